"""The pieces every Foxglove message here is made of: frames, times, poses, colours, and
the scene primitives (lines, cylinders, cubes) with every field the schemas require."""

from __future__ import annotations

import colorsys
import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

WORLD_FRAME = "world"
ROBOT_FRAME = "base_link"

UINT8 = 1  # foxglove.NumericType
LINE_STRIP, LINE_LOOP = 0, 1  # foxglove.LineType

OCCUPIED, FREE = 100, 0
"""Grid cell values, ROS ``OccupancyGrid`` style, in the single ``occupancy`` field."""

Color = tuple[float, float, float, float]
ROBOT_COLOR: Color = (0.10, 0.45, 0.90, 1.0)
HEADING_COLOR: Color = (1.0, 1.0, 1.0, 1.0)
MOVING_OBSTACLE_COLOR: Color = (0.90, 0.20, 0.15, 0.9)
SENSED_OBSTACLE_COLOR: Color = (1.0, 0.45, 0.70, 0.6)
SENSED_CELL_COLOR: Color = (0.45, 0.45, 0.45, 0.8)
DETECTION_COLOR: Color = (0.95, 0.75, 0.10, 0.8)
GLOBAL_PATH_COLOR: Color = (0.20, 0.70, 0.30, 1.0)
PRUNED_PATH_COLOR: Color = (0.60, 0.20, 0.80, 1.0)
LOCAL_PLAN_COLOR: Color = (1.0, 0.55, 0.0, 1.0)


@dataclass(frozen=True)
class RobotColors:
    """The colours one robot is drawn in: its body, global path, pruned path, local plan."""

    body: Color = ROBOT_COLOR
    global_path: Color = GLOBAL_PATH_COLOR
    pruned_path: Color = PRUNED_PATH_COLOR
    local_plan: Color = LOCAL_PLAN_COLOR


CLASSIC_COLORS = RobotColors()
"""A lone robot's colours."""


def fleet_robot_colors(index: int) -> RobotColors:
    """The colours of a fleet's ``index``-th robot: one hue per robot, hues spread by the
    golden ratio so any number of robots stay apart; the paths in lighter shades."""
    hue = (0.07 + index * 0.618033988749895) % 1.0
    r, g, b = colorsys.hsv_to_rgb(hue, 0.85, 0.90)
    lr, lg, lb = colorsys.hsv_to_rgb(hue, 0.45, 1.0)
    dr, dg, db = colorsys.hsv_to_rgb(hue, 1.0, 0.65)
    return RobotColors(
        body=(r, g, b, 1.0),
        global_path=(lr, lg, lb, 0.9),
        pruned_path=(lr, lg, lb, 0.6),
        local_plan=(dr, dg, db, 1.0),
    )


DETECTION_CIRCLE_SEGMENTS = 64
BODY_HEIGHT_M = 0.2
"""Height of the robot's and the obstacles' bodies."""
LINE_Z_M = 0.02
"""Height lines and waypoints are drawn at, just above the grid."""


def time_dict(stamp_ns: int) -> dict[str, int]:
    """A Foxglove ``time``: non-negative seconds and nanoseconds."""
    stamp_ns = max(0, int(stamp_ns))
    return {"sec": stamp_ns // 1_000_000_000, "nsec": stamp_ns % 1_000_000_000}


def vector3(x: float, y: float, z: float = 0.0) -> dict[str, float]:
    """A ``foxglove.Vector3`` (m)."""
    return {"x": float(x), "y": float(y), "z": float(z)}


def yaw_quaternion(theta_rad: float) -> dict[str, float]:
    """The rotation by ``theta_rad`` about +z."""
    half = 0.5 * float(theta_rad)
    return {"x": 0.0, "y": 0.0, "z": math.sin(half), "w": math.cos(half)}


def pose(x: float, y: float, z: float = 0.0, theta_rad: float = 0.0) -> dict[str, Any]:
    """A ``foxglove.Pose``: a position (m) and a heading about +z."""
    return {"position": vector3(x, y, z), "orientation": yaw_quaternion(theta_rad)}


def rgba(color: Color) -> dict[str, float]:
    """A ``foxglove.Color`` of an ``(r, g, b, a)`` tuple, each 0..1."""
    r, g, b, a = color
    return {"r": float(r), "g": float(g), "b": float(b), "a": float(a)}


def scene_entity(
    entity_id: str, stamp_ns: int, frame_id: str = WORLD_FRAME, **primitives: Any
) -> dict[str, Any]:
    """A ``foxglove.SceneEntity`` with every primitive list present (the schema requires it)."""
    entity: dict[str, Any] = {
        "timestamp": time_dict(stamp_ns),
        "frame_id": frame_id,
        "id": entity_id,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": False,
        "metadata": [],
    }
    for kind in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts"):
        entity[kind] = list(primitives.pop(kind, []))
    entity["models"] = []
    if primitives:
        raise TypeError(f"unknown scene primitives: {sorted(primitives)}")
    return entity


def line_primitive(
    points_xy: Iterable[tuple[float, float]],
    color: Color,
    thickness_m: float,
    line_type: int = LINE_STRIP,
) -> dict[str, Any]:
    """A ``foxglove.LinePrimitive`` through ``points_xy``, just above the ground."""
    return {
        "type": line_type,
        "pose": pose(0.0, 0.0),
        "thickness": float(thickness_m),
        "scale_invariant": False,
        "points": [vector3(x, y, LINE_Z_M) for x, y in points_xy],
        "color": rgba(color),
        "colors": [],
        "indices": [],
    }


def cylinder_primitive(
    x: float, y: float, radius_m: float, height_m: float, color: Color
) -> dict[str, Any]:
    """A ``foxglove.CylinderPrimitive`` standing on the ground at ``(x, y)``."""
    return {
        "pose": pose(x, y, 0.5 * height_m),
        "size": vector3(2 * radius_m, 2 * radius_m, height_m),
        "bottom_scale": 1.0,
        "top_scale": 1.0,
        "color": rgba(color),
    }


def cube_primitive(
    x: float, y: float, side_x_m: float, side_y_m: float, height_m: float, color: Color
) -> dict[str, Any]:
    """A ``foxglove.CubePrimitive`` standing on the ground at ``(x, y)``."""
    return {
        "pose": pose(x, y, 0.5 * height_m),
        "size": vector3(side_x_m, side_y_m, height_m),
        "color": rgba(color),
    }


def circle_points(
    x: float, y: float, radius_m: float, segments: int = DETECTION_CIRCLE_SEGMENTS
) -> list[tuple[float, float]]:
    """``segments`` points on a circle, for a ``LINE_LOOP`` (the loop closes itself)."""
    step = 2 * math.pi / segments
    return [
        (x + radius_m * math.cos(i * step), y + radius_m * math.sin(i * step))
        for i in range(segments)
    ]
