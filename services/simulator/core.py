"""The simulator's pure core: the :class:`sim.world.World` stepped tick by tick (no network).

:class:`SimulatorCore` is what ``python -m services.simulator`` wraps, and what
the tests drive in-process.  For tick ``k`` (simulated time ``t_k = k · dt``)
:meth:`SimulatorCore.tick_messages` builds the messages the simulator publishes,
in publication order (sensed obstacles, ground truth, clock, odometry); the
local planner's answer is applied with :meth:`SimulatorCore.apply` (lockstep:
the command of tick ``k`` or none) or :meth:`SimulatorCore.apply_latest`
(realtime: the newest command, stamped with the tick it answers).

The mission ends, and :meth:`SimulatorCore.outcome` is final, exactly where
:func:`antnav.navigation.navigate` ends its loop, with the same values:

* the local planner's status of tick ``k`` is ``reached`` (goal reached) or
  ``stuck`` (its reason): the world is not stepped for that tick;
* before tick 0 is stepped, the local planner answers the probe with
  ``stuck`` (its first plan failed; :meth:`SimulatorCore.end_before_start`):
  no step at all, the outcome says why;
* the world collides during the step of tick ``k`` (collision);
* the clock reaches the scenario's time limit (time limit).

``compute_ms_per_step`` and ``samples_per_step`` are the local planner's, from
the ``compute_ms`` / ``samples`` of its :class:`NavigationStatus` messages,
divided by the number of decisions as ``navigate`` divides them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from common.messages import (
    ClockMode,
    ClockTick,
    GroundTruth,
    MissionOutcome,
    MovingObstacle,
    NavigationStatus,
    Odometry,
    RobotState,
    SensedObstaclesMsg,
    Time,
    VelocityCommand,
    sensed_to_msg,
)
from common.obstacles import MovingObstacleEstimate, SensedObstacles
from sim.scan_sensor import ScanSensor, ScanSettings
from sim.scenario import Scenario, build_world
from sim.world import World

Answer = tuple[VelocityCommand | None, NavigationStatus | None]
"""A local planner's answer to one tick: its command and its status (either may be absent)."""

FINAL_STATUSES = frozenset({"reached", "stuck", "canceled"})
"""Local planner statuses that end the mission (a goal)."""

_TIME_EPS_S = 1e-9
"""The time-limit tolerance ``navigate`` uses."""


@dataclass(frozen=True)
class TickMessages:
    """What the simulator publishes for one tick, in publication order."""

    sensed: SensedObstaclesMsg
    ground_truth: GroundTruth
    clock: ClockTick
    odometry: Odometry


def _moving_msg(o: MovingObstacleEstimate) -> MovingObstacle:
    return MovingObstacle(id=o.id, x=o.x, y=o.y, vx=o.vx, vy=o.vy, shape=o.shape, size_m=o.size_m)


