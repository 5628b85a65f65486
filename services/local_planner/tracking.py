"""Which node of a path the robot is heading for; the initial heading of Eq 4.4."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

LeaveCheck = Callable[[float, float, int], bool]
"""``(x_m, y_m, index)`` → whether a robot there may leave node ``index`` for the next one."""


def initial_heading(
    start_xy_m: tuple[float, float], first_subgoal_xy_m: tuple[float, float]
) -> float:
    """Eq 4.4: the heading from the start to the first sub-goal, φ = atan2(y1 − ys, x1 − xs)."""
    return math.atan2(first_subgoal_xy_m[1] - start_xy_m[1], first_subgoal_xy_m[0] - start_xy_m[0])


class SubgoalTracker:
    """Which node of a path the robot is heading for.

    The current node advances when the robot is within ``acceptance_radius_m``
    of it, or has passed it: its projection onto the segment leading into the
    node (for the first node, the segment leaving it) lies beyond the node.
    The last node is never passed this way; the caller decides when the goal
    is reached.  ``may_leave``, when given, is asked before a node within the
    acceptance radius counts as reached (a passed node is left regardless).
    """

    def __init__(
        self,
        nodes_xy_m: np.ndarray,
        acceptance_radius_m: float,
        may_leave: LeaveCheck | None = None,
    ) -> None:
        nodes = np.asarray(nodes_xy_m, dtype=np.float64).reshape(-1, 2)
        if nodes.shape[0] == 0:
            raise ValueError("a SubgoalTracker needs at least one node")
        self._nodes = nodes
        self._radius_m = float(acceptance_radius_m)
        self._may_leave = may_leave
        self._index = 0

    @property
    def index(self) -> int:
        return self._index

    @property
    def nodes(self) -> np.ndarray:
        """All the path's nodes, (n, 2)."""
        return self._nodes

    @property
    def current_xy_m(self) -> tuple[float, float]:
        node = self._nodes[self._index]
        return (float(node[0]), float(node[1]))

    @property
    def is_final(self) -> bool:
        return self._index == self._nodes.shape[0] - 1

    def nodes_ahead(self) -> np.ndarray:
        """The nodes from the current one to the end (a view)."""
        return self._nodes[self._index :]

    def _reached_or_passed(self, x_m: float, y_m: float) -> bool:
        node = self._nodes[self._index]
        within = math.hypot(x_m - node[0], y_m - node[1]) <= self._radius_m
        if within and (self._may_leave is None or self._may_leave(x_m, y_m, self._index)):
            return True
        if self._nodes.shape[0] == 1:
            return False
        # beyond the node along the segment into it (the first node: the one leaving it)
        i = self._index
        along = self._nodes[1] - node if i == 0 else node - self._nodes[i - 1]
        return float(np.dot((x_m - node[0], y_m - node[1]), along)) > 0.0

    def update(self, x_m: float, y_m: float) -> int:
        """Advance past every reached or passed node; returns the current index."""
        while not self.is_final and self._reached_or_passed(x_m, y_m):
            self._index += 1
        return self._index


class NearestNodeTracker(SubgoalTracker):
    """Tracking of a dense cell path: the target is the first node ``lookahead_m`` past
    the nearest node ahead (``lookahead_m`` 0: node by node).

    For the traditional DWA on the unpruned cell path (nodes one cell apart),
    and for the δ_g nodes ahead of the robot.  See
    :class:`services.local_planner.config.LookaheadConfig` for why a look-ahead.
    """

    def __init__(
        self,
        nodes_xy_m: np.ndarray,
        acceptance_radius_m: float,
        lookahead_m: float,
        search_nodes: int = 8,
    ) -> None:
        super().__init__(nodes_xy_m, acceptance_radius_m)
        self.lookahead_m = lookahead_m
        self.search_nodes = search_nodes
        self._nearest = 0

    @property
    def nearest_index(self) -> int:
        """The path node the robot is nearest to (never moves backwards)."""
        return self._nearest

    def update(self, x_m: float, y_m: float) -> int:
        """Advance the nearest node (never backwards, at most ``search_nodes`` at a time),
        then put the target ``lookahead_m`` along the path from it."""
        window = self._nodes[self._nearest : self._nearest + self.search_nodes]
        self._nearest += int(np.argmin(np.hypot(window[:, 0] - x_m, window[:, 1] - y_m)))
        if self.lookahead_m <= 0.0:
            self._index = max(self._index, self._nearest)
            return super().update(x_m, y_m)
        target = self._nearest
        last = self._nodes.shape[0] - 1
        while target < last and math.dist(self._nodes[target], self._nodes[self._nearest]) < (
            self.lookahead_m
        ):
            target += 1
        self._index = target
        return self._index
