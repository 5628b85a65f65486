"""The scenario file format: frozen ``msgspec.Struct`` types, unknown keys rejected.

What the types cannot say (one of two fields, cells on the map, bounds) is
checked by :func:`sim.scenario.validation.validate_scenario`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Annotated, Any, Literal

import msgspec

from common.robot import CONTROL_PERIOD_S, RobotLimits
from sim.scenario.limits import MAX_SEED
from sim.world import DEFAULT_DETECTION_RADIUS_M

PositiveFloat = Annotated[float, msgspec.Meta(gt=0)]
NonNegativeFloat = Annotated[float, msgspec.Meta(ge=0)]
CellPair = tuple[int, int]
PointXY = tuple[float, float]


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
    planner: dict[str, Any] = {}
    """``[planner]``: the local planner's tuning for this scenario, the tables of
    ``antnav config --defaults`` (any subset), laid over the preset of the DWA variant
    run unless the table names its own ``preset``; ``--planner-config`` replaces it."""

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
