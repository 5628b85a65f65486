"""`python -m services.local_planner`'s process: the session, the status reporter, the
map wait, the warm-up, the liveliness token, then :class:`LocalPlannerService`'s loop."""

from __future__ import annotations

import argparse
import logging
import threading
import time
from collections.abc import Callable

from common.bus import (
    BusCounters,
    BusOptions,
    Publisher,
    declare_alive,
    describe,
    install_signal_handlers,
    open_session,
)
from common.messages import ServiceStatus, Time
from services.local_planner.core import LocalPlannerSettings
from services.local_planner.plan_asking import FIRST_PLAN_PATIENCE_S, REPLAN_PATIENCE_S
from services.local_planner.service import SERVICE, STATUS_PERIOD_S, LocalPlannerService
from services.local_planner.warm_up import warm_up

log = logging.getLogger("antnav.local_planner")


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


__all__ = ["run"]
