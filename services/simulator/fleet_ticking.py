"""A fleet's two clocks: lockstep (a tick once every running robot answered) and realtime.

Both run while some robot has a mission, starting each goal that comes meanwhile
(:meth:`FleetSimulatorService.start_goals`), and return when none has (the world is
then paused).  Each robot's tick is its own (it stands while the robot has no mission,
see :mod:`services.simulator.fleet_core`); the clock publishes the fleet's step count.

* :func:`run_fleet_lockstep`: every running robot's messages out, then the answer of
  every robot whose planner is alive is awaited (``--deadline-s``); a robot whose
  planner is gone gets no command (its base brakes it to rest) and the others go on.
* :func:`run_fleet_realtime`: every control period of wall time (divided by
  ``--speed``, :class:`~services.simulator.ticking.WallClock`) every running robot is
  stepped with the newest command its planner sent; a command older than the base's
  timeout is ignored (the robot brakes), as in the single-robot service.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

from services.simulator.core import FINAL_STATUSES, Answer, TickMessages
from services.simulator.ticking import WallClock

if TYPE_CHECKING:
    from services.simulator.fleet_service import FleetSimulatorService

log = logging.getLogger("antnav.simulator")


def run_fleet_lockstep(service: FleetSimulatorService) -> None:
    core = service.core
    arrivals, idle = service.planner_counts()
    while not service.shutdown.is_set():
        service.start_goals(hold=True)
        ticks = core.tick_messages()
        if not ticks:
            return
        service.publish_ticks(ticks)
        first = any(msgs.odometry.tick == 0 for msgs in ticks.values())
        deadline_s = service.first_deadline_s if first else service.deadline_s
        while True:

            def all_in(ticks: dict[str, TickMessages] = ticks) -> bool:
                return _all_answered(service, ticks, arrivals, idle)

            service.wait(all_in, deadline_s)
            if service.shutdown.is_set() or not service.resend_goals(
                ticks, arrivals, idle, tick_again=True
            ):
                break
        answers: dict[str, Answer] = {}
        for name, msgs in ticks.items():
            link = service.links[name]
            tick = msgs.odometry.tick
            command, status = answers[name] = link.answer(tick)
            final = link.mailbox.final_status
            if final is not None and (status is None or status.status not in FINAL_STATUSES):
                core.end_on(name, final)  # ended at another tick (canceled, preempted)
                continue
            if command is None and not link.mailbox.planner_alive:
                service.stats["ticks_without_planner"] += 1
            elif command is None and (status is None or status.status not in FINAL_STATUSES):
                log.warning("%s: tick %d: no command within the deadline", name, tick)
        core.apply(answers)
        service.publish_outcomes()
        for name, msgs in ticks.items():
            service.links[name].mailbox.forget_below(msgs.odometry.tick + 1)


def _all_answered(
    service: FleetSimulatorService,
    ticks: dict[str, TickMessages],
    arrivals: dict[str, int],
    idle: dict[str, int],
) -> bool:
    """Whether every running robot whose planner is alive answered its tick (or something
    needs :meth:`FleetSimulatorService.resend_goals`, or a goal came for one)."""
    for name, msgs in ticks.items():
        link = service.links[name]
        mailbox = link.mailbox
        if mailbox.planner_arrivals != arrivals[name] or mailbox.idle_count != idle[name]:
            return True  # a restarted or goal-less planner: handled by resend_goals
        if not mailbox.planner_alive:
            continue  # gone: its robot brakes, the others go on
        if not link.answered(msgs.odometry.tick):
            return False
    return True


def run_fleet_realtime(service: FleetSimulatorService) -> None:
    core = service.core
    clock = WallClock(core.fleet.control_period_s / service.speed, service.shutdown,
                      service.stats)  # fmt: skip
    arrivals, idle = service.planner_counts()
    while not service.shutdown.is_set():
        service.start_goals(hold=False)
        ticks = core.tick_messages()
        if not ticks:
            return
        service.resend_goals(ticks, arrivals, idle, tick_again=False)
        service.publish_ticks(ticks)
        if not clock.wait_next(core.fleet.steps):
            return
        answers: dict[str, Answer] = {}
        for name in ticks:
            mailbox = service.links[name].mailbox
            robot = core.robots[name]
            for unrecorded in mailbox.take_unrecorded():
                robot.record_status(unrecorded)
            with mailbox.changed:
                answers[name] = (mailbox.latest_command,
                                 mailbox.final_status or mailbox.latest_status)  # fmt: skip
        core.apply(answers, latest=True)
        service.publish_outcomes()
        for name in ticks:
            service.links[name].mailbox.forget_below(core.robots[name].tick)


__all__ = ["run_fleet_lockstep", "run_fleet_realtime"]
