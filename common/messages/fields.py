"""The constrained field types of the messages: finite floats, JavaScript-safe integers,
bounded lists and strings, and the enumerations (``Literal`` types) they carry."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from common.messages.limits import FLOAT_MAX, MAX_MAP_CELLS, MAX_SAFE_INT

Finite = Annotated[float, msgspec.Meta(ge=-FLOAT_MAX, le=FLOAT_MAX)]
"""Any finite float (the bounds exclude NaN and ±infinity)."""
NonNegative = Annotated[float, msgspec.Meta(ge=0.0, le=FLOAT_MAX)]
Positive = Annotated[float, msgspec.Meta(gt=0.0, le=FLOAT_MAX)]
Count = Annotated[int, msgspec.Meta(ge=0, le=MAX_SAFE_INT)]
"""A non-negative integer a JavaScript reader holds exactly (ticks, counters, revisions)."""
Int32 = Annotated[int, msgspec.Meta(ge=-(2**31), le=2**31 - 1)]
GridCell = tuple[Int32, Int32]
"""``[row, col]``, zero-based, row 0 = the first line of the map file."""
CellList = Annotated[list[GridCell], msgspec.Meta(max_length=MAX_MAP_CELLS)]
RequestId = Annotated[str, msgspec.Meta(min_length=1, max_length=128)]
ShortText = Annotated[str, msgspec.Meta(max_length=256)]
Text = Annotated[str, msgspec.Meta(max_length=4096)]

Algorithm = Literal["astar", "aco", "improved-aco", "improved-aco-paper"]
"""The global planner's algorithms (``services.global_planner.planner.ALGORITHMS``)."""
PlanErrorCode = Literal[
    "bad_cell", "no_path", "bad_parameter", "bad_request", "too_large", "no_map"
]
NavState = Literal[
    "idle",
    "ready",
    "following",
    "braking",
    "replanning",
    "recovering",
    "reached",
    "stuck",
    "canceled",
]
"""The navigator's statuses (``services.local_planner.navigator.NavStatus``), plus
``idle`` (no goal), ``ready`` (the local planner holds its first plan and waits for the
mission's first tick) and ``canceled`` (the goal was canceled or preempted).  ``reached``,
``stuck`` and ``canceled`` end a goal."""
ReasonCode = Literal[
    "",
    "reached",
    "stuck",
    "no_path",
    "planner_error",
    "planner_unavailable",
    "off_map",
    "timeout",
    "preempted",
    "canceled",
]
"""Why a goal ended, for machines (``NavigationStatus.reason`` says it for humans):
``no_path`` (the goal is blocked, off the map or walled in), ``planner_error`` (the global
planner refused the request: too large, bad parameter), ``planner_unavailable`` (no global
planner answered for the patience), ``stuck`` (no progress, replan limit), ``off_map``
(the robot is not on the map), ``timeout`` (the goal's own time limit), ``preempted`` (a
new goal replaced it), ``canceled``."""
GoalId = Annotated[str, msgspec.Meta(min_length=1, max_length=128, pattern=r"^[^\x00-\x1f]+$")]
ClockMode = Literal["lockstep", "realtime"]
ServiceState = Literal["starting", "ready", "stopping"]
