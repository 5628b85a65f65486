"""The simulator on the bus: missions around :class:`~services.simulator.core.SimulatorCore`.

:class:`SimulatorService` waits for the local planner, drives a mission per goal
(the scenario's, announced, or one from outside while the world is paused), runs the
probe handshake and one of the clocks of :mod:`services.simulator.ticking`, and
publishes each mission's outcome (see :mod:`services.simulator.__main__`).
"""

from __future__ import annotations

import argparse
import logging
import math
import secrets
import threading
import time
from collections.abc import Callable

import zenoh

from common.bus import BusCounters, Publisher
from common.messages import (
    ClockTick,
    MissionOutcome,
    NavigationGoal,
    NavigationStatus,
    Time,
)
from common.topics import Topics
from services.simulator.core import FINAL_STATUSES, SimulatorCore, TickMessages
from services.simulator.robot_link import RobotLink
from services.simulator.ticking import run_lockstep, run_realtime

WAITING_LOG_PERIOD_S = 5.0
IDLE_REPEAT_S = 0.5
"""While there is no goal, the current tick is published again this often (the world
is paused: in both clock modes no tick passes without a goal)."""

log = logging.getLogger("antnav.simulator")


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
        self.core: SimulatorCore | None = None
        self.stats = {
            "missions": 0,
            "resent_ticks": 0,
            "goals_resent": 0,
            "ticks_without_planner": 0,
            "late_restarts": 0,
        }
        self.answer_ms: list[float] = []
        """Lockstep: wall time from publishing each tick to having its answer."""
        # The robot's keys: commands and statuses only from the session holding the local
        # planner's token, goals from anyone (antnav goal, antnav up).
        self.link = RobotLink(session, topics, counters)
        self.mailbox = self.link.mailbox
        self.clock_pub = Publisher(session, topics.clock, ClockTick, counters=counters)
        self._goal_ids = f"{secrets.token_hex(3)}"
        """Makes this process's scenario goal ids its own (a restarted simulator's differ)."""

    def status_counters(self) -> dict[str, int]:
        core = self.core
        extra = (
            {"tick": core.tick, "missed_ticks": core.missed_ticks,
             "late_commands": core.late_commands} if core else {}
        )  # fmt: skip
        pacing = self.link.pacing_counters()
        return {**self.counters.as_status_counters(), **self.stats, **extra, **pacing}

    def publish_tick(self, msgs: TickMessages) -> None:
        """Sensed, ground truth, clock, odometry: the protocol's order."""
        self.link.publish_tick(msgs, self.clock_pub)

    def wait_for_planner(self) -> bool:
        """Until the local planner's token exists; False on shutdown."""
        last_log = time.monotonic()
        mailbox = self.mailbox
        while not self.shutdown.is_set():
            with mailbox.changed:
                if mailbox.changed.wait_for(lambda: mailbox.planner_alive, timeout=0.1):
                    return True
            if time.monotonic() - last_log >= WAITING_LOG_PERIOD_S:
                log.info(
                    "waiting for the local planner (%s)",
                    self.topics.alive(self.link.planner_service),
                )
                last_log = time.monotonic()
        return False

    def scenario_goal(self, number: int) -> NavigationGoal:
        """The scenario's goal as the ``number``-th mission's NavigationGoal."""
        from sim.scenario import Scenario, scenario_grid

        scenario = self.scenario
        assert isinstance(scenario, Scenario)
        x_m, y_m = scenario_grid(scenario).cell_center_xy(scenario.goal_spec().cell)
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
        self.link.pacing.pause()
        self.answer_ms.clear()
        began = time.perf_counter()
        probe = core.tick_messages()
        if probe is None:  # a zero time limit, or a collided world: nothing to do
            return self._finish(core)
        ready = self._handshake(probe, goal, seen, announce=announce)
        if self.shutdown.is_set():
            return None
        if ready is None and self.preempted(core):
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
            run_lockstep(self, core)
        else:
            run_realtime(self, core)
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
        self.link.truth_pub.publish(core.ground_truth())
        outcome = core.outcome()
        self.link.outcome_pub.publish(outcome)
        self.link.pacing.pause()
        self.mailbox.end_active()
        return outcome

    def wait(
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
                self.wait(lambda: tick in mailbox.acknowledged, self.first_deadline_s)
                if mailbox.pending_goal is not None:
                    return None  # someone else's goal came first: it replaces ours
                self.link.goal_pub.publish(goal)
            elif arrivals != mailbox.planner_arrivals:
                self.link.goal_pub.publish(goal)  # a restarted local planner lost it

            def ready_final_or_restarted(seen_arrivals: int = arrivals) -> bool:
                return ready_or_final() or mailbox.planner_arrivals != seen_arrivals

            self.wait(ready_final_or_restarted, self.first_deadline_s)
            if mailbox.planner_arrivals != arrivals and not ready_or_final():
                arrivals = mailbox.planner_arrivals
                continue
            with mailbox.changed:
                if mailbox.ready_count > seen:
                    return mailbox.ready
                return final()
        return None

    def preempted(self, core: SimulatorCore) -> bool:
        """Whether a new goal came: it ends this mission (the next one drives to it)."""
        pending = self.mailbox.pending_goal
        if pending is None:
            return False
        core.end(f"preempted by goal {pending.goal_id}", "preempted")
        return True

    def announce_again(self, why: str) -> None:
        """Send the active goal again: a local planner that restarted, or that lost the
        goal while it reconnected, does not know it."""
        goal = self.mailbox.active_goal
        if goal is not None:
            log.info("goal %s sent again: %s", goal.goal_id, why)
            self.link.goal_pub.publish(goal)

    def close(self) -> None:
        self.link.close()
        self.clock_pub.undeclare()


__all__ = ["SimulatorService"]
