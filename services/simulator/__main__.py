"""`python -m services.simulator --scenario FILE|NAME`: the world as its own process.

Owns the clock (protocol step 3 and the tick loop).  Start-up: load the
scenario (``--phase-seed K`` draws the moving obstacles' phases with
``sim.scenario.randomized_phases``), subscribe to ``{ns}/{robot}/cmd_vel`` and
``{ns}/{robot}/nav_status`` and to the local planner's liveliness, declare the
``simulator`` token, wait for the ``local_planner`` token.

A mission:

1. *probe*: publish tick 0 of the scenario's world (sensed, ground truth,
   clock, odometry); the local planner asks for its first plan and answers
   with ``NavigationStatus(status="ready", initial_heading_rad=...)`` — or,
   when its first plan failed for good, with a final status (``stuck``, the
   reason): the mission then ends at once and its outcome is published
   (``reached`` false, that reason, no step);
2. rebuild the world with that heading (None: the scenario's) and publish
   tick 0 again — the first tick the local planner answers;
3. ``--lockstep`` (default): for each tick wait for the local planner's
   ``VelocityCommand`` and ``NavigationStatus`` of that tick (or a final
   status), up to ``--deadline-s`` (``--first-deadline-s`` for tick 0 and the
   probe); on the deadline step with no new command (the base's timeout
   brakes the robot) and count a missed tick.  When the local planner's token
   goes (it crashed, or froze for a lease), the simulator steps on without
   commands, at once, until the robot is at rest — what a real base does: the
   last command holds for the command timeout (0.5 s), then the robot brakes
   — and then the clock stands still (no deadline runs) until the local
   planner is back.  When it comes back, and on a ``ready`` status in the
   middle of a mission (a restarted local planner took the tick for its
   probe), the simulator publishes the current tick again.
   ``--realtime``: tick every control period of wall time (divided by
   ``--speed``) with the newest command (stamped with the tick it answers, so
   the base's timeout applies, whether the local planner is there or not).  A
   simulator that fell more than a period behind (it was frozen, or starved of
   CPU) starts its schedule again from now instead of racing through the
   missed ticks;
4. at the end (goal reached, stuck, collision, time limit) publish the final
   ``GroundTruth`` and the ``MissionOutcome`` on ``{ns}/{robot}/outcome``
   (:class:`services.simulator.core.SimulatorCore`: the values of ``antnav
   navigate --json``).  ``--missions N`` runs the scenario N times back to back
   (each a new mission from tick 0).  With ``--until-done`` exit 0 after the
   last; otherwise stay up idle.

``ServiceStatus`` on ``{ns}/status/simulator`` twice a second carries the bus
counters plus ``tick``, ``missed_ticks``, ``missions``, ``resent_ticks``,
``ticks_without_planner`` (lockstep: stepped while the local planner was gone)
and ``late_restarts`` (realtime: schedules started again after a stall).

A restarted simulator starts the scenario again from its start (nothing of the
world survives a crash); the local planner, which forgot the old mission when
the token went, plans the new one from the start pose.

Exit status: 0 after the mission with ``--until-done`` or after SIGINT/SIGTERM,
1 if the bus cannot be joined, 2 for bad arguments or an unusable scenario.
"""

from __future__ import annotations

import argparse
import logging
import math
import secrets
import sys
import threading
import time
from collections.abc import Callable, Sequence

import zenoh

from common.arguments import positive_float, positive_int
from common.bus import (
    IMPLAUSIBLE,
    BusCounters,
    BusOptions,
    Publisher,
    TokenHolders,
    TypedSubscriber,
    UnusableMessageError,
    add_bus_arguments,
    declare_alive,
    describe,
    install_signal_handlers,
    open_session,
    options_from_args,
)
from common.messages import (
    ClockTick,
    GroundTruth,
    MissionOutcome,
    NavigationGoal,
    NavigationStatus,
    Odometry,
    SensedObstaclesMsg,
    ServiceStatus,
    Time,
    VelocityCommand,
)
from common.service_main import service_main
from common.topics import Topics
from services.simulator.core import FINAL_STATUSES, SimulatorCore, TickMessages

