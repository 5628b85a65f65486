"""DWA step time against the number of sampled trajectories: numba kernel vs plain Python.

Run with ``python -m benchmarks.dwa_step``.  Each row is one full
``DWAPlanner.compute_velocity_command`` (window, rollout over 3 s at 0.1 s,
rejection, critics, selection) on a 20×20 map with 20 % blocked cells and three
moving obstacles, once with the numba rollout and once with the plain-Python
reference rollout.  Times are medians of repeated steps after a warm-up.

The last column compares the numba time per trajectory with PythonRobotics'
``dynamic_window_approach.py``, quoted at ≈36 ms per step for ≈400
trajectories (≈90 µs per trajectory; /work/shared/STYLE.md); the target is at
least 30× faster per trajectory.  With ``--pythonrobotics FILE`` (a copy of
that file; it is not part of antnav) its ``dwa_control`` is timed side by side
instead, on the same map (blocked cells and moving obstacles as its point
obstacles), window resolutions chosen for the same number of trajectories.

A second table holds the trajectory count at ≈ 400 and varies the moving obstacles
(:data:`OBSTACLE_COUNTS`: the scene's three first, then seeded ones 1.5–6 m from the
robot, discs and squares at up to 0.5 m/s): what each obstacle adds to a step.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import platform
import statistics
import time
from collections.abc import Callable

import numba
import numpy as np

from common.grid import OccupancyGrid
from common.obstacles import MovingObstacleEstimate
from common.robot import Pose, RobotLimits
from services.local_planner.config import DWAConfig
from services.local_planner.dwa import DWAPlanner, warm_up
from services.local_planner.rollout import rollout, rollout_reference

PYTHONROBOTICS_US_PER_TRAJECTORY = 36_000.0 / 400.0

SAMPLE_GRIDS = [(8, 13), (15, 13), (22, 19), (29, 27), (43, 37), (50, 41)]
"""(v_samples, w_samples): ≈100 … 2000 trajectories.  v_samples − 1 is a multiple
of 7 and w_samples is odd, so the current v and w (which the sampler always
adds) already lie on the grid and the counts are exact products."""

OBSTACLE_COUNTS = (0, 3, 10, 30)
OBSTACLE_GRID = SAMPLE_GRIDS[2]
"""≈ 400 trajectories for the obstacle table."""

NUMBA_REPEATS = 200
REFERENCE_REPEATS = 5


def scene() -> tuple[OccupancyGrid, list[MovingObstacleEstimate], Pose, np.ndarray]:
    rng = np.random.default_rng(2024)
    blocked = rng.random((20, 20)) < 0.2
    blocked[8:12, 8:12] = False
    grid = OccupancyGrid(blocked)
    moving = [
        MovingObstacleEstimate(0, 12.5, 11.5, -0.4, 0.0, "disc", 0.5),
        MovingObstacleEstimate(1, 9.5, 13.5, 0.0, -0.4, "square", 0.5),
        MovingObstacleEstimate(2, 14.5, 7.5, -0.3, 0.3, "disc", 0.4),
    ]
    pose = Pose(10.0, 10.0, 0.6, 0.8, 0.0)
    path_nodes = np.array([[10.5 + i, 10.5 + i] for i in range(9)])
    return grid, moving, pose, path_nodes


def moving_obstacles(
    count: int, first: list[MovingObstacleEstimate], pose: Pose
) -> list[MovingObstacleEstimate]:
    """``count`` moving obstacles: ``first`` (the scene's), then seeded ones around ``pose``."""
    rng = np.random.default_rng(7)
    obstacles = list(first[:count])
    while len(obstacles) < count:
        distance, bearing = rng.uniform(1.5, 6.0), rng.uniform(-math.pi, math.pi)
        speed, heading = rng.uniform(0.0, 0.5), rng.uniform(-math.pi, math.pi)
        obstacles.append(
            MovingObstacleEstimate(
                len(obstacles),
                pose.x + distance * math.cos(bearing),
                pose.y + distance * math.sin(bearing),
                speed * math.cos(heading),
                speed * math.sin(heading),
                "disc" if len(obstacles) % 2 else "square",
                float(rng.uniform(0.2, 0.5)),
            )
        )
    return obstacles


def median_step_s(step: Callable[[], object], repeats: int) -> float:
    step()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        step()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def pythonrobotics_step_s(
    module_path: str, grid: OccupancyGrid, moving: list[MovingObstacleEstimate], pose: Pose,
    trajectories: int, repeats: int,
) -> tuple[float, int]:  # fmt: skip
    """(median ``dwa_control`` time, trajectories it evaluated) for about ``trajectories``."""
    spec = importlib.util.spec_from_file_location("pythonrobotics_dwa", module_path)
    assert spec is not None and spec.loader is not None
    dwa = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(dwa)
    config = dwa.Config()
    config.robot_radius = 0.1
    side = max(2, round(math.sqrt(trajectories)))
    cells = [grid.cell_center_xy((int(r), int(c))) for r, c in np.argwhere(grid.blocked)]
    ob = np.array(cells + [(m.x, m.y) for m in moving], dtype=float)
    x = np.array([pose.x, pose.y, pose.theta, 0.5, 0.0])
    goal = np.array([18.5, 18.5])
    # The file's API was renamed in 2020 (max_dyawrate → max_delta_yaw_rate, v_reso →
    # v_resolution, ..., dwa_control without u): both are taken.
    renamed = hasattr(config, "max_delta_yaw_rate")
    names = ("v_resolution", "yaw_rate_resolution", "max_delta_yaw_rate") if renamed else (
        "v_reso", "yawrate_reso", "max_dyawrate")  # fmt: skip
    v_name, w_name, w_accel = names
    setattr(config, v_name, 2.0 * config.max_accel * config.dt / side)
    setattr(config, w_name, 2.0 * getattr(config, w_accel) * config.dt / side)
    window = dwa.calc_dynamic_window(x, config)
    count = len(np.arange(window[0], window[1], getattr(config, v_name))) * len(
        np.arange(window[2], window[3], getattr(config, w_name))
    )
    if renamed:
        step = lambda: dwa.dwa_control(x.copy(), config, goal, ob)  # noqa: E731
    else:
        u = np.array([0.5, 0.0])
        step = lambda: dwa.dwa_control(x.copy(), u, config, goal, ob)  # noqa: E731
    return median_step_s(step, repeats), count


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.dwa_step")
    parser.add_argument(
        "--pythonrobotics", metavar="FILE",
        help="PythonRobotics' dynamic_window_approach.py, timed side by side",
    )  # fmt: skip
    args = parser.parse_args(argv)
    warm_up()
    grid, moving, pose, path_nodes = scene()
    limits = RobotLimits()
    print(
        f"DWA step, 3.0 s window at 0.1 s, 20x20 map, {len(moving)} moving obstacles "
        f"(python {platform.python_version()}, numba {numba.__version__}, "
        f"median of {NUMBA_REPEATS} / {REFERENCE_REPEATS} steps)\n"
    )
    print(
        "| trajectories | numba step (ms) | numba / traj (µs) | reference step (ms) "
        "| reference / traj (µs) | reference / numba | PythonRobotics / numba |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|")
    target = (18.5, 18.5)
    for v_samples, w_samples in SAMPLE_GRIDS:
        config = DWAConfig(v_samples=v_samples, w_samples=w_samples)
        fast = DWAPlanner(config, limits, rollout_fn=rollout)
        slow = DWAPlanner(config, limits, rollout_fn=rollout_reference)
        result = fast.compute_velocity_command(pose, grid, moving, target, path_nodes)
        check = slow.compute_velocity_command(pose, grid, moving, target, path_nodes)
        assert (result.v_mps, result.w_rps) == (check.v_mps, check.w_rps)
        count = result.samples_evaluated
        fast_s = median_step_s(
            lambda p=fast: p.compute_velocity_command(pose, grid, moving, target, path_nodes),
            NUMBA_REPEATS,
        )
        slow_s = median_step_s(
            lambda p=slow: p.compute_velocity_command(pose, grid, moving, target, path_nodes),
            REFERENCE_REPEATS,
        )
        fast_us = fast_s * 1e6 / count
        slow_us = slow_s * 1e6 / count
        theirs_us = PYTHONROBOTICS_US_PER_TRAJECTORY
        measured = ""
        if args.pythonrobotics:
            theirs_s, theirs_count = pythonrobotics_step_s(
                args.pythonrobotics, grid, moving, pose, count, REFERENCE_REPEATS
            )
            theirs_us = theirs_s * 1e6 / theirs_count
            measured = f" ({theirs_count} in {theirs_s * 1e3:.1f} ms)"
        print(
            f"| {count} | {fast_s * 1e3:.3f} | {fast_us:.2f} | {slow_s * 1e3:.1f} "
            f"| {slow_us:.1f} | {slow_s / fast_s:.0f}× "
            f"| {theirs_us / fast_us:.0f}×{measured} |"
        )
    obstacle_table(args.pythonrobotics, grid, moving, pose, path_nodes, limits)


def obstacle_table(
    pythonrobotics: str | None, grid: OccupancyGrid, first: list[MovingObstacleEstimate],
    pose: Pose, path_nodes: np.ndarray, limits: RobotLimits,
) -> None:  # fmt: skip
    """The numba step at ≈ 400 trajectories against the number of moving obstacles."""
    v_samples, w_samples = OBSTACLE_GRID
    config = DWAConfig(v_samples=v_samples, w_samples=w_samples)
    planner = DWAPlanner(config, limits, rollout_fn=rollout)
    print(
        "\n| moving obstacles | trajectories | numba step (ms) | numba / traj (µs) "
        "| PythonRobotics / numba |"
    )
    print("|---:|---:|---:|---:|---:|")
    target = (18.5, 18.5)
    for count in OBSTACLE_COUNTS:
        moving = moving_obstacles(count, first, pose)
        result = planner.compute_velocity_command(pose, grid, moving, target, path_nodes)
        step_s = median_step_s(
            lambda m=moving: planner.compute_velocity_command(pose, grid, m, target, path_nodes),
            NUMBA_REPEATS,
        )
        per_traj_us = step_s * 1e6 / result.samples_evaluated
        theirs = f"{PYTHONROBOTICS_US_PER_TRAJECTORY / per_traj_us:.0f}× (quoted)"
        if pythonrobotics:
            theirs_s, theirs_count = pythonrobotics_step_s(
                pythonrobotics, grid, moving, pose, result.samples_evaluated, REFERENCE_REPEATS
            )
            ratio = theirs_s * 1e6 / theirs_count / per_traj_us
            theirs = f"{ratio:.0f}× ({theirs_count} in {theirs_s * 1e3:.1f} ms)"
        print(
            f"| {count} | {result.samples_evaluated} | {step_s * 1e3:.3f} "
            f"| {per_traj_us:.2f} | {theirs} |"
        )


if __name__ == "__main__":
    main()
