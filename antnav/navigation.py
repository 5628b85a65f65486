"""The whole navigation loop in one process: global plan, then DWA against the world.

This is what ``antnav navigate`` and ``antnav experiment dynamic`` run: the
same cores the distributed services wrap (global planner, :class:`Navigator`,
:class:`sim.world.World`), stepped in lockstep with no network.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Literal

from common.grid import Cell
from services.global_planner.planner import NoPathError, plan
from services.local_planner.config import DWAConfig
from services.local_planner.navigator import Navigator
from sim.scenario import Scenario, build_world, scenario_grid, start_cell, start_pose

LocalPlannerVariant = Literal["traditional", "improved"]

GLOBAL_ALGORITHM = "improved-aco"
"""Open point (what the traditional DWA follows): both DWA variants follow the
same improved-ACO global path, so Tables 3–4 compare the local planners only."""


@dataclass
class NavigationOutcome:
    """A finished run; ``to_json_dict`` gives the CLI's field names."""

    scenario: str
    planner: str
    seed: int
    reached: bool
    collisions: int
    min_clearance_m: float | None
    """Smallest footprint clearance over the run; None when nothing was ever in range."""
    trajectory_length_m: float
    time_to_goal_s: float | None
    steps: int
    replans: int
    compute_ms_per_step: float
    samples_per_step: float
    reason: str
    trajectory: list[list[float]]
    global_path: list[Cell] = field(default_factory=list)
    followed_nodes: list[Cell] = field(default_factory=list)
    plans: list[list[Cell]] = field(default_factory=list)
    sensed_cells: list[Cell] = field(default_factory=list)

    def to_json_dict(self) -> dict[str, object]:
        return {
            "scenario": self.scenario,
            "planner": self.planner,
            "seed": self.seed,
            "reached": self.reached,
            "collisions": self.collisions,
            "min_clearance_m": self.min_clearance_m,
            "trajectory_length_m": self.trajectory_length_m,
            "time_to_goal_s": self.time_to_goal_s,
            "steps": self.steps,
            "replans": self.replans,
            "compute_ms_per_step": self.compute_ms_per_step,
            "samples_per_step": self.samples_per_step,
            "reason": self.reason,
            "global_path": [list(c) for c in self.global_path],
            "followed_nodes": [list(c) for c in self.followed_nodes],
            "trajectory": self.trajectory,
        }


def navigate(
    scenario: Scenario, variant: LocalPlannerVariant = "improved", seed: int | None = None
) -> NavigationOutcome:
    """Run one scenario to its end: goal reached, collision, stuck or time limit."""
    seed = scenario.seed if seed is None else seed
    grid = scenario_grid(scenario)
    start = start_cell(scenario, grid)
    goal = scenario.goal.cell
    config = DWAConfig.improved() if variant == "improved" else DWAConfig.traditional()
    navigator = Navigator(grid, goal, scenario.robot, config, scenario.detection_radius_m)
    first_plan = plan(grid, start, goal, GLOBAL_ALGORITHM, seed=seed)
    navigator.set_global_path(first_plan.path, 0.0)
    pose0 = start_pose(scenario, grid)
    theta = navigator.initial_heading_rad((pose0.x, pose0.y)) if variant == "improved" else None
    world = build_world(scenario, theta_rad=theta)

    plans = [first_plan.path]
    trajectory: list[list[float]] = []
    compute_s = 0.0
    samples = 0
    steps = 0
    reason = "time limit"
    reached = False
    while world.time_s < scenario.time_limit_s - 1e-9:
        pose = world.pose
        trajectory.append([world.time_s, pose.x, pose.y, pose.theta, pose.v, pose.w])
        began = time.perf_counter()
        command = navigator.step(pose, world.time_s, world.sense())
        compute_s += time.perf_counter() - began
        if command.dwa is not None:
            samples += command.dwa.samples_evaluated
        if command.status == "reached":
            reached, reason = True, "goal reached"
            break
        if command.status == "stuck":
            reason = command.replan_reason or "stuck"
            break
        if command.replan_reason is not None:
            try:
                replanned = plan(
                    navigator.known_grid, navigator.replan_start(pose), goal, GLOBAL_ALGORITHM,
                    seed=seed + navigator.replans,
                )  # fmt: skip
            except NoPathError:
                reason = "no path to the goal on the map with the sensed cells"
                break
            navigator.set_global_path(replanned.path, world.time_s, pose)
            plans.append(replanned.path)
        world.step(command.v_mps, command.w_rps, world.time_s)
        steps += 1
        if world.collided:
            reason = "collision"
            break
    pose = world.pose
    last = [world.time_s, pose.x, pose.y, pose.theta, pose.v, pose.w]
    if not trajectory or trajectory[-1] != last:
        trajectory.append(last)
    decisions = max(1, steps + (1 if reached else 0))
    return NavigationOutcome(
        scenario=scenario.name,
        planner=variant,
        seed=seed,
        reached=reached,
        collisions=1 if world.collided else 0,
        min_clearance_m=world.min_clearance_m if math.isfinite(world.min_clearance_m) else None,
        trajectory_length_m=world.path_length_m,
        time_to_goal_s=world.time_s if reached else None,
        steps=steps,
        replans=navigator.replans,
        compute_ms_per_step=1000.0 * compute_s / decisions,
        samples_per_step=samples / decisions,
        reason=reason,
        trajectory=trajectory,
        global_path=first_plan.path,
        followed_nodes=navigator.followed_nodes,
        plans=plans,
        sensed_cells=sorted(navigator.sensed_cells),
    )
