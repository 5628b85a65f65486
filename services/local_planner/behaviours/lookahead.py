"""The traditional DWA's look-ahead: the farthest node up to the carrot seen with room."""

from __future__ import annotations

from common.robot import Pose
from services.local_planner.distance_field import ClearanceField
from services.local_planner.free_space import segment_has_room
from services.local_planner.tracking import NearestNodeTracker, SubgoalTracker


def visible_target(
    tracker: SubgoalTracker, field: ClearanceField, pose: Pose, margin_m: float
) -> tuple[float, float]:
    """The tracker's target, or for a look-ahead the farthest node up to it that the robot
    sees with room (a pure-pursuit carrot must not cut a corner: aiming through an
    obstacle corner wedges the robot into it)."""
    if not isinstance(tracker, NearestNodeTracker) or tracker.lookahead_m <= 0:
        return tracker.current_xy_m
    nodes = tracker.nodes
    first, last = tracker.nearest_index, tracker.index
    for index in range(last, first, -1):
        x, y = nodes[index]
        if segment_has_room(field, pose.x, pose.y, float(x), float(y), margin_m):
            return (float(x), float(y))
    x, y = nodes[min(first + 1, len(nodes) - 1)]
    return (float(x), float(y))
