"""The bounds a scenario keeps beyond its types, so a run ends and its numbers mean something."""

from __future__ import annotations

from common.arguments import MAX_SEED

MAX_TICKS = 100_000
"""Most control ticks a scenario may last (``time_limit_s / control_period_s``): 10 000 s at
the default 10 Hz.  A run is bounded, however long the stated limit."""
MAX_CONTROL_PERIOD_S = 1.0
"""Longest control period: a robot commanded once a second is already barely controlled."""
MAX_ROBOT_LIMIT = 1000.0
"""Largest value of any ``[robot]`` limit (m/s, rad/s, m/s², rad/s², m): far beyond a ground
robot (the paper's drives at 1.5 m/s), small enough that no simulated number overflows."""

__all__ = ["MAX_CONTROL_PERIOD_S", "MAX_ROBOT_LIMIT", "MAX_SEED", "MAX_TICKS"]
