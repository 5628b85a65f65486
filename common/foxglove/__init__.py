"""Foxglove well-known messages (JSON) built from antnav's state: pure functions → dicts.

The recorder writes these next to antnav's own channels so the Foxglove 3D
panel shows a run without any extension.  Every function returns a plain
``dict`` that validates against the schema of the same name in
``common/data/foxglove-schemas/`` (copied unchanged from ``@foxglove/schemas``
2.1.0; :func:`load_schema` reads them).  JSON conventions Foxglove expects:
times are ``{"sec", "nsec"}`` objects, bytes are base64 strings, enums are
their integer values.

Two layers: geometric builders (:func:`grid`, :func:`path_scene`,
:func:`robot_scene`, :func:`obstacles_scene`, :func:`frame_transform`,
:func:`poses_in_frame`) that take metres and arrays, and the recorder's
converters from antnav messages (:func:`map_grid`, :func:`global_path_scenes`,
:func:`local_plan_scene`, :func:`ground_truth_scene`, :func:`sensed_scene`,
:func:`odometry_transform`), which turn cells into metres with the map.

Frames: ``world`` is the fixed map frame (x right, y up, the grid's lower-left
corner at the map's origin, as in :mod:`common.grid`); ``base_link`` is the
robot, placed by the ``world`` → ``base_link`` :func:`frame_transform`.  Scene
entities are drawn in ``world``; their ids carry the robot's name
(``robot/global_path``), so an entity replaces its own previous version.

The package: :mod:`~common.foxglove.schemas` (the schema files),
:mod:`~common.foxglove.primitives` (frames, colours, scene primitives),
:mod:`~common.foxglove.builders` (the geometric builders) and
:mod:`~common.foxglove.converters` (the recorder's converters).  Every name is
importable from ``common.foxglove`` itself.
"""

from __future__ import annotations

from common.foxglove.builders import (
    delete_scene_entity,
    frame_transform,
    grid,
    obstacles_scene,
    path_scene,
    poses_in_frame,
    robot_scene,
)
from common.foxglove.converters import (
    cells_xy,
    global_path_scenes,
    ground_truth_scene,
    local_plan_scene,
    map_grid,
    occupancy_grid,
    odometry_transform,
    sensed_scene,
)
from common.foxglove.primitives import (
    DETECTION_CIRCLE_SEGMENTS,
    DETECTION_COLOR,
    FREE,
    GLOBAL_PATH_COLOR,
    HEADING_COLOR,
    LINE_LOOP,
    LINE_STRIP,
    LOCAL_PLAN_COLOR,
    MOVING_OBSTACLE_COLOR,
    OCCUPIED,
    PRUNED_PATH_COLOR,
    ROBOT_COLOR,
    ROBOT_FRAME,
    SENSED_CELL_COLOR,
    SENSED_OBSTACLE_COLOR,
    UINT8,
    WORLD_FRAME,
    Color,
    RobotColors,
    circle_points,
    fleet_robot_colors,
    time_dict,
    yaw_quaternion,
)
from common.foxglove.schemas import (
    FRAME_TRANSFORM,
    GRID,
    POSES_IN_FRAME,
    SCENE_UPDATE,
    SCHEMAS_DIR,
    load_schema,
)

__all__ = [
    "DETECTION_CIRCLE_SEGMENTS",
    "DETECTION_COLOR",
    "FRAME_TRANSFORM",
    "FREE",
    "GLOBAL_PATH_COLOR",
    "GRID",
    "HEADING_COLOR",
    "LINE_LOOP",
    "LINE_STRIP",
    "LOCAL_PLAN_COLOR",
    "MOVING_OBSTACLE_COLOR",
    "OCCUPIED",
    "POSES_IN_FRAME",
    "PRUNED_PATH_COLOR",
    "ROBOT_COLOR",
    "ROBOT_FRAME",
    "SCENE_UPDATE",
    "SCHEMAS_DIR",
    "SENSED_CELL_COLOR",
    "SENSED_OBSTACLE_COLOR",
    "UINT8",
    "WORLD_FRAME",
    "Color",
    "RobotColors",
    "cells_xy",
    "circle_points",
    "delete_scene_entity",
    "fleet_robot_colors",
    "frame_transform",
    "global_path_scenes",
    "grid",
    "ground_truth_scene",
    "load_schema",
    "local_plan_scene",
    "map_grid",
    "obstacles_scene",
    "occupancy_grid",
    "odometry_transform",
    "path_scene",
    "poses_in_frame",
    "robot_scene",
    "sensed_scene",
    "time_dict",
    "yaw_quaternion",
]
