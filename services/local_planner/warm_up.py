"""Compile (or load) the local planner's kernels before it says it is ready."""

from __future__ import annotations

from services.local_planner.core import LocalPlannerSettings


def warm_up(settings: LocalPlannerSettings) -> None:
    """Compile (or load) every DWA kernel, then run a few Navigator steps on a tiny map
    with a moving obstacle in range, so the first real tick is not a compilation."""
    import numpy as np

    from common.grid import OccupancyGrid
    from common.obstacles import MovingObstacleEstimate, SensedObstacles
    from common.robot import Pose
    from services.local_planner.dwa import warm_up as warm_up_dwa
    from services.local_planner.navigator import Navigator

    warm_up_dwa()
    blocked = np.zeros((3, 6), dtype=np.bool_)
    blocked[0, 3] = True
    grid = OccupancyGrid(blocked)
    navigator = Navigator(grid, (1, 5), settings.limits, settings.dwa_config())
    navigator.set_global_path([(1, c) for c in range(6)], 0.0)
    pose = Pose(*grid.cell_center_xy((1, 0)), 0.0)
    moving = [MovingObstacleEstimate(0, 4.5, 0.5, -0.3, 0.0, "square", 0.3)]
    for k in range(3):
        sensed = SensedObstacles(time_s=0.1 * k, cells=[(2, 2)], moving=moving)
        command = navigator.step(pose, 0.1 * k, sensed)
        pose = Pose(pose.x, pose.y, pose.theta, command.v_mps, command.w_rps)


__all__ = ["warm_up"]
