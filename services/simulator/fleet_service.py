"""The simulator on the bus for a fleet: every robot of a ``[[robots]]`` scenario, one clock.

Each robot has its own keys (``{ns}/{name}/odom``, ``.../cmd_vel``, ...), its own
local planner process (liveliness ``local_planner.{name}``, see
:func:`common.topics.local_planner_service`) and its own :class:`Mailbox`; the clock
(``{ns}/clock``, the fleet's step count) is one.  A scenario's fleet mission:

1. every robot with a goal waits for its local planner; each gets its probe tick 0
   and, once a status shows its planner has that odometry, its goal (robots without
   one end at once, ``no goal given``, and stay obstacles);
2. when every robot is ``ready`` (or failed its first plan, or ``--first-deadline-s``
   passed), the world is built with their start headings;
3. the clock runs (:mod:`services.simulator.fleet_ticking`, lockstep or realtime) while
   some robot has a mission; a robot whose planner is gone gets no command (its base
   brakes it to rest) and the others go on; a planner that comes back gets its tick
   and its goal again;
4. each robot's outcome is published on ``{ns}/{name}/outcome`` when its mission
   ends; the fleet's mission ends when every robot's has.

Goals at runtime (``antnav goal --robot NAME``, on ``{ns}/{name}/goal``) address one
robot: it starts a new mission from where it stands (preempting the one it had), in
the same world, while the others go on.  In lockstep the clock waits for that robot's
``ready`` first; in realtime it does not stop.  A robot without a mission stands (an
obstacle to the others) and its tick stands too, so its local planner sees its ticks
follow on; its current tick is published again every 0.5 s.  When no robot has a
mission the world is paused (``--no-scenario-goal``: from the start) until a goal
comes.
"""

from __future__ import annotations

import argparse
import logging
import math
import threading
import time
from collections.abc import Callable, Iterable

import zenoh

