"""Room around the robot on the known map: segments with clearance, the escape direction."""

from __future__ import annotations

import math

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
) -> bool:
    """Whether every point of the segment, sampled every ``step_m``, has more than ``margin_m``."""
    steps = max(1, math.ceil(math.hypot(x1 - x0, y1 - y0) / step_m))
    for k in range(steps + 1):
        f = k / steps
        if field_clearance_m(field, x0 + f * (x1 - x0), y0 + f * (y1 - y0)) <= margin_m:
            return False
    return True


def escape_heading_rad(
    field: ClearanceField, x_m: float, y_m: float, step_m: float = 0.05
) -> float | None:
    """The direction in which clearance grows fastest (away from the nearest obstacle),
    from central differences of the clearance field; None where the field is flat
    (nothing within its horizon)."""
    h = step_m
    dx = field_clearance_m(field, x_m + h, y_m) - field_clearance_m(field, x_m - h, y_m)
    dy = field_clearance_m(field, x_m, y_m + h) - field_clearance_m(field, x_m, y_m - h)
    if math.hypot(dx, dy) < 1e-9:
        return None
    return math.atan2(dy, dx)
