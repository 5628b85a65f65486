"""The local planner's shell: :class:`~services.local_planner.core.LocalPlannerCore` on the bus.

Start-up, in this order (protocol step 4): subscribe to ``{ns}/map``,
``{ns}/{robot}/sensed``, ``{ns}/{robot}/odom`` and ``{ns}/clock`` and to the simulator's
liveliness; ask ``{ns}/map`` for the latched map until it answers; compile (or
load from numba's cache) the DWA kernels and run a tiny Navigator step; only
then declare the ``local_planner`` liveliness token.

The main thread handles the messages one at a time, in arrival order
(Zenoh's callbacks only queue them), so the core sees exactly one ordered
stream — the one a recording holds:

* a sensor reading is kept until the odometry of its tick;
* an odometry of tick ``k`` waits briefly for the reading of tick ``k`` if it
  has not come yet, goes to the core, and a plan request the core returns is
  asked synchronously on ``{ns}/plan`` (``--plan-timeout-s``).  The first plan
  of a mission is asked again, with a back-off up to 1 s, until it is adopted
  (no tick is answered meanwhile).  A failed replan (the global planner is
  down, frozen or slow) is asked again after the same back-off while the robot
  brakes.  Every mission ends, though (issue 9): a permanent error
  (``bad_cell``, ``no_path``, ``too_large``, ``bad_parameter``, ``bad_request``)
  is asked at most 3 times, at least 0.5 s apart, a replan's ``no_path`` not
  again; a transient failure (no global planner answered, no answer in time,
  ``no_map``) for at most 30 s for the first plan (``first_plan_patience_s``)
  and 120 s for replans (``replan_patience_s``); then the mission ends with
  ``NavigationStatus(status="stuck")`` whose reason names the error (``first
  plan failed: bad_cell: start cell (8, 1) is blocked (map revision 1) (3
  attempts)``, ``first plan failed: no global planner answered for 30 s (34
  attempts)``), and the simulator turns it into the MissionOutcome — for a
  first plan, the status of the probe tick, which it waits for.  The clock's
  mode (``{ns}/clock``) decides how a tick inside a replan's back-off is
  answered: in lockstep it waits out the back-off and asks (the simulator
  waits too, so simulated time advances one tick per attempt instead of
  racing to the time limit while the global planner is away); in realtime,
  or before any clock message, it is answered at once, braking, without asking
  (a late answer would make the braking late).  Then ``VelocityCommand``,
  ``LocalPlan`` and ``NavigationStatus`` are published, in this order;
* when several odometry messages are queued (the planner fell behind:
  realtime, or a lockstep deadline passed) only the newest is handled;
* when the simulator's liveliness token disappears the mission is forgotten
  (nothing is commanded); the next odometry starts a new one, as does a tick 0.

``ServiceStatus`` on ``{ns}/status/local_planner`` twice a second carries the
bus counters plus ``missions``, ``missions_stuck`` (ended ``stuck`` here: no path,
a plan that kept failing, no progress), ``plan_requests``, ``plan_failures``,
``plans_other_algorithm`` (answered by another algorithm than asked: the global
planner's A* fallback on a large map), ``replans_deferred`` (ticks answered
without asking, during a back-off),
``odometry_skipped``, ``ticks_answered`` and ``errors`` (messages the core
could not use: logged at most once a second per kind, never fatal).
"""

from __future__ import annotations

import argparse
import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import zenoh

from common.bus import (
    IMPLAUSIBLE,
    WARNING_PERIOD_S,
    BusCounters,
    BusOptions,
    Publisher,
    TokenHolders,
    TypedSubscriber,
    declare_alive,
    describe,
    install_signal_handlers,
    open_session,
)
from common.messages import (
    ClockTick,
    GoalCancel,
    LocalPlan,
    MapMsg,
    MessageError,
    NavigationGoal,
    NavigationStatus,
    Odometry,
    PlanError,
    PlanRequest,
    PlanResultMsg,
    SensedObstaclesMsg,
    ServiceStatus,
    Time,
    VelocityCommand,
    decode,
    encode,
)
from common.qos import QUERY_QOS
from common.topics import Topics
from services.local_planner.core import (
    FIRST_PLAN_FAILED,
    PERMANENT_PLAN_ERRORS,
    REPLAN_FAILED,
    LocalPlannerCore,
    LocalPlannerSettings,
    PlanReply,
    TickOutputs,
)

