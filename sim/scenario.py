"""Scenario files: one TOML file describes a dynamic world run (paper section 5.2).

The types below are the file format (``msgspec.Struct``, frozen, unknown keys
rejected).  :func:`load_scenario` decodes and validates a file;
:func:`build_world` turns a scenario into a :class:`sim.world.World`.  Every
problem raises :class:`ScenarioError`, whose message is one line naming the
file, the field path and the bad value::

    corridor.toml: moving_obstacles[0].speed_mps = -0.4: expected `float` >= 0.0

Example::

    name = "example"
    time_limit_s = 120.0
    seed = 0
    detection_radius_m = 2.5          # optional, default DEFAULT_DETECTION_RADIUS_M
    control_period_s = 0.1            # optional, default CONTROL_PERIOD_S

    [map]
    cell_size_m = 1.0                 # optional: 1.0 inline; file maps keep their own
    inline = '''
    ....#
    .....
    '''                               # or: file = "../../common/data/maps/paper-20x20.txt"

    [start]
    cell = [1, 0]                     # or: x = 0.5, y = 0.5
    theta_rad = 0.0                   # optional

    [goal]
    cell = [0, 3]

    [robot]                           # optional, any RobotLimits field; defaults = paper's
    max_speed_mps = 1.5

    [[added_cells]]                   # grey cells: blocked from time_s on
    time_s = 3.0
    cells = [[0, 2], [1, 2]]          # a wall across the map from t = 3 s

    [[moving_obstacles]]
    shape = "disc"                    # "disc" (size_m = radius) or "square" (half side)
    size_m = 0.4
    speed_mps = 0.4
    route_cells = [[1, 4], [1, 0]]    # or route = [[x, y], ...] in metres
    mode = "pingpong"                 # or "loop"
    phase_s = 0.0

Cells are zero-based ``(row, col)``, row 0 = the first line of the map.

Beyond the types, :func:`validate_scenario` refuses what would make a run
endless or its numbers meaningless: more than :data:`MAX_TICKS` control ticks
(``time_limit_s / control_period_s``), a control period above
:data:`MAX_CONTROL_PERIOD_S`, robot limits above :data:`MAX_ROBOT_LIMIT`,
obstacle speeds, sizes, routes, phases or headings beyond the bounds messages
carry (:mod:`common.messages`), and a map reaching beyond
``±MAX_COORDINATE_M``.  The map itself holds at most
:data:`common.map_formats.MAX_MAP_CELLS` cells.
"""

from __future__ import annotations

import math
import os
import re
import stat
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any, Literal

import msgspec
import numpy as np

from common.grid import Cell, OccupancyGrid
from common.map_formats import MAX_MAP_FILE_BYTES, MapFormatError, load_map, parse_text_grid
from common.messages import MAX_ANGLE_RAD, MAX_COORDINATE_M, MAX_SPEED_MPS, MIN_CELL_SIZE_M
from common.robot import CONTROL_PERIOD_S, MIN_RADIUS_M, Pose, RobotLimits
from sim.collision import footprint_hits_grid
from sim.routes import MovingObstacle
from sim.world import DEFAULT_DETECTION_RADIUS_M, TimedCells, World

SCENARIO_DIR = Path(__file__).parent / "scenarios"
"""Where the shipped scenario files live."""

MAX_TICKS = 100_000
"""Most control ticks a scenario may last (``time_limit_s / control_period_s``): 10 000 s at
the default 10 Hz.  A run is bounded, however long the stated limit."""
MAX_CONTROL_PERIOD_S = 1.0
"""Longest control period: a robot commanded once a second is already barely controlled."""
MAX_ROBOT_LIMIT = 1000.0
"""Largest value of any ``[robot]`` limit (m/s, rad/s, m/s², rad/s², m): far beyond a ground
robot (the paper's drives at 1.5 m/s), small enough that no simulated number overflows."""

from common.arguments import MAX_SEED  # noqa: E402  (one limit for files and arguments)

PositiveFloat = Annotated[float, msgspec.Meta(gt=0)]
NonNegativeFloat = Annotated[float, msgspec.Meta(ge=0)]
CellPair = tuple[int, int]
PointXY = tuple[float, float]


