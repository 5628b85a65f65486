"""Geometric builders: Foxglove messages from metres and arrays (grids, paths, poses, the
robot and its obstacles)."""

from __future__ import annotations

import base64
import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from common.foxglove.primitives import (
    BODY_HEIGHT_M,
    DETECTION_COLOR,
    FREE,
    GLOBAL_PATH_COLOR,
    HEADING_COLOR,
    LINE_LOOP,
    LINE_Z_M,
    MOVING_OBSTACLE_COLOR,
    OCCUPIED,
    ROBOT_COLOR,
    ROBOT_FRAME,
    SENSED_CELL_COLOR,
    UINT8,
    WORLD_FRAME,
    Color,
    circle_points,
    cube_primitive,
    cylinder_primitive,
    line_primitive,
    pose,
    rgba,
    scene_entity,
    time_dict,
    vector3,
    yaw_quaternion,
)


def grid(
    blocked: np.ndarray,
    cell_size_m: float,
    origin_xy_m: tuple[float, float],
    stamp_ns: int,
    frame_id: str = WORLD_FRAME,
) -> dict[str, Any]:
    """``foxglove.Grid`` of an occupancy map: one ``uint8`` field ``occupancy`` (0 / 100).

    ``blocked`` is ``(rows, cols)`` with row 0 at the top (largest y, as in
    :mod:`common.grid`); Foxglove's data starts at the grid's origin corner
    and goes up in y, so the rows are written bottom-up.
    """
    cells = np.asarray(blocked, dtype=np.bool_)
    if cells.ndim != 2:
        raise ValueError("blocked must be a 2-D array")
    cols = cells.shape[1]
    packed = np.where(cells[::-1], OCCUPIED, FREE).astype(np.uint8)
    return {
        "timestamp": time_dict(stamp_ns),
        "frame_id": frame_id,
        "pose": pose(origin_xy_m[0], origin_xy_m[1]),
        "column_count": int(cols),
        "cell_size": {"x": float(cell_size_m), "y": float(cell_size_m)},
        "row_stride": int(cols),
        "cell_stride": 1,
        "fields": [{"name": "occupancy", "offset": 0, "type": UINT8}],
        "data": base64.b64encode(packed.tobytes()).decode("ascii"),
    }


def path_scene(
    entity_id: str,
    points_xy: Sequence[tuple[float, float]],
    stamp_ns: int,
    color: Color = GLOBAL_PATH_COLOR,
    thickness_m: float = 0.08,
    waypoint_radius_m: float = 0.0,
    frame_id: str = WORLD_FRAME,
) -> dict[str, Any]:
    """``foxglove.SceneUpdate`` with one entity: the path as a line strip.

    A positive ``waypoint_radius_m`` also marks every vertex with a sphere
    (useful for a pruned path, whose vertices are the sub-goals).  An empty
    path deletes the entity.
    """
    if not points_xy:
        return delete_scene_entity(entity_id, stamp_ns)
    spheres = []
    if waypoint_radius_m > 0:
        diameter = 2 * waypoint_radius_m
        spheres = [
            {
                "pose": pose(x, y, LINE_Z_M),
                "size": vector3(diameter, diameter, diameter),
                "color": rgba(color),
            }
            for x, y in points_xy
        ]
    entity = scene_entity(
        entity_id,
        stamp_ns,
        frame_id,
        lines=[line_primitive(points_xy, color, thickness_m)],
        spheres=spheres,
    )
    return {"deletions": [], "entities": [entity]}


def delete_scene_entity(entity_id: str, stamp_ns: int) -> dict[str, Any]:
    """``foxglove.SceneUpdate`` that removes one entity (``MATCHING_ID``)."""
    return {
        "deletions": [{"timestamp": time_dict(stamp_ns), "type": 0, "id": entity_id}],
        "entities": [],
    }


def poses_in_frame(
    points_xy: Sequence[tuple[float, float]],
    stamp_ns: int,
    frame_id: str = WORLD_FRAME,
) -> dict[str, Any]:
    """``foxglove.PosesInFrame`` of a path, each pose facing the next vertex."""
    poses = []
    for i, (x, y) in enumerate(points_xy):
        if i + 1 < len(points_xy):
            nx, ny = points_xy[i + 1]
            theta = math.atan2(ny - y, nx - x)
        elif i > 0:
            px, py = points_xy[i - 1]
            theta = math.atan2(y - py, x - px)
        else:
            theta = 0.0
        poses.append(pose(x, y, 0.0, theta))
    return {"timestamp": time_dict(stamp_ns), "frame_id": frame_id, "poses": poses}


