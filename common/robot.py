"""The robot's kinematic limits and pose, shared by the simulator and the local planner.

Defaults are the paper's (section 5.2) except where the paper leaves a point
open; each such decision is a named constant below with its reason.
"""

from __future__ import annotations

import msgspec

PAPER_MAX_SPEED_MPS = 1.5
PAPER_MAX_YAW_RATE_RPS = 0.35
PAPER_ACCEL_MPS2 = 0.2
PAPER_YAW_ACCEL_RPS2 = 0.9

BRAKING_DECEL_MPS2 = 0.5
"""Open point: the paper prints v̇_d = 0 m/s², which means the robot could never
slow down.  We brake at 0.5 m/s² = v_max / prediction window, so a full stop
from top speed fits inside the 3 s window the DWA looks ahead (and V_b,
Eq 4.2, is meaningful)."""

CONTROL_PERIOD_S = 0.1
"""Open point: the paper gives no control period; 0.1 s is the common DWA rate
(PythonRobotics, Nav2's 10–20 Hz controller)."""

COMMAND_TIMEOUT_S = 0.5
"""A base controller brakes when commands stop for this long (5 control periods)."""

MIN_RADIUS_M = 0.005
"""Smallest non-zero footprint radius (5 mm).  The swept collision check samples the
path every r/2, so a radius of 1e-290 m would ask for ~1e288 poses per period; below
5 mm a robot is a point for any practical map, and 0 says so."""


class RobotLimits(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """Speed and acceleration limits of a differential-drive (unicycle) robot, Eq 4.1–4.2."""

    max_speed_mps: float = PAPER_MAX_SPEED_MPS
    min_speed_mps: float = 0.0
    max_yaw_rate_rps: float = PAPER_MAX_YAW_RATE_RPS
    accel_mps2: float = PAPER_ACCEL_MPS2
    decel_mps2: float = BRAKING_DECEL_MPS2
    yaw_accel_rps2: float = PAPER_YAW_ACCEL_RPS2
    radius_m: float = 0.0
    """Circular footprint radius; 0 is the paper's point robot, else >= MIN_RADIUS_M."""


class Pose(msgspec.Struct, frozen=True):
    """Planar pose and body velocity in the world frame (x right, y up, theta from +x)."""

    x: float
    y: float
    theta: float
    v: float = 0.0
    w: float = 0.0