class ScenarioError(ValueError):
    """A scenario that cannot be used; ``str()`` is one line: file, field path, value, problem."""

    def __init__(self, source: str, field: str, value: Any, problem: str) -> None:
        self.source = source
        self.field = field
        self.value = value
        self.problem = problem
        where = f"{field} = {_show(value)}" if value is not _MISSING else field
        super().__init__(" ".join(f"{source}: {where}: {problem}".split()))


_MISSING: Any = type("_Missing", (), {"__repr__": lambda self: "<missing>"})()


def _show(value: Any, limit: int = 80) -> str:
    """A short one-line rendering of a bad value, arrays written as in TOML (``[1, 2]``)."""
    text = repr(_as_written(value))
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _as_written(value: Any) -> Any:
    if isinstance(value, tuple | list):
        return [_as_written(v) for v in value]
    if isinstance(value, dict):
        return {k: _as_written(v) for k, v in value.items()}
    return value


# --- the file format -----------------------------------------------------------


class MapSpec(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """``[map]``: exactly one of ``file`` (path relative to the scenario file) or ``inline``.

    ``inline`` is the project's text grid (:func:`common.map_formats.parse_text_grid`):
    rows of ``.`` (free) and ``#`` (blocked), indentation ignored.  ``cell_size_m``
    defaults to 1.0 for inline maps; a file map keeps its own resolution (ROS
    YAML) or 1.0 unless this is given.
    """

    file: str | None = None
    inline: str | None = None
    cell_size_m: PositiveFloat | None = None


class StartSpec(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """``[start]``: ``cell = [row, col]`` (the cell's centre) or ``x``, ``y`` in metres; heading."""

    cell: CellPair | None = None
    x: float | None = None
    y: float | None = None
    theta_rad: float = 0.0


class GoalSpec(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """``[goal]``: ``cell = [row, col]``."""

    cell: CellPair


class AddedCellsSpec(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """``[[added_cells]]``: grey cells that become blocked at ``time_s``."""

    time_s: NonNegativeFloat
    cells: list[CellPair]


class MovingObstacleSpec(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """``[[moving_obstacles]]``: a shape on a waypoint route.

    Exactly one of ``route`` (``[x, y]`` in metres, world frame) or ``route_cells``
    (``[row, col]``, converted to cell centres).  Route points in metres may lie
    off the map (an obstacle may enter from outside).
    """

    shape: Literal["disc", "square"]
    size_m: PositiveFloat
    speed_mps: NonNegativeFloat
    route: list[PointXY] | None = None
    route_cells: list[CellPair] | None = None
    mode: Literal["loop", "pingpong"] = "loop"
    phase_s: float = 0.0


class Scenario(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """One scenario file.  ``seed`` is for the planners (the world itself is deterministic)."""

    name: str
    map: MapSpec
    start: StartSpec
    goal: GoalSpec
    time_limit_s: PositiveFloat
    robot: RobotLimits = msgspec.field(default_factory=RobotLimits)
    detection_radius_m: PositiveFloat = DEFAULT_DETECTION_RADIUS_M
    control_period_s: PositiveFloat = CONTROL_PERIOD_S
    added_cells: list[AddedCellsSpec] = []
    moving_obstacles: list[MovingObstacleSpec] = []
    seed: Annotated[int, msgspec.Meta(ge=0, le=MAX_SEED)] = 0

    def with_overrides(self, **changes: Any) -> Scenario:
        """A copy with top-level fields replaced (``msgspec.structs.replace``); not re-validated."""
        return msgspec.structs.replace(self, **changes)

    def with_obstacle_phases(self, phases_s: Sequence[float]) -> Scenario:
        """A copy whose moving obstacles start at these phases (one per obstacle, in order)."""
        if len(phases_s) != len(self.moving_obstacles):
            raise ValueError(
                f"{len(phases_s)} phases for {len(self.moving_obstacles)} moving obstacles"
            )
        obstacles = [
            msgspec.structs.replace(o, phase_s=float(p))
            for o, p in zip(self.moving_obstacles, phases_s, strict=True)
        ]
        return msgspec.structs.replace(self, moving_obstacles=obstacles)


# --- decoding ------------------------------------------------------------------


def load_scenario(path: str | Path) -> Scenario:
    """Read, decode and validate a scenario file; ``map.file`` comes back as an absolute path."""
    path = Path(path)
    source = str(path)
    try:
        info = os.stat(path)
        if stat.S_ISDIR(info.st_mode):
            raise IsADirectoryError(21, "Is a directory")
        if not stat.S_ISREG(info.st_mode):  # a FIFO would block, /dev/zero never end
            raise ScenarioError(source, "<file>", source, "cannot read: not a regular file")
        if info.st_size > MAX_MAP_FILE_BYTES:
            raise ScenarioError(
                source,
                "<file>",
                source,
                f"file of {info.st_size} bytes is larger than the {MAX_MAP_FILE_BYTES}-byte limit",
            )
        data = path.read_bytes()
    except OSError as err:
        raise ScenarioError(source, "<file>", source, f"cannot read: {err.strerror}") from err
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ScenarioError(
            source,
            "<file>",
            _MISSING,
            f"not a UTF-8 text file (invalid byte at offset {err.start})",
        ) from err
    return parse_scenario(text, source=source, base_dir=path.parent)


def parse_scenario(
    text: str, *, source: str = "<string>", base_dir: Path | None = None
) -> Scenario:
    """Decode and validate scenario TOML text.

    A relative ``map.file`` is resolved against ``base_dir`` (default: the working directory).
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        problem = re.sub(r"\s*\(at line \d+, column \d+\)", "", str(err))
        raise ScenarioError(
            source, _toml_where(str(err)), _MISSING, f"TOML syntax error: {problem}"
        ) from err
    _reject_non_finite(data, source)
    try:
        scenario = msgspec.convert(data, Scenario)
    except msgspec.ValidationError as err:
        raise _from_validation_error(err, data, source) from err
    if scenario.map.file is not None:
        map_path = Path(scenario.map.file)
        if not map_path.is_absolute():
            map_path = (base_dir or Path.cwd()) / map_path
        scenario = msgspec.structs.replace(
            scenario, map=msgspec.structs.replace(scenario.map, file=str(map_path.resolve()))
        )
    validate_scenario(scenario, source=source)
    return scenario


def _toml_where(message: str) -> str:
    match = re.search(r"line (\d+), column (\d+)", message)
    return f"line {match[1]}, column {match[2]}" if match else "<toml>"


def _reject_non_finite(data: Any, source: str, path: str = "") -> None:
    """TOML allows ``nan`` and ``inf``; no scenario number may be either."""
    if isinstance(data, float) and not math.isfinite(data):
        raise ScenarioError(source, path or "<root>", data, "must be a finite number")
    if isinstance(data, dict):
        for key, value in data.items():
            _reject_non_finite(value, source, f"{path}.{key}" if path else str(key))
    elif isinstance(data, list):
        for i, value in enumerate(data):
            _reject_non_finite(value, source, f"{path}[{i}]")


_AT = re.compile(r"^(?P<problem>.*?)(?: - at `\$(?P<path>[^`]*)`)?$")


def _from_validation_error(err: msgspec.ValidationError, data: Any, source: str) -> ScenarioError:
    """Turn msgspec's message (``... - at `$.a[0].b` ``) into field path + offending value."""
    match = _AT.match(str(err))
    assert match is not None
    problem = match["problem"]
    field = (match["path"] or "").lstrip(".")
    named = re.match(r"Object (missing required|contains unknown) field `([^`]+)`", problem)
    if named:
        field = f"{field}.{named[2]}" if field else named[2]
        if named[1] == "missing required":
            return ScenarioError(source, field, _MISSING, "missing required field")
        return ScenarioError(source, field, _lookup(data, field), "unknown field")
    return ScenarioError(
        source, field or "<root>", _lookup(data, field), problem[0].lower() + problem[1:]
    )


def _lookup(data: Any, field: str) -> Any:
    """The raw TOML value at a msgspec-style path such as ``moving_obstacles[0].speed_mps``."""
    value = data
    for key, index in re.findall(r"([^.\[\]]+)|\[(\d+)\]", field):
        try:
            value = value[key] if key else value[int(index)]
        except (KeyError, IndexError, TypeError):
            return _MISSING
    return value


# --- semantic checks -------------------------------------------------------------


def validate_scenario(
    scenario: Scenario, *, source: str, grid: OccupancyGrid | None = None
) -> None:
    """Checks the types cannot express: map choice, cells on the map and free, routes, limits."""
    _validate_robot(scenario.robot, source)
    _validate_timing(scenario, source)
    grid = grid if grid is not None else scenario_grid(scenario, source=source)
    _validate_extent(grid, scenario, source)
    radius_m = scenario.robot.radius_m
    start = scenario.start
    _require_within(start.theta_rad, MAX_ANGLE_RAD, "start.theta_rad", source)
    if scenario.detection_radius_m > MAX_COORDINATE_M:
        raise ScenarioError(
            source,
            "detection_radius_m",
            scenario.detection_radius_m,
            f"must be <= {MAX_COORDINATE_M:g} m",
        )
    start_as_given: object
    if start.cell is not None:
        if start.x is not None or start.y is not None:
            raise ScenarioError(
                source, "start", _start_value(start), "give `cell` or `x`/`y`, not both"
            )
        _require_free_cell(grid, start.cell, "start.cell", source)
        x_m, y_m = grid.cell_center_xy(start.cell)
        start_field, start_as_given = "start.cell", start.cell
    elif start.x is not None and start.y is not None:
        x_m, y_m = start.x, start.y
        start_field, start_as_given = "start", (start.x, start.y)
    else:
        raise ScenarioError(
            source, "start", _start_value(start), "needs `cell` or both `x` and `y`"
        )
    if footprint_hits_grid(grid, x_m, y_m, radius_m):
        raise ScenarioError(
            source,
            start_field,
            start_as_given,
            f"robot footprint (radius {radius_m} m) touches a blocked cell or the map edge",
        )
    _require_free_cell(grid, scenario.goal.cell, "goal.cell", source)
    for i, added in enumerate(scenario.added_cells):
        for j, cell in enumerate(added.cells):
            field = f"added_cells[{i}].cells[{j}]"
            _require_on_map(grid, cell, field, source)
            if grid.blocked[cell]:
                raise ScenarioError(source, field, cell, "is already blocked on the static map")
    for i, obstacle in enumerate(scenario.moving_obstacles):
        prefix = f"moving_obstacles[{i}]"
        if (obstacle.route is None) == (obstacle.route_cells is None):
            given = {"route": obstacle.route, "route_cells": obstacle.route_cells}
            raise ScenarioError(
                source, prefix, given, "give exactly one of `route` or `route_cells`"
            )
        _require_within(obstacle.speed_mps, MAX_SPEED_MPS, f"{prefix}.speed_mps", source)
        _require_within(obstacle.size_m, MAX_COORDINATE_M, f"{prefix}.size_m", source)
        _require_within(
            obstacle.phase_s, MAX_TICKS * MAX_CONTROL_PERIOD_S, f"{prefix}.phase_s", source
        )
        name = "route" if obstacle.route is not None else "route_cells"
        waypoints = obstacle.route if obstacle.route is not None else obstacle.route_cells
        assert waypoints is not None
        for j, point in enumerate(obstacle.route or []):
            for axis, value in zip("xy", point, strict=True):
                _require_within(value, MAX_COORDINATE_M, f"{prefix}.route[{j}].{axis}", source)
        if len(waypoints) < 2:
            raise ScenarioError(
                source, f"{prefix}.{name}", waypoints, "a route needs at least 2 waypoints"
            )
        if obstacle.route_cells is not None:
            for j, cell in enumerate(obstacle.route_cells):
                _require_on_map(grid, cell, f"{prefix}.route_cells[{j}]", source)


def _start_value(start: StartSpec) -> dict[str, Any]:
    return {k: v for k, v in msgspec.structs.asdict(start).items() if v is not None}


def _validate_robot(robot: RobotLimits, source: str) -> None:
    for name in (
        "max_speed_mps",
        "max_yaw_rate_rps",
        "accel_mps2",
        "decel_mps2",
        "yaw_accel_rps2",
        "radius_m",
    ):
        value = getattr(robot, name)
        if value < 0:
            raise ScenarioError(source, f"robot.{name}", value, "must be >= 0")
        if value > MAX_ROBOT_LIMIT:
            raise ScenarioError(source, f"robot.{name}", value, f"must be <= {MAX_ROBOT_LIMIT:g}")
    if 0.0 < robot.radius_m < MIN_RADIUS_M:
        raise ScenarioError(
            source,
            "robot.radius_m",
            robot.radius_m,
            f"must be 0 (a point robot) or >= {MIN_RADIUS_M:g} m",
        )
    if abs(robot.min_speed_mps) > MAX_ROBOT_LIMIT:
        raise ScenarioError(
            source,
            "robot.min_speed_mps",
            robot.min_speed_mps,
            f"must be within ±{MAX_ROBOT_LIMIT:g}",
        )
    if robot.min_speed_mps > robot.max_speed_mps:
        raise ScenarioError(
            source,
            "robot.min_speed_mps",
            robot.min_speed_mps,
            f"must be <= robot.max_speed_mps ({robot.max_speed_mps})",
        )


def _validate_timing(scenario: Scenario, source: str) -> None:
    period_s = scenario.control_period_s
    if period_s > MAX_CONTROL_PERIOD_S:
        raise ScenarioError(
            source, "control_period_s", period_s, f"must be <= {MAX_CONTROL_PERIOD_S:g} s"
        )
    ticks = scenario.time_limit_s / period_s
    if ticks > MAX_TICKS:
        raise ScenarioError(
            source,
            "time_limit_s",
            scenario.time_limit_s,
            f"is {ticks:.3g} control ticks of {period_s:g} s; a scenario lasts at most "
            f"{MAX_TICKS} ticks",
        )


def _validate_extent(grid: OccupancyGrid, scenario: Scenario, source: str) -> None:
    """The map must fit inside the coordinates messages carry (``±MAX_COORDINATE_M``), with
    cells no smaller than :data:`~common.messages.MIN_CELL_SIZE_M`."""
    if grid.cell_size_m < MIN_CELL_SIZE_M:
        raise ScenarioError(
            source, "map.cell_size_m", grid.cell_size_m, f"must be >= {MIN_CELL_SIZE_M:g} m"
        )
    reach_m = max(abs(grid.origin_xy_m[0]), abs(grid.origin_xy_m[1])) + (
        max(grid.rows, grid.cols) * grid.cell_size_m
    )
    if reach_m > MAX_COORDINATE_M:
        raise ScenarioError(
            source,
            "map.cell_size_m",
            scenario.map.cell_size_m if scenario.map.cell_size_m is not None else grid.cell_size_m,
            f"a {grid.rows}×{grid.cols} map of these cells reaches beyond ±{MAX_COORDINATE_M:g} m",
        )


def _require_within(value: float, limit: float, field: str, source: str) -> None:
    if abs(value) > limit:
        raise ScenarioError(source, field, value, f"must be within ±{limit:g}")


def _require_on_map(grid: OccupancyGrid, cell: Cell, field: str, source: str) -> None:
    if not grid.contains(cell):
        raise ScenarioError(
            source, field, cell, f"off the map (rows 0..{grid.rows - 1}, cols 0..{grid.cols - 1})"
        )


def _require_free_cell(grid: OccupancyGrid, cell: Cell, field: str, source: str) -> None:
    _require_on_map(grid, cell, field, source)
    if grid.blocked[cell]:
        raise ScenarioError(source, field, cell, "is a blocked cell")


# --- maps ---------------------------------------------------------------------


def scenario_grid(scenario: Scenario, *, source: str | None = None) -> OccupancyGrid:
    """The scenario's static map, loaded from ``map.file`` or parsed from ``map.inline``."""
    source = source or f"scenario {scenario.name!r}"
    spec = scenario.map
    if (spec.file is None) == (spec.inline is None):
        given = {"file": spec.file, "inline": spec.inline}
        raise ScenarioError(source, "map", given, "give exactly one of `file` or `inline`")
    if spec.inline is not None:
        try:
            return parse_text_grid(spec.inline, f"{source}: map.inline", spec.cell_size_m or 1.0)
        except MapFormatError as err:
            where = f"line {err.line} of the inline map: " if err.line is not None else ""
            raise ScenarioError(source, "map.inline", _MISSING, where + err.reason) from err
    assert spec.file is not None
    try:
        return load_map(spec.file, spec.cell_size_m)
    except (MapFormatError, OSError) as err:
        reason = err.reason if isinstance(err, MapFormatError) else str(err)
        line = f"line {err.line}: " if isinstance(err, MapFormatError) and err.line else ""
        raise ScenarioError(source, "map.file", spec.file, line + reason) from err


# --- building the world ----------------------------------------------------------


def start_pose(scenario: Scenario, grid: OccupancyGrid, theta_rad: float | None = None) -> Pose:
    """The robot's initial pose (at rest); ``theta_rad`` overrides the file's heading."""
    start = scenario.start
    if start.cell is not None:
        x_m, y_m = grid.cell_center_xy(start.cell)
    else:
        assert start.x is not None and start.y is not None
        x_m, y_m = start.x, start.y
    return Pose(x_m, y_m, start.theta_rad if theta_rad is None else theta_rad)


def start_cell(scenario: Scenario, grid: OccupancyGrid) -> Cell:
    """The cell the robot starts in (what a global planner starts from)."""
    if scenario.start.cell is not None:
        return scenario.start.cell
    pose = start_pose(scenario, grid)
    return grid.xy_to_cell(pose.x, pose.y)


def moving_obstacles(scenario: Scenario, grid: OccupancyGrid) -> list[MovingObstacle]:
    """The scenario's moving obstacles, ids 0, 1, ... in file order.

    Routes are in metres; ``route_cells`` become cell centres.
    """
    built: list[MovingObstacle] = []
    for i, spec in enumerate(scenario.moving_obstacles):
        if spec.route is not None:
            route = tuple((float(x), float(y)) for x, y in spec.route)
        else:
            assert spec.route_cells is not None
            route = tuple(grid.cell_center_xy(cell) for cell in spec.route_cells)
        built.append(
            MovingObstacle(
                i, spec.shape, spec.size_m, spec.speed_mps, route, spec.mode, spec.phase_s
            )
        )
    return built


def randomized_phases(scenario: Scenario, seed: int) -> Scenario:
    """A copy whose moving obstacles start at phases drawn uniformly over their route periods.

    The only randomness in ``sim``: ``numpy.random.default_rng(seed)``, one draw
    per obstacle in order.  A stationary obstacle keeps phase 0.
    """
    rng = np.random.default_rng(seed)
    phases_s = []
    for obstacle in moving_obstacles(scenario, scenario_grid(scenario)):
        draw = float(rng.random())
        phases_s.append(draw * obstacle.period_s if math.isfinite(obstacle.period_s) else 0.0)
    return scenario.with_obstacle_phases(phases_s)


def build_world(scenario: Scenario, *, theta_rad: float | None = None) -> World:
    """The :class:`World` a scenario describes, at time 0.

    ``theta_rad`` overrides the start heading (the improved DWA's Eq 4.4 heading).

    The scenario is validated again (it may have been built in code or
    overridden), so a bad one raises :class:`ScenarioError` here too.
    """
    source = f"scenario {scenario.name!r}"
    grid = scenario_grid(scenario, source=source)
    validate_scenario(scenario, source=source, grid=grid)
    return World(
        grid,
        start_pose(scenario, grid, theta_rad),
        scenario.robot,
        added_cells=[TimedCells(a.time_s, tuple(a.cells)) for a in scenario.added_cells],
        moving_obstacles=moving_obstacles(scenario, grid),
        detection_radius_m=scenario.detection_radius_m,
        control_period_s=scenario.control_period_s,
    )


def shipped_scenarios() -> list[Path]:
    """The scenario files shipped in :data:`SCENARIO_DIR`, sorted by name."""
    return sorted(SCENARIO_DIR.glob("*.toml"))
