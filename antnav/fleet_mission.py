"""A fleet's mission in one process: every robot's local planner over one simulated world.

:func:`run_fleet_in_process` composes the services' cores as a fleet deployment
does (issue 11): the fleet simulator core (:mod:`services.simulator.fleet_core`),
one local planner core per robot (each with its own keys, ``{ns}/{name}/...``) and
one in-process global planner that answers them all.  Per robot, as
:func:`antnav.mission.run_in_process` does for one: probe tick 0, ``idle``, the
robot's goal announced, its first plan, ``ready`` with its start heading; then, once
every robot has answered, the world is built with those headings and the fleet runs
in lockstep until every robot's mission is over.  A robot without a goal in the
scenario ends at once (``no goal``) and stays where it is, an obstacle to the others.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import msgspec

from antnav.mission import InProcessGlobalPlanner
from antnav.robot_loop import RobotLoop, through
from common.messages import MissionOutcome, NavigationGoal, Time, VelocityCommand, map_to_msg
from common.topics import DEFAULT_NAMESPACE, Topics
from services.local_planner.config import PlannerConfig
from services.local_planner.core import LocalPlannerCore, LocalPlannerSettings, Variant
from services.local_planner.latency import LatencyCompensation, sensed_ahead
from services.local_planner.navigator import Navigator
from services.simulator.core import FINAL_STATUSES
from services.simulator.fleet_core import FleetSimulatorCore
from sim.scenario import Scenario, scenario_grid


@dataclass
class FleetRobotRun:
    """One robot's part of a fleet run."""

    name: str
    outcome: MissionOutcome
    trajectory: list[list[float]]
    navigator: Navigator | None
    plans: list[list[tuple[int, int]]]
    collided_with: str | None
    """The robot it ran into (or that ran into it), if any."""


@dataclass
class FleetRun:
    """What :func:`run_fleet_in_process` returns."""

    robots: list[FleetRobotRun]
    messages: list[tuple[str, msgspec.Struct]] = field(default_factory=list)
    """Every message (key, message) in the order the services publish them."""
    makespan_s: float = 0.0
    """Simulated time from the start until the last robot's mission ended."""


def run_fleet_in_process(
    scenario: Scenario,
    variant: Variant = "improved",
    seed: int | None = None,
    *,
    namespace: str = DEFAULT_NAMESPACE,
    algorithm: str = "improved-aco",
    wire: bool = True,
    config: PlannerConfig | None = None,
    late_base: bool = False,
    compensate: bool = False,
) -> FleetRun:
    """Every robot of ``scenario`` to its goal in one world, lockstep, no network.

    ``seed`` is every robot's planning seed (None: the scenario's); ``config`` the
    local planners' configuration (None: the preset of ``variant``, or the
    scenario's ``[planner]`` table).  ``late_base``: every command comes into force
    one period late, as on a CPU-saturated realtime machine whose planners answer after
    the period's boundary; ``compensate``: the planners plan from where the robot will
    be then (:mod:`services.local_planner.latency`, what the realtime service does).
    """
    if config is not None and config.variant != variant:
        raise ValueError(f"a {config.variant} configuration for the {variant} DWA")
    grid = scenario_grid(scenario)
    map_msg = map_to_msg(grid, revision=0)
    planner = InProcessGlobalPlanner(grid)
    sim = FleetSimulatorCore(scenario, planner=variant, seed=seed)
    messages: list[tuple[str, msgspec.Struct]] = [(Topics(namespace).map, map_msg)]
    loops: dict[str, RobotLoop] = {}
    specs = {spec.name: spec for spec in scenario.fleet()}
    for spec in specs.values():
        settings = LocalPlannerSettings.from_scenario(
            scenario.for_robot(spec.name), variant, algorithm=algorithm, seed=seed,
            robot=spec.name, standing_goal=False, fleet=tuple(specs),
        )  # fmt: skip
        if config is not None:
            settings = replace(settings, planner_config=config)
        core = LocalPlannerCore(settings)
        core.on_map(through(map_msg, wire))
        loops[spec.name] = RobotLoop(
            core, Topics(namespace, spec.name), planner, messages,
            sim.robots[spec.name].record_status, wire,
        )  # fmt: skip
    headings: dict[str, float | None] = {}
    for name, probe in sim.tick_messages().items():
        robot_sim, loop = sim.robots[name], loops[name]
        spec = specs[name]
        goal_id = f"{scenario.name}:{name}"[-100:] if scenario.is_fleet else scenario.name[:100]
        robot_sim.begin_mission(goal_id or "goal")
        idle = loop.publish_tick(probe).status
        assert idle is not None and idle.status == "idle", idle
        if spec.goal is None:
            robot_sim.end("no goal given", "no_goal")
            continue
        goal_x, goal_y = grid.cell_center_xy(spec.goal.cell)
        goal = NavigationGoal(stamp=Time(sec=0, nsec=0), goal_id=goal_id or "goal",
                              x=goal_x, y=goal_y)  # fmt: skip
        ready = loop.announce(goal)
        if ready is not None and ready.status in FINAL_STATUSES:  # the first plan failed
            sim.end_before_start(name, ready)
        elif ready is None or ready.status != "ready":
            raise RuntimeError(f"robot {name}'s local planner did not get ready: {ready}")
        else:
            headings[name] = ready.initial_heading_rad
    sim.set_initial_headings(headings)
    compensations = {
        name: LatencyCompensation(loop.core.settings.limits, loop.core.settings.control_period_s)
        for name, loop in loops.items()
        if compensate
    }
    held: dict[str, VelocityCommand | None] = {}
    while ticks := sim.tick_messages():
        answers = {}
        announced = []
        for name, tick in ticks.items():
            compensation = compensations.get(name)
            k = tick.odometry.tick
            if compensation is not None:
                # the clock counts ticks: a late answer goes out after the next odometry came
                compensation.arrived(tick.odometry, at_s=k)
                odometry, lead_s = compensation.carried_forward(tick.odometry)
                tick = replace(tick, odometry=odometry, sensed=sensed_ahead(tick.sensed, lead_s))
            outputs = loops[name].publish_tick(tick)
            if compensation is not None and (command := outputs.command) is not None:
                sent_s = k + (1.5 if late_base else 0.5)
                compensation.sent(k, command.v_mps, command.w_rps, at_s=sent_s)
            # a late base latches the command of the tick before
            answers[name] = (held.get(name) if late_base else outputs.command, outputs.status)
            held[name] = outputs.command
            if outputs.local_plan is not None:
                announced.append((name, outputs.local_plan))
        for name, plan in announced:  # each robot hears the others' plans of this tick
            for other, loop in loops.items():
                if other != name:
                    loop.core.on_peer_plan(name, plan)
        sim.apply(answers, latest=late_base)
    robots = []
    for name, loop in loops.items():
        messages.append((loop.topics.ground_truth, sim.robots[name].ground_truth()))
        outcome = sim.outcome(name)
        messages.append((loop.topics.outcome, outcome))
        robots.append(
            FleetRobotRun(
                name,
                outcome,
                sim.trajectory(name),
                loop.core.navigator,
                loop.plans,
                sim.robot_collided_with(name),
            )
        )
    makespan_s = max((r.trajectory[-1][0] for r in robots if r.trajectory), default=0.0)
    return FleetRun(robots, messages, makespan_s)


__all__ = ["FleetRobotRun", "FleetRun", "run_fleet_in_process"]
