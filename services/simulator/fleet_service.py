"""The simulator on the bus for a fleet: every robot of a ``[[robots]]`` scenario, one clock.

Each robot has its own keys (``{ns}/{name}/odom``, ``.../cmd_vel``, ...), its own
local planner process (liveliness ``local_planner.{name}``, see
:func:`common.topics.local_planner_service`) and its own :class:`Mailbox`; the clock
(``{ns}/clock``) is one.  A fleet mission (lockstep):

1. every robot with a goal waits for its local planner; each gets its probe tick 0
   and, once a status shows its planner has that odometry, its goal (robots without
   one end at once, ``no goal given``, and stay obstacles);
2. when every robot is ``ready`` (or failed its first plan, or ``--first-deadline-s``
   passed), the world is built with their start headings;
3. each tick: every running robot's messages out, then the answer of every robot
   whose planner is alive is awaited (``--deadline-s``); a robot whose planner is
   gone gets no command (its base brakes it to rest) and the others go on; a
   planner that comes back gets its tick and its goal again;
4. each robot's outcome is published on ``{ns}/{name}/outcome`` when its mission
   ends; the fleet's mission ends when every robot's has.

Realtime fleets are not served yet (``--realtime`` is refused for a fleet).
"""

from __future__ import annotations

import argparse
import logging
import threading
import time
from collections.abc import Callable

import zenoh

from common.bus import BusCounters, Publisher
from common.messages import (
    ClockTick,
    MissionOutcome,
    NavigationGoal,
    Time,
)
from common.topics import Topics
from services.simulator.core import FINAL_STATUSES, TickMessages
from services.simulator.fleet_core import FleetSimulatorCore
from services.simulator.robot_link import RobotLink
from sim.scenario import Scenario, scenario_grid

log = logging.getLogger("antnav.simulator")