def frame_transform(
    x: float,
    y: float,
    theta_rad: float,
    stamp_ns: int,
    parent_frame_id: str = WORLD_FRAME,
    child_frame_id: str = ROBOT_FRAME,
) -> dict[str, Any]:
    """``foxglove.FrameTransform`` placing the robot: ``world`` → ``base_link``."""
    return {
        "timestamp": time_dict(stamp_ns),
        "parent_frame_id": parent_frame_id,
        "child_frame_id": child_frame_id,
        "translation": vector3(x, y),
        "rotation": yaw_quaternion(theta_rad),
    }


def robot_scene(
    x: float,
    y: float,
    theta_rad: float,
    radius_m: float,
    stamp_ns: int,
    *,
    detection_radius_m: float | None = None,
    moving_obstacles: Iterable[tuple[float, float, str, float]] = (),
    blocked_cells_xy: Iterable[tuple[float, float]] = (),
    cell_size_m: float = 1.0,
    entity_prefix: str = "robot",
    body_color: Color = ROBOT_COLOR,
) -> dict[str, Any]:
    """``foxglove.SceneUpdate`` of the robot and what is around it, in ``world``.

    Entities: ``{prefix}`` (a disc of ``radius_m`` with a heading arrow),
    ``{prefix}/detection`` (the detection circle as a line loop, when a
    radius is given) and the two of :func:`obstacles_scene`.
    """
    radius_m = max(float(radius_m), 0.05)  # a point robot still needs a visible body
    arrow = {
        "pose": pose(x, y, BODY_HEIGHT_M + 0.01, theta_rad),
        "shaft_length": 1.2 * radius_m,
        "shaft_diameter": 0.25 * radius_m,
        "head_length": 0.6 * radius_m,
        "head_diameter": 0.6 * radius_m,
        "color": rgba(HEADING_COLOR),
    }
    body = [cylinder_primitive(x, y, radius_m, BODY_HEIGHT_M, body_color)]
    entities = [scene_entity(entity_prefix, stamp_ns, cylinders=body, arrows=[arrow])]
    if detection_radius_m is not None and detection_radius_m > 0:
        loop = line_primitive(
            circle_points(x, y, detection_radius_m), DETECTION_COLOR, 0.03, LINE_LOOP
        )
        entities.append(scene_entity(f"{entity_prefix}/detection", stamp_ns, lines=[loop]))
    around = obstacles_scene(
        moving_obstacles, blocked_cells_xy, cell_size_m, stamp_ns, entity_prefix=entity_prefix
    )
    return {"deletions": [], "entities": entities + around["entities"]}


def obstacles_scene(
    moving_obstacles: Iterable[tuple[float, float, str, float]],
    blocked_cells_xy: Iterable[tuple[float, float]],
    cell_size_m: float,
    stamp_ns: int,
    *,
    entity_prefix: str = "robot",
    color: Color = MOVING_OBSTACLE_COLOR,
) -> dict[str, Any]:
    """``foxglove.SceneUpdate`` of obstacles: ``{prefix}/obstacles`` and ``{prefix}/cells``.

    ``moving_obstacles`` are ``(x, y, shape, size_m)``: a ``"disc"`` of radius
    ``size_m`` or a ``"square"`` of half side ``size_m``; ``blocked_cells_xy``
    are the centres of blocked cells that are not on the map (they appeared,
    or were sensed), drawn as low cubes.  Both entities are always present,
    possibly empty, so an obstacle that left is removed from the view.
    """
    cylinders, cubes = [], []
    for ox, oy, shape, size_m in moving_obstacles:
        if shape == "square":
            cubes.append(cube_primitive(ox, oy, 2 * size_m, 2 * size_m, BODY_HEIGHT_M, color))
        else:
            cylinders.append(cylinder_primitive(ox, oy, size_m, BODY_HEIGHT_M, color))
    cells = [
        cube_primitive(cx, cy, cell_size_m, cell_size_m, 0.5 * BODY_HEIGHT_M, SENSED_CELL_COLOR)
        for cx, cy in blocked_cells_xy
    ]
    return {
        "deletions": [],
        "entities": [
            scene_entity(f"{entity_prefix}/obstacles", stamp_ns, cylinders=cylinders, cubes=cubes),
            scene_entity(f"{entity_prefix}/cells", stamp_ns, cubes=cells),
        ],
    }
