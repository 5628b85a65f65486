"""Sub-goal room: a sub-goal is left only once the next one is in sight with room (improved DWA)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from services.local_planner.distance_field import ClearanceField
from services.local_planner.free_space import segment_has_room


class SubgoalRoom:
    """The tracker's ``may_leave`` check for the nodes of one plan.

    A robot within the acceptance radius of node i may leave it for node i + 1
    when the straight segment from the robot to node i + 1 keeps more than
    ``margin_m`` (the robot's radius) from every known blocked cell — or
    when even the segment from node i itself does not, since then waiting
    cannot help and the tracker behaves as without this check.  See
    :class:`services.local_planner.config.SubgoalRoomConfig` for why.
    ``field`` gives the current clearance field (it changes as cells are sensed).
    """

    def __init__(
        self, nodes_xy_m: np.ndarray, field: Callable[[], ClearanceField], margin_m: float
    ) -> None:
        self._nodes = np.asarray(nodes_xy_m, dtype=np.float64).reshape(-1, 2)
        self._field = field
        self._margin_m = margin_m

    def _has_room(self, x0: float, y0: float, index: int) -> bool:
        x1, y1 = self._nodes[index + 1]
        return segment_has_room(self._field(), x0, y0, float(x1), float(y1), self._margin_m)

    def __call__(self, x_m: float, y_m: float, index: int) -> bool:
        if index + 1 >= self._nodes.shape[0]:
            return True
        if self._has_room(x_m, y_m, index):
            return True
        node_x, node_y = self._nodes[index]
        return not self._has_room(float(node_x), float(node_y), index)
