"""`python -m services.local_planner`'s process: the session, the status reporter, the
map wait, the warm-up, the liveliness token, then :class:`LocalPlannerService`'s loop."""

from __future__ import annotations

import argparse
import logging
import time

from common.bus import (
    BusCounters,
    BusOptions,
    declare_alive,
    describe,
    install_signal_handlers,
    open_session,
)
from common.service_status import StatusReporter
from common.topics import local_planner_service
from services.local_planner.core import LocalPlannerSettings
from services.local_planner.plan_asking import FIRST_PLAN_PATIENCE_S, REPLAN_PATIENCE_S
from services.local_planner.service import LocalPlannerService
from services.local_planner.warm_up import warm_up

log = logging.getLogger("antnav.local_planner")


def run(args: argparse.Namespace, options: BusOptions, settings: LocalPlannerSettings) -> int:
    """Serve until SIGINT/SIGTERM; the exit status."""
    topics = options.topics
    service_name = local_planner_service(topics.robot)
    shutdown = install_signal_handlers()
    began = time.perf_counter()
    with open_session(options) as session:
        counters = BusCounters()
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
        try:
            # The last status, with the final counters, on every way out (a signal while
            # waiting for the map too).
            with StatusReporter(
                session, topics, service_name, counters, service.status_counters
            ) as status:
                if not service.wait_for_map():
                    return 0
                warm_began = time.perf_counter()
                warm_up(settings)
                log.info("DWA kernels ready in %.2f s", time.perf_counter() - warm_began)
                with declare_alive(session, topics, service_name):
                    status.set_state("ready")
                    log.info(
                        "%s DWA, %s plans (seed %d), goals on %s, ready %.2f s after start (%s)",
                        settings.variant, settings.algorithm, settings.seed, topics.goal,
                        time.perf_counter() - began, describe(options),
                    )  # fmt: skip
                    service.run()
        finally:
            service.close()
    return 0


__all__ = ["run"]
