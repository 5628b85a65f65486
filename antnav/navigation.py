"""The whole navigation loop in one process: global plan, then DWA against the world.

This is what ``antnav navigate`` and ``antnav experiment dynamic`` run: the
services' own cores (:mod:`antnav.mission`: simulator core, local planner core,
the global planner's request handler), stepped in lockstep with no network.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

from common.grid import Cell
from services.global_planner.planner import NoPathError
from sim.scenario import Scenario

if TYPE_CHECKING:
    from common.messages import MissionOutcome
    from services.local_planner.config import PlannerConfig
    from services.local_planner.navigator import Navigator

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
    scenario: Scenario,
    variant: LocalPlannerVariant = "improved",
    seed: int | None = None,
    *,
    config: PlannerConfig | None = None,
) -> NavigationOutcome:
    """Run one scenario to its end: goal reached, collision, stuck or time limit.

    The services' cores composed in one process (:func:`antnav.mission.run_in_process`,
    no encoding): what the deployment does, message for message.  ``config`` is the
    local planner's configuration (None: the preset of ``variant``; else its
    ``variant`` must be ``variant``).  Raises :class:`NoPathError` when the first
    plan cannot be made.
    """
    from antnav.mission import run_in_process

    run = run_in_process(
        scenario, variant, seed, algorithm=GLOBAL_ALGORITHM, wire=False, config=config
    )
    if not run.plans:
        raise NoPathError(run.outcome.reason)
    return _navigation_outcome(
        scenario.name, variant, run.outcome, run.trajectory, run.plans, run.navigator
    )


def _navigation_outcome(
    scenario_name: str,
    variant: str,
    outcome: MissionOutcome,
    trajectory: list[list[float]],
    plans: list[list[Cell]],
    navigator: Navigator | None,
) -> NavigationOutcome:
    return NavigationOutcome(
        scenario=scenario_name,
        planner=variant,
        seed=outcome.seed,
        reached=outcome.reached,
        collisions=outcome.collisions,
        min_clearance_m=outcome.min_clearance_m,
        trajectory_length_m=outcome.trajectory_length_m,
        time_to_goal_s=outcome.time_to_goal_s,
        steps=outcome.steps,
        replans=outcome.replans,
        compute_ms_per_step=outcome.compute_ms_per_step,
        samples_per_step=outcome.samples_per_step,
        reason=outcome.reason,
        trajectory=trajectory,
        global_path=plans[0] if plans else [],
        followed_nodes=navigator.followed_nodes if navigator is not None else [],
        plans=plans,
        sensed_cells=sorted(navigator.sensed_cells) if navigator is not None else [],
    )


@dataclass
class FleetOutcome:
    """A finished fleet run: each robot's outcome by name, and the fleet's figures."""

    robots: list[tuple[str, NavigationOutcome]]
    robot_collisions: int
    """Robots whose mission ended touching another robot."""
    obstacle_collisions: int
    """Robots whose mission ended touching anything else (a cell, a moving obstacle)."""
    makespan_s: float
    """Simulated time until the last robot's mission ended."""

    @property
    def reached(self) -> int:
        return sum(1 for _, outcome in self.robots if outcome.reached)

    def fleet_json(self) -> dict[str, object]:
        return {
            "robots": len(self.robots),
            "reached": self.reached,
            "robot_collisions": self.robot_collisions,
            "obstacle_collisions": self.obstacle_collisions,
            "makespan_s": self.makespan_s,
        }


def navigate_fleet(
    scenario: Scenario,
    variant: LocalPlannerVariant = "improved",
    seed: int | None = None,
    *,
    config: PlannerConfig | None = None,
) -> FleetOutcome:
    """Every robot of ``scenario`` to its goal in one world (:mod:`antnav.fleet_mission`)."""
    from antnav.fleet_mission import run_fleet_in_process

    run = run_fleet_in_process(
        scenario, variant, seed, algorithm=GLOBAL_ALGORITHM, wire=False, config=config
    )
    robots = [
        (r.name, _navigation_outcome(scenario.name, variant, r.outcome, r.trajectory, r.plans,
                                     r.navigator))
        for r in run.robots
    ]  # fmt: skip
    robot_hits = sum(1 for r in run.robots if r.collided_with is not None)
    other_hits = sum(1 for r in run.robots if r.outcome.collisions and r.collided_with is None)
    return FleetOutcome(robots, robot_hits, other_hits, run.makespan_s)
