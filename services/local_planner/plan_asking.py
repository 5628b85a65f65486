"""How the local planner service asks for plans and how long it keeps asking (issue 9).

:class:`PlanAsking` (mixed into :class:`~services.local_planner.service.LocalPlannerService`)
asks the core's plan requests on ``{ns}/plan``: a mission's first plan again and again
with a back-off (0.05 s doubling to 1 s; at least :data:`PERMANENT_RETRY_S` after a
permanent error) until adopted, until the core ends the mission (permanent errors), or
until ``first_plan_patience_s`` of transient failures; a failed replan after the same
back-off while the robot brakes, for at most ``replan_patience_s``.  In lockstep a tick
inside a replan's back-off waits it out; in realtime it is answered at once, braking.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import TYPE_CHECKING

import zenoh

from common.bus import TokenHolders
from common.messages import PlanError, PlanRequest, PlanResultMsg
from common.topics import Topics
from services.local_planner.core import FIRST_PLAN_FAILED, REPLAN_FAILED, LocalPlannerCore
from services.local_planner.inbox import Inbox
from services.local_planner.plan_queries import is_permanent, query_plan
from services.local_planner.plan_requests import PlanReply

if TYPE_CHECKING:
    from services.local_planner.reporting import TickOutputs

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

log = logging.getLogger("antnav.local_planner")


class PlanAsking:
    """Plan queries and their patience (mixed into ``LocalPlannerService``)."""

    session: zenoh.Session
    topics: Topics
    core: LocalPlannerCore
    inbox: Inbox
    shutdown: threading.Event
    simulator_alive: threading.Event
    planners: TokenHolders
    plan_timeout_s: float
    first_plan_patience_s: float
    replan_patience_s: float
    clock_mode: str | None
    stats: dict[str, int]
    _answered: TickOutputs | None
    _replan_retry_at: float | None
    _replan_backoff_s: float
    _replan_failing_since: float | None
    _replan_attempts: int
    _last_failure: str

    if TYPE_CHECKING:

        def _publish(self, outputs: TickOutputs) -> None: ...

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
            pause_s = max(backoff_s, PERMANENT_RETRY_S) if is_permanent(reply) else backoff_s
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
        self._replan_failed(permanent=is_permanent(reply))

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


__all__ = [
    "FIRST_BACKOFF_S",
    "FIRST_PLAN_PATIENCE_S",
    "MAX_BACKOFF_S",
    "PERMANENT_RETRY_S",
    "REPLAN_PATIENCE_S",
    "PlanAsking",
]
