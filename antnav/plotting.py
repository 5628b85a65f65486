"""Pictures of maps, paths, runs and convergence curves (the paper's Figures 4–13).

Every map is drawn in the map frame: metres, x right, y up, the origin at the
map's lower-left corner (ROS map_server, :class:`~common.grid.OccupancyGrid`),
with the start and the goal marked.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.patches import Circle, Rectangle

from common.grid import Cell, OccupancyGrid

GRID_LINES_MAX_CELLS = 80
"""Cell edges are drawn as thin lines up to this many cells per side (beyond, they are a blur)."""


def draw_grid(ax: Axes, grid: OccupancyGrid, *, cell_lines: bool = True) -> None:
    """Black blocked cells on white in the map frame: metres, x right, y up, row 0 on top."""
    x_min, x_max, y_min, y_max = grid.extent_xy_m
    ax.imshow(
        grid.blocked,
        cmap="Greys",
        vmin=0,
        vmax=1,
        origin="upper",
        extent=(x_min, x_max, y_min, y_max),
        interpolation="nearest",
    )
    if cell_lines and max(grid.rows, grid.cols) <= GRID_LINES_MAX_CELLS:
        size = grid.cell_size_m
        edges = [
            [(x_min + i * size, y_min), (x_min + i * size, y_max)] for i in range(grid.cols + 1)
        ]
        edges += [
            [(x_min, y_min + j * size), (x_max, y_min + j * size)] for j in range(grid.rows + 1)
        ]
        ax.add_collection(LineCollection(edges, colors="0.85", linewidths=0.4, zorder=1))
    ax.set_xlim(x_min, x_max)
    ax.set_ylim(y_min, y_max)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def cell_rectangle(grid: OccupancyGrid, cell: Cell, **style: object) -> Rectangle:
    """The square of one cell in the map frame (for grey cells)."""
    x, y = grid.cell_center_xy(cell)
    half = grid.cell_size_m / 2
    return Rectangle((x - half, y - half), grid.cell_size_m, grid.cell_size_m, **style)  # type: ignore[arg-type]


def draw_cell_path(ax: Axes, grid: OccupancyGrid, path: Sequence[Cell], **style: object) -> None:
    """A path of cells through their centres, in metres."""
    if not path:
        return
    xy = np.asarray(grid.cells_to_xy(list(path)), dtype=float)
    ax.plot(xy[:, 0], xy[:, 1], **style)  # type: ignore[arg-type]


def draw_start_goal(
    ax: Axes, start_xy_m: Sequence[float] | None, goal_xy_m: Sequence[float] | None
) -> None:
    """A green disc at the start, a gold star at the goal (both labelled for the legend)."""
    if start_xy_m is not None:
        ax.plot(start_xy_m[0], start_xy_m[1], "o", color="tab:green", markersize=9,
                markeredgecolor="k", zorder=7, label="start")  # fmt: skip
    if goal_xy_m is not None:
        ax.plot(goal_xy_m[0], goal_xy_m[1], "*", color="gold", markersize=14,
                markeredgecolor="k", zorder=7, label="goal")  # fmt: skip


def plot_paths(
    grid: OccupancyGrid,
    paths: dict[str, Sequence[Cell]],
    out: str | Path,
    title: str = "",
) -> None:
    """Map with one or more labelled cell paths, start and goal marked (Figures 4 and 6)."""
    fig, ax = plt.subplots(figsize=(6, 6))
    draw_grid(ax, grid)
    styles = [
        {"color": "tab:red", "linewidth": 2.0},
        {"color": "tab:blue", "linewidth": 1.6, "linestyle": "--"},
        {"color": "tab:green", "linewidth": 1.4, "linestyle": ":"},
        {"color": "tab:orange", "linewidth": 1.4, "linestyle": "-."},
    ]
    first: Sequence[Cell] = ()
    for (label, path), style in zip(paths.items(), styles * 4, strict=False):
        draw_cell_path(ax, grid, path, label=label, marker=".", markersize=4, **style)
        first = first or path
    if first:
        draw_start_goal(ax, grid.cell_center_xy(first[0]), grid.cell_center_xy(first[-1]))
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=3, fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def plot_convergence(
    curves: dict[str, Sequence[Sequence[float]]],
    out: str | Path,
    title: str = "",
) -> None:
    """Best-so-far length per iteration (Figures 5 and 7): mean over seeds with a ±1 std band."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for label, runs in curves.items():
        length = max(len(r) for r in runs)
        data = np.full((len(runs), length), np.nan)
        for i, run in enumerate(runs):
            values = np.array([np.nan if v is None else v for v in run], dtype=float)
            data[i, : len(values)] = values
            data[i, len(values) :] = values[-1] if len(values) else np.nan
        mean = np.nanmean(data, axis=0)
        std = np.nanstd(data, axis=0)
        x = np.arange(1, length + 1)
        ax.plot(x, mean, label=f"{label} (mean of {len(runs)})")
        ax.fill_between(x, mean - std, mean + std, alpha=0.2)
    ax.set_xlabel("iteration")
    ax.set_ylabel("best path length so far")
    ax.set_title(title)
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def plot_navigation(
    grid: OccupancyGrid,
    runs: dict[str, object],
    out: str | Path,
    title: str = "",
    added_cells: Sequence[Cell] = (),
    obstacle_routes: Sequence[Sequence[tuple[float, float]]] = (),
    detection_radius_m: float | None = None,
) -> None:
    """Map, grey cells, global and followed paths, trajectories, obstacle routes, start and
    goal (Figures 8–13), in metres.

    ``runs`` maps a label to a :class:`antnav.navigation.NavigationOutcome`; the start is
    the first run's first pose, the goal the end of its global path.
    """
    from antnav.navigation import NavigationOutcome

    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    draw_grid(ax, grid)
    for cell in added_cells:
        ax.add_patch(cell_rectangle(grid, cell, color="0.6", zorder=2))
    for route in obstacle_routes:
        pts = np.asarray(route, dtype=float).reshape(-1, 2)
        ax.plot(pts[:, 0], pts[:, 1], ":", color="purple", linewidth=1.5, label="obstacle route")
    colours = ["tab:red", "tab:blue", "tab:orange", "tab:green"]
    start_xy: tuple[float, float] | None = None
    goal_xy: tuple[float, float] | None = None
    for (label, run), colour in zip(runs.items(), colours, strict=False):
        assert isinstance(run, NavigationOutcome)
        traj = np.asarray(run.trajectory, dtype=float).reshape(-1, 6)
        if start_xy is None:
            draw_cell_path(ax, grid, run.global_path, color="0.3", linestyle="--",
                           linewidth=1.0, label="global path")  # fmt: skip
            start_xy = (float(traj[0, 1]), float(traj[0, 2])) if len(traj) else None
            goal_xy = grid.cell_center_xy(run.global_path[-1]) if run.global_path else None
        if run.planner == "improved":
            draw_cell_path(
                ax,
                grid,
                run.followed_nodes,
                color="tab:green",
                linestyle="-.",
                marker="o",
                markersize=3,
                linewidth=1.0,
                label="pruned path",
            )
        status = "reached" if run.reached else run.reason
        ax.plot(traj[:, 1], traj[:, 2], color=colour, linewidth=1.8,
                label=f"{label}: {run.trajectory_length_m:.1f} m, {status}")  # fmt: skip
        if detection_radius_m and len(traj):
            mid = traj[len(traj) // 2, 1:3]
            ax.add_patch(Circle((float(mid[0]), float(mid[1])), detection_radius_m, fill=False,
                                linestyle="--", color="tab:blue", linewidth=0.8))  # fmt: skip
    draw_start_goal(ax, start_xy, goal_xy)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2, fontsize=7)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def plot_fleet(
    grid: OccupancyGrid,
    robots: Sequence[tuple[str, object]],
    out: str | Path,
    title: str = "",
    added_cells: Sequence[Cell] = (),
    obstacle_routes: Sequence[Sequence[tuple[float, float]]] = (),
) -> None:
    """Every robot of a fleet run in its own colour: global path (dashed), trajectory,
    start (disc), goal (star) and where a collision ended it (cross), in metres.

    ``robots`` are ``(name, NavigationOutcome)`` pairs in the fleet's order.
    """
    from antnav.navigation import NavigationOutcome

    fig, ax = plt.subplots(figsize=(7.0, 7.0))
    draw_grid(ax, grid, cell_lines=grid.rows * grid.cols <= 4096)
    for cell in added_cells:
        ax.add_patch(cell_rectangle(grid, cell, color="0.6", zorder=2))
    for route in obstacle_routes:
        pts = np.asarray(route, dtype=float).reshape(-1, 2)
        ax.plot(pts[:, 0], pts[:, 1], ":", color="purple", linewidth=1.2)
    colours = [plt.get_cmap("tab10")(i) for i in range(10)]
    for i, (name, run) in enumerate(robots):
        assert isinstance(run, NavigationOutcome)
        colour = colours[i % len(colours)]
        traj = np.asarray(run.trajectory, dtype=float).reshape(-1, 6)
        draw_cell_path(ax, grid, run.global_path, color=colour, linestyle="--", linewidth=0.8,
                       alpha=0.6)  # fmt: skip
        status = "reached" if run.reached else run.reason
        if len(traj):
            ax.plot(traj[:, 1], traj[:, 2], color=colour, linewidth=1.8,
                    label=f"{name}: {status}")  # fmt: skip
            ax.plot(traj[0, 1], traj[0, 2], "o", color=colour, markersize=6)
            if run.collisions:
                ax.plot(traj[-1, 1], traj[-1, 2], "x", color="black", markersize=9, mew=2)
        if run.global_path:
            gx, gy = grid.cell_center_xy(run.global_path[-1])
            ax.plot(gx, gy, "*", color=colour, markersize=12, markeredgecolor="black")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=3, fontsize=7)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


