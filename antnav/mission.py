"""One mission in one process: the services' cores composed with their message flow.

:func:`run_in_process` runs the simulator core, the local planner core and an
in-process global planner (:class:`InProcessGlobalPlanner`, the global planner
service's request handler) exactly as the processes exchange messages on the bus:
probe tick 0, the local planner's ``idle`` status, the scenario's
``NavigationGoal``, the first plan, ``ready`` with the start heading, the world
rebuilt, tick 0 again, then lockstep ticks until the outcome.  It returns the
outcome and every message in publication order.  ``antnav navigate`` and the
experiments run it (:mod:`antnav.navigation`); a recording of the live services
replays to the same commands (:mod:`antnav.replay_check`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import msgspec

from antnav.robot_loop import RobotLoop, through
from common.grid import GridError, OccupancyGrid
from common.messages import (
    GlobalPath,
    MissionOutcome,
    NavigationGoal,
    PlanError,
    PlanRequest,
    PlanResultMsg,
    Time,
    VelocityCommand,
    map_to_msg,
    plan_result_to_msg,
)
from common.topics import Topics
from services.local_planner.config import PlannerConfig
from services.local_planner.core import (
    LocalPlannerCore,
    LocalPlannerSettings,
    Variant,
)
from services.local_planner.navigator import Navigator

# --- the global planner's answers, in process --------------------------------------


@dataclass
class InProcessGlobalPlanner:
    """Answers :class:`PlanRequest` as the global planner service does (protocol step 2):
    plans on the map with ``extra_blocked`` added, replies a PlanResultMsg or a
    PlanError, and makes the GlobalPath it would publish for each success."""

    grid: OccupancyGrid
    robot_revision: int = 0

    def answer(
        self, request: PlanRequest
    ) -> tuple[PlanResultMsg | PlanError | None, GlobalPath | None]:
        """The reply (None: no answer) and the GlobalPath published for it, if any."""
        from services.global_planner.planner import NoPathError, params_for, plan

        try:
            overrides = {
                name: value
                for name, value in (("iterations", request.iterations), ("ants", request.ants))
                if value is not None
            }
            params = params_for(request.algorithm, **overrides) if overrides else None
            grid = self.grid.with_blocked(list(request.extra_blocked))
            result = plan(
                grid,
                tuple(request.start),  # type: ignore[arg-type]
                tuple(request.goal),  # type: ignore[arg-type]
                request.algorithm,
                seed=request.seed,
                allow_corner_cutting=request.allow_corner_cutting,
                aco_params=params,
            )
        except NoPathError as err:
            return PlanError(request_id=request.request_id, code="no_path", message=str(err)), None
        except GridError as err:
            return PlanError(request_id=request.request_id, code="bad_cell", message=str(err)), None
        except (ValueError, msgspec.ValidationError) as err:
            error = PlanError(request_id=request.request_id, code="bad_parameter", message=str(err))
            return error, None
        reply = plan_result_to_msg(request.request_id, result)
        self.robot_revision += 1
        path = GlobalPath(
            stamp=Time.now(),
            revision=self.robot_revision,
            path=reply.path,
            pruned_path=reply.pruned_path,
            request_id=request.request_id,
        )
        return reply, path


# --- the whole loop in one process ------------------------------------------------------


@dataclass
class InProcessRun:
    """What :func:`run_in_process` returns."""

    outcome: MissionOutcome
    trajectory: list[list[float]]
    commands: list[VelocityCommand]
    messages: list[tuple[str, msgspec.Struct]] = field(default_factory=list)
    """Every message (key, message) in the order the services publish them."""
    navigator: Navigator | None = None
    """The local planner's navigator at the end (its followed nodes, sensed cells)."""
    plans: list[list[tuple[int, int]]] = field(default_factory=list)
    """Every global path adopted, the first plan first."""


def run_in_process(
    scenario: object,
    variant: Variant = "improved",
    seed: int | None = None,
    *,
    topics: Topics | None = None,
    algorithm: str = "improved-aco",
    wire: bool = True,
    planner: InProcessGlobalPlanner | None = None,
    config: PlannerConfig | None = None,
) -> InProcessRun:
    """One lockstep mission with the services' cores and message flow, no network.

    With ``wire`` every message a core receives went through ``encode`` /
    ``decode`` first, as it does on the bus.  ``planner`` answers the plan
    requests (default: an :class:`InProcessGlobalPlanner` on the scenario's map).
    ``config`` is the local planner's configuration (None: the preset of
    ``variant``); its ``variant`` must be ``variant``.
    """
    from services.simulator.core import FINAL_STATUSES, SimulatorCore
    from sim.scenario import Scenario, scenario_grid

    assert isinstance(scenario, Scenario)
    topics = topics or Topics()
    settings = LocalPlannerSettings.from_scenario(
        scenario, variant, algorithm=algorithm, seed=seed, robot=topics.robot, standing_goal=False
    )
    if config is not None:
        if config.variant != variant:
            raise ValueError(f"a {config.variant} configuration for the {variant} DWA")
        settings = replace(settings, planner_config=config)
    grid = scenario_grid(scenario)
    goal_x, goal_y = grid.cell_center_xy(tuple(scenario.goal_spec().cell))  # type: ignore[arg-type]
    goal = NavigationGoal(stamp=Time(sec=0, nsec=0), goal_id=scenario.name[:100] or "goal",
                          x=goal_x, y=goal_y)  # fmt: skip
    map_msg = map_to_msg(grid, revision=0)
    planner = planner or InProcessGlobalPlanner(grid)
    sim = SimulatorCore(scenario, planner=variant, seed=settings.seed)
    core = LocalPlannerCore(settings)
    messages: list[tuple[str, msgspec.Struct]] = [(topics.map, map_msg)]
    core.on_map(through(map_msg, wire))
    robot = RobotLoop(core, topics, planner, messages, sim.record_status, wire)
    probe = sim.tick_messages()
    assert probe is not None
    sim.begin_mission(goal.goal_id)
    idle = robot.publish_tick(probe).status  # no goal yet: the local planner idles
    assert idle is not None and idle.status == "idle", idle
    ready = robot.announce(goal)  # the simulator announces the scenario's goal
    if ready is not None and ready.status in FINAL_STATUSES:  # the first plan failed
        sim.end_before_start(ready)
    elif ready is None or ready.status != "ready":
        raise RuntimeError(f"the local planner did not get ready: {ready}")
    else:
        sim.set_initial_heading(ready.initial_heading_rad)
    while (tick := sim.tick_messages()) is not None:
        outputs = robot.publish_tick(tick)
        sim.apply(outputs.command, outputs.status)
    messages.append((topics.ground_truth, sim.ground_truth()))
    outcome = sim.outcome()
    messages.append((topics.outcome, outcome))
    return InProcessRun(
        outcome, sim.trajectory, robot.commands, messages, core.navigator, robot.plans
    )


__all__ = ["InProcessGlobalPlanner", "InProcessRun", "run_in_process"]