class FleetSimulatorService:
    """A fleet's missions on the bus around :class:`FleetSimulatorCore`."""

    def __init__(
        self,
        session: zenoh.Session,
        topics: Topics,
        scenario: Scenario,
        args: argparse.Namespace,
        shutdown: threading.Event,
        counters: BusCounters,
    ) -> None:
        self.scenario = scenario
        self.mode = "lockstep"
        self.deadline_s: float = args.deadline_s
        self.first_deadline_s: float = args.first_deadline_s
        self.shutdown = shutdown
        self.counters = counters
        self.core = FleetSimulatorCore(scenario, "lockstep")
        self._changed = threading.Condition()
        """Every robot's mailbox notifies this one condition."""
        self.links = {
            spec.name: RobotLink(
                session, Topics(topics.namespace, spec.name), counters, self._changed
            )
            for spec in scenario.fleet()
        }
        self.clock_pub = Publisher(session, topics.clock, ClockTick, counters=counters)
        self.stats = {
            "missions": 0,
            "resent_ticks": 0,
            "goals_resent": 0,
            "ticks_without_planner": 0,
        }
        self._published: set[str] = set()

    def status_counters(self) -> dict[str, int]:
        any_core = next(iter(self.core.robots.values()))
        return {**self.counters.as_status_counters(), **self.stats, "tick": any_core.tick,
                "robots": len(self.links)}  # fmt: skip

    # --- one fleet mission -------------------------------------------------------------

    def run_mission(self) -> dict[str, MissionOutcome] | None:
        """The scenario's fleet mission from its start to every robot's outcome (None if
        shut down first)."""
        self.stats["missions"] += 1
        goals = self._scenario_goals()
        if not self._wait(lambda: all(self.links[n].mailbox.planner_alive for n in goals),
                          None, "every robot's local planner"):  # fmt: skip
            return None
        headings = self._handshake(goals)
        if headings is None:
            return None
        self.core.set_initial_headings(headings)
        self._publish_outcomes()  # robots that ended before their first step
        self._run_lockstep()
        if self.shutdown.is_set() and not self.core.done:
            return None
        self._publish_outcomes()
        return {name: self.core.outcome(name) for name in self.links}

    def _scenario_goals(self) -> dict[str, NavigationGoal]:
        grid = scenario_grid(self.scenario)
        goals = {}
        for spec in self.scenario.fleet():
            core = self.core.robots[spec.name]
            if spec.goal is None:
                core.begin_mission("")
                core.end("no goal given", "no_goal")
                continue
            x_m, y_m = grid.cell_center_xy(spec.goal.cell)
            goal_id = f"{self.scenario.name}:{spec.name}#{self.stats['missions']}"[-120:]
            goals[spec.name] = NavigationGoal(stamp=Time.now(), goal_id=goal_id, x=x_m, y=y_m)
            core.begin_mission(goal_id)
        return goals

    def _handshake(self, goals: dict[str, NavigationGoal]) -> dict[str, float | None] | None:
        """Probe tick 0 to every robot, each goal once its planner has that odometry, then
        until every one is ready or failed; the start headings (None on shutdown)."""
        probes = self.core.tick_messages()
        seen = {name: self.links[name].mailbox.ready_count for name in goals}
        for name, goal in goals.items():
            self.links[name].mailbox.activate(goal)
        self._publish_ticks(probes)
        pending = dict(goals)
        deadline = time.monotonic() + self.first_deadline_s
        while pending and not self.shutdown.is_set() and time.monotonic() < deadline:
            for name in list(pending):
                mailbox = self.links[name].mailbox
                if 0 in mailbox.acknowledged:
                    self.links[name].goal_pub.publish(pending.pop(name))
            with self._changed:
                self._changed.wait(0.05)
        for name, goal in pending.items():  # never acknowledged: send the goal anyway
            self.links[name].goal_pub.publish(goal)
        headings: dict[str, float | None] = {}

        def decided(name: str) -> bool:
            mailbox = self.links[name].mailbox
            status = mailbox.statuses.get(0)
            return mailbox.ready_count > seen[name] or (
                status is not None and status.status in FINAL_STATUSES
            )

        self._wait(lambda: all(decided(n) for n in goals), self.first_deadline_s, "ready")
        if self.shutdown.is_set():
            return None
        for name in goals:
            mailbox = self.links[name].mailbox
            status = mailbox.statuses.get(0)
            if status is not None and status.status in FINAL_STATUSES:
                self.core.end_before_start(name, status)
                log.warning("%s: mission ended before its first step: %s", name, status.reason)
            elif mailbox.ready_count > seen[name] and mailbox.ready is not None:
                headings[name] = mailbox.ready.initial_heading_rad
            else:
                log.warning("%s: no ready status within %g s: starting anyway", name,
                            self.first_deadline_s)  # fmt: skip
        log.info("fleet of %d ready; start headings %s", len(self.links), headings)
        return headings

    def _run_lockstep(self) -> None:
        arrivals = {name: link.mailbox.planner_arrivals for name, link in self.links.items()}
        idle = {name: link.mailbox.idle_count for name, link in self.links.items()}
        while not self.shutdown.is_set():
            ticks = self.core.tick_messages()
            if not ticks:
                return
            tick = next(iter(ticks.values())).odometry.tick
            self._publish_ticks(ticks)
            deadline_s = self.first_deadline_s if tick == 0 else self.deadline_s
            while True:

                def all_in(ticks: dict[str, TickMessages] = ticks, tick: int = tick) -> bool:
                    return self._all_answered(ticks, tick, arrivals, idle)

                self._wait(all_in, deadline_s, None)
                if not self._catch_up(ticks, arrivals, idle) or self.shutdown.is_set():
                    break
            answers = {name: self.links[name].answer(tick) for name in ticks}
            for name in ticks:
                command, status = answers[name]
                final = self.links[name].mailbox.final_status
                if final is not None and (status is None or status.status not in FINAL_STATUSES):
                    self.core.end_on(name, final)  # ended at another tick (canceled)
                    continue
                if command is None and not self.links[name].mailbox.planner_alive:
                    self.stats["ticks_without_planner"] += 1
                elif command is None and (status is None or status.status not in FINAL_STATUSES):
                    log.warning("%s: tick %d: no command within the deadline", name, tick)
            self.core.apply(answers)
            self._publish_outcomes()
            for link in self.links.values():
                link.mailbox.forget_below(tick + 1)

    def _all_answered(
        self, ticks: dict[str, TickMessages], tick: int, arrivals: dict[str, int],
        idle: dict[str, int],
    ) -> bool:  # fmt: skip
        for name in ticks:
            link = self.links[name]
            mailbox = link.mailbox
            if mailbox.planner_arrivals != arrivals[name] or mailbox.idle_count != idle[name]:
                return True  # a restarted or goal-less planner: handled by _catch_up
            if not mailbox.planner_alive:
                continue  # gone: its robot brakes, the others go on
            if not link.answered(tick):
                return False
        return True

    def _catch_up(
        self, ticks: dict[str, TickMessages], arrivals: dict[str, int], idle: dict[str, int]
    ) -> bool:
        """A planner that came back gets its tick and goal again; one that answered
        ``idle`` its goal again.  True when something was sent (wait again)."""
        sent = False
        for name, msgs in ticks.items():
            link = self.links[name]
            mailbox = link.mailbox
            goal = mailbox.active_goal
            if mailbox.planner_arrivals != arrivals[name]:
                arrivals[name] = mailbox.planner_arrivals
                log.info("%s: local planner back: tick %d and its goal sent again", name,
                         msgs.odometry.tick)  # fmt: skip
                self.stats["resent_ticks"] += 1
                link.publish_tick(msgs, self.clock_pub)
                if goal is not None:
                    link.goal_pub.publish(goal)
                sent = True
            elif mailbox.idle_count != idle[name]:
                idle[name] = mailbox.idle_count
                if goal is not None:
                    self.stats["goals_resent"] += 1
                    log.info("%s: goal %s sent again: the local planner reports no goal",
                             name, goal.goal_id)  # fmt: skip
                    link.goal_pub.publish(goal)
                    sent = True
        return sent

    # --- plumbing ----------------------------------------------------------------------

    def _publish_ticks(self, ticks: dict[str, TickMessages]) -> None:
        """Every robot's messages; the one clock with the first robot's."""
        for i, (name, msgs) in enumerate(ticks.items()):
            self.links[name].publish_tick(msgs, self.clock_pub if i == 0 else None)

    def _publish_outcomes(self) -> None:
        for name, core in self.core.robots.items():
            if core.done and name not in self._published:
                self._published.add(name)
                link = self.links[name]
                for status in link.mailbox.take_unrecorded():
                    core.record_status(status)
                link.truth_pub.publish(core.ground_truth())
                outcome = self.core.outcome(name)
                link.outcome_pub.publish(outcome)
                link.mailbox.end_active()
                log.info("%s: %s after %d steps", name, outcome.reason, outcome.steps)

    def _wait(
        self, predicate: Callable[[], bool], timeout_s: float | None, what: str | None
    ) -> bool:
        """Until ``predicate`` (under the shared condition), ``timeout_s`` (None: forever,
        logging what it waits for every 5 s) or shutdown."""
        began = last_log = time.monotonic()
        with self._changed:
            while not self.shutdown.is_set():
                if predicate():
                    return True
                now = time.monotonic()
                if timeout_s is not None and now - began >= timeout_s:
                    return False
                if what is not None and now - last_log >= 5.0:
                    log.info("waiting for %s", what)
                    last_log = now
                self._changed.wait(0.05)
        return False

    def close(self) -> None:
        for link in self.links.values():
            link.close()
        self.clock_pub.undeclare()


__all__ = ["FleetSimulatorService"]