SERVICE = "local_planner"
SIMULATOR = "simulator"
MAP_SERVER = "map_server"
GLOBAL_PLANNER = "global_planner"
TICKS_AHEAD = 50
"""An odometry more than this many ticks (5 s) past the last one is implausible: refused,
unless the next odometry follows it (the simulator's clock really jumped)."""
STATUS_PERIOD_S = 0.5
MAP_QUERY_TIMEOUT_S = 1.0
MAP_RETRY_S = 0.5
SENSED_WAIT_S = 0.25
"""How long an odometry waits for the sensor reading of its tick (it normally came first)."""
FIRST_BACKOFF_S = 0.05
MAX_BACKOFF_S = 1.0
"""Back-off between attempts at a plan (a mission's first, or a replan): 0.05 s doubling
up to 1 s, below the lockstep simulator's default 2 s deadline per tick."""
PERMANENT_RETRY_S = 0.5
"""After a permanent error (``core.PERMANENT_PLAN_ERRORS``) the next attempt waits at least
this long: the map server polls its file every 0.5 s, so a map change on its way arrives
before the mission gives up (``core.PERMANENT_ATTEMPTS`` attempts, about 1 s)."""
FIRST_PLAN_PATIENCE_S = 30.0
"""How long a mission's first plan is asked again while it fails transiently (no answer,
``no_map``) before the mission ends ``stuck``: half the simulator's 60 s probe deadline."""
REPLAN_PATIENCE_S = 120.0
"""The same for replans failing one after the other (the robot brakes meanwhile): longer,
for a global planner that crashed is restarted (``antnav up --restart``), which takes
seconds, on a loaded machine tens of them."""
WAITING_LOG_PERIOD_S = 5.0

log = logging.getLogger("antnav.local_planner")


# --- warming up ----------------------------------------------------------------------


def warm_up(settings: LocalPlannerSettings) -> None:
    """Compile (or load) every DWA kernel, then run a few Navigator steps on a tiny map
    with a moving obstacle in range, so the first real tick is not a compilation."""
    import numpy as np

    from common.grid import OccupancyGrid
    from common.obstacles import MovingObstacleEstimate, SensedObstacles
    from common.robot import Pose
    from services.local_planner.dwa import warm_up as warm_up_dwa
    from services.local_planner.navigator import Navigator

    warm_up_dwa()
    blocked = np.zeros((3, 6), dtype=np.bool_)
    blocked[0, 3] = True
    grid = OccupancyGrid(blocked)
    navigator = Navigator(grid, (1, 5), settings.limits, settings.dwa_config())
    navigator.set_global_path([(1, c) for c in range(6)], 0.0)
    pose = Pose(*grid.cell_center_xy((1, 0)), 0.0)
    moving = [MovingObstacleEstimate(0, 4.5, 0.5, -0.3, 0.0, "square", 0.3)]
    for k in range(3):
        sensed = SensedObstacles(time_s=0.1 * k, cells=[(2, 2)], moving=moving)
        command = navigator.step(pose, 0.1 * k, sensed)
        pose = Pose(pose.x, pose.y, pose.theta, command.v_mps, command.w_rps)


# --- the inbox ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Event:
    """One thing for the main loop: a message (``map``/``odom``) or a liveliness change."""

    kind: str
    item: Any