FrameProgress = Callable[[int, int], None]
"""Called as each frame is drawn, with (frames drawn so far, frames in all)."""


def animation_frame_times(end_s: float, frame_every_s: float, max_frames: int) -> list[float]:
    """The simulated times of the frames: ``frame_every_s`` apart, spread wider when the run
    is long so there are at most ``max_frames``, the last one at ``end_s``."""
    step_s = max(frame_every_s, end_s / max(1, max_frames - 1))
    times = [i * step_s for i in range(math.ceil(end_s / step_s - 1e-9))] or [0.0]
    if times[-1] < end_s - 1e-9:
        times.append(end_s)  # the last frame shows how the run ended
    return times[:max_frames]


def animate_navigation(
    grid: OccupancyGrid,
    run: object,
    obstacles: Sequence[object],
    out: str | Path,
    title: str = "",
    added_cells: Sequence[tuple[float, Sequence[Cell]]] = (),
    detection_radius_m: float | None = None,
    robot_radius_m: float = 0.0,
    frame_every_s: float = 1.0,
    max_frames: int = 120,
    progress: FrameProgress | None = None,
) -> int:
    """A GIF of one run (Pillow writer): robot, trajectory so far, moving obstacles, detection,
    start and goal, in the map frame (metres).

    ``run`` is a :class:`antnav.navigation.NavigationOutcome`; ``obstacles`` are
    :class:`sim.routes.MovingObstacle` (their true position at each frame comes
    from ``state_at``); ``added_cells`` are ``(time_s, cells)`` pairs drawn grey
    from their time on.  Frames: :func:`animation_frame_times`.  ``progress`` is
    called after every frame written.  Returns the number of frames written.
    """
    from bisect import bisect_right

    from matplotlib.animation import FuncAnimation, PillowWriter

    from antnav.navigation import NavigationOutcome
    from sim.routes import MovingObstacle

    assert isinstance(run, NavigationOutcome)
    traj = np.asarray(run.trajectory, dtype=float).reshape(-1, 6)
    if len(traj) == 0:
        raise ValueError("the run has no trajectory to animate")
    times = animation_frame_times(float(traj[-1, 0]), frame_every_s, max_frames)

    fig, ax = plt.subplots(figsize=(4.8, 5.0), dpi=80)
    # Every frame is drawn in full and ticks cost more than everything else together:
    # no axes; the scale is in the corner label instead.
    draw_grid(ax, grid)
    ax.axis("off")
    x_min, x_max, y_min, y_max = grid.extent_xy_m
    ax.add_patch(Rectangle((x_min, y_min), x_max - x_min, y_max - y_min, fill=False, color="k",
                           lw=0.8, clip_on=False))  # fmt: skip
    draw_cell_path(ax, grid, run.global_path, color="0.3", linestyle="--", linewidth=1.0,
                   label="global path")  # fmt: skip
    if run.planner == "improved" and run.followed_nodes:
        draw_cell_path(ax, grid, run.followed_nodes, color="tab:green", linestyle="-.",
                       marker="o", markersize=3, linewidth=1.0, label="pruned path")  # fmt: skip
    goal_xy = grid.cell_center_xy(run.global_path[-1]) if run.global_path else None
    draw_start_goal(ax, (float(traj[0, 1]), float(traj[0, 2])), goal_xy)
    grey: list[tuple[float, Rectangle]] = []
    for time_s, cells in added_cells:
        for cell in cells:
            patch = cell_rectangle(grid, tuple(cell), color="0.6", zorder=2, visible=False)  # type: ignore[arg-type]
            ax.add_patch(patch)
            grey.append((float(time_s), patch))
    (trail,) = ax.plot([], [], color="tab:red", linewidth=1.8, label="trajectory", zorder=4)
    (robot,) = ax.plot([], [], "o", color="tab:red", markersize=6, zorder=6)
    (heading,) = ax.plot([], [], color="k", linewidth=1.2, zorder=6)
    body = Circle((0, 0), max(robot_radius_m, 1e-6), color="tab:red", alpha=0.4, zorder=5,
                  visible=robot_radius_m > 0)  # fmt: skip
    ax.add_patch(body)
    sensor = Circle((0, 0), detection_radius_m or 0.0, fill=False, linestyle="--",
                    color="tab:blue", linewidth=0.9, zorder=5,
                    visible=bool(detection_radius_m))  # fmt: skip
    ax.add_patch(sensor)
    movers: list[tuple[MovingObstacle, Rectangle | Circle]] = []
    for obstacle in obstacles:
        assert isinstance(obstacle, MovingObstacle)
        half = obstacle.size_m
        shape: Rectangle | Circle
        if obstacle.shape == "square":
            shape = Rectangle((0, 0), 2 * half, 2 * half, color="purple", zorder=5)
        else:
            shape = Circle((0, 0), half, color="purple", zorder=5)
        ax.add_patch(shape)
        movers.append((obstacle, shape))
    scale = f"cell {grid.cell_size_m:g} m"
    # Above the map, under the title: inside it would cover the start in a corner.
    label = ax.text(0.0, 1.01, "", transform=ax.transAxes, va="bottom", fontsize=8)
    ax.set_title(title, fontsize=9, pad=14)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.03), ncol=3, fontsize=7)
    fig.tight_layout()
    stamps = traj[:, 0].tolist()
    reach_m = max(0.6 * grid.cell_size_m, 1.5 * robot_radius_m)

    def draw(frame: int) -> list[Artist]:
        t = times[frame]
        upto = max(1, bisect_right(stamps, t + 1e-9))
        trail.set_data(traj[:upto, 1], traj[:upto, 2])
        x, y, theta = (float(v) for v in traj[upto - 1, 1:4])
        robot.set_data([x], [y])
        heading.set_data([x, x + reach_m * math.cos(theta)], [y, y + reach_m * math.sin(theta)])
        body.center = (x, y)
        sensor.center = (x, y)
        for time_s, patch in grey:
            patch.set_visible(time_s <= t + 1e-9)
        for obstacle, shape in movers:
            ox, oy, _, _ = obstacle.state_at(t)
            if isinstance(shape, Rectangle):
                shape.set_xy((ox - obstacle.size_m, oy - obstacle.size_m))
            else:
                shape.center = (ox, oy)
        label.set_text(f"t = {t:5.1f} s   v = {traj[upto - 1, 4]:.2f} m/s   {scale}")
        return [trail, robot, heading, body, sensor, label]

    fps = 8
    animation = FuncAnimation(fig, draw, frames=len(times), interval=1000 / fps, blit=False)
    callback = None if progress is None else (lambda done, total: progress(done + 1, total))
    try:
        animation.save(str(out), writer=PillowWriter(fps=fps), progress_callback=callback)
    finally:
        plt.close(fig)
    return len(times)
