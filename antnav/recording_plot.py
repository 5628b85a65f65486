"""A picture of a recorded run (Figures 8–13 style), made from the MCAP file alone."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

from antnav.navigation import NavigationOutcome
from antnav.plotting import plot_navigation
from common.messages import (
    GlobalPath,
    GroundTruth,
    MapMsg,
    MessageError,
    MissionOutcome,
    Odometry,
    decode,
    msg_to_grid,
)
from common.recording import iter_recorded


def plot_recording(recording: str | Path, out: str | Path, title: str | None = None) -> Path:
    """Draw the map, grey cells, the global path adopted first and last, the robot's
    odometry trajectory and the moving obstacles' traces from ``recording``, in the map
    frame (metres), the start (first odometry) and the goal (end of the first path) marked."""
    grid_msg: MapMsg | None = None
    paths: list[GlobalPath] = []
    trajectory: list[list[float]] = []
    traces: dict[int, list[tuple[float, float]]] = defaultdict(list)
    appeared: list[tuple[int, int]] = []
    outcome: MissionOutcome | None = None
    for record in iter_recorded(recording):
        key = record.key
        try:
            if key.endswith("/map") and grid_msg is None:
                grid_msg = decode(record.payload, MapMsg)
            elif key.endswith("/global_path"):
                paths.append(decode(record.payload, GlobalPath))
            elif key.endswith("/odom"):
                odom = decode(record.payload, Odometry)
                trajectory.append([odom.stamp.to_seconds(), odom.x, odom.y, odom.theta, odom.v,
                                   odom.w])  # fmt: skip
            elif key.endswith("/ground_truth"):
                truth = decode(record.payload, GroundTruth)
                for obstacle in truth.moving:
                    traces[obstacle.id].append((obstacle.x, obstacle.y))
                appeared = [tuple(c) for c in truth.appeared]  # type: ignore[misc]
            elif key.endswith("/outcome"):
                outcome = decode(record.payload, MissionOutcome)
        except MessageError:
            continue
    if grid_msg is None or not trajectory:
        raise ValueError(f"{recording}: no map or no odometry recorded; nothing to plot")
    grid = msg_to_grid(grid_msg)
    first = [tuple(c) for c in paths[0].path] if paths else []
    last = paths[-1] if paths else None
    run = NavigationOutcome(
        scenario=(outcome.scenario if outcome else "") or Path(recording).stem,
        planner=(outcome.planner if outcome else "") or "improved",
        seed=outcome.seed if outcome else 0,
        reached=bool(outcome and outcome.reached),
        collisions=outcome.collisions if outcome else 0,
        min_clearance_m=outcome.min_clearance_m if outcome else None,
        trajectory_length_m=outcome.trajectory_length_m if outcome else 0.0,
        time_to_goal_s=outcome.time_to_goal_s if outcome else None,
        steps=outcome.steps if outcome else len(trajectory),
        replans=outcome.replans if outcome else max(0, len(paths) - 1),
        compute_ms_per_step=outcome.compute_ms_per_step if outcome else 0.0,
        samples_per_step=outcome.samples_per_step if outcome else 0.0,
        reason=outcome.reason if outcome else "recording ended",
        trajectory=trajectory,
        global_path=first,  # type: ignore[arg-type]
        followed_nodes=[tuple(c) for c in last.pruned_path] if last else [],  # type: ignore[misc]
    )
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    label = f"{run.planner} DWA (over Zenoh)"
    plot_navigation(
        grid,
        {label: run},
        out,
        title or f"{run.scenario}: recorded run",
        added_cells=appeared,
        obstacle_routes=list(traces.values()),
    )
    return out