SERVICE = "simulator"
LOCAL_PLANNER = "local_planner"
STATUS_PERIOD_S = 0.5
DEFAULT_DEADLINE_S = 2.0
DEFAULT_FIRST_DEADLINE_S = 60.0
"""Tick 0 (and the probe before it) holds the first plan and the first step."""
STATUS_GRACE_S = 0.25
"""Once the command of a tick is in, how long to wait for its status (normally right behind)."""
FLUSH_S = 0.2
"""Pause before closing the session after the outcome, so it leaves the process."""
WAITING_LOG_PERIOD_S = 5.0
IDLE_REPEAT_S = 0.5
"""While there is no goal, the current tick is published again this often (the world
is paused: in both clock modes no tick passes without a goal)."""

log = logging.getLogger("antnav.simulator")


def build_parser() -> argparse.ArgumentParser:
    from common.arguments import non_negative_int

    parser = argparse.ArgumentParser(
        prog="python -m services.simulator",
        description="Simulate the scenario's world and robot; publish the clock, odometry, "
        "sensed obstacles and ground truth; step on the local planner's commands.",
        allow_abbrev=False,
    )
    parser.add_argument(
        "--scenario",
        required=True,
        help="scenario TOML file, or the name of a shipped one (e.g. paper-20x20-dynamic)",
    )
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument(
        "--lockstep", action="store_true", help="advance on each tick's command (default)"
    )
    mode.add_argument("--realtime", action="store_true", help="advance with the wall clock")
    parser.add_argument(
        "--speed",
        type=positive_float,
        default=1.0,
        help="realtime: simulated seconds per wall second (default %(default)s)",
    )
    parser.add_argument(
        "--deadline-s",
        type=positive_float,
        default=DEFAULT_DEADLINE_S,
        help="lockstep: wall time a tick waits for its command (default %(default)s)",
    )
    parser.add_argument(
        "--first-deadline-s",
        type=positive_float,
        default=DEFAULT_FIRST_DEADLINE_S,
        help="lockstep: the same for the probe and tick 0 (default %(default)s)",
    )
    parser.add_argument(
        "--until-done", action="store_true", help="exit 0 once the mission outcome is published"
    )
    parser.add_argument(
        "--missions",
        type=positive_int,
        default=1,
        metavar="N",
        help="run the scenario N times back to back, each a new mission from tick 0 with the "
        "scenario's goal (default %(default)s); with --no-scenario-goal: the number of goals "
        "--until-done waits for",
    )
    parser.add_argument(
        "--no-scenario-goal",
        action="store_true",
        help="do not send the scenario's goal: the world waits (its clock stopped) for goals "
        "on {ns}/{robot}/goal (antnav goal)",
    )
    parser.add_argument(
        "--phase-seed",
        type=non_negative_int,
        metavar="K",
        help="start the moving obstacles at random phases (sim.scenario.randomized_phases)",
    )
    add_bus_arguments(parser)
    return parser


# --- what the local planner sends --------------------------------------------------------


