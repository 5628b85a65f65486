"""`--robot-config FILE.toml`: the robot a local planner drives, without a scenario.

The file holds the fields of the scenario's ``[robot]`` table (``common.robot.RobotLimits``)
at the top level, plus the sensor range and the control period::

    max_speed_mps = 0.8
    radius_m = 0.2
    detection_radius_m = 3.0   # optional: caps the speed to what can be sensed
    control_period_s = 0.1     # optional: the simulator's / base's tick period

Every field is optional (the paper's robot, a 0.1 s period, no sensor cap); an unknown
field or a bad value is an error naming the file and the field.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import msgspec

from common.robot import CONTROL_PERIOD_S, MIN_RADIUS_M, RobotLimits

_PAPER = RobotLimits()


class RobotFileError(ValueError):
    """A robot file that cannot be used; one line naming the file and the problem."""


class RobotFile(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """The robot file's fields (see the module docstring)."""

    max_speed_mps: float = _PAPER.max_speed_mps
    min_speed_mps: float = _PAPER.min_speed_mps
    max_yaw_rate_rps: float = _PAPER.max_yaw_rate_rps
    accel_mps2: float = _PAPER.accel_mps2
    decel_mps2: float = _PAPER.decel_mps2
    yaw_accel_rps2: float = _PAPER.yaw_accel_rps2
    radius_m: float = _PAPER.radius_m
    detection_radius_m: float | None = None
    control_period_s: float = CONTROL_PERIOD_S

    def limits(self) -> RobotLimits:
        fields = msgspec.structs.asdict(self)
        del fields["detection_radius_m"], fields["control_period_s"]
        return RobotLimits(**fields)


_POSITIVE = ("max_speed_mps", "max_yaw_rate_rps", "accel_mps2", "decel_mps2", "control_period_s")
_LIMIT = 1000.0


def load_robot_file(path: str | Path) -> RobotFile:
    """Read and check ``path``; :class:`RobotFileError` (one line) for any problem."""
    try:
        text = Path(path).read_bytes()
    except OSError as err:
        raise RobotFileError(f"{path}: cannot read: {err.strerror or err}") from None
    try:
        raw = tomllib.loads(text.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise RobotFileError(f"{path}: not TOML: {err}") from None
    try:
        robot = msgspec.convert(raw, RobotFile)
    except msgspec.ValidationError as err:
        raise RobotFileError(f"{path}: {err}") from None
    for name in msgspec.structs.asdict(robot):
        value = getattr(robot, name)
        if value is None:
            continue
        positive = name in _POSITIVE or name == "detection_radius_m"
        if (positive and not value > 0) or abs(value) > _LIMIT or value != value:
            bound = "> 0" if positive else f"within ±{_LIMIT:g}"
            raise RobotFileError(f"{path}: {name} = {value!r}: must be {bound}")
    if robot.radius_m < 0 or 0 < robot.radius_m < MIN_RADIUS_M:
        raise RobotFileError(
            f"{path}: radius_m = {robot.radius_m!r}: must be 0 (a point) or >= {MIN_RADIUS_M:g} m"
        )
    if robot.min_speed_mps > robot.max_speed_mps:
        raise RobotFileError(
            f"{path}: min_speed_mps = {robot.min_speed_mps!r}: must be <= max_speed_mps"
        )
    return robot


__all__ = ["RobotFile", "RobotFileError", "load_robot_file"]
