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
        help="run the scenario N times back to back, each a new mission from tick 0 "
        "(default %(default)s; for soak runs)",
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
        self.current_tick = 0
        """The tick published last: nothing can answer a later one."""

    def _require_published(self, tick: int, what: str) -> None:
        if tick > self.current_tick:
            raise UnusableMessageError(
                IMPLAUSIBLE, f"{what} for tick {tick}, but the clock is at {self.current_tick}"
            )

    def clear(self) -> None:
        with self.changed:
            self.commands.clear()
            self.statuses.clear()
            self.latest_command = self.latest_status = self.final_status = self.ready = None
            self.unrecorded.clear()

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

    def run_mission(self) -> MissionOutcome | None:
        """One mission from the probe to the outcome (None if shut down first)."""
        from sim.scenario import Scenario

        assert isinstance(self.scenario, Scenario)
        if not self.wait_for_planner():
            return None
        self.mailbox.clear()
        self.answer_ms.clear()
        core = self.core = SimulatorCore(self.scenario, self.mode)  # type: ignore[arg-type]
        self.stats["missions"] += 1
        began = time.perf_counter()
        probe = core.tick_messages()
        if probe is None:  # a zero time limit: nothing to do
            return self._finish(core)
        ready = self._handshake(probe)
        if self.shutdown.is_set():
            return None
        if ready is not None and ready.status in FINAL_STATUSES:
            core.end_before_start(ready)
            outcome = self._finish(core)
            log.warning("mission ended before its first step: %s", outcome.reason)
            return outcome
        if ready is not None:
            core.set_initial_heading(ready.initial_heading_rad)
            heading = ready.initial_heading_rad
            log.info(
                "local planner ready after %.2f s; start heading %s",
                time.perf_counter() - began,
                "the scenario's" if heading is None else f"{math.degrees(heading):.1f}°",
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

    def _handshake(self, probe: TickMessages) -> NavigationStatus | None:
        """Publish the probe tick and wait for the local planner's ``ready``, or a final
        status of the probe tick (its first plan failed: the mission ends); None when
        neither came within ``--first-deadline-s``."""
        mailbox = self.mailbox
        seen = mailbox.ready_count
        tick = probe.odometry.tick

        def final() -> NavigationStatus | None:
            status = mailbox.statuses.get(tick)
            return status if status is not None and status.status in FINAL_STATUSES else None

        self.publish_tick(probe)
        if self._wait(
            lambda: mailbox.ready_count > seen or final() is not None, self.first_deadline_s
        ):
            with mailbox.changed:
                return mailbox.ready if mailbox.ready_count > seen else final()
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
                return k in mailbox.commands and status is not None

            def answered_or_ready(k: int = tick) -> bool:
                return (
                    answered(k) or k in mailbox.commands or planner_restarted()
                    or gone_while_moving()
                )  # fmt: skip

            while True:
                self._wait(answered_or_ready, deadline_s)
                if answered() or self.shutdown.is_set():
                    break
                if planner_restarted():  # a restarted local planner needs this tick again
                    seen.update(ready=mailbox.ready_count, arrivals=mailbox.planner_arrivals)
                    self.stats["resent_ticks"] += 1
                    absent = False
                    log.info("local planner back: tick %d sent again", tick)
                    self.publish_tick(msgs)
                    continue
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
        while not self.shutdown.is_set():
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

    def close(self) -> None:
        self.planners.undeclare()
        for subscriber in self._subscribers:
            subscriber.undeclare()
        for publisher in (
            self.sensed_pub, self.truth_pub, self.clock_pub, self.odom_pub, self.outcome_pub,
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
                for number in range(1, args.missions + 1):
                    outcome = service.run_mission()
                    if outcome is None:
                        break
                    log.info(
                        "outcome %d/%d: reached %s, %s, %d steps, %.2f m",
                        number, args.missions, outcome.reached, outcome.reason, outcome.steps,
                        outcome.trajectory_length_m,
                    )  # fmt: skip
                if not args.until_done:
                    while not shutdown.wait(STATUS_PERIOD_S):
                        pass
                elif outcome is not None:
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
