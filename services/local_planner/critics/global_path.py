"""δ_g, the global-path term of Eq 4.6 (improved DWA)."""

from __future__ import annotations

import numpy as np

from services.local_planner.config import GlobalPathConfig
from services.local_planner.critics.base import ScoringCritic, StepContext, TrajectoryBatch


def global_path_critic(
    end_x_m: np.ndarray, end_y_m: np.ndarray, path_nodes_ahead_xy_m: np.ndarray
) -> np.ndarray:
    """δ_g(v, w) of Eq 4.6, as −distance from the trajectory's end to its nearest next path node.

    The paper's (x_g, y_g) is "the next node closest to the endpoint of the
    predicted trajectory": per trajectory, the closest of the global-path nodes
    ahead of the robot (``path_nodes_ahead_xy_m``, shape (n, 2)).  Negated like
    δ_t.  With no nodes ahead the term is 0 for every trajectory.
    """
    nodes = np.asarray(path_nodes_ahead_xy_m, dtype=np.float64).reshape(-1, 2)
    if nodes.shape[0] == 0:
        return np.zeros(np.shape(end_x_m))
    dx = end_x_m[:, None] - nodes[None, :, 0]
    dy = end_y_m[:, None] - nodes[None, :, 1]
    return np.asarray(-np.sqrt((dx * dx + dy * dy).min(axis=1)))


def nodes_within_lookahead(path_nodes_xy_m: np.ndarray, lookahead_m: float) -> np.ndarray:
    """The leading nodes whose distance along the path from the first node is ≤ ``lookahead_m``."""
    nodes = np.asarray(path_nodes_xy_m, dtype=np.float64).reshape(-1, 2)
    if nodes.shape[0] <= 1:
        return nodes
    along_m = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(nodes, axis=0).T))))
    return nodes[along_m <= lookahead_m]


class GlobalPathCritic(ScoringCritic):
    """Eq 4.6's δ_g over the path nodes ahead, up to ``lookahead_m`` along the path (c5)."""

    name = "global_path"

    def __init__(self, config: GlobalPathConfig) -> None:
        super().__init__()
        self.weight = config.weight
        self.lookahead_m = config.lookahead_m
        self._nodes = np.empty((0, 2))

    def prepare(self, step: StepContext) -> None:
        super().prepare(step)
        self._nodes = nodes_within_lookahead(step.path_nodes_xy, self.lookahead_m)

    @property
    def nodes(self) -> np.ndarray:
        """This step's path nodes ahead within the lookahead (n, 2)."""
        return self._nodes

    def score(self, batch: TrajectoryBatch) -> np.ndarray:
        return global_path_critic(batch.end_x_m, batch.end_y_m, self._nodes)
