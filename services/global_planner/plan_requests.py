"""What a plan request asks for, checked before it is planned: the colony's limits, the
map with the request's extra blocked cells, and the error a bad request gets."""

from __future__ import annotations

import msgspec
import numpy as np

from common.grid import OccupancyGrid
from common.messages import MAX_PAYLOAD_BYTES, PlanErrorCode, PlanRequest
from services.global_planner.planner import PlanTooLargeError, check_budget, params_for

MAX_MESSAGE_CHARS = 4096
"""PlanError.message's limit."""


class RequestError(Exception):
    """A request that gets a :class:`PlanError` (code and one-line message)."""

    def __init__(self, code: PlanErrorCode, message: str) -> None:
        super().__init__(message)
        self.code: PlanErrorCode = code
        self.message = " ".join(message.split())[:MAX_MESSAGE_CHARS]


class _RequestIdOnly(msgspec.Struct):
    """Just the ``request_id`` of a JSON object (every other field skipped, not built)."""

    request_id: str = ""


_request_id_decoder = msgspec.json.Decoder(_RequestIdOnly)


def request_id_of(payload: bytes) -> str:
    """The ``request_id`` of a payload that is not a valid PlanRequest, if it has a usable one."""
    if len(payload) > MAX_PAYLOAD_BYTES:
        return ""  # not parsed at all: decode refused it for its size
    try:
        value = _request_id_decoder.decode(payload).request_id
    except (msgspec.DecodeError, msgspec.ValidationError, RecursionError):
        return ""
    return value if len(value) <= 128 else ""


def check_limits(request: PlanRequest, grid: OccupancyGrid) -> str | None:
    """Raise :class:`RequestError` for ``iterations`` / ``ants`` out of range (``bad_parameter``)
    or beyond the planner's limits (``too_large``, :func:`~planner.check_budget`).

    A colony that is only too costly for this map is not an error: the reason it will be
    planned with A* instead is returned (None: planned as asked)."""
    for name, value in (("iterations", request.iterations), ("ants", request.ants)):
        if value is not None and value < 1:
            raise RequestError("bad_parameter", f"{name}={value} must be at least 1")
    params = None
    if request.algorithm != "astar":
        overrides = {
            name: value
            for name, value in (("iterations", request.iterations), ("ants", request.ants))
            if value is not None
        }
        params = params_for(request.algorithm, **overrides)
    try:
        return check_budget(grid, request.algorithm, params, astar_fallback=True)
    except PlanTooLargeError as err:
        raise RequestError("too_large", str(err)) from None


def planning_grid(request: PlanRequest, grid: OccupancyGrid) -> OccupancyGrid:
    """The map with ``extra_blocked`` added (off-map cells ignored, as ``with_blocked`` does)."""
    if not request.extra_blocked:
        return grid
    cells = np.asarray(request.extra_blocked, dtype=np.int64).reshape(-1, 2)
    inside = (
        (cells[:, 0] >= 0)
        & (cells[:, 0] < grid.rows)
        & (cells[:, 1] >= 0)
        & (cells[:, 1] < grid.cols)
    )
    cells = cells[inside]
    blocked = grid.blocked.copy()
    blocked[cells[:, 0], cells[:, 1]] = True
    return OccupancyGrid(blocked, grid.cell_size_m, grid.origin_xy_m, grid.source)
