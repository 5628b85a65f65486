"""The simulator's two clocks: lockstep (a tick per answer) and realtime (a tick per period).

:func:`run_lockstep` publishes tick k, waits for the local planner's command and status
of tick k (or a final status, or its absence), and steps; :func:`run_realtime` steps
every control period of wall time with the newest command.  Both end when the mission
does, or when a new goal preempts it (see :mod:`services.simulator.__main__`).
"""

from __future__ import annotations

import logging
import threading
import time
from typing import TYPE_CHECKING

from services.simulator.core import FINAL_STATUSES, SimulatorCore

if TYPE_CHECKING:
    from services.simulator.service import SimulatorService

STATUS_GRACE_S = 0.25
"""Once the command of a tick is in, how long to wait for its status (normally right behind)."""

log = logging.getLogger("antnav.simulator")


def run_lockstep(service: SimulatorService, core: SimulatorCore) -> None:
    mailbox = service.mailbox
    seen = {
        "ready": mailbox.ready_count,
        "arrivals": mailbox.planner_arrivals,
        "idle": mailbox.idle_count,
    }

    def planner_restarted() -> bool:
        return mailbox.ready_count > seen["ready"] or mailbox.planner_arrivals > seen["arrivals"]

    def gone_while_moving() -> bool:
        return not mailbox.planner_alive and not core.at_rest

    absent = False  # the local planner's absence is logged once per absence
    while not service.shutdown.is_set():
        if service.preempted(core):
            return
        msgs = core.tick_messages()
        if msgs is None:
            return
        tick = core.tick
        published = time.perf_counter()
        service.publish_tick(msgs)
        deadline_s = service.first_deadline_s if tick == 0 else service.deadline_s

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
                or mailbox.idle_count > seen["idle"]
            )  # fmt: skip

        while True:
            service.wait(answered_or_ready, deadline_s)
            if answered() or service.shutdown.is_set():
                break
            if planner_restarted():  # a restarted local planner needs this tick again
                arrived = mailbox.planner_arrivals > seen["arrivals"]
                seen.update(ready=mailbox.ready_count, arrivals=mailbox.planner_arrivals)
                service.stats["resent_ticks"] += 1
                absent = False
                log.info("local planner back: tick %d sent again", tick)
                service.publish_tick(msgs)
                if arrived:
                    service.announce_again("the local planner restarted")
                continue
            if mailbox.idle_count > seen["idle"]:  # it has no goal: tell it again
                seen["idle"] = mailbox.idle_count
                service.stats["goals_resent"] += 1
                service.announce_again("the local planner reports no goal")
                continue
            if mailbox.pending_goal is not None:
                break
            if tick in mailbox.commands:  # the command is in; its status is due
                # on the wall clock: a planner killed between the two never sends it
                service.wait(answered, STATUS_GRACE_S, while_alive=False)
            break
        if answered():
            service.answer_ms.append(1000.0 * (time.perf_counter() - published))
        for unrecorded in mailbox.take_unrecorded():
            core.record_status(unrecorded)
        with mailbox.changed:
            command = mailbox.commands.get(tick)
            status = mailbox.statuses.get(tick)
            planner_alive = mailbox.planner_alive
            final = mailbox.final_status
        if final is not None and (status is None or status.status not in FINAL_STATUSES):
            core.end_on(final)
            return
        if not planner_alive and command is None:
            service.stats["ticks_without_planner"] += 1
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


class WallClock:
    """Realtime's schedule: a tick every ``period_s`` of wall time.  A simulator that fell
    more than a period behind (frozen, or starved of CPU) starts the schedule again from
    now instead of racing through the missed ticks (counted in ``stats["late_restarts"]``)."""

    def __init__(self, period_s: float, shutdown: threading.Event, stats: dict[str, int]) -> None:
        self.period_s = period_s
        self.shutdown = shutdown
        self.stats = stats
        self.stats.setdefault("late_restarts", 0)
        self._next_tick_at = time.perf_counter()

    def wait_next(self, tick: int) -> bool:
        """Sleep until the next tick is due (after tick ``tick`` went out); False on
        shutdown."""
        self._next_tick_at += self.period_s
        delay = self._next_tick_at - time.perf_counter()
        if delay < -self.period_s:
            self.stats["late_restarts"] += 1
            log.warning(
                "tick %d: %.2f s behind the wall clock; the schedule starts again now",
                tick, -delay,
            )  # fmt: skip
            self._next_tick_at, delay = time.perf_counter(), 0.0
        return not (delay > 0 and self.shutdown.wait(delay))


def run_realtime(service: SimulatorService, core: SimulatorCore) -> None:
    clock = WallClock(core.control_period_s / service.speed, service.shutdown, service.stats)
    arrivals = service.mailbox.planner_arrivals
    idle = service.mailbox.idle_count
    while not service.shutdown.is_set():
        if service.preempted(core):
            return
        if service.mailbox.planner_arrivals != arrivals:
            arrivals = service.mailbox.planner_arrivals
            service.announce_again("the local planner restarted")
        elif service.mailbox.idle_count != idle:
            idle = service.mailbox.idle_count
            service.stats["goals_resent"] += 1
            service.announce_again("the local planner reports no goal")
        msgs = core.tick_messages()
        if msgs is None:
            return
        service.publish_tick(msgs)
        if not clock.wait_next(core.tick):
            return
        for unrecorded in service.mailbox.take_unrecorded():
            core.record_status(unrecorded)
        with service.mailbox.changed:
            command = service.mailbox.latest_command
            status = service.mailbox.final_status or service.mailbox.latest_status
        if core.apply_latest(command, status):
            return
        service.mailbox.forget_below(core.tick)


__all__ = ["WallClock", "run_lockstep", "run_realtime"]
