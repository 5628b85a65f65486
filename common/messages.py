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
"""

from __future__ import annotations

import copy
import math
import sys
import time
from functools import cache
from typing import Annotated, Any, ClassVar, Literal, Protocol, TypeVar

import msgspec
import numpy as np

from common.grid import OccupancyGrid
from common.obstacles import MovingObstacleEstimate, ObstacleShape, SensedObstacles

# --- limits ------------------------------------------------------------------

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

_FLOAT_MAX = sys.float_info.max

# --- constrained scalar types --------------------------------------------------

Finite = Annotated[float, msgspec.Meta(ge=-_FLOAT_MAX, le=_FLOAT_MAX)]
"""Any finite float (the bounds exclude NaN and ±infinity)."""
NonNegative = Annotated[float, msgspec.Meta(ge=0.0, le=_FLOAT_MAX)]
Positive = Annotated[float, msgspec.Meta(gt=0.0, le=_FLOAT_MAX)]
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


class MessageError(ValueError):
    """A payload that is not a valid message of the expected type (one-line reason)."""


def _require_within(value: float, limit: float, name: str, unit: str) -> None:
    """ValueError (a validation error on decode) for a finite ``|value| > limit``.

    Non-finite values are left to the field types (``Finite``), which :func:`encode`
    and :func:`decode` check with their own message.
    """
    if math.isfinite(value) and abs(value) > limit:
        raise ValueError(f"{name} = {value!r} {unit} is beyond ±{limit:g} {unit}")


def _require_pose(x: float, y: float, theta: float) -> None:
    _require_within(x, MAX_COORDINATE_M, "x", "m")
    _require_within(y, MAX_COORDINATE_M, "y", "m")
    _require_within(theta, MAX_ANGLE_RAD, "theta", "rad")


def _require_velocity(v: float, w: float, v_name: str = "v", w_name: str = "w") -> None:
    _require_within(v, MAX_SPEED_MPS, v_name, "m/s")
    _require_within(w, MAX_YAW_RATE_RPS, w_name, "rad/s")


# --- time ----------------------------------------------------------------------


class Time(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """A point in time as whole seconds and nanoseconds (Foxglove's ``time``).

    Simulation messages carry the simulator's clock (seconds since the run
    began); :meth:`now` is the wall clock (seconds since the Unix epoch).
    """

    sec: Annotated[int, msgspec.Meta(ge=0, le=2**32 - 1)]
    nsec: Annotated[int, msgspec.Meta(ge=0, le=999_999_999)]

    @classmethod
    def from_seconds(cls, seconds: float) -> Time:
        """The time ``seconds`` after zero, rounded to the nearest nanosecond."""
        if not math.isfinite(seconds) or seconds < 0:
            raise ValueError(f"a time must be a finite, non-negative number of seconds: {seconds}")
        sec = math.floor(seconds)
        nsec = round((seconds - sec) * 1e9)
        if nsec >= 1_000_000_000:
            sec, nsec = sec + 1, nsec - 1_000_000_000
        return cls(sec=sec, nsec=nsec)

    @classmethod
    def from_nanoseconds(cls, nanoseconds: int) -> Time:
        """The time ``nanoseconds`` after zero."""
        if nanoseconds < 0:
            raise ValueError(f"a time must be non-negative: {nanoseconds} ns")
        sec, nsec = divmod(int(nanoseconds), 1_000_000_000)
        return cls(sec=sec, nsec=nsec)

    @classmethod
    def now(cls) -> Time:
        """The wall clock (Unix epoch)."""
        return cls.from_nanoseconds(time.time_ns())

    def to_seconds(self) -> float:
        return self.sec + self.nsec * 1e-9

    def to_nanoseconds(self) -> int:
        """Exact integer nanoseconds (e.g. an MCAP ``log_time``)."""
        return self.sec * 1_000_000_000 + self.nsec


# --- map -----------------------------------------------------------------------


class MapMsg(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """The occupancy grid with its metric placement (latched: published and served).

    ``cells`` is the grid bit-packed row-major, first cell in the most
    significant bit of the first byte (``numpy.packbits(blocked.ravel())``),
    ``ceil(rows * cols / 8)`` bytes, padding bits zero; base64 in JSON.
    ``revision`` increments whenever the map changes.
    """

    SCHEMA: ClassVar[str] = "antnav.Map"
    VERSION: ClassVar[int] = 1

    revision: Count
    rows: Annotated[int, msgspec.Meta(ge=1, le=MAX_MAP_CELLS)]
    cols: Annotated[int, msgspec.Meta(ge=1, le=MAX_MAP_CELLS)]
    cell_size_m: Positive
    origin_x_m: Finite
    """World x of the grid's lower-left corner (ROS map_server convention)."""
    origin_y_m: Finite
    cells: bytes
    source: ShortText = ""
    """Where the map came from (a file name), for humans."""

    def __post_init__(self) -> None:
        n_cells = self.rows * self.cols
        if n_cells > MAX_MAP_CELLS:
            raise ValueError(
                f"map of {self.rows}×{self.cols} = {n_cells} cells exceeds {MAX_MAP_CELLS}"
            )
        expected = (n_cells + 7) // 8
        if len(self.cells) != expected:
            raise ValueError(
                f"cells hold {len(self.cells)} bytes; a {self.rows}×{self.cols} map "
                f"needs {expected}"
            )
        padding = expected * 8 - n_cells
        if padding and self.cells[-1] & ((1 << padding) - 1):
            raise ValueError("padding bits after the last cell must be zero")
        if self.cell_size_m < MIN_CELL_SIZE_M:
            raise ValueError(f"cell_size_m = {self.cell_size_m!r} is below {MIN_CELL_SIZE_M:g} m")
        reach_m = max(abs(self.origin_x_m), abs(self.origin_y_m)) + (
            max(self.rows, self.cols) * self.cell_size_m
        )
        if math.isfinite(reach_m) and reach_m > MAX_COORDINATE_M:
            raise ValueError(
                f"a {self.rows}×{self.cols} map of {self.cell_size_m:g} m cells at origin "
                f"({self.origin_x_m:g}, {self.origin_y_m:g}) m reaches beyond "
                f"±{MAX_COORDINATE_M:g} m"
            )