class Mailbox:
    """The local planner's commands, statuses and liveliness, for the main thread."""

    def __init__(self) -> None:
        self.changed = threading.Condition()
        self.active_goal: NavigationGoal | None = None
        """The goal of the mission running (statuses about other goals are not ours)."""
        self.pending_goal: NavigationGoal | None = None
        """A goal received that is not the active one: it ends the mission (preempts)."""
        self._early_ready: NavigationStatus | None = None
        """A ``ready`` for the pending goal that came before it became active."""
        self._ended_goals: list[str] = []
        self.commands: dict[int, VelocityCommand] = {}
        self.statuses: dict[int, NavigationStatus] = {}
        """The latest non-``ready`` status of each tick."""
        self.latest_command: VelocityCommand | None = None
        self.latest_status: NavigationStatus | None = None
        self.final_status: NavigationStatus | None = None
        self.ready: NavigationStatus | None = None
        self.ready_count = 0
        self.planner_alive = False
        self.planner_arrivals = 0
        """How many times the local planner's token appeared."""
        self.unrecorded: list[NavigationStatus] = []
        self.acknowledged: set[int] = set()
        """Ticks some status (idle, about any goal) answered since the mission began: the
        local planner has their odometry."""
        self.current_tick = 0
        """The tick published last: nothing can answer a later one."""

    def _require_published(self, tick: int, what: str) -> None:
        if tick > self.current_tick:
            raise UnusableMessageError(
                IMPLAUSIBLE, f"{what} for tick {tick}, but the clock is at {self.current_tick}"
            )

    def activate(self, goal: NavigationGoal) -> None:
        """The mission of ``goal`` begins: forget what answered the previous one."""
        with self.changed:
            self.active_goal = goal
            if self.pending_goal is not None and self.pending_goal.goal_id == goal.goal_id:
                self.pending_goal = None
            self.commands.clear()
            self.statuses.clear()
            self.latest_command = self.latest_status = self.final_status = self.ready = None
            self.unrecorded.clear()
            self.acknowledged.clear()
            early, self._early_ready = self._early_ready, None
            if early is not None and early.goal_id == goal.goal_id:
                self.ready = early
                self.ready_count += 1

    def end_active(self) -> None:
        with self.changed:
            if self.active_goal is not None:
                self._ended_goals.append(self.active_goal.goal_id)
                del self._ended_goals[:-64]
            self.active_goal = None

    def on_goal(self, msg: NavigationGoal) -> None:
        """A goal from the user (or antnav up): the next mission, preempting the current."""
        with self.changed:
            active = self.active_goal
            if (active is not None and msg.goal_id == active.goal_id) or (
                msg.goal_id in self._ended_goals
            ):
                return  # a repeat
            self.pending_goal = msg
            self.changed.notify_all()

    def _ours(self, msg: NavigationStatus) -> bool:
        active = self.active_goal
        if active is not None and msg.goal_id == active.goal_id:
            return True
        pending = self.pending_goal
        if pending is not None and msg.goal_id == pending.goal_id and msg.status == "ready":
            self._early_ready = msg
        return False

    def on_command(self, msg: VelocityCommand) -> None:
        self._require_published(msg.tick, "a command")
        with self.changed:
            self.commands[msg.tick] = msg
            if self.latest_command is None or msg.tick >= self.latest_command.tick:
                self.latest_command = msg
            self.changed.notify_all()

    def on_status(self, msg: NavigationStatus) -> None:
        self._require_published(msg.tick, "a navigation status")
        with self.changed:
            if len(self.acknowledged) < 4096:
                self.acknowledged.add(msg.tick)
            if not self._ours(msg):  # idle, or about another goal
                self.changed.notify_all()
                return
            if msg.status == "ready":
                self.ready = msg
                self.ready_count += 1
            else:
                self.statuses[msg.tick] = msg
                self.unrecorded.append(msg)
                if msg.status in FINAL_STATUSES and self.final_status is None:
                    self.final_status = msg
                if self.latest_status is None or msg.tick >= self.latest_status.tick:
                    self.latest_status = msg
            self.changed.notify_all()

    def on_holders(self, holders: frozenset[str]) -> None:
        """The sessions holding the local planner's token changed (one arrived or left)."""
        with self.changed:
            alive = bool(holders)
            if alive and not self.planner_alive:
                self.planner_arrivals += 1
            self.planner_alive = alive
            self.changed.notify_all()

    def take_unrecorded(self) -> list[NavigationStatus]:
        with self.changed:
            taken, self.unrecorded = self.unrecorded, []
            return taken

    def forget_below(self, tick: int) -> None:
        """Drop what answers ticks before ``tick`` (keeps the dictionaries small)."""
        with self.changed:
            for store in (self.commands, self.statuses):
                for old in [t for t in store if t < tick]:
                    del store[old]


# --- the service -------------------------------------------------------------------------


