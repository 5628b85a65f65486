"""Room around the robot on the known map: segments with clearance, the escape direction."""

from __future__ import annotations

import math
from collections.abc import Sequence

from common.obstacles import MovingObstacleEstimate
from services.local_planner.distance_field import ClearanceField
from services.local_planner.rollout import field_clearance_m


def segment_has_room(
    field: ClearanceField,
    x0: float,
    y0: float,
    x1: float,
    y1: float,
    margin_m: float,
    step_m: float = 0.05,
    resting: Sequence[MovingObstacleEstimate] = (),
) -> bool:
    """Whether every point of the segment, sampled every ``step_m``, has more than
    ``margin_m`` from the known map and from the obstacles at rest ``resting``."""
    steps = max(1, math.ceil(math.hypot(x1 - x0, y1 - y0) / step_m))
    for k in range(steps + 1):
        f = k / steps
        x, y = x0 + f * (x1 - x0), y0 + f * (y1 - y0)
        if min(field_clearance_m(field, x, y), resting_clearance_m(resting, x, y)) <= margin_m:
            return False
    return True


def resting_clearance_m(resting: Sequence[MovingObstacleEstimate], x_m: float, y_m: float) -> float:
    """Distance from (x, y) to the nearest of ``resting`` (a disc, or a square's bounding
    disc), inf without any."""
    best = math.inf
    for o in resting:
        size = o.size_m if o.shape == "disc" else o.size_m * math.sqrt(2.0)
        best = min(best, max(math.hypot(x_m - o.x, y_m - o.y) - size, 0.0))
    return best


def escape_heading_rad(
    field: ClearanceField,
    x_m: float,
    y_m: float,
    step_m: float = 0.05,
    resting: Sequence[MovingObstacleEstimate] = (),
) -> float | None:
    """The direction in which clearance grows fastest (away from the nearest obstacle),
    from central differences of the clearance field; None where the field is flat
    (nothing within its horizon).  An obstacle at rest of ``resting`` nearer than the
    map's nearest: straight away from its centre."""
    nearest = min(resting, key=lambda o: math.hypot(x_m - o.x, y_m - o.y), default=None)
    if nearest is not None and resting_clearance_m(resting, x_m, y_m) < field_clearance_m(
        field, x_m, y_m
    ):
        return math.atan2(y_m - nearest.y, x_m - nearest.x)
    h = step_m
    dx = field_clearance_m(field, x_m + h, y_m) - field_clearance_m(field, x_m - h, y_m)
    dy = field_clearance_m(field, x_m, y_m + h) - field_clearance_m(field, x_m, y_m - h)
    if math.hypot(dx, dy) < 1e-9:
        return None
    return math.atan2(dy, dx)