class MapUpdate(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """Cells that became blocked (``added``) or free (``removed``); applying it to revision
    ``revision - 1`` gives ``revision``.

    A receiver that holds an older revision than ``revision - 1`` has missed an
    update and should fetch the whole map again.
    """

    SCHEMA: ClassVar[str] = "antnav.MapUpdate"
    VERSION: ClassVar[int] = 1

    stamp: Time
    revision: Count
    added: CellList
    removed: CellList = []


# --- global planning -----------------------------------------------------------


class PlanRequest(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """A global-plan query (the payload of a query on ``{ns}/plan``).

    ``iterations`` / ``ants`` override the algorithm's ACO defaults; the
    planner checks their range (``bad_parameter``).  ``extra_blocked`` are
    cells to treat as blocked on top of the map, e.g. the cells the local
    planner sensed when it asks for a replan.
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


# --- robot state and sensing -----------------------------------------------------


class Odometry(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """The robot's pose (m, m, rad; world frame, theta from +x) and body velocity (m/s, rad/s)."""

    SCHEMA: ClassVar[str] = "antnav.Odometry"
    VERSION: ClassVar[int] = 1

    stamp: Time
    tick: Count
    x: Finite
    y: Finite
    theta: Finite
    v: Finite
    w: Finite

    def __post_init__(self) -> None:
        _require_pose(self.x, self.y, self.theta)
        _require_velocity(self.v, self.w)


class MovingObstacle(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """A moving obstacle: centre (m), velocity (m/s), shape.

    ``size_m`` is the radius of a disc or the half side of an axis-aligned square.
    """

    id: Int32
    x: Finite
    y: Finite
    vx: Finite
    vy: Finite
    shape: ObstacleShape
    size_m: NonNegative

    def __post_init__(self) -> None:
        _require_within(self.x, MAX_COORDINATE_M, "x", "m")
        _require_within(self.y, MAX_COORDINATE_M, "y", "m")
        _require_within(self.vx, MAX_SPEED_MPS, "vx", "m/s")
        _require_within(self.vy, MAX_SPEED_MPS, "vy", "m/s")
        _require_within(self.size_m, MAX_COORDINATE_M, "size_m", "m")


class SensedObstaclesMsg(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """One sensor reading: blocked cells not on the known map, and moving obstacles in range."""

    SCHEMA: ClassVar[str] = "antnav.SensedObstacles"
    VERSION: ClassVar[int] = 1

    stamp: Time
    tick: Count
    cells: CellList
    moving: list[MovingObstacle]


class VelocityCommand(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """The local planner's command for control tick ``tick``."""

    SCHEMA: ClassVar[str] = "antnav.VelocityCommand"
    VERSION: ClassVar[int] = 1

    stamp: Time
    tick: Count
    v_mps: Finite
    w_rps: Finite

    def __post_init__(self) -> None:
        _require_velocity(self.v_mps, self.w_rps, "v_mps", "w_rps")


class LocalPlan(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """The chosen DWA trajectory as ``[x_m, y_m, theta_rad]`` poses, and how many samples
    were evaluated (``samples``) and survived the obstacle check (``admissible``)."""

    SCHEMA: ClassVar[str] = "antnav.LocalPlan"
    VERSION: ClassVar[int] = 1

    stamp: Time
    tick: Count
    poses: Annotated[list[tuple[Finite, Finite, Finite]], msgspec.Meta(max_length=MAX_POSES)]
    admissible: Count
    samples: Count

    def __post_init__(self) -> None:
        for x, y, theta in self.poses:
            _require_pose(x, y, theta)


class NavigationStatus(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """What the local planner is doing, and why (``reason`` is empty when there is none).

    ``initial_heading_rad`` (only in a ``ready`` status): the start heading the
    simulator gives the robot, None = keep the scenario's.  ``compute_ms`` and
    ``samples``: the wall time of this tick's navigator step and the DWA samples
    it evaluated (None when no step ran).  ``plan_request_id``: the
    :class:`PlanRequest` whose global path the robot follows now (empty before
    the first plan), so a recording tells which plan replies were adopted.
    """

    SCHEMA: ClassVar[str] = "antnav.NavigationStatus"
    VERSION: ClassVar[int] = 1

    stamp: Time
    tick: Count
    status: NavState
    reason: Text
    replans: Count
    distance_to_goal_m: NonNegative
    initial_heading_rad: Finite | None = None
    compute_ms: NonNegative | None = None
    samples: Count | None = None
    plan_request_id: Annotated[str, msgspec.Meta(max_length=128)] = ""
    goal_id: Annotated[str, msgspec.Meta(max_length=128)] = ""
    """The goal this status is about ("" when idle, or for the standing goal of an
    in-process run)."""
    reason_code: ReasonCode = ""
    """Why the goal ended (in a ``reached``, ``stuck`` or ``canceled`` status), else ""."""


class NavigationGoal(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """Drive to ``(x, y)`` m in the map frame, like Nav2's NavigateToPose goal.

    ``goal_id`` names the goal: the statuses and the outcome about it carry it, and a
    goal with the id of the current one changes nothing (a sender may repeat it until
    it sees a status).  A new id preempts the current goal.  ``theta_rad``: the heading
    to turn to once there (None: any).  ``tolerance_m``: how close counts as reached
    (None: the local planner's default).  ``time_limit_s``: simulated seconds after
    which the goal ends ``stuck`` / ``timeout`` (None: no limit).
    """

    SCHEMA: ClassVar[str] = "antnav.NavigationGoal"
    VERSION: ClassVar[int] = 1

    stamp: Time
    goal_id: GoalId
    x: Finite
    y: Finite
    theta_rad: Finite | None = None
    tolerance_m: Annotated[float, msgspec.Meta(gt=0.0, le=1.0e3)] | None = None
    time_limit_s: Annotated[float, msgspec.Meta(gt=0.0, le=1.0e7)] | None = None

    def __post_init__(self) -> None:
        _require_pose(self.x, self.y, 0.0 if self.theta_rad is None else self.theta_rad)


class GoalCancel(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """Cancel goal ``goal_id`` ("" = whatever goal is current); the robot brakes."""

    SCHEMA: ClassVar[str] = "antnav.GoalCancel"
    VERSION: ClassVar[int] = 1

    stamp: Time
    goal_id: Annotated[str, msgspec.Meta(max_length=128)] = ""


# --- simulation ----------------------------------------------------------------


class ClockTick(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """The simulator's clock: tick ``tick`` begins at simulated time ``stamp``."""

    SCHEMA: ClassVar[str] = "antnav.ClockTick"
    VERSION: ClassVar[int] = 1

    stamp: Time
    tick: Count
    mode: ClockMode


class RobotState(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """A robot's true pose (m, m, rad) and body velocity (m/s, rad/s)."""

    x: Finite
    y: Finite
    theta: Finite
    v: Finite
    w: Finite

    def __post_init__(self) -> None:
        _require_pose(self.x, self.y, self.theta)
        _require_velocity(self.v, self.w)


class GroundTruth(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """The simulator's truth at a tick: robot, every moving obstacle, contact, and the
    cells that have appeared so far (all of them, so a late reader needs no history)."""

    SCHEMA: ClassVar[str] = "antnav.GroundTruth"
    VERSION: ClassVar[int] = 1

    stamp: Time
    tick: Count
    robot: RobotState
    moving: list[MovingObstacle]
    collided: bool
    appeared: CellList


class MissionOutcome(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """How a run ended; the fields of ``antnav navigate --json`` (without the traces).

    ``min_clearance_m`` is None when nothing was ever in range,
    ``time_to_goal_s`` None when the goal was not reached.
    """

    SCHEMA: ClassVar[str] = "antnav.MissionOutcome"
    VERSION: ClassVar[int] = 1

    stamp: Time
    reached: bool
    collisions: Count
    min_clearance_m: Finite | None
    trajectory_length_m: NonNegative
    time_to_goal_s: NonNegative | None
    steps: Count
    replans: Count
    compute_ms_per_step: NonNegative
    samples_per_step: NonNegative
    reason: Text
    scenario: ShortText = ""
    planner: ShortText = ""
    seed: Count = 0
    goal_id: Annotated[str, msgspec.Meta(max_length=128)] = ""
    """The goal this mission drove to."""
    reason_code: ShortText = ""
    """The local planner's reason code for the end (``ReasonCode``), or ``collision`` /
    ``time_limit`` when the simulator ended it."""


# --- services ------------------------------------------------------------------


class ServiceStatus(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """A service's lifecycle state and counters (e.g. ``published:<key>``, ``rejected:<key>``).

    ``stamp`` is the wall clock.
    """

    SCHEMA: ClassVar[str] = "antnav.ServiceStatus"
    VERSION: ClassVar[int] = 1

    stamp: Time
    service: ShortText
    state: ServiceState
    counters: dict[ShortText, Count] = {}


MESSAGE_TYPES: tuple[type[msgspec.Struct], ...] = (
    MapMsg,
    MapUpdate,
    PlanRequest,
    PlanResultMsg,
    PlanError,
    GlobalPath,
    Odometry,
    SensedObstaclesMsg,
    VelocityCommand,
    LocalPlan,
    NavigationStatus,
    NavigationGoal,
    GoalCancel,
    ClockTick,
    ServiceStatus,
    GroundTruth,
    MissionOutcome,
)
"""Every top-level message type (the ones with ``SCHEMA`` and ``VERSION``)."""

_BY_SCHEMA: dict[str, type[msgspec.Struct]] = {cls.SCHEMA: cls for cls in MESSAGE_TYPES}  # type: ignore[attr-defined]

M = TypeVar("M", bound=msgspec.Struct)


def type_for_schema(schema: str) -> type[msgspec.Struct] | None:
    """The message type whose ``SCHEMA`` is ``schema`` (e.g. from a Zenoh encoding), if any."""
    return _BY_SCHEMA.get(schema)


# --- encoding --------------------------------------------------------------------


def encode(msg: msgspec.Struct) -> bytes:
    """``msg`` as msgspec JSON, after checking every field against its type.

    Raises :class:`MessageError` for a value the type forbids, e.g. a NaN or
    infinite float (which JSON would turn into ``null``) or an out-of-range
    integer: a bad message fails at the sender, not at every reader.
    """
    cls = type(msg)
    if getattr(cls, "SCHEMA", None) is None:
        raise MessageError(f"{cls.__name__} is not an antnav message type")
    try:
        msgspec.convert(msgspec.to_builtins(msg, builtin_types=(bytes,)), cls)
    except (msgspec.ValidationError, ValueError) as err:
        raise MessageError(f"{cls.SCHEMA}: {_one_line(err)}") from None  # type: ignore[attr-defined]
    return msgspec.json.encode(msg)


@cache
def _decoder(cls: type[M]) -> msgspec.json.Decoder[M]:
    return msgspec.json.Decoder(cls)


def decode(data: bytes | bytearray | memoryview, cls: type[M]) -> M:
    """Decode one ``cls`` message; :class:`MessageError` (one line) if it is not one."""
    name = getattr(cls, "SCHEMA", cls.__name__)
    if len(data) > MAX_PAYLOAD_BYTES:
        raise MessageError(f"{name}: payload of {len(data)} bytes exceeds {MAX_PAYLOAD_BYTES}")
    try:
        return _decoder(cls).decode(data)
    except (msgspec.DecodeError, msgspec.ValidationError) as err:
        raise MessageError(f"{name}: {_one_line(err)}") from None
    except RecursionError:  # nesting deeper than the decoder follows
        raise MessageError(f"{name}: JSON is nested too deeply") from None


_FINITE_BOUNDS = (f"`float` >= {-_FLOAT_MAX!r}", f"`float` <= {_FLOAT_MAX!r}")


def _one_line(err: Exception) -> str:
    text = " ".join(str(err).split())
    for bound in _FINITE_BOUNDS:
        text = text.replace(bound, "a finite `float`")
    return text


# --- schemas ---------------------------------------------------------------------

JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"


def json_schema(cls: type[msgspec.Struct]) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a message type, self-contained.

    ``msgspec.json.schema`` refers to nested structs through ``$defs``; here
    every ``$ref`` is inlined so a reader (an MCAP viewer) can validate with
    this one document.  ``title`` is the schema name, ``$comment`` carries
    the version.
    """
    raw = msgspec.json.schema(cls)
    defs = raw.get("$defs", {})
    schema = _inline(raw, defs, ())
    schema.pop("$defs", None)
    schema["title"] = cls.SCHEMA  # type: ignore[attr-defined]
    schema["$comment"] = f"{cls.SCHEMA} version {cls.VERSION}"  # type: ignore[attr-defined]
    return {"$schema": JSON_SCHEMA_DIALECT, **schema}


def _inline(node: Any, defs: dict[str, Any], seen: tuple[str, ...]) -> Any:
    if isinstance(node, dict):
        ref = node.get("$ref")
        if isinstance(ref, str):
            name = ref.removeprefix("#/$defs/")
            if name in seen:
                raise ValueError(f"recursive message type {name} cannot be inlined")
            target = _inline(copy.deepcopy(defs[name]), defs, (*seen, name))
            extra = {k: _inline(v, defs, seen) for k, v in node.items() if k != "$ref"}
            return {**target, **extra}
        out = {k: _inline(v, defs, seen) for k, v in node.items() if k != "$defs"}
        # The ±float-max bounds of Finite only exclude NaN/inf, which JSON cannot hold anyway.
        if out.get("minimum") == -_FLOAT_MAX:
            del out["minimum"]
        if out.get("maximum") == _FLOAT_MAX:
            del out["maximum"]
        return out
    if isinstance(node, list):
        return [_inline(v, defs, seen) for v in node]
    return node


# --- conversions -----------------------------------------------------------------


def map_to_msg(grid: OccupancyGrid, revision: int) -> MapMsg:
    """The wire form of ``grid`` at map revision ``revision``."""
    if grid.rows * grid.cols > MAX_MAP_CELLS:
        raise MessageError(
            f"map of {grid.rows}×{grid.cols} cells exceeds the {MAX_MAP_CELLS}-cell limit"
        )
    try:
        return MapMsg(
            revision=revision,
            rows=grid.rows,
            cols=grid.cols,
            cell_size_m=float(grid.cell_size_m),
            origin_x_m=float(grid.origin_xy_m[0]),
            origin_y_m=float(grid.origin_xy_m[1]),
            cells=np.packbits(grid.blocked.ravel(), bitorder="big").tobytes(),
            source=grid.source[-256:],
        )
    except ValueError as err:  # the map reaches beyond MAX_COORDINATE_M
        raise MessageError(f"{MapMsg.SCHEMA}: {_one_line(err)}") from None


def msg_to_grid(msg: MapMsg) -> OccupancyGrid:
    """The :class:`OccupancyGrid` a :class:`MapMsg` carries (already validated on decode)."""
    n_cells = msg.rows * msg.cols
    bits = np.unpackbits(np.frombuffer(msg.cells, dtype=np.uint8), count=n_cells, bitorder="big")
    return OccupancyGrid(
        bits.reshape(msg.rows, msg.cols).astype(np.bool_),
        cell_size_m=msg.cell_size_m,
        origin_xy_m=(msg.origin_x_m, msg.origin_y_m),
        source=msg.source or f"map revision {msg.revision}",
    )


class PlanResultLike(Protocol):
    """What :func:`plan_result_to_msg` reads (``services.global_planner.planner.PlanResult``)."""

    algorithm: str
    path: list[tuple[int, int]]
    length: float
    pruned_path: list[tuple[int, int]]
    pruned_length: float
    turning_points: int
    convergence_iteration: int | None
    runtime_s: float


def plan_result_to_msg(request_id: str, result: PlanResultLike) -> PlanResultMsg:
    """The wire form of a planner result answering ``request_id``."""
    return PlanResultMsg(
        request_id=request_id,
        algorithm=result.algorithm,  # type: ignore[arg-type]
        path=[(int(r), int(c)) for r, c in result.path],
        length=float(result.length),
        pruned_path=[(int(r), int(c)) for r, c in result.pruned_path],
        pruned_length=float(result.pruned_length),
        turning_points=int(result.turning_points),
        convergence_iteration=(
            None if result.convergence_iteration is None else int(result.convergence_iteration)
        ),
        runtime_s=float(result.runtime_s),
    )


def sensed_to_msg(sensed: SensedObstacles, tick: int) -> SensedObstaclesMsg:
    """The wire form of a sensor reading taken at control tick ``tick``."""
    return SensedObstaclesMsg(
        stamp=Time.from_seconds(sensed.time_s),
        tick=tick,
        cells=[(int(r), int(c)) for r, c in sensed.cells],
        moving=[
            MovingObstacle(id=o.id, x=o.x, y=o.y, vx=o.vx, vy=o.vy, shape=o.shape, size_m=o.size_m)
            for o in sensed.moving
        ],
    )


def msg_to_sensed(msg: SensedObstaclesMsg) -> SensedObstacles:
    """The :class:`SensedObstacles` the local planner's core consumes."""
    return SensedObstacles(
        time_s=msg.stamp.to_seconds(),
        cells=[(r, c) for r, c in msg.cells],
        moving=[
            MovingObstacleEstimate(
                id=o.id, x=o.x, y=o.y, vx=o.vx, vy=o.vy, shape=o.shape, size_m=o.size_m
            )
            for o in msg.moving
        ],
    )


__all__ = [
    "MAX_ANGLE_RAD",
    "MAX_COORDINATE_M",
    "MAX_MAP_CELLS",
    "MAX_PAYLOAD_BYTES",
    "MAX_SPEED_MPS",
    "MAX_YAW_RATE_RPS",
    "MESSAGE_TYPES",
    "MIN_CELL_SIZE_M",
    "ClockTick",
    "GlobalPath",
    "GoalCancel",
    "GroundTruth",
    "LocalPlan",
    "MapMsg",
    "MapUpdate",
    "MessageError",
    "MissionOutcome",
    "MovingObstacle",
    "NavigationGoal",
    "NavigationStatus",
    "Odometry",
    "PlanError",
    "PlanRequest",
    "PlanResultMsg",
    "ReasonCode",
    "RobotState",
    "SensedObstaclesMsg",
    "ServiceStatus",
    "Time",
    "VelocityCommand",
    "decode",
    "encode",
    "json_schema",
    "map_to_msg",
    "msg_to_grid",
    "msg_to_sensed",
    "plan_result_to_msg",
    "sensed_to_msg",
    "type_for_schema",
]