class Inbox:
    """What the Zenoh callbacks hand to the main thread, in arrival order."""

    def __init__(self) -> None:
        self._events: deque[Event] = deque()
        self._changed = threading.Condition()
        self._sensed: dict[int, SensedObstaclesMsg] = {}

    def put(self, kind: str, item: Any) -> None:
        with self._changed:
            self._events.append(Event(kind, item))
            self._changed.notify_all()

    def put_sensed(self, msg: SensedObstaclesMsg) -> None:
        with self._changed:
            self._sensed[msg.tick] = msg
            if len(self._sensed) > 64:
                del self._sensed[min(self._sensed)]
            self._changed.notify_all()

    def get(self, timeout_s: float) -> Event | None:
        with self._changed:
            if not self._changed.wait_for(lambda: bool(self._events), timeout=timeout_s):
                return None
            return self._events.popleft()

    def newer_odometry_queued(self, accept: Callable[[Any], bool] = lambda _: True) -> bool:
        """Whether an odometry that ``accept`` takes is queued."""
        with self._changed:
            return any(event.kind == "odom" and accept(event.item) for event in self._events)

    def goal_queued(self) -> bool:
        """Whether a goal or a cancel waits (it may end the mission being planned)."""
        with self._changed:
            return any(event.kind in ("goal", "cancel") for event in self._events)

    def wait_for_odometry(self, timeout_s: float) -> bool:
        """Whether an odometry is (or within ``timeout_s`` gets) queued."""
        with self._changed:
            return self._changed.wait_for(
                lambda: any(event.kind == "odom" for event in self._events), timeout=timeout_s
            )

    def take_sensed(self, tick: int, timeout_s: float) -> SensedObstaclesMsg | None:
        """The reading of ``tick``, waiting up to ``timeout_s`` for it; older ones are dropped."""
        with self._changed:
            self._changed.wait_for(lambda: tick in self._sensed, timeout=timeout_s)
            msg = self._sensed.pop(tick, None)
            for old in [t for t in self._sensed if t < tick]:
                del self._sensed[old]
            return msg

    def clear_sensed(self) -> None:
        with self._changed:
            self._sensed.clear()


# --- plan queries ------------------------------------------------------------------------


def query_plan(
    session: zenoh.Session,
    topics: Topics,
    request: PlanRequest,
    timeout_s: float,
    planners: TokenHolders | None = None,
) -> PlanReply:
    """Ask ``{ns}/plan``; the PlanResultMsg or PlanError answering ``request``, else None.

    With ``planners``, only a reply from a holder of the global planner's token counts.
    """
    replies = session.get(
        topics.plan,
        payload=encode(request),
        timeout=timeout_s,
        congestion_control=QUERY_QOS.congestion_control,
        priority=QUERY_QOS.priority,
        express=QUERY_QOS.express,
    )
    for reply in replies:
        if planners is not None and not planners.replied(reply):
            log.warning("ignored an answer to plan %s from a session that is not the "
                        "global planner", request.request_id)  # fmt: skip
            continue
        try:
            if reply.ok is not None:
                result = decode(reply.ok.payload.to_bytes(), PlanResultMsg)
                if result.request_id == request.request_id:
                    return result
            elif reply.err is not None:
                error = decode(reply.err.payload.to_bytes(), PlanError)
                if error.request_id in (request.request_id, ""):
                    return error
        except MessageError as err:
            log.warning("unreadable answer to plan request %s: %s", request.request_id, err)
    return None


def fetch_map(
    session: zenoh.Session,
    topics: Topics,
    timeout_s: float,
    servers: TokenHolders | None = None,
) -> MapMsg | None:
    """The latched map from ``{ns}/map``'s queryable, or None when nobody answered.

    With ``servers``, only a reply from a holder of the map server's token counts.
    """
    for reply in session.get(topics.map, timeout=timeout_s):
        if reply.ok is None or (servers is not None and not servers.replied(reply)):
            continue
        try:
            return decode(reply.ok.payload.to_bytes(), MapMsg)
        except MessageError as err:
            log.warning("unreadable map reply: %s", err)
    return None


def _is_permanent(reply: PlanReply) -> bool:
    """Whether ``reply`` is an error that asking the same again cannot escape."""
    return isinstance(reply, PlanError) and reply.code in PERMANENT_PLAN_ERRORS


# --- the service -------------------------------------------------------------------------


