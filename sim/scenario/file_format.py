"""The scenario file format: frozen ``msgspec.Struct`` types, unknown keys rejected.

What the types cannot say (one of two fields, cells on the map, bounds) is
checked by :func:`sim.scenario.validation.validate_scenario`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Annotated, Any, Literal

import msgspec

from common.robot import CONTROL_PERIOD_S, RobotLimits
from sim.scenario.errors import MISSING, ScenarioError
from sim.scenario.limits import MAX_SEED
from sim.world import DEFAULT_DETECTION_RADIUS_M

PositiveFloat = Annotated[float, msgspec.Meta(gt=0)]
NonNegativeFloat = Annotated[float, msgspec.Meta(ge=0)]
CellPair = tuple[int, int]
PointXY = tuple[float, float]
SINGLE_ROBOT_NAME = "robot"
"""The robot of a ``[start]``/``[goal]`` scenario (``common.topics.DEFAULT_ROBOT``)."""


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


class RobotSpec(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """``[[robots]]``: one robot of a fleet, its keys under ``{ns}/{name}/``.

    ``goal`` may be left out (goals then come at runtime, ``antnav goal --robot NAME``);
    ``radius_m`` replaces ``[robot].radius_m`` for this robot (the other limits are the
    fleet's ``[robot]`` table).
    """

    name: str
    start: StartSpec
    goal: GoalSpec | None = None
    radius_m: NonNegativeFloat | None = None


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


class SensorSpec(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """``[sensor]``: ``ideal`` (the appeared cells and moving obstacles in range, exactly)
    or ``scan`` (a simulated laser scan through the tracker, :mod:`sim.scan_sensor`);
    its range is ``detection_radius_m``."""

    kind: Literal["ideal", "scan"] = "ideal"
    beams: Annotated[int, msgspec.Meta(ge=8, le=4096)] = 360
    noise_m: Annotated[float, msgspec.Meta(ge=0.0, le=1.0)] = 0.01


class Scenario(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """One scenario file.  ``seed`` is for the planners (the world itself is deterministic)."""

    name: str
    map: MapSpec
    start: StartSpec | None = None
    goal: GoalSpec | None = None
    robots: list[RobotSpec] = []
    """A fleet: ``[[robots]]`` tables instead of ``[start]`` and ``[goal]``."""
    time_limit_s: PositiveFloat
    robot: RobotLimits = msgspec.field(default_factory=RobotLimits)
    detection_radius_m: PositiveFloat = DEFAULT_DETECTION_RADIUS_M
    control_period_s: PositiveFloat = CONTROL_PERIOD_S
    sensor: SensorSpec = msgspec.field(default_factory=SensorSpec)
    added_cells: list[AddedCellsSpec] = []
    moving_obstacles: list[MovingObstacleSpec] = []
    seed: Annotated[int, msgspec.Meta(ge=0, le=MAX_SEED)] = 0
    planner: dict[str, Any] = {}
    """``[planner]``: the local planner's tuning for this scenario, the tables of
    ``antnav config --defaults`` (any subset), laid over the preset of the DWA variant
    run unless the table names its own ``preset``; ``--planner-config`` replaces it."""

    @property
    def is_fleet(self) -> bool:
        """Whether the file gives ``[[robots]]`` (a fleet, even of one) rather than
        ``[start]``/``[goal]``."""
        return bool(self.robots)

    def fleet(self) -> list[RobotSpec]:
        """Every robot: the ``[[robots]]``, or the one robot of ``[start]``/``[goal]``,
        named ``robot`` (the default key segment)."""
        if self.robots:
            return list(self.robots)
        assert self.start is not None
        return [RobotSpec(name=SINGLE_ROBOT_NAME, start=self.start, goal=self.goal)]

    def for_robot(self, name: str) -> Scenario:
        """The single-robot scenario of fleet robot ``name``: its start, goal (None if
        it has none) and radius, the rest shared; KeyError for an unknown name."""
        if not self.robots and name == SINGLE_ROBOT_NAME:
            return self
        for spec in self.robots:
            if spec.name == name:
                robot = self.robot
                if spec.radius_m is not None:
                    robot = msgspec.structs.replace(robot, radius_m=spec.radius_m)
                return msgspec.structs.replace(
                    self, start=spec.start, goal=spec.goal, robots=[], robot=robot
                )
        names = ", ".join(spec.name for spec in self.fleet())
        raise KeyError(f"no robot {name!r} in scenario {self.name!r} (robots: {names})")

    def start_spec(self) -> StartSpec:
        """``[start]`` of a single-robot scenario (:meth:`for_robot` makes one of a fleet)."""
        if self.start is None:
            names = ", ".join(spec.name for spec in self.robots)
            raise ScenarioError(
                f"scenario {self.name!r}", "robots", names,
                "a fleet: name one of its robots (e.g. --robot NAME)",
            )  # fmt: skip
        return self.start

    def goal_spec(self) -> GoalSpec:
        """``[goal]`` of a single-robot scenario; a ScenarioError if it has none."""
        if self.goal is None:
            raise ScenarioError(
                f"scenario {self.name!r}", "goal", MISSING,
                "no [goal] (its goals come at runtime: antnav goal, antnav up --no-goal)",
            )  # fmt: skip
        return self.goal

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