class SimulatorService:
    """Missions on the bus around :class:`SimulatorCore` (runs on the calling thread)."""

    def __init__(
        self,
        session: zenoh.Session,
        topics: Topics,
        scenario: object,
        args: argparse.Namespace,
        shutdown: threading.Event,
        counters: BusCounters,
    ) -> None:
        self.session = session
        self.topics = topics
        self.scenario = scenario
        self.mode = "realtime" if args.realtime else "lockstep"
        self.speed: float = args.speed
        self.deadline_s: float = args.deadline_s
        self.first_deadline_s: float = args.first_deadline_s
        self.shutdown = shutdown
        self.counters = counters
        self.mailbox = Mailbox()
        self.core: SimulatorCore | None = None
        self.stats = {
            "missions": 0,
            "resent_ticks": 0,
            "ticks_without_planner": 0,
            "late_restarts": 0,
        }
        self.answer_ms: list[float] = []
        """Lockstep: wall time from publishing each tick to having its answer."""
        self.sensed_pub = Publisher(session, topics.sensed, SensedObstaclesMsg, counters=counters)
        self.truth_pub = Publisher(session, topics.ground_truth, GroundTruth, counters=counters)
        self.clock_pub = Publisher(session, topics.clock, ClockTick, counters=counters)
        self.odom_pub = Publisher(session, topics.odom, Odometry, counters=counters)
        self.outcome_pub = Publisher(session, topics.outcome, MissionOutcome, counters=counters)
        self.goal_pub = Publisher(session, topics.goal, NavigationGoal, counters=counters)
        self._goal_ids = f"{secrets.token_hex(3)}"
        """Makes this process's scenario goal ids its own (a restarted simulator's differ)."""
        # Commands and statuses only from the session holding the local planner's token.
        self.planners = TokenHolders(session, topics, LOCAL_PLANNER, self.mailbox.on_holders)
        self._subscribers = [
            TypedSubscriber(
                session,
                topics.cmd_vel,
                VelocityCommand,
                self.mailbox.on_command,
                counters=counters,
                senders=self.planners,
            ),
            TypedSubscriber(
                session,
                topics.nav_status,
                NavigationStatus,
                self.mailbox.on_status,
                counters=counters,
                senders=self.planners,
            ),
            # Goals from anyone (antnav goal, antnav up): the local planner takes them too.
            TypedSubscriber(
                session, topics.goal, NavigationGoal, self.mailbox.on_goal, counters=counters
            ),
        ]

    def status_counters(self) -> dict[str, int]:
        core = self.core
        extra = {"tick": core.tick, "missed_ticks": core.missed_ticks} if core else {}
        return {**self.counters.as_status_counters(), **self.stats, **extra}

    def publish_tick(self, msgs: TickMessages) -> None:
        """Sensed, ground truth, clock, odometry: the protocol's order."""
        with self.mailbox.changed:
            self.mailbox.current_tick = msgs.odometry.tick
        self.sensed_pub.publish(msgs.sensed)
        self.truth_pub.publish(msgs.ground_truth)
        self.clock_pub.publish(msgs.clock)
        self.odom_pub.publish(msgs.odometry)

    def wait_for_planner(self) -> bool:
        """Until the local planner's token exists; False on shutdown."""
        last_log = time.monotonic()
        mailbox = self.mailbox
        while not self.shutdown.is_set():
            with mailbox.changed:
                if mailbox.changed.wait_for(lambda: mailbox.planner_alive, timeout=0.1):
                    return True
            if time.monotonic() - last_log >= WAITING_LOG_PERIOD_S:
                log.info("waiting for the local planner (%s)", self.topics.alive(LOCAL_PLANNER))
                last_log = time.monotonic()
        return False

    def scenario_goal(self, number: int) -> NavigationGoal:
        """The scenario's goal as the ``number``-th mission's NavigationGoal."""
        from sim.scenario import Scenario, scenario_grid

        scenario = self.scenario
        assert isinstance(scenario, Scenario)
        x_m, y_m = scenario_grid(scenario).cell_center_xy(tuple(scenario.goal.cell))
        return NavigationGoal(
            stamp=Time.now(),
            goal_id=f"{scenario.name[:100]}#{number}-{self._goal_ids}",
            x=x_m,
            y=y_m,
        )

    def run_mission(self, goal: NavigationGoal | None = None) -> MissionOutcome | None:
        """One mission of the scenario from its start (a new world), to ``goal`` (default:
        the scenario's), from the probe to the outcome (None if shut down first)."""
        if not self.wait_for_planner():
            return None
        self.stats["missions"] += 1
        goal = goal or self.scenario_goal(self.stats["missions"])
        core = self.core = SimulatorCore(self.scenario, self.mode)  # type: ignore[arg-type]
        core.begin_mission(goal.goal_id)
        return self._drive(core, goal, announce=True)

    def serve_goal(self) -> MissionOutcome | None:
        """Wait (the world paused) for a goal from outside, then drive to it from where the
        robot is: one mission (None if shut down first)."""
        if not self.wait_for_planner():
            return None
        core = self.core
        if core is None:
            core = self.core = SimulatorCore(self.scenario, self.mode)  # type: ignore[arg-type]
        goal = self._idle_until_goal(core)
        if goal is None:
            return None
        self.stats["missions"] += 1
        core.begin_mission(goal.goal_id)
        return self._drive(core, goal, announce=False)

    def _idle_until_goal(self, core: SimulatorCore) -> NavigationGoal | None:
        """Publish the current tick now and every :data:`IDLE_REPEAT_S` (the local planner
        learns where the robot is) until a goal comes; None on shutdown."""
        mailbox = self.mailbox
        log.info("waiting for a goal on %s (tick %d)", self.topics.goal, core.tick)
        published = -math.inf
        while not self.shutdown.is_set():
            with mailbox.changed:
                if mailbox.pending_goal is not None:
                    return mailbox.pending_goal
            if time.perf_counter() - published >= IDLE_REPEAT_S:
                self.publish_tick(core.current_messages())
                published = time.perf_counter()
            with mailbox.changed:
                mailbox.changed.wait_for(lambda: mailbox.pending_goal is not None, timeout=0.1)
        return None

    def _drive(
        self, core: SimulatorCore, goal: NavigationGoal, *, announce: bool
    ) -> MissionOutcome | None:
        """The mission to ``goal``: the probe handshake (announcing the goal first with
        ``announce``), then the tick loop, then the outcome."""
        seen = self.mailbox.ready_count
        self.mailbox.activate(goal)
        self.answer_ms.clear()
        began = time.perf_counter()
        probe = core.tick_messages()
        if probe is None:  # a zero time limit, or a collided world: nothing to do
            return self._finish(core)
        ready = self._handshake(probe, goal, seen, announce=announce)
        if self.shutdown.is_set():
            return None
        if ready is None and self._preempted(core):
            return self._finish(core)
        if ready is not None and ready.status in FINAL_STATUSES:
            core.end_before_start(ready)
            outcome = self._finish(core)
            log.warning("mission ended before its first step: %s", outcome.reason)
            return outcome
        if ready is not None:
            heading = ready.initial_heading_rad if announce and core.can_set_heading else None
            if heading is not None:
                core.set_initial_heading(heading)
            log.info(
                "local planner ready for goal %s after %.2f s; start heading %s",
                goal.goal_id,
                time.perf_counter() - began,
                "the robot's" if heading is None else f"{math.degrees(heading):.1f}°",
            )
        else:
            log.warning("no ready status within %g s: starting anyway", self.first_deadline_s)
        ticking = time.perf_counter()
        if self.mode == "lockstep":
            self._lockstep(core)
        else:
            self._realtime(core)
        if self.shutdown.is_set() and not core.done:
            return None
        outcome = self._finish(core)
        wall_s = time.perf_counter() - ticking
        log.info(
            "%s after %d steps (%.1f s simulated, %.2f s wall, %.2f ms/tick, %d missed)",
            outcome.reason, core.steps, core.time_s, wall_s,
            1000.0 * wall_s / max(1, core.steps), core.missed_ticks,
        )  # fmt: skip
        if self.answer_ms:
            ordered = sorted(self.answer_ms)
            log.info(
                "tick → answer latency: mean %.2f ms, median %.2f ms, 95%% %.2f ms, max %.2f ms",
                sum(ordered) / len(ordered), ordered[len(ordered) // 2],
                ordered[min(len(ordered) - 1, int(0.95 * len(ordered)))], ordered[-1],
            )  # fmt: skip
        return outcome

    def _finish(self, core: SimulatorCore) -> MissionOutcome:
        for status in self.mailbox.take_unrecorded():
            core.record_status(status)
        self.truth_pub.publish(core.ground_truth())
        outcome = core.outcome()
        self.outcome_pub.publish(outcome)
        self.mailbox.end_active()
        return outcome

    def _wait(
        self, predicate: Callable[[], bool], deadline_s: float, *, while_alive: bool = True
    ) -> bool:
        """Wait until ``predicate`` or ``deadline_s`` of wall time *while the local planner
        is alive* (any wall time, with ``while_alive=False``) has passed (or shutdown);
        True when the predicate holds."""
        mailbox = self.mailbox
        remaining = deadline_s
        while not self.shutdown.is_set():
            step = min(0.1, max(remaining, 0.0))
            began = time.perf_counter()
            with mailbox.changed:
                if mailbox.changed.wait_for(predicate, timeout=step):
                    return True
                alive = mailbox.planner_alive
            if alive or not while_alive:
                remaining -= time.perf_counter() - began
            if remaining <= 0:
                return bool(predicate())
        return False

    def _handshake(
        self, probe: TickMessages, goal: NavigationGoal, seen: int, *, announce: bool
    ) -> NavigationStatus | None:
        """Until the local planner is ``ready`` for ``goal`` (its first plan), or sends a
        final status about it for the probe tick (the first plan failed: the mission
        ends); None when neither came within ``--first-deadline-s``.

        A ``ready`` already in (the local planner started the goal from the odometry it
        had) needs no probe.  Otherwise the probe tick is published; with ``announce``
        the goal follows once a status shows the local planner has that odometry (so it
        plans from this world, not from a stale pose).  A local planner that arrives
        meanwhile (restarted) gets the probe and the goal again.
        """
        mailbox = self.mailbox
        tick = probe.odometry.tick

        def final() -> NavigationStatus | None:
            status = mailbox.statuses.get(tick)
            return status if status is not None and status.status in FINAL_STATUSES else None

        def ready_or_final() -> bool:
            return mailbox.ready_count > seen or final() is not None

        arrivals = mailbox.planner_arrivals
        while not self.shutdown.is_set():
            with mailbox.changed:
                if ready_or_final():
                    return mailbox.ready if mailbox.ready_count > seen else final()
            self.publish_tick(probe)
            if announce:
                self._wait(lambda: tick in mailbox.acknowledged, self.first_deadline_s)
                if mailbox.pending_goal is not None:
                    return None  # someone else's goal came first: it replaces ours
                self.goal_pub.publish(goal)
            elif arrivals != mailbox.planner_arrivals:
                self.goal_pub.publish(goal)  # a restarted local planner lost it
            self._wait(
                lambda seen_arrivals=arrivals: (
                    ready_or_final() or mailbox.planner_arrivals != seen_arrivals
                ),
                self.first_deadline_s,
            )
            if mailbox.planner_arrivals != arrivals and not ready_or_final():
                arrivals = mailbox.planner_arrivals
                continue
            with mailbox.changed:
                if mailbox.ready_count > seen:
                    return mailbox.ready
                return final()
        return None

    def _lockstep(self, core: SimulatorCore) -> None:
        mailbox = self.mailbox
        seen = {"ready": mailbox.ready_count, "arrivals": mailbox.planner_arrivals}

        def planner_restarted() -> bool:
            return (
                mailbox.ready_count > seen["ready"] or mailbox.planner_arrivals > seen["arrivals"]
            )

        def gone_while_moving() -> bool:
            return not mailbox.planner_alive and not core.at_rest

        absent = False  # the local planner's absence is logged once per absence
        while not self.shutdown.is_set():
            if self._preempted(core):
                return
            msgs = core.tick_messages()
            if msgs is None:
                return
            tick = core.tick
            published = time.perf_counter()
            self.publish_tick(msgs)
            deadline_s = self.first_deadline_s if tick == 0 else self.deadline_s

            def answered(k: int = tick) -> bool:
                status = mailbox.statuses.get(k)
                if status is not None and status.status in FINAL_STATUSES:
                    return True
                if mailbox.final_status is not None:  # ended at another tick (canceled)
                    return True
                return k in mailbox.commands and status is not None

            def answered_or_ready(k: int = tick) -> bool:
                return (
                    answered(k) or k in mailbox.commands or planner_restarted()
                    or gone_while_moving() or mailbox.pending_goal is not None
                )  # fmt: skip

            while True:
                self._wait(answered_or_ready, deadline_s)
                if answered() or self.shutdown.is_set():
                    break
                if planner_restarted():  # a restarted local planner needs this tick again
                    arrived = mailbox.planner_arrivals > seen["arrivals"]
                    seen.update(ready=mailbox.ready_count, arrivals=mailbox.planner_arrivals)
                    self.stats["resent_ticks"] += 1
                    absent = False
                    log.info("local planner back: tick %d sent again", tick)
                    self.publish_tick(msgs)
                    if arrived:
                        self._announce_again()
                    continue
                if mailbox.pending_goal is not None:
                    break
                if tick in mailbox.commands:  # the command is in; its status is due
                    # on the wall clock: a planner killed between the two never sends it
                    self._wait(answered, STATUS_GRACE_S, while_alive=False)
                break
            if answered():
                self.answer_ms.append(1000.0 * (time.perf_counter() - published))
            for status in mailbox.take_unrecorded():
                core.record_status(status)
            with mailbox.changed:
                command = mailbox.commands.get(tick)
                status = mailbox.statuses.get(tick)
                planner_alive = mailbox.planner_alive
                final = mailbox.final_status
            if final is not None and (status is None or status.status not in FINAL_STATUSES):
                core.end_on(final)
                return
            if not planner_alive and command is None:
                self.stats["ticks_without_planner"] += 1
                if not absent:
                    absent = True
                    log.warning(
                        "tick %d: local planner gone; stepping without commands until the "
                        "robot is at rest, then waiting for it", tick,
                    )  # fmt: skip
            elif command is None and (status is None or status.status not in FINAL_STATUSES):
                log.warning("tick %d: no command within the deadline", tick)
            if core.apply(command, status):
                return
            mailbox.forget_below(core.tick)

    def _realtime(self, core: SimulatorCore) -> None:
        period_s = core.control_period_s / self.speed
        next_tick_at = time.perf_counter()
        arrivals = self.mailbox.planner_arrivals
        while not self.shutdown.is_set():
            if self._preempted(core):
                return
            if self.mailbox.planner_arrivals != arrivals:
                arrivals = self.mailbox.planner_arrivals
                self._announce_again()
            msgs = core.tick_messages()
            if msgs is None:
                return
            self.publish_tick(msgs)
            next_tick_at += period_s
            delay = next_tick_at - time.perf_counter()
            if delay < -period_s:  # frozen or starved: no burst of ticks to catch up
                self.stats["late_restarts"] += 1
                log.warning(
                    "tick %d: %.2f s behind the wall clock; the schedule starts again now",
                    core.tick, -delay,
                )  # fmt: skip
                next_tick_at, delay = time.perf_counter(), 0.0
            if delay > 0 and self.shutdown.wait(delay):
                return
            for status in self.mailbox.take_unrecorded():
                core.record_status(status)
            with self.mailbox.changed:
                command = self.mailbox.latest_command
                status = self.mailbox.final_status or self.mailbox.latest_status
            if core.apply_latest(command, status):
                return
            self.mailbox.forget_below(core.tick)

    def _preempted(self, core: SimulatorCore) -> bool:
        """Whether a new goal came: it ends this mission (the next one drives to it)."""
        pending = self.mailbox.pending_goal
        if pending is None:
            return False
        core.end(f"preempted by goal {pending.goal_id}", "preempted")
        return True

    def _announce_again(self) -> None:
        """Send the active goal again: a local planner that restarted does not know it."""
        goal = self.mailbox.active_goal
        if goal is not None:
            log.info("goal %s sent again to the restarted local planner", goal.goal_id)
            self.goal_pub.publish(goal)

    def close(self) -> None:
        self.planners.undeclare()
        for subscriber in self._subscribers:
            subscriber.undeclare()
        for publisher in (
            self.sensed_pub, self.truth_pub, self.clock_pub, self.odom_pub, self.outcome_pub,
            self.goal_pub,
        ):  # fmt: skip
            publisher.undeclare()


def run(args: argparse.Namespace, options: BusOptions, scenario: object) -> int:
    """Run the mission (and idle, without ``--until-done``) until done or signalled."""
    topics = options.topics
    shutdown = install_signal_handlers()
    with open_session(options) as session:
        counters = BusCounters()
        status_pub = Publisher(session, topics.status(SERVICE), ServiceStatus, counters=counters)
        service = SimulatorService(session, topics, scenario, args, shutdown, counters)
        state = ["starting"]

        def publish_status() -> None:
            status_pub.publish(
                ServiceStatus(
                    stamp=Time.now(),
                    service=SERVICE,
                    state=state[0],  # type: ignore[arg-type]
                    counters=service.status_counters(),
                )
            )

        stop_status = threading.Event()

        def status_loop() -> None:
            while not stop_status.wait(STATUS_PERIOD_S):
                try:
                    publish_status()
                except Exception:
                    log.exception("could not publish the service status")

        reporter = threading.Thread(target=status_loop, name="status", daemon=True)
        reporter.start()
        try:
            with declare_alive(session, topics, SERVICE):
                state[0] = "ready"
                publish_status()
                log.info(
                    "%s, %s (%s)", getattr(scenario, "name", "?"), service.mode, describe(options)
                )
                outcome = serve_missions(service, args)
                if args.until_done and outcome is not None:
                    time.sleep(FLUSH_S)
        finally:
            # The last word, with the final counters, after the periodic reporter has
            # stopped (so no "ready" follows it) and before the session closes.
            stop_status.set()
            reporter.join(timeout=2.0)
            state[0] = "stopping"
            try:
                publish_status()
            except Exception:
                log.exception("could not publish the final service status")
            service.close()
            status_pub.undeclare()
    return 0


def serve_missions(service: SimulatorService, args: argparse.Namespace) -> MissionOutcome | None:
    """The scenario's missions (``--missions``, each from its start with its goal, unless
    ``--no-scenario-goal``), then goals from outside in the same world, until
    ``--until-done`` is satisfied or shutdown; the last outcome."""
    scenario_runs = outcomes = 0
    outcome: MissionOutcome | None = None
    while not service.shutdown.is_set():
        if args.until_done and (
            outcomes >= args.missions if args.no_scenario_goal else scenario_runs >= args.missions
        ):
            break
        if (
            service.mailbox.pending_goal is None
            and not args.no_scenario_goal
            and scenario_runs < args.missions
        ):
            scenario_runs += 1
            outcome = service.run_mission()
        else:
            outcome = service.serve_goal()
        if outcome is None:
            break
        outcomes += 1
        log.info(
            "outcome %d (goal %s): reached %s, %s, %d steps, %.2f m",
            outcomes, outcome.goal_id, outcome.reached, outcome.reason, outcome.steps,
            outcome.trajectory_length_m,
        )  # fmt: skip
    return outcome


def main(argv: Sequence[str] | None = None) -> int:
    from sim.scenario import ScenarioError

    return service_main(
        SERVICE, argv, build_parser(), _setup, lambda args, prepared: run(args, *prepared),
        input_errors=(ScenarioError,),
    )  # fmt: skip


def _setup(args: argparse.Namespace) -> tuple[BusOptions, object]:
    """Bus options and the scenario, every problem found now, as one line."""
    from sim.scenario import build_world, randomized_phases
    from sim.shipped import load_named_scenario

    options = options_from_args(args)
    scenario = load_named_scenario(args.scenario)
    if args.phase_seed is not None:
        scenario = randomized_phases(scenario, args.phase_seed)
    build_world(scenario)
    return options, scenario


if __name__ == "__main__":
    sys.exit(main())