class LocalPlannerService:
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
    ) -> None:
        self.session = session
        self.topics = topics
        self.settings = settings
        self.plan_timeout_s = plan_timeout_s
        self.first_plan_patience_s = first_plan_patience_s
        self.replan_patience_s = replan_patience_s
        self.shutdown = shutdown
        self.counters = counters
        self.core = LocalPlannerCore(settings)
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
        self.cmd_pub = Publisher(session, topics.cmd_vel, VelocityCommand, counters=counters)
        self.plan_pub = Publisher(session, topics.local_plan, LocalPlan, counters=counters)
        self.nav_pub = Publisher(session, topics.nav_status, NavigationStatus, counters=counters)
        # Who may send what (issue 9): the world only from the simulator, the map only
        # from the map server, plans only from the global planner.
        self.simulator = TokenHolders(session, topics, SIMULATOR, self._on_simulator_token)
        self.map_servers = TokenHolders(session, topics, MAP_SERVER)
        self.planners = TokenHolders(session, topics, GLOBAL_PLANNER)
        self._suspect_tick: int | None = None
        """An odometry tick refused as too far ahead: the next one may confirm it."""
        self._answered: TickOutputs | None = None
        """What the last answered tick published."""
        self._subscribers = [
            TypedSubscriber(
                session,
                topics.map,
                MapMsg,
                lambda m: self.inbox.put("map", m),
                counters=counters,
                senders=self.map_servers,
            ),
            TypedSubscriber(
                session,
                topics.sensed,
                SensedObstaclesMsg,
                self.inbox.put_sensed,
                counters=counters,
                senders=self.simulator,
            ),
            TypedSubscriber(
                session,
                topics.odom,
                Odometry,
                lambda m: self.inbox.put("odom", m),
                counters=counters,
                senders=self.simulator,
            ),
            TypedSubscriber(
                session,
                topics.clock,
                ClockTick,
                self._on_clock,
                counters=counters,
                senders=self.simulator,
            ),
            # Goals are the user's: from any session (under --secure, the ACL decides who).
            TypedSubscriber(
                session,
                topics.goal,
                NavigationGoal,
                lambda m: self.inbox.put("goal", m),
                counters=counters,
            ),
            TypedSubscriber(
                session,
                topics.goal_cancel,
                GoalCancel,
                lambda m: self.inbox.put("cancel", m),
                counters=counters,
            ),
        ]

    def _on_clock(self, msg: ClockTick) -> None:
        self.clock_mode = msg.mode

    def _on_simulator_token(self, holders: frozenset[str]) -> None:
        alive = bool(holders)
        if alive == self.simulator_alive.is_set():
            return
        if alive:
            self.simulator_alive.set()
        else:
            self.simulator_alive.clear()
        self.inbox.put("simulator", alive)

    def status_counters(self) -> dict[str, int]:
        core = self.core
        extra = {
            "odometry_off_the_map": core.odometry_rejected,
            "goals_received": core.goals_received,
            "goals_repeated": core.goals_repeated,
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
            self.nav_pub.publish(status)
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
        if not self.core.has_sensed(odom.tick):
            sensed = self.inbox.take_sensed(odom.tick, SENSED_WAIT_S)
            if sensed is not None:
                self.core.on_sensed(sensed)
            else:
                log.warning("tick %d: no sensor reading; stepping with an empty one", odom.tick)
        mission_before = self.core.mission
        decision = self.core.on_odometry(odom)
        if self.core.mission != mission_before:
            self._reset_replan_backoff()  # a new mission starts with no back-off
            self.stats["missions"] += 1
            goal = self.core.goal
            log.info("mission %d (%s): first plan from tick %d", self.core.mission,
                     goal.describe() if goal is not None else "?", odom.tick)  # fmt: skip
        request = decision.plan_request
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

    def _first_plan(self, request: PlanRequest) -> bool:
        """Ask a mission's first plan until it is adopted or the mission ends; False when
        the service gave up instead (shutdown, or the simulator went): mission forgotten.

        A permanent error ends the mission in the core after ``PERMANENT_ATTEMPTS``
        (asked again after at least :data:`PERMANENT_RETRY_S`, so a map update on its
        way can arrive); a transient failure is asked again with the back-off until
        ``first_plan_patience_s`` have passed since the first attempt, then the mission
        ends ``stuck`` with the last failure as its reason.
        """
        began = time.monotonic()
        backoff_s = FIRST_BACKOFF_S
        attempts = 0
        next_request: PlanRequest | None = request
        while next_request is not None:
            reply = self._ask(next_request)
            attempts += 1
            if self.core.on_plan(reply) or self.core.phase != "planning":
                return True
            waited_s = time.monotonic() - began
            if waited_s >= self.first_plan_patience_s:
                self.core.end_mission(
                    f"{FIRST_PLAN_FAILED}: {self._last_failure} for {waited_s:.0f} s "
                    f"({attempts} attempts)",
                    "planner_unavailable",
                )
                return True
            self._publish(self.core.outputs())  # "first plan failed (…)" for whoever watches
            if self.inbox.goal_queued():  # a new goal or a cancel decides (handled next)
                return False
            pause_s = max(backoff_s, PERMANENT_RETRY_S) if _is_permanent(reply) else backoff_s
            pause_s = min(pause_s, self.first_plan_patience_s - waited_s)
            if self.shutdown.wait(pause_s) or not self.simulator_alive.is_set():
                self.core.reset(keep_goal=False)  # gave up: the world (and its goal) went
                self._answered = None
                return False
            backoff_s = min(MAX_BACKOFF_S, 2.0 * backoff_s)
            next_request = self.core.retry_first_plan()
        return True

    def _replan(self, request: PlanRequest) -> None:
        """Ask a replan once (this tick).  Adopted: the back-off starts again.  Failed:
        the core ends the mission on ``no_path`` or the ``PERMANENT_ATTEMPTS``-th
        permanent error; otherwise the next attempt waits out the back-off (at least
        :data:`PERMANENT_RETRY_S` after a permanent error), and once replans have failed
        for ``replan_patience_s`` the mission ends ``stuck``."""
        reply = self._ask(request)
        if self.core.on_plan(reply):
            self._reset_replan_backoff()
            return
        if self.core.phase == "done":
            return
        now = time.monotonic()
        if self._replan_failing_since is None:
            self._replan_failing_since = now
        self._replan_attempts += 1
        failing_s = now - self._replan_failing_since
        if failing_s >= self.replan_patience_s:
            self.core.end_mission(
                f"{REPLAN_FAILED}: {self._last_failure} for {failing_s:.0f} s "
                f"({self._replan_attempts} attempts)",
                "planner_unavailable",
            )
            return
        self._replan_failed(permanent=_is_permanent(reply))

    def _replan_due(self) -> bool:
        """Whether to ask the pending replan now.  Inside the back-off after a failed one:
        in lockstep wait it out (unless a newer odometry comes first), else no."""
        if self._replan_retry_at is None:
            return True
        remaining_s = self._replan_retry_at - time.monotonic()
        if remaining_s <= 0:
            return True
        if self.clock_mode != "lockstep":
            return False
        return not self.inbox.wait_for_odometry(remaining_s) and not self.shutdown.is_set()

    def _replan_failed(self, *, permanent: bool) -> None:
        pause_s = self._replan_backoff_s
        if permanent:
            pause_s = max(pause_s, PERMANENT_RETRY_S)
        self._replan_retry_at = time.monotonic() + pause_s
        self._replan_backoff_s = min(MAX_BACKOFF_S, 2.0 * self._replan_backoff_s)

    def _reset_replan_backoff(self) -> None:
        self._replan_retry_at = None
        self._replan_backoff_s = FIRST_BACKOFF_S
        self._replan_failing_since = None
        self._replan_attempts = 0

    def _ask(self, request: PlanRequest) -> PlanReply:
        self.stats["plan_requests"] += 1
        began = time.perf_counter()
        reply = query_plan(self.session, self.topics, request, self.plan_timeout_s, self.planners)
        if not isinstance(reply, PlanResultMsg):
            self.stats["plan_failures"] += 1
            why = (
                f"{reply.code}: {reply.message}"
                if isinstance(reply, PlanError)
                else f"no answer within {self.plan_timeout_s:g} s"
                if time.perf_counter() - began >= self.plan_timeout_s
                else "no global planner answered"
            )
            self._last_failure = why
            log.warning("plan %s failed after %.2f s: %s", request.request_id,
                        time.perf_counter() - began, why)  # fmt: skip
        elif reply.algorithm != request.algorithm:
            self.stats["plans_other_algorithm"] += 1
            log.info("plan %s: %s asked, %s answered (the global planner fell back)",
                     request.request_id, request.algorithm, reply.algorithm)  # fmt: skip
        return reply

    def _publish(self, outputs: TickOutputs) -> None:
        if outputs.command is not None:
            self._answered = outputs
            self.cmd_pub.publish(outputs.command)
            self.stats["ticks_answered"] += 1
        if outputs.local_plan is not None:
            self.plan_pub.publish(outputs.local_plan)
        if outputs.status is not None:
            self.nav_pub.publish(outputs.status)

    def close(self) -> None:
        for holders in (self.simulator, self.map_servers, self.planners):
            holders.undeclare()
        for subscriber in self._subscribers:
            subscriber.undeclare()
        for publisher in (self.cmd_pub, self.plan_pub, self.nav_pub):
            publisher.undeclare()


def run(args: argparse.Namespace, options: BusOptions, settings: LocalPlannerSettings) -> int:
    """Serve until SIGINT/SIGTERM; the exit status."""
    topics = options.topics
    shutdown = install_signal_handlers()
    began = time.perf_counter()
    with open_session(options) as session:
        counters = BusCounters()
        status_pub = Publisher(session, topics.status(SERVICE), ServiceStatus, counters=counters)
        service = LocalPlannerService(
            session,
            topics,
            settings,
            plan_timeout_s=args.plan_timeout_s,
            shutdown=shutdown,
            counters=counters,
            # --first-plan-patience-s / --replan-patience-s, where the parser has them
            first_plan_patience_s=getattr(args, "first_plan_patience_s", FIRST_PLAN_PATIENCE_S),
            replan_patience_s=getattr(args, "replan_patience_s", REPLAN_PATIENCE_S),
        )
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

        reporter = _Periodic(STATUS_PERIOD_S, publish_status, shutdown)
        reporter.start()
        try:
            if not service.wait_for_map():
                return 0
            warm_began = time.perf_counter()
            warm_up(settings)
            log.info("DWA kernels ready in %.2f s", time.perf_counter() - warm_began)
            with declare_alive(session, topics, SERVICE):
                state[0] = "ready"
                log.info(
                    "%s DWA, %s plans (seed %d), goals on %s, ready %.2f s after start (%s)",
                    settings.variant, settings.algorithm, settings.seed, topics.goal,
                    time.perf_counter() - began, describe(options),
                )  # fmt: skip
                publish_status()
                service.run()
        finally:
            # The last word, with the final counters, on every way out (a signal while
            # waiting for the map too): after the periodic reporter, before the close.
            reporter.stop()
            state[0] = "stopping"
            try:
                publish_status()
            except Exception:
                log.exception("could not publish the final service status")
            service.close()
            status_pub.undeclare()
    return 0


class _Periodic(threading.Thread):
    """Calls ``action`` every ``period_s`` until stopped (a daemon thread)."""

    def __init__(self, period_s: float, action: Callable[[], None], shutdown: threading.Event):
        super().__init__(name="status", daemon=True)
        self._period_s = period_s
        self._action = action
        self._stop_event = threading.Event()
        self._shutdown = shutdown

    def run(self) -> None:
        while not self._stop_event.wait(self._period_s):
            try:
                self._action()
            except Exception:  # the status line must never take the service down
                log.exception("could not publish the service status")

    def stop(self) -> None:
        self._stop_event.set()
        self.join(timeout=2.0)


__all__ = ["Inbox", "LocalPlannerService", "fetch_map", "query_plan", "run", "warm_up"]
