"""Every message antnav's processes exchange, as ``msgspec.Struct`` types.

These types are the one source of truth: the wire encoding (msgspec JSON), the
MCAP schema (:func:`json_schema`, JSON Schema draft 2020-12, self-contained)
and the documentation all come from them.

Conventions:

- Every struct is frozen, keyword-only and rejects unknown fields; each topic
  message has a class-level schema name (``SCHEMA = "antnav.Odometry"``) and a
  ``VERSION`` that increments on any incompatible change.
- Times are :class:`Time` ``{sec, nsec}`` objects, never 64-bit nanoseconds
  (JavaScript readers such as Foxglove lose precision on those); integers are
  bounded to JavaScript's safe range for the same reason.
- Floats must be finite.  JSON has no NaN/infinity and msgspec encodes them as
  ``null``, which a reader then rejects (or, for an optional field, silently
  reads as "absent"); :func:`encode` therefore refuses them at the sender.
- Cells are ``[row, col]`` pairs of the map grid (``common.grid``'s convention).
  Messages do not know the map, so an off-map cell is the consumer's to reject.
- Values no map or robot can have are rejected on decode (and construction):
  positions beyond ±:data:`MAX_COORDINATE_M`, speeds beyond :data:`MAX_SPEED_MPS`
  / :data:`MAX_YAW_RATE_RPS`, angles beyond ±:data:`MAX_ANGLE_RAD`, a map
  reaching beyond ±:data:`MAX_COORDINATE_M` or with cells under
  :data:`MIN_CELL_SIZE_M`.  They are checked in
  ``__post_init__``, so they are not part of the JSON Schema.
- :func:`decode` raises one :class:`MessageError` with a one-line reason for
  anything that is not a valid message of the expected type.

The package, one job per module: :mod:`~common.messages.limits` (the bounds),
:mod:`~common.messages.fields` (constrained field types and enumerations),
:mod:`~common.messages.stamp` (:class:`Time`), one module per family of
messages (:mod:`~common.messages.map_messages`,
:mod:`~common.messages.planning`, :mod:`~common.messages.sensing`,
:mod:`~common.messages.navigation`, :mod:`~common.messages.simulation`,
:mod:`~common.messages.service_status`), :mod:`~common.messages.registry`
(every message type, by schema name), :mod:`~common.messages.codec`
(:func:`encode`, :func:`decode`), :mod:`~common.messages.schema`
(:func:`json_schema`) and :mod:`~common.messages.conversions` (between the
wire and the cores).  Every name is importable from ``common.messages`` itself.
"""

from __future__ import annotations

from common.messages.codec import MessageError, decode, encode
from common.messages.conversions import (
    PlanResultLike,
    map_to_msg,
    msg_to_grid,
    msg_to_sensed,
    plan_result_to_msg,
    sensed_to_msg,
)
from common.messages.fields import (
    Algorithm,
    CellList,
    ClockMode,
    Count,
    Finite,
    GoalId,
    GridCell,
    Int32,
    NavState,
    NonNegative,
    PlanErrorCode,
    Positive,
    ReasonCode,
    RequestId,
    ServiceState,
    ShortText,
    Text,
)
from common.messages.limits import (
    MAX_ANGLE_RAD,
    MAX_COORDINATE_M,
    MAX_MAP_CELLS,
    MAX_PAYLOAD_BYTES,
    MAX_POSES,
    MAX_SAFE_INT,
    MAX_SPEED_MPS,
    MAX_YAW_RATE_RPS,
    MIN_CELL_SIZE_M,
)
from common.messages.map_messages import MapMsg, MapUpdate
from common.messages.navigation import (
    GoalCancel,
    LocalPlan,
    NavigationGoal,
    NavigationStatus,
    VelocityCommand,
)
from common.messages.planning import GlobalPath, PlanError, PlanRequest, PlanResultMsg
from common.messages.registry import MESSAGE_TYPES, schema_of, type_for_schema, version_of
from common.messages.schema import JSON_SCHEMA_DIALECT, json_schema
from common.messages.sensing import MovingObstacle, Odometry, SensedObstaclesMsg
from common.messages.service_status import ServiceStatus
from common.messages.simulation import ClockTick, GroundTruth, MissionOutcome, RobotState
from common.messages.stamp import Time

__all__ = [
    "JSON_SCHEMA_DIALECT",
    "MAX_ANGLE_RAD",
    "MAX_COORDINATE_M",
    "MAX_MAP_CELLS",
    "MAX_PAYLOAD_BYTES",
    "MAX_POSES",
    "MAX_SAFE_INT",
    "MAX_SPEED_MPS",
    "MAX_YAW_RATE_RPS",
    "MESSAGE_TYPES",
    "MIN_CELL_SIZE_M",
    "Algorithm",
    "CellList",
    "ClockMode",
    "ClockTick",
    "Count",
    "Finite",
    "GlobalPath",
    "GoalCancel",
    "GoalId",
    "GridCell",
    "GroundTruth",
    "Int32",
    "LocalPlan",
    "MapMsg",
    "MapUpdate",
    "MessageError",
    "MissionOutcome",
    "MovingObstacle",
    "NavState",
    "NavigationGoal",
    "NavigationStatus",
    "NonNegative",
    "Odometry",
    "PlanError",
    "PlanErrorCode",
    "PlanRequest",
    "PlanResultLike",
    "PlanResultMsg",
    "Positive",
    "ReasonCode",
    "RequestId",
    "RobotState",
    "SensedObstaclesMsg",
    "ServiceState",
    "ServiceStatus",
    "ShortText",
    "Text",
    "Time",
    "VelocityCommand",
    "decode",
    "encode",
    "json_schema",
    "map_to_msg",
    "msg_to_grid",
    "msg_to_sensed",
    "plan_result_to_msg",
    "schema_of",
    "sensed_to_msg",
    "type_for_schema",
    "version_of",
]