from common.bus import BusCounters, Publisher
from common.messages import ClockMode, ClockTick, NavigationGoal, Time
from common.topics import Topics
from services.simulator.core import FINAL_STATUSES, TickMessages
from services.simulator.fleet_core import FleetSimulatorCore
from services.simulator.fleet_ticking import run_fleet_lockstep, run_fleet_realtime
from services.simulator.robot_link import RobotLink
from services.simulator.service import IDLE_REPEAT_S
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
        self.mode: ClockMode = "realtime" if getattr(args, "realtime", False) else "lockstep"
        self.speed: float = getattr(args, "speed", 1.0)
        self.deadline_s: float = args.deadline_s
        self.first_deadline_s: float = args.first_deadline_s
        self.shutdown = shutdown
        self.counters = counters
        self.core = FleetSimulatorCore(scenario, self.mode)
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
            "goals": 0,
            "resent_ticks": 0,
            "goals_resent": 0,
            "ticks_without_planner": 0,
            "late_restarts": 0,
        }
        self.goal_outcomes = 0
        """Outcomes published of missions that had a goal (``--until-done`` counts them)."""
        self._published: set[str] = set()
        """Robots whose current mission's outcome is out (or that wait for a goal)."""
        self._idle_published_at = -math.inf

    def status_counters(self) -> dict[str, int]:
        pacing = {key: value for name, link in self.links.items()
                  for key, value in link.pacing_counters(f":{name}").items()}  # fmt: skip
        # Per robot, this mission's ticks stepped without a new command (in realtime: its
        # command came after the step, so the base drove the tick on the one before).
        missed = {f"missed_ticks:{name}": robot.missed_ticks
                  for name, robot in self.core.robots.items()}  # fmt: skip
        missed |= {f"late_commands:{name}": robot.late_commands
                   for name, robot in self.core.robots.items()}  # fmt: skip
        return {**self.counters.as_status_counters(), **self.stats, **pacing, **missed,
                "tick": self.core.fleet.steps, "robots": len(self.links)}  # fmt: skip

    # --- what the simulator serves -----------------------------------------------------

    def serve(self, missions: int, *, scenario_goals: bool, until_done: bool) -> None:
        """``missions`` of the scenario (each a new world, its goals announced; none
        with ``scenario_goals`` False), then goals from outside until shutdown — or,
        with ``until_done``, until the scenario's missions ended (without scenario
        goals: until ``missions`` goals ended)."""
        runs = 0
        if not scenario_goals:
            self._stand_all("waiting for a goal")
        while not self.shutdown.is_set():
            if scenario_goals and runs < missions:
                if runs:
                    self.core = FleetSimulatorCore(self.scenario, self.mode)
                    self._published.clear()
                runs += 1
                if not self.run_mission():
                    return
                continue
            if until_done and (scenario_goals or self.goal_outcomes >= missions):
                return
            if not self._paused_until_goal():
                return
            self._run_clock()

    def run_mission(self) -> bool:
        """The scenario's fleet mission from its start until every robot's mission ended
        (False if shut down first)."""
        self.stats["missions"] += 1
        goals = self._scenario_goals()
        if not self._wait(lambda: all(self.links[n].mailbox.planner_alive for n in goals),
                          None, "every robot's local planner"):  # fmt: skip
            return False
        headings = self._handshake(goals, announce=True)
        if headings is None:
            return False
        self.core.set_initial_headings(headings)
        self.publish_outcomes()  # robots that ended before their first step
        self._run_clock()
        return not self.shutdown.is_set() or self.core.done

    def _run_clock(self) -> None:
        if self.mode == "lockstep":
            run_fleet_lockstep(self)
        else:
            run_fleet_realtime(self)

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
            self.core.begin_mission(spec.name, goal_id)
        return goals

    def _stand_all(self, why: str) -> None:
        """Every robot without a mission (no outcome: none began)."""
        for name, core in self.core.robots.items():
            core.begin_mission("")
            core.end(why, "no_goal")
            self._published.add(name)

    def _paused_until_goal(self) -> bool:
        """The world paused (every robot's tick published again every 0.5 s) until a goal
        comes for some robot; False on shutdown."""
        log.info("waiting for a goal (robots %s)", ", ".join(self.links))
        while not self.shutdown.is_set():
            if self._pending():
                return True
            self.publish_idle(force=False)
            with self._changed:
                self._changed.wait_for(lambda: bool(self._pending()), timeout=0.1)
        return False

    def _pending(self) -> list[str]:
        return [n for n, link in self.links.items() if link.mailbox.pending_goal is not None]

    # --- goals at runtime ------------------------------------------------------------

    def start_goals(self, *, hold: bool) -> None:
        """Every goal that came for a robot starts its next mission from where it
        stands; a running mission ends ``preempted`` first.  With ``hold`` (lockstep)
        the clock waits for those robots' ``ready`` (:meth:`_handshake`)."""
        goals: dict[str, NavigationGoal] = {}
        for name in self._pending():
            goal = self.links[name].mailbox.pending_goal
            assert goal is not None
            core = self.core.robots[name]
            if not core.done:
                core.end(f"preempted by goal {goal.goal_id}", "preempted")
            self.publish_outcomes()
            self.core.begin_mission(name, goal.goal_id)
            self._published.discard(name)
            self.stats["goals"] += 1
            log.info("%s: goal %s: (%.2f, %.2f) m from tick %d", name, goal.goal_id, goal.x,
                     goal.y, core.tick)  # fmt: skip
            goals[name] = goal
        if not goals:
            return
        if hold:
            self._handshake(goals, announce=False)
            self.publish_outcomes()
        else:
            for name, goal in goals.items():
                self.links[name].mailbox.activate(goal)
                self.links[name].pacing.pause()

    def _handshake(
        self, goals: dict[str, NavigationGoal], *, announce: bool
    ) -> dict[str, float | None] | None:
        """Each robot of ``goals`` gets its current tick (the probe) and, with
        ``announce``, its goal once its planner has that odometry; then until every one
        is ready or failed.  The start headings of the ready ones (None on shutdown)."""
        probes = {name: msgs for name, msgs in self.core.tick_messages().items()
                  if name in goals}  # fmt: skip
        seen = {name: self.links[name].mailbox.ready_count for name in goals}
        for name, goal in goals.items():
            self.links[name].mailbox.activate(goal)
            self.links[name].pacing.pause()
        self.publish_ticks(probes)
        pending = dict(goals) if announce else {}
        deadline = time.monotonic() + self.first_deadline_s
        while pending and not self.shutdown.is_set() and time.monotonic() < deadline:
            for name in list(pending):
                if probes[name].odometry.tick in self.links[name].mailbox.acknowledged:
                    self.links[name].goal_pub.publish(pending.pop(name))
            with self._changed:
                self._changed.wait(0.05)
        for name, goal in pending.items():  # never acknowledged: send the goal anyway
            self.links[name].goal_pub.publish(goal)

        def final(name: str) -> bool:
            status = self.links[name].mailbox.statuses.get(probes[name].odometry.tick)
            return status is not None and status.status in FINAL_STATUSES

        def decided(name: str) -> bool:
            return name not in probes or self.links[name].mailbox.ready_count > seen[name] \
                or final(name)  # fmt: skip

        self._wait(lambda: all(decided(n) for n in goals), self.first_deadline_s, "ready")
        if self.shutdown.is_set():
            return None
        headings: dict[str, float | None] = {}
        for name in probes:
            mailbox = self.links[name].mailbox
            if final(name):
                status = mailbox.statuses[probes[name].odometry.tick]
                self.core.end_before_start(name, status)
                log.warning("%s: mission ended before its first step: %s", name, status.reason)
            elif mailbox.ready_count > seen[name] and mailbox.ready is not None:
                headings[name] = mailbox.ready.initial_heading_rad
            else:
                log.warning("%s: no ready status within %g s: starting anyway", name,
                            self.first_deadline_s)  # fmt: skip
        log.info("%d of %d ready; start headings %s", len(headings), len(goals), headings)
        return headings

    def resend_goals(
        self,
        ticks: dict[str, TickMessages],
        arrivals: dict[str, int],
        idle: dict[str, int],
        *,
        tick_again: bool,
    ) -> bool:
        """A planner that came back gets its goal again (with ``tick_again``, lockstep,
        also its tick: it is waited for); one that answered ``idle`` during its mission
        its goal again.  True when something was sent."""
        sent = False
        for name, msgs in ticks.items():
            link = self.links[name]
            mailbox = link.mailbox
            goal = mailbox.active_goal
            if mailbox.planner_arrivals != arrivals.get(name, 0):
                arrivals[name] = mailbox.planner_arrivals
                log.info("%s: local planner back: its goal sent again (tick %d)", name,
                         msgs.odometry.tick)  # fmt: skip
                if tick_again:
                    self.stats["resent_ticks"] += 1
                    link.publish_tick(msgs, None)
                if goal is not None:
                    link.goal_pub.publish(goal)
                sent = True
            elif mailbox.idle_count != idle.get(name, 0):
                idle[name] = mailbox.idle_count
                if goal is not None:
                    self.stats["goals_resent"] += 1
                    log.info("%s: goal %s sent again: the local planner reports no goal",
                             name, goal.goal_id)  # fmt: skip
                    link.goal_pub.publish(goal)
                    sent = True
        return sent

    def planner_counts(self) -> tuple[dict[str, int], dict[str, int]]:
        """Each robot's planner arrivals and idle statuses so far (what
        :meth:`resend_goals` compares against)."""
        links = self.links.items()
        return ({n: link.mailbox.planner_arrivals for n, link in links},
                {n: link.mailbox.idle_count for n, link in links})  # fmt: skip

    # --- plumbing ----------------------------------------------------------------------

    def publish_ticks(self, ticks: dict[str, TickMessages]) -> None:
        """The fleet's clock, every running robot's sensed reading and odometry, then their
        ground truths (telemetry: the last robot's odometry does not wait behind 31 of
        them); a robot without a mission gets its current tick again every
        :data:`IDLE_REPEAT_S`."""
        fleet = self.core.fleet
        self.clock_pub.publish(
            ClockTick(stamp=Time.from_seconds(fleet.time_s), tick=fleet.steps, mode=self.mode)
        )
        for name, msgs in ticks.items():
            self.links[name].publish_control(msgs)
        for name, msgs in ticks.items():
            self.links[name].publish_truth(msgs)
        self.publish_idle(force=False, running=ticks)

    def publish_idle(self, *, force: bool, running: Iterable[str] = ()) -> None:
        """The current tick of each robot not in ``running`` (due every
        :data:`IDLE_REPEAT_S`, or now with ``force``)."""
        now = time.perf_counter()
        if not force and now - self._idle_published_at < IDLE_REPEAT_S:
            return
        self._idle_published_at = now
        busy = set(running)
        for name, core in self.core.robots.items():
            if name not in busy:
                self.links[name].publish_tick(core.current_messages(), None)

    def publish_outcomes(self) -> None:
        for name, core in self.core.robots.items():
            if core.done and name not in self._published:
                self._published.add(name)
                link = self.links[name]
                for status in link.mailbox.take_unrecorded():
                    core.record_status(status)
                link.truth_pub.publish(core.ground_truth())
                outcome = self.core.outcome(name)
                link.outcome_pub.publish(outcome)
                link.pacing.pause()
                if outcome.goal_id:
                    self.goal_outcomes += 1
                link.mailbox.end_active()
                log.info("%s: %s after %d steps", name, outcome.reason, outcome.steps)

    def wait(self, predicate: Callable[[], bool], timeout_s: float | None) -> bool:
        """Until ``predicate`` (under the shared condition), ``timeout_s`` or shutdown."""
        return self._wait(predicate, timeout_s, None)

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
