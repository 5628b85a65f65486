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
    from services.local_planner.config import PlannerConfig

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
    outcome = run.outcome
    if not run.plans:
        raise NoPathError(outcome.reason)
    navigator = run.navigator
    return NavigationOutcome(
        scenario=scenario.name,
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
        trajectory=run.trajectory,
        global_path=run.plans[0],
        followed_nodes=navigator.followed_nodes if navigator is not None else [],
        plans=run.plans,
        sensed_cells=sorted(navigator.sensed_cells) if navigator is not None else [],
    )
