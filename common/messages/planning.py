"""Global planning on the wire: the plan query, its result or error, and the path a robot
follows now."""

from __future__ import annotations

from typing import Annotated, ClassVar

import msgspec

from common.messages.fields import (
    Algorithm,
    CellList,
    Count,
    GridCell,
    Int32,
    NonNegative,
    PlanErrorCode,
    RequestId,
    Text,
)
from common.messages.stamp import Time


class PlanRequest(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """A global-plan query (the payload of a query on ``{ns}/plan``).

    ``iterations`` / ``ants`` override the algorithm's ACO defaults; the
    planner checks their range (``bad_parameter``).  ``extra_blocked`` are
    cells to treat as blocked on top of the map, e.g. the cells the local
    planner sensed when it asks for a replan.  ``timeout_s``: how long the asker
    waits for the answer (0: not said); a query that waited that long for a
    planning worker is dropped unplanned (its asker has stopped listening).
    """

    SCHEMA: ClassVar[str] = "antnav.PlanRequest"
    VERSION: ClassVar[int] = 1

    request_id: RequestId
    algorithm: Algorithm
    start: GridCell
    goal: GridCell
    seed: Count = 0
    iterations: Int32 | None = None
    ants: Int32 | None = None
    allow_corner_cutting: bool = False
    extra_blocked: CellList = []
    timeout_s: NonNegative = 0.0


class PlanResultMsg(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """A successful plan with the metrics of the paper's Tables 1–2 (the planner's PlanResult)."""

    SCHEMA: ClassVar[str] = "antnav.PlanResult"
    VERSION: ClassVar[int] = 1

    request_id: RequestId
    algorithm: Algorithm
    path: CellList
    length: NonNegative
    pruned_path: CellList
    pruned_length: NonNegative
    turning_points: Count
    convergence_iteration: Count | None
    runtime_s: NonNegative


class PlanError(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """Why a plan request failed.

    ``request_id`` is empty when the request was too malformed to read it.
    Codes: ``bad_cell`` (start/goal off the map or blocked), ``no_path``,
    ``bad_parameter`` (an ACO setting out of range), ``bad_request`` (not a
    valid :class:`PlanRequest`), ``too_large`` (beyond the planner's limits),
    ``no_map`` (the planner has no map yet).
    """

    SCHEMA: ClassVar[str] = "antnav.PlanError"
    VERSION: ClassVar[int] = 1

    request_id: Annotated[str, msgspec.Meta(max_length=128)]
    code: PlanErrorCode
    message: Text


class GlobalPath(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """The global path a robot follows now; ``revision`` increments with each new plan."""

    SCHEMA: ClassVar[str] = "antnav.GlobalPath"
    VERSION: ClassVar[int] = 1

    stamp: Time
    revision: Count
    path: CellList
    pruned_path: CellList
    request_id: Annotated[str, msgspec.Meta(max_length=128)] = ""
    """The :class:`PlanRequest` this path answers, if any."""
