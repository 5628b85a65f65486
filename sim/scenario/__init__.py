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

The package, one job per module: :mod:`~sim.scenario.file_format` (the types),
:mod:`~sim.scenario.errors` (:class:`ScenarioError`), :mod:`~sim.scenario.limits`,
:mod:`~sim.scenario.decoding` (:func:`load_scenario`, :func:`parse_scenario`),
:mod:`~sim.scenario.validation` (:func:`validate_scenario`),
:mod:`~sim.scenario.static_map` (:func:`scenario_grid`),
:mod:`~sim.scenario.world_building` (:func:`build_world` and the start, obstacles and
phases it is made of) and :mod:`~sim.scenario.shipped_files`.  Every name is importable
from ``sim.scenario`` itself.
"""

from __future__ import annotations

from sim.scenario.decoding import load_scenario, parse_scenario
from sim.scenario.errors import ScenarioError
from sim.scenario.file_format import (
    AddedCellsSpec,
    CellPair,
    GoalSpec,
    MapSpec,
    MovingObstacleSpec,
    NonNegativeFloat,
    PointXY,
    PositiveFloat,
    RobotSpec,
    Scenario,
    SensorSpec,
    StartSpec,
)
from sim.scenario.limits import MAX_CONTROL_PERIOD_S, MAX_ROBOT_LIMIT, MAX_SEED, MAX_TICKS
from sim.scenario.shipped_files import SCENARIO_DIR, shipped_scenarios
from sim.scenario.static_map import scenario_grid
from sim.scenario.validation import validate_scenario
from sim.scenario.world_building import (
    build_fleet,
    build_world,
    moving_obstacles,
    randomized_phases,
    start_cell,
    start_pose,
    with_sensor,
)

__all__ = [
    "MAX_CONTROL_PERIOD_S",
    "MAX_ROBOT_LIMIT",
    "MAX_SEED",
    "MAX_TICKS",
    "SCENARIO_DIR",
    "AddedCellsSpec",
    "CellPair",
    "GoalSpec",
    "MapSpec",
    "MovingObstacleSpec",
    "NonNegativeFloat",
    "PointXY",
    "PositiveFloat",
    "RobotSpec",
    "Scenario",
    "ScenarioError",
    "SensorSpec",
    "StartSpec",
    "build_fleet",
    "build_world",
    "load_scenario",
    "moving_obstacles",
    "parse_scenario",
    "randomized_phases",
    "scenario_grid",
    "shipped_scenarios",
    "start_cell",
    "start_pose",
    "validate_scenario",
    "with_sensor",
]
