"""The bounds every message is checked against: sizes, and values no map or robot can have.

A finite value beyond these is refused on decode (and construction) by the
messages' ``__post_init__`` (:func:`require_within` and its kin), so the bounds
are not part of the JSON Schema.
"""

from __future__ import annotations

import math
import sys

MAX_MAP_CELLS = 4_000_000
"""Largest map a :class:`MapMsg` may carry (2000 × 2000): 500 kB of bits on the wire."""

MAX_PAYLOAD_BYTES = 16 * 1024 * 1024
"""Largest payload :func:`decode` accepts; a full-size map is about 0.7 MB."""

MAX_POSES = 100_000
"""Largest number of poses in a :class:`LocalPlan`."""

MAX_SAFE_INT = 2**53 - 1
"""Largest integer a JavaScript reader represents exactly."""

MAX_COORDINATE_M = 1.0e7
"""Largest ``|x|`` or ``|y|`` of a world position (10 000 km): every map a :class:`MapMsg`
may carry lies inside, so a pose beyond it is off every map (e.g. ``x = 1e300``)."""

MAX_SPEED_MPS = 1000.0
"""Largest linear speed (robot, obstacle, command) a message may carry; the paper's robot
drives at 1.5 m/s."""

MAX_YAW_RATE_RPS = 1000.0
"""Largest angular speed a message may carry (the paper's robot: 0.35 rad/s)."""

MIN_CELL_SIZE_M = 1.0e-3
"""Smallest cell a map may have (1 mm; ROS maps use 5 cm): below it, metres → cells overflow."""

MAX_ANGLE_RAD = 1.0e6
"""Largest ``|theta|``: headings are wrapped to [-π, π); this only refuses absurd ones."""

FLOAT_MAX = sys.float_info.max
"""The largest finite float: ``Finite``'s bounds, which exclude NaN and ±infinity."""


def require_within(value: float, limit: float, name: str, unit: str) -> None:
    """ValueError (a validation error on decode) for a finite ``|value| > limit``.

    Non-finite values are left to the field types (``Finite``), which :func:`encode`
    and :func:`decode` check with their own message.
    """
    if math.isfinite(value) and abs(value) > limit:
        raise ValueError(f"{name} = {value!r} {unit} is beyond ±{limit:g} {unit}")


def require_pose(x: float, y: float, theta: float) -> None:
    require_within(x, MAX_COORDINATE_M, "x", "m")
    require_within(y, MAX_COORDINATE_M, "y", "m")
    require_within(theta, MAX_ANGLE_RAD, "theta", "rad")


def require_poses(poses: list[tuple[float, float, float]]) -> None:
    """:func:`require_pose` for each of ``poses``, fast when all are in range (one chained
    comparison a pose: a fleet's robot decodes dozens of announced plans a tick)."""
    m, a = MAX_COORDINATE_M, MAX_ANGLE_RAD
    for x, y, theta in poses:
        if not (-m <= x <= m and -m <= y <= m and -a <= theta <= a):
            require_pose(x, y, theta)  # out of range or not finite: its own verdict


def require_velocity(v: float, w: float, v_name: str = "v", w_name: str = "w") -> None:
    require_within(v, MAX_SPEED_MPS, v_name, "m/s")
    require_within(w, MAX_YAW_RATE_RPS, w_name, "rad/s")