@dataclass
class SimulatorCore:
    """One mission of one scenario: world, clock, and the outcome bookkeeping.

    ``planner`` and ``seed`` only label the :class:`MissionOutcome`.
    """

    scenario: Scenario
    mode: ClockMode = "lockstep"
    planner: str = ""
    seed: int | None = None
    world: World = field(init=False)
    tick: int = field(init=False, default=0)
    """The tick whose messages are out (or about to be) and whose answer is awaited."""
    steps: int = field(init=False, default=0)
    missed_ticks: int = field(init=False, default=0)
    """Ticks stepped with no command for them (lockstep deadline, or no new command)."""
    late_commands: int = field(init=False, default=0)
    """Realtime: commands that came into force a period or more after their tick (they came
    after the step of their tick): the planner was that far behind."""
    done: bool = field(init=False, default=False)
    reached: bool = field(init=False, default=False)
    reason: str = field(init=False, default="")
    replans: int = field(init=False, default=0)
    initial_heading_rad: float | None = field(init=False, default=None)
    _trajectory: list[list[float]] = field(init=False, default_factory=list)
    _recorded_tick: int | None = field(init=False, default=None)
    _compute_ms: float = field(init=False, default=0.0)
    _samples: int = field(init=False, default=0)
    _counted_ticks: set[int] = field(init=False, default_factory=set)
    _last_status_tick: int = field(init=False, default=-1)
    _applied_command_tick: int | None = field(init=False, default=None)
    goal_id: str = field(init=False, default="")
    """The goal of the current mission."""
    reason_code: str = field(init=False, default="")
    world_steps: int = field(init=False, default=0)
    """Steps of the world over all its missions (``steps`` counts this mission's)."""
    _mission_began_s: float = field(init=False, default=0.0)
    _scanned: tuple[int, SensedObstacles] | None = field(init=False, default=None)

    def __post_init__(self) -> None:
        self.world = build_world(self.scenario)
        self._mission_began_s = self.world.time_s
        spec = self.scenario.sensor
        self._scan: ScanSensor | None = None
        if spec.kind == "scan":
            settings = ScanSettings(beams=spec.beams, noise_m=spec.noise_m)
            self._scan = ScanSensor(self.world.static_grid, settings, self.scenario.seed)

    def begin_mission(self, goal_id: str) -> None:
        """A new mission (goal) in the same world, from where the robot is now: the
        outcome's figures start again, the clock and the world go on.  The world's first
        mission keeps what the probe tick recorded."""
        self.goal_id = goal_id
        if self.world_steps == 0 and self.steps == 0 and not self.done:
            return
        self.done = self.reached = False
        self.reason = self.reason_code = ""
        self.steps = self.missed_ticks = self.late_commands = self.replans = 0
        self._compute_ms, self._samples = 0.0, 0
        self._counted_ticks.clear()
        self._last_status_tick = -1
        self._trajectory.clear()
        self._recorded_tick = None
        self._mission_began_s = self.world.time_s
        self.world.path_length_m = 0.0
        self.world.min_clearance_m = self.world.clearance_now_m()
        if self.world.collided:
            self.done, self.reason, self.reason_code = True, "collision", "collision"

    @property
    def can_set_heading(self) -> bool:
        """Whether the robot may still be given its start heading (the world never stepped)."""
        return self.world_steps == 0 and not self.done

    def end(self, reason: str, code: str) -> None:
        """End the mission now (e.g. a new goal preempted it)."""
        if not self.done:
            self.done, self.reason, self.reason_code = True, reason, code

    # --- the clock -----------------------------------------------------------

    @property
    def control_period_s(self) -> float:
        return self.world.control_period_s

    @property
    def time_s(self) -> float:
        """Simulated time of the current tick (``k · dt``)."""
        return self.world.time_s

    def tick_time_s(self, tick: int) -> float:
        """Simulated time at which tick ``tick`` of this mission's run of ticks begins
        (``k · dt`` for a single robot; in a fleet a robot's ticks stand while it has no
        mission and the world goes on, so it is counted back from the current tick)."""
        steps_before = self.world_steps - (self.tick - tick)
        return self.world.start_time_s + steps_before * self.control_period_s

    @property
    def at_rest(self) -> bool:
        """Whether the robot stands still and stays so with no new command (the last one,
        if any, has timed out: the base holds it at zero)."""
        pose = self.world.pose
        return pose.v == 0.0 and pose.w == 0.0 and self.world.command_is_stale()

    def set_initial_heading(self, theta_rad: float | None) -> None:
        """Rebuild the world with this start heading (None: the scenario's); only before tick 0
        is stepped.  What ``navigate`` does with the improved DWA's Eq 4.4 heading."""
        if not self.can_set_heading:
            raise RuntimeError("the start heading can only change before the first step")
        self.initial_heading_rad = theta_rad
        self.world = build_world(self.scenario, theta_rad=theta_rad)
        self._trajectory.clear()
        self._recorded_tick = None
        self._check_time_limit()

    def _check_time_limit(self) -> bool:
        elapsed_s = self.world.time_s - self._mission_began_s
        if not self.done and elapsed_s >= self.scenario.time_limit_s - _TIME_EPS_S:
            self.done, self.reason, self.reason_code = True, "time limit", "time_limit"
        return self.done

    # --- messages ----------------------------------------------------------------

    def tick_messages(self) -> TickMessages | None:
        """The messages of the current tick (None once the mission is over).

        Building them again for the same tick (a re-send) gives the same
        messages and records the trajectory point once.
        """
        if self.done or self._check_time_limit():
            return None
        world, k = self.world, self.tick
        pose = world.pose
        if self._recorded_tick != k:
            self._trajectory.append([world.time_s, pose.x, pose.y, pose.theta, pose.v, pose.w])
            self._recorded_tick = k
        return self.current_messages()

    def current_messages(self) -> TickMessages:
        """The current tick's messages, also between missions (the world paused while
        there is no goal); records nothing."""
        world, k = self.world, self.tick
        pose = world.pose
        stamp = Time.from_seconds(world.time_s)
        return TickMessages(
            sensed=sensed_to_msg(self._sensed(k), k),
            ground_truth=self.ground_truth(),
            clock=ClockTick(stamp=stamp, tick=k, mode=self.mode),
            odometry=Odometry(
                stamp=stamp, tick=k, x=pose.x, y=pose.y, theta=pose.theta, v=pose.v, w=pose.w
            ),
        )

    def _sensed(self, tick: int) -> SensedObstacles:
        """The reading of ``tick``: the ideal sensor's, or the scan's through the tracker
        (taken once per tick: a re-sent tick repeats it, the tracker steps once)."""
        if self._scan is None:
            return self.world.sense()
        if self._scanned is None or self._scanned[0] != tick:
            self._scanned = (tick, self._scan.sense(self.world))
        return self._scanned[1]

    def ground_truth(self) -> GroundTruth:
        """The world's truth now (also after the mission, for the final pose)."""
        world = self.world
        pose = world.pose
        return GroundTruth(
            stamp=Time.from_seconds(world.time_s),
            tick=self.tick,
            robot=RobotState(x=pose.x, y=pose.y, theta=pose.theta, v=pose.v, w=pose.w),
            moving=[_moving_msg(o) for o in world.obstacle_states()],
            collided=world.collided,
            appeared=[(int(r), int(c)) for r, c in world.appeared_cells],
        )

    # --- the local planner's answers ---------------------------------------------------

    def record_status(self, status: NavigationStatus) -> None:
        """Take the replans count and the compute/sample figures of a navigation status
        (each tick counted once)."""
        if status.tick >= self._last_status_tick and status.status != "ready":
            self._last_status_tick = status.tick
            self.replans = status.replans
        if status.compute_ms is not None and status.tick not in self._counted_ticks:
            self._counted_ticks.add(status.tick)
            self._compute_ms += status.compute_ms
            self._samples += status.samples or 0

    def apply(self, command: VelocityCommand | None, status: NavigationStatus | None) -> bool:
        """Lockstep: end or step the current tick with the local planner's answer to it.

        ``command`` / ``status`` for another tick count as absent.  A final
        status ends the mission without a step; otherwise the world steps with
        the command (or, with none, without a new one: the base's timeout
        brakes the robot, and the tick counts as missed).  True once the
        mission is over.
        """
        if self.take_answer(command, status):
            return True
        self.world.advance()
        return self.after_step()

    def take_answer(self, command: VelocityCommand | None, status: NavigationStatus | None) -> bool:
        """Lockstep's first half (a fleet takes every robot's before stepping them all):
        a final status ends the mission (True: no step for this robot); else the command
        of this tick is given to the base, or the tick counts as missed."""
        if self.done:
            return True
        if status is not None and status.tick == self.tick:
            self.record_status(status)
            if self._final(status):
                return True
        if command is not None and command.tick == self.tick:
            self.world.receive(command.v_mps, command.w_rps, self.world.time_s)
            self._applied_command_tick = command.tick
        else:
            self.missed_ticks += 1
        return False

    def apply_latest(
        self, command: VelocityCommand | None, status: NavigationStatus | None
    ) -> bool:
        """Realtime: step the current tick with the newest command received so far.

        The command keeps the simulated time of the tick it answers, so the
        base ignores it once it is older than its timeout; a command already
        applied is not applied again (the last one holds until it times out).
        A final status ends the mission.  True once the mission is over.
        """
        if self.take_latest(command, status):
            return True
        self.world.advance()
        return self.after_step()

    def take_latest(self, command: VelocityCommand | None, status: NavigationStatus | None) -> bool:
        """Realtime's first half (a fleet takes every robot's before stepping them all): a
        final status ends the mission (True: no step); else the newest command, if not
        applied yet, is given to the base with its tick's time (the last one holds until
        it times out), or the tick counts as missed."""
        if self.done:
            return True
        if status is not None:
            self.record_status(status)
            if status.tick <= self.tick and self._final(status):
                return True
        fresh = (
            command is not None
            and command.tick <= self.tick
            and (self._applied_command_tick is None or command.tick > self._applied_command_tick)
        )
        if fresh:
            assert command is not None
            self.world.receive(command.v_mps, command.w_rps, self.tick_time_s(command.tick))
            self._applied_command_tick = command.tick
            self.late_commands += command.tick < self.tick
        else:
            self.missed_ticks += 1
        return False

    def end_before_start(self, status: NavigationStatus) -> bool:
        """End the mission on a final status answering the probe (the current tick, not
        stepped yet): what a local planner whose first plan failed sends instead of
        ``ready``.  True when it ended (False: not final, or not for this tick)."""
        if self.done:
            return True
        if status.tick != self.tick or status.status not in FINAL_STATUSES:
            return False
        self.record_status(status)
        return self._final(status)

    def end_on(self, status: NavigationStatus) -> bool:
        """End the mission on a final status of any tick (a goal canceled between ticks)."""
        if self.done:
            return True
        self.record_status(status)
        return self._final(status)

    def _final(self, status: NavigationStatus) -> bool:
        if status.status not in FINAL_STATUSES:
            return False
        self.done = True
        self.reason_code = status.reason_code or status.status
        if status.status == "reached":
            self.reached, self.reason = True, "goal reached"
        else:
            self.reason = status.reason or status.status
        return True

    def stood(self) -> None:
        """The world stepped while this robot had no mission (a fleet's robot between
        goals): its tick stands, so its local planner sees its ticks follow on."""
        self.world_steps += 1

    def after_step(self) -> bool:
        """Count the step the world just took; True once the mission is over (collision,
        time limit)."""
        self.steps += 1
        self.world_steps += 1
        self.tick += 1
        if self.world.collided:
            self.done, self.reason, self.reason_code = True, "collision", "collision"
        return self._check_time_limit()

    # --- the outcome -----------------------------------------------------------------

    @property
    def trajectory(self) -> list[list[float]]:
        """``[t, x, y, theta, v, w]`` at each tick, then the final pose (``navigate``'s trace)."""
        pose = self.world.pose
        last = [self.world.time_s, pose.x, pose.y, pose.theta, pose.v, pose.w]
        trajectory = [list(p) for p in self._trajectory]
        if self.done and (not trajectory or trajectory[-1] != last):
            trajectory.append(last)
        return trajectory

    @property
    def decisions(self) -> int:
        """Navigator steps the figures are divided by (``navigate``'s count)."""
        return max(1, self.steps + (1 if self.reached else 0))

    def outcome(self) -> MissionOutcome:
        """The mission's outcome with ``antnav navigate --json``'s values."""
        world = self.world
        clearance = world.min_clearance_m
        return MissionOutcome(
            stamp=Time.from_seconds(world.time_s),
            reached=self.reached,
            collisions=1 if world.collided else 0,
            min_clearance_m=clearance if math.isfinite(clearance) else None,
            trajectory_length_m=world.path_length_m,
            time_to_goal_s=world.time_s - self._mission_began_s if self.reached else None,
            steps=self.steps,
            replans=self.replans,
            compute_ms_per_step=self._compute_ms / self.decisions,
            samples_per_step=self._samples / self.decisions,
            reason=self.reason or "running",
            scenario=self.scenario.name[-256:],
            planner=self.planner,
            seed=self.scenario.seed if self.seed is None else self.seed,
            goal_id=self.goal_id,
            reason_code=self.reason_code,
        )


__all__ = ["FINAL_STATUSES", "Answer", "SimulatorCore", "TickMessages"]
