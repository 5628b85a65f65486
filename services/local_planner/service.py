"""The local planner's shell: :class:`~services.local_planner.core.LocalPlannerCore` on the bus.

Start-up, in this order (protocol step 4): subscribe to ``{ns}/map``, ``{ns}/{robot}/sensed``,
``{ns}/{robot}/odom``, ``{ns}/clock`` and the simulator's liveliness; ask ``{ns}/map`` for
the latched map until it answers; compile (or load from numba's cache) the DWA kernels
and run a tiny Navigator step; only then declare the ``local_planner`` liveliness token.

The main thread handles the messages one at a time, in arrival order
(Zenoh's callbacks only queue them), so the core sees exactly one ordered
stream — the one a recording holds:

* a sensor reading is kept until the odometry of its tick;
* an odometry of tick ``k`` waits briefly for the reading of tick ``k`` if it has not
  come yet, goes to the core (in realtime carried forward through a command the base
  has not latched yet, :mod:`.latency`), and a plan request the core returns is asked
  synchronously on ``{ns}/plan`` (``--plan-timeout-s``), again and again within bounds
  (:mod:`.plan_asking`: every mission ends).  Then ``VelocityCommand``, ``LocalPlan``
  and ``NavigationStatus`` are published, in this order (:mod:`.answers`; in realtime
  the command waits for its phase of the period, :mod:`.command_release`);
* a goal (``{ns}/{robot}/goal``, from any session) goes to the core
  (:mod:`services.local_planner.goals`): the statuses of a preempted goal are
  published at once, and a goal that came while idle starts from the newest
  odometry; a cancel likewise;
* when several odometry messages are queued (the planner fell behind:
  realtime, or a lockstep deadline passed) only the newest is handled;
* when the simulator's liveliness token disappears the mission and its goal are
  forgotten (nothing is commanded; a new simulator sends its goal); a tick 0 starts
  the goal again in a new world.

``ServiceStatus`` on ``{ns}/status/local_planner`` twice a second carries the
bus counters plus ``missions``, ``missions_stuck`` (ended ``stuck`` here: no path,
a plan that kept failing, no progress), ``plan_requests``, ``plan_failures``,
``plans_other_algorithm`` (answered by another algorithm than asked: the global
planner's A* fallback on a large map), ``replans_deferred`` (ticks answered
without asking, during a back-off), ``odometry_skipped``, ``ticks_answered``,
``ticks_answered_again`` (a tick that came again, answered again),
``ticks_planned_ahead`` (carried forward), ``commands_held`` / ``commands_after_phase``
(realtime commands that waited for their phase / whose step ended after it),
``goals_received``, ``goals_repeated`` and
``errors`` (messages the core could not use: logged at most once a second, never fatal).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from contextlib import nullcontext
from functools import partial
from typing import Any

import zenoh

from common.bus import (
    IMPLAUSIBLE,
    WARNING_PERIOD_S,
    BusCounters,
    TokenHolders,
    TypedSubscriber,
)
from common.messages import (
    ClockTick,
    GoalCancel,
    MapMsg,
    NavigationGoal,
    NavigationStatus,
    Odometry,
    SensedObstaclesMsg,
)
from common.topics import Topics
from services.local_planner.answers import TickAnswers
from services.local_planner.command_release import COMMAND_PHASE, CommandRelease
from services.local_planner.core import (
    LocalPlannerCore,
    LocalPlannerSettings,
    OdometryDecision,
    TickOutputs,
)
from services.local_planner.inbox import Event, Inbox
from services.local_planner.latency import LatencyCompensation, reading_carried, sensed_ahead
from services.local_planner.peer_links import PeerLinks
from services.local_planner.plan_asking import (
    FIRST_BACKOFF_S,
    FIRST_PLAN_PATIENCE_S,
    REPLAN_PATIENCE_S,
    PlanAsking,
)
from services.local_planner.plan_queries import fetch_map, query_plan
from services.local_planner.tile_exchange import TileExchange
from services.local_planner.turns import TickTurns
from services.local_planner.warm_up import warm_up

SIMULATOR = "simulator"
MAP_SERVER = "map_server"
GLOBAL_PLANNER = "global_planner"
TICKS_AHEAD = 50
"""An odometry more than this many ticks (5 s) past the last one is implausible: refused,
unless the next odometry follows it (the simulator's clock really jumped)."""
MAP_QUERY_TIMEOUT_S = 1.0
MAP_RETRY_S = 0.5
SENSED_WAIT_S = 0.25
"""How long an odometry waits for the sensor reading of its tick (it normally came first)."""
WAITING_LOG_PERIOD_S = 5.0

log = logging.getLogger("antnav.local_planner")


# --- the service -------------------------------------------------------------------------


class LocalPlannerService(PlanAsking):
    """The main loop around one :class:`LocalPlannerCore` (runs on the calling thread)."""

    def __init__(
        self,
        session: zenoh.Session,
        topics: Topics,
        settings: LocalPlannerSettings,
        *,
        plan_timeout_s: float,
        shutdown: threading.Event,
        counters: BusCounters,
        first_plan_patience_s: float = FIRST_PLAN_PATIENCE_S,
        replan_patience_s: float = REPLAN_PATIENCE_S,
        turns: TickTurns | None = None,
        release: CommandRelease | None = None,
        command_phase: float = COMMAND_PHASE,
        tiles: TileExchange | None = None,
    ) -> None:
        """``turns``, ``release`` and ``tiles``: the process's, when it hosts several
        robots (:mod:`.turns`, :mod:`.command_release`, :mod:`.tile_exchange`);
        ``command_phase``: when in the period a realtime command leaves (0: at once)."""
        self.session = session
        self.topics = topics
        self.settings = settings
        self.plan_timeout_s = plan_timeout_s
        self.first_plan_patience_s = first_plan_patience_s
        self.replan_patience_s = replan_patience_s
        self.shutdown = shutdown
        self.counters = counters
        self.core = LocalPlannerCore(settings)
        self._turns = turns
        fleet = settings.fleet
        self._place = fleet.index(settings.robot) if settings.robot in fleet else 0
        self.latency = LatencyCompensation(settings.limits, settings.control_period_s)
        self.inbox = Inbox()
        self.simulator_alive = threading.Event()
        self.stats: dict[str, int] = {
            "missions": 0,
            "missions_stuck": 0,
            "plan_requests": 0,
            "plan_failures": 0,
            "plans_other_algorithm": 0,
            "replans_deferred": 0,
            "odometry_skipped": 0,
            "ticks_answered": 0,
            "ticks_answered_again": 0,
            "errors": 0,
        }
        self._last_warning: dict[str, float] = {}
        self._replan_retry_at: float | None = None
        """``time.monotonic()`` before which a failed replan is not asked again."""
        self._replan_backoff_s = FIRST_BACKOFF_S
        self._replan_failing_since: float | None = None
        """``time.monotonic()`` of the first failure of the replans failing now."""
        self._replan_attempts = 0
        self._last_failure = ""
        """Why the latest plan query failed (for a mission's final reason)."""
        self._ended: int | None = None
        """The last mission whose end was logged."""
        self.clock_mode: str | None = None
        """The simulator's clock mode (``lockstep``/``realtime``), once a ClockTick came."""
        # Who may send what (issue 9): the world only from the simulator, the map only
        # from the map server, plans only from the global planner.
        self.simulator = TokenHolders(session, topics, SIMULATOR, self._on_simulator_token)
        self.map_servers = TokenHolders(session, topics, MAP_SERVER)
        self.planners = TokenHolders(session, topics, GLOBAL_PLANNER)
        self._suspect_tick: int | None = None
        """An odometry tick refused as too far ahead: the next one may confirm it."""
        self._answered: TickOutputs | None = None
        """What the last answered tick published."""
        on = partial(TypedSubscriber, session, counters=counters)
        world = self.simulator
        self._subscribers: list[TypedSubscriber[Any]] = [
            on(topics.map, MapMsg, lambda m: self.inbox.put("map", m), senders=self.map_servers),
            on(topics.sensed, SensedObstaclesMsg, self.inbox.put_sensed, senders=world),
            on(topics.odom, Odometry, self._on_odometry, senders=world),
            # A callback, not a polled ring: a stranger's flood could fill the ring first.
            on(topics.clock, ClockTick, self._on_clock, senders=world),
            # Goals are the user's: from any session (under --secure, the ACL decides who).
            on(topics.goal, NavigationGoal, self.inbox.put_goal),
            on(topics.goal_cancel, GoalCancel, lambda m: self.inbox.put("cancel", m)),
        ]
        self.peer_links = PeerLinks(session, topics, self.core, counters, tiles)
        self.answers = TickAnswers(
            session, topics, counters, self.latency, self.peer_links, release, command_phase
        )

    def _on_odometry(self, msg: Odometry) -> None:
        arrived_s = time.monotonic()
        self.latency.arrived(msg, at_s=arrived_s)
        self.answers.arrived(msg.tick, arrived_s)
        self.inbox.put("odom", msg)

    def _on_clock(self, msg: ClockTick) -> None:
        self.clock_mode = msg.mode

    def _on_simulator_token(self, holders: frozenset[str]) -> None:
        alive = bool(holders)
        if alive != self.simulator_alive.is_set():
            (self.simulator_alive.set if alive else self.simulator_alive.clear)()
            self.inbox.put("simulator", alive)

    def status_counters(self) -> dict[str, int]:
        core = self.core
        extra = {
            "odometry_off_the_map": core.odometry_rejected,
            "goals_received": core.goals_received,
            "goals_repeated": core.goals_repeated,
            "goals_replaced": self.inbox.goals_replaced,
            "peer_plans_late": self.peer_links.late,
            "peer_plans_received": core.peers.received,
            "peer_plan_tiles": self.peer_links.tiles,
            "ticks_planned_ahead": self.latency.lagging_ticks,
            **self.answers.status_counters(),
            **self.peer_links.shared_counters(),
        }
        return {**self.counters.as_status_counters(), **self.stats, **extra}

    def wait_for_map(self) -> bool:
        """Ask for the latched map until it answers (or a map is published); False on shutdown."""
        last_log = time.monotonic()
        while not self.shutdown.is_set():
            msg = fetch_map(self.session, self.topics, MAP_QUERY_TIMEOUT_S, self.map_servers)
            if msg is not None:
                self.core.on_map(msg)
            self._drain_maps()
            if self.core.grid is not None:
                grid = self.core.grid
                log.info("map revision %s (%d×%d)", self.core.map_revision, grid.rows, grid.cols)
                return True
            if time.monotonic() - last_log >= WAITING_LOG_PERIOD_S:
                log.info("waiting for the map on %s", self.topics.map)
                last_log = time.monotonic()
            self.shutdown.wait(MAP_RETRY_S)
        return False

    def _drain_maps(self) -> None:
        kept: list[Event] = []
        while (event := self.inbox.get(0.0)) is not None:
            if event.kind == "map":
                self.core.on_map(event.item)
            else:
                kept.append(event)
        for event in kept:
            self.inbox.put(event.kind, event.item)

    def run(self) -> None:
        """Handle events until shutdown."""
        while not self.shutdown.is_set():
            event = self.inbox.get(0.1)
            if event is None:
                continue
            try:
                self.handle(event)
            except Exception as err:  # a message the core cannot use must not stop the service
                self.stats["errors"] += 1
                now = time.monotonic()
                if now - self._last_warning.get(event.kind, -math.inf) >= WARNING_PERIOD_S:
                    self._last_warning[event.kind] = now
                    log.warning(
                        "could not handle %s: %s: %s", event.kind, type(err).__name__, err,
                        exc_info=True,
                    )  # fmt: skip

    def handle(self, event: Event) -> None:
        """One event of the inbox."""
        if event.kind == "map":
            self.core.on_map(event.item)
        elif event.kind == "simulator":
            if not event.item and self.core.phase != "idle":
                log.info("simulator gone: mission %d and its goal forgotten", self.core.mission)
                self.core.reset(keep_goal=False)  # a new simulator sends its goal
                self._answered = None
                self.inbox.clear_sensed()
                self._reset_replan_backoff()
        elif event.kind == "goal":
            goal: NavigationGoal = event.item
            ended = self.core.on_goal(goal)
            self._publish_ended(ended)
            if self.core.has_goal and self.core.phase == "idle":
                log.info("goal %s: (%.2f, %.2f) m", goal.goal_id, goal.x, goal.y)
                self._start_pending_goal()
        elif event.kind == "cancel":
            self._publish_ended(self.core.on_cancel(event.item))
        elif event.kind == "odom":
            if not self.core.accepts_odometry(event.item):  # off the map: not our robot
                self.core.on_odometry(event.item)  # counts it, changes nothing
                return
            if not self._plausible_tick(event.item.tick):
                return
            if self.inbox.newer_odometry_queued(self.core.accepts_odometry):
                self.stats["odometry_skipped"] += 1
                return
            self.handle_odometry(event.item)

    def _publish_ended(self, statuses: list[NavigationStatus]) -> None:
        for status in statuses:
            log.info("goal %s ended: %s", status.goal_id, status.reason)
            self.answers.nav_pub.publish(status)
        if statuses:
            self._reset_replan_backoff()

    def _start_pending_goal(self) -> None:
        """Start a goal that came while idle from the newest odometry (in lockstep the
        simulator holds its clock while there is no goal, so that pose is current)."""
        odom = self.core.latest_odometry
        if odom is not None and self.simulator_alive.is_set():
            self.handle_odometry(odom)

    @property
    def _answered_tick(self) -> int | None:
        answered = self._answered
        if answered is None or answered.command is None:
            return None
        return answered.command.tick

    def _plausible_tick(self, tick: int) -> bool:
        """Whether an odometry's tick is near the last one answered (a tick 0 always is: a
        new mission).  A lone far-ahead tick is refused and counted; if the very next one
        follows it, the simulator's clock really moved on and both are taken."""
        last = self._answered_tick
        if tick == 0 or last is None or tick <= last + TICKS_AHEAD:
            self._suspect_tick = None
            return True
        if self._suspect_tick is not None and tick == self._suspect_tick + 1:
            self._suspect_tick = None
            return True
        self._suspect_tick = tick
        self.counters.add_rejected(self.topics.odom, IMPLAUSIBLE)
        log.warning("tick %d refused: %d ticks past the last one answered (%d)",
                    tick, tick - last, last)  # fmt: skip
        return False

    def handle_odometry(self, odom: Odometry) -> None:
        """One tick: sensed reading, core step, plan queries, publications."""
        realtime = self.clock_mode == "realtime"
        sensed = None
        if not self.core.has_sensed(odom.tick):
            sensed = self.inbox.take_sensed(odom.tick, SENSED_WAIT_S)
            if sensed is None:
                log.warning("tick %d: no sensor reading; stepping with an empty one", odom.tick)
        self.peer_links.wait(odom, self.clock_mode)  # lockstep: the plans of the tick before
        mission_before = self.core.mission
        with self._turns.turn((odom.tick, self._place)) if self._turns else nullcontext():
            if realtime and self.inbox.newer_odometry_queued(self.core.accepts_odometry):
                # Gone stale while it waited (a hosted robot's turn on a busy machine): the
                # newest tick is stepped instead, in this turn, from the robot's state now.
                newer, taken = self.inbox.take_newest_odometry(
                    lambda m: (
                        self.core.accepts_odometry(m)
                        and odom.tick < m.tick <= odom.tick + TICKS_AHEAD
                    )
                )
                self.stats["odometry_skipped"] += max(taken, 1)  # the stale one, those between
                if newer is None:
                    return  # something else queued before it: the main loop, in order
                # The simulator publishes a tick's reading before its odometry.
                reading = self.inbox.take_sensed(newer.tick, 0.0)
                if reading is None:
                    period_s = self.settings.control_period_s
                    reading = reading_carried(sensed, odom.tick, newer, period_s)
                odom, sensed = newer, reading
            # Carried forward after the wait: the clock tells whether the command is late.
            odom, lead_s = self.latency.carried_forward(odom) if realtime else (odom, 0.0)
            if sensed is not None:
                self.core.on_sensed(sensed_ahead(sensed, lead_s))
            decision = self.core.on_odometry(odom)
            if decision.plan_request is None:  # its command leaves before the next robot steps
                self._answer(odom, decision, mission_before)
                return
        self._answer(odom, decision, mission_before)  # a plan to wait for: not in the turn

    def _answer(self, odom: Odometry, decision: OdometryDecision, mission_before: int) -> None:
        """The tick's plan query, if any, then its command, plan and status."""
        if self.core.mission != mission_before:
            self._reset_replan_backoff()  # a new mission starts with no back-off
            self.stats["missions"] += 1
            goal = self.core.goal
            log.info("mission %d (%s): first plan from tick %d", self.core.mission,
                     goal.describe() if goal is not None else "?", odom.tick)  # fmt: skip
        request = decision.plan_request
        repeated = decision == (None, None) and self._answered_tick == odom.tick
        if repeated and self.core.phase == "running":  # not once ended: nothing to say again
            self._publish_again(self._answered)
            return
        if request is not None and self.core.pending_is_replan and not self._replan_due():
            self.core.defer_replan()
            self.stats["replans_deferred"] += 1
            request = None
        if request is not None and self.core.pending_is_replan:
            self._replan(request)
        elif request is not None and not self._first_plan(request):
            return
        outputs = self.core.outputs()
        status = outputs.status
        if status is not None and status.status == "ready":
            heading = status.initial_heading_rad
            log.info(
                "mission %d ready: plan %s, start heading %s",
                self.core.mission,
                status.plan_request_id,
                "scenario's" if heading is None else f"{math.degrees(heading):.1f}°",
            )
        elif status is not None and status.status == "stuck" and self._ended != self.core.mission:
            self._ended = self.core.mission
            self.stats["missions_stuck"] += 1
            log.warning("mission %d ends at tick %d: %s", self.core.mission, status.tick,
                        status.reason)  # fmt: skip
        self._publish(outputs)

    def _publish(self, outputs: TickOutputs) -> None:
        if outputs.command is not None:
            self._answered = outputs
            self.stats["ticks_answered"] += 1
        self.answers.publish(outputs, realtime=self.clock_mode == "realtime")

    def _publish_again(self, outputs: TickOutputs | None) -> None:
        """A tick already answered came again (a paused simulator repeats its tick 0): the
        same answer again, so whoever missed it has it; the core is not stepped twice."""
        assert outputs is not None
        self.stats["ticks_answered_again"] += 1
        self.answers.publish_again(outputs)

    def close(self) -> None:
        for holders in (self.simulator, self.map_servers, self.planners):
            holders.undeclare()
        self.peer_links.close()
        for subscriber in self._subscribers:
            subscriber.undeclare()
        self.answers.close()


__all__ = ["Inbox", "LocalPlannerService", "fetch_map", "query_plan", "warm_up"]
