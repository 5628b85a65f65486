"""The recorder's converters: one antnav message (plus the map, where cells must become
metres) → one Foxglove message.  ``stamp_ns`` is the time to show it at."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

from common.foxglove.builders import (
    frame_transform,
    grid,
    obstacles_scene,
    path_scene,
    robot_scene,
)
from common.foxglove.primitives import (
    CLASSIC_COLORS,
    ROBOT_FRAME,
    SENSED_OBSTACLE_COLOR,
    WORLD_FRAME,
    RobotColors,
)
from common.grid import OccupancyGrid
from common.messages import (
    GlobalPath,
    GroundTruth,
    LocalPlan,
    MapMsg,
    MovingObstacle,
    Odometry,
    SensedObstaclesMsg,
    msg_to_grid,
)


def map_grid(msg: MapMsg, stamp_ns: int) -> dict[str, Any]:
    """``foxglove.Grid`` of a :class:`~common.messages.MapMsg`."""
    return occupancy_grid(msg_to_grid(msg), stamp_ns)


def occupancy_grid(grid_map: OccupancyGrid, stamp_ns: int) -> dict[str, Any]:
    """``foxglove.Grid`` of an :class:`~common.grid.OccupancyGrid`."""
    return grid(grid_map.blocked, grid_map.cell_size_m, grid_map.origin_xy_m, stamp_ns)


def cells_xy(grid_map: OccupancyGrid, cells: Iterable[Sequence[int]]) -> list[tuple[float, float]]:
    """World centres (m) of ``(row, col)`` cells."""
    return [grid_map.cell_center_xy((int(row), int(col))) for row, col in cells]


def global_path_scenes(
    msg: GlobalPath,
    grid_map: OccupancyGrid,
    stamp_ns: int,
    robot: str = "robot",
    colors: RobotColors = CLASSIC_COLORS,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The ``foxglove.SceneUpdate`` of a global path and of its pruned path (with sub-goals)."""
    full = path_scene(
        f"{robot}/global_path", cells_xy(grid_map, msg.path), stamp_ns, color=colors.global_path
    )
    pruned = path_scene(
        f"{robot}/pruned_path",
        cells_xy(grid_map, msg.pruned_path),
        stamp_ns,
        color=colors.pruned_path,
        thickness_m=0.05,
        waypoint_radius_m=0.12 * grid_map.cell_size_m,
    )
    return full, pruned


def local_plan_scene(
    msg: LocalPlan, stamp_ns: int, robot: str = "robot", colors: RobotColors = CLASSIC_COLORS
) -> dict[str, Any]:
    """``foxglove.SceneUpdate`` of the chosen DWA trajectory."""
    points = [(x, y) for x, y, _theta in msg.poses]
    return path_scene(
        f"{robot}/local_plan", points, stamp_ns, color=colors.local_plan, thickness_m=0.05
    )


def _moving(obstacles: Iterable[MovingObstacle]) -> list[tuple[float, float, str, float]]:
    return [(o.x, o.y, o.shape, o.size_m) for o in obstacles]


def ground_truth_scene(
    msg: GroundTruth,
    grid_map: OccupancyGrid | None,
    stamp_ns: int,
    *,
    robot: str = "robot",
    robot_radius_m: float = 0.2,
    detection_radius_m: float | None = None,
    colors: RobotColors = CLASSIC_COLORS,
) -> dict[str, Any]:
    """``foxglove.SceneUpdate`` of the simulator's truth: robot, detection circle, moving
    obstacles, and the cells that appeared (only drawn once the map is known)."""
    state = msg.robot
    appeared = cells_xy(grid_map, msg.appeared) if grid_map is not None else []
    return robot_scene(
        state.x,
        state.y,
        state.theta,
        robot_radius_m,
        stamp_ns,
        detection_radius_m=detection_radius_m,
        moving_obstacles=_moving(msg.moving),
        blocked_cells_xy=appeared,
        cell_size_m=grid_map.cell_size_m if grid_map is not None else 1.0,
        entity_prefix=robot,
        body_color=colors.body,
    )


def sensed_scene(
    msg: SensedObstaclesMsg, grid_map: OccupancyGrid | None, stamp_ns: int, robot: str = "robot"
) -> dict[str, Any]:
    """``foxglove.SceneUpdate`` of what the robot's sensor reports (``{robot}/sensed/...``)."""
    cells = cells_xy(grid_map, msg.cells) if grid_map is not None else []
    return obstacles_scene(
        _moving(msg.moving),
        cells,
        grid_map.cell_size_m if grid_map is not None else 1.0,
        stamp_ns,
        entity_prefix=f"{robot}/sensed",
        color=SENSED_OBSTACLE_COLOR,
    )


def odometry_transform(
    msg: Odometry, stamp_ns: int, child_frame_id: str = ROBOT_FRAME
) -> dict[str, Any]:
    """``foxglove.FrameTransform`` ``world`` → ``base_link`` of the robot's odometry."""
    return frame_transform(msg.x, msg.y, msg.theta, stamp_ns, WORLD_FRAME, child_frame_id)
