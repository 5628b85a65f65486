"""`python -m services.global_planner [--replica NAME]`: answer plan queries on ``{ns}/plan``.

Start-up, in this order: subscribe to ``{ns}/map`` and ``{ns}/map/updates``,
ask ``{ns}/map`` for the latched map, compile (or load from numba's cache)
the planning kernels, wait for the map (asking again every 0.5 s), declare
the queryable ``{ns}/plan`` and only then the ``global_planner`` liveliness
token (with ``--replica NAME`` also ``global_planner.NAME``).  A query's payload is a
:class:`~common.messages.PlanRequest`; the reply is a
:class:`~common.messages.PlanResultMsg` (``reply``) or a
:class:`~common.messages.PlanError` (``reply_err``: bad_request, no_map,
bad_cell, bad_parameter, too_large, no_path).  Each plan is also published as
a :class:`~common.messages.GlobalPath` on ``{ns}/{robot}/global_path``, the robot
that asked (its request id's prefix; else ``--robot``).  Queries are answered by a
pool of one worker thread per CPU (:mod:`services.global_planner.workers`): one
robot's query never waits for another's whole colony.

Replicas: several global planners may serve one ``{ns}/plan``, each with its own
``--replica NAME``.  Each plans only the queries whose request id hashes to it among the
live replicas (:mod:`services.global_planner.replicas`): a query is planned once, the load
spreads, and a replica killed mid-plan costs its client one more attempt.  Every replica
holds the shared ``global_planner`` token (``{ns}/alive/global_planner/{zid}`` names its
session: the holders the local planner takes plans from) and its own
``global_planner.NAME`` token (what ``antnav up`` waits for).

``ServiceStatus`` on ``{ns}/status/global_planner`` (``{ns}/status/global_planner.NAME``
for a replica) twice a second carries the bus counters plus
``requests``, ``plans``, ``plan_errors:<code>``, ``fallbacks:astar`` (ACO requests
answered with an A* path because the map makes the colony too costly: the reply's
``algorithm`` says ``astar``; see :mod:`services.global_planner.server`),
``map_revision``, ``map_updates_applied``, ``workers``, ``queue_depth``,
``queue_peak``, ``in_flight``, ``queries_dropped``, and ``replicas`` (the live replicas it
sees, itself included), ``queries_taken``, ``queries_left`` (to another replica).

Exit status: 0 after SIGINT/SIGTERM, 1 if the bus cannot be joined, 2 for bad
arguments (one line on stderr).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import time
from collections.abc import Sequence

from common.bus import (
    BusCounters,
    BusOptions,
    TokenHolders,
    add_bus_arguments,
    declare_alive,
    describe,
    install_signal_handlers,
    open_session,
    options_from_args,
)
from common.heap import freeze_startup_heap
from common.process_exit import exit_process
from common.service_main import service_main
from common.service_status import StatusReporter
from common.topics import global_planner_service
from services.global_planner.paths_out import RobotPaths
from services.global_planner.replicas import ReplicaShare
from services.global_planner.server import MapFollower, MapHolder, PlannerServer
from services.global_planner.workers import PlanWorkers

SERVICE = "global_planner"
MAP_RETRY_S = 0.5
WAITING_LOG_PERIOD_S = 5.0

log = logging.getLogger("antnav.global_planner")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m services.global_planner",
        description="Answer global-plan queries (A*, ACO, improved ACO) on the bus.",
        allow_abbrev=False,
    )
    add_bus_arguments(parser)
    parser.add_argument(
        "--replica",
        metavar="NAME",
        help="one of several global planners on the same {ns}/plan: a name unique among "
        "them (status on {ns}/status/global_planner.NAME); default: the only planner",
    )
    return parser


def prepare(args: argparse.Namespace) -> tuple[BusOptions, str]:
    """The bus options and this planner's status name, checked before the bus is joined."""
    return options_from_args(args), global_planner_service(args.replica)


def run(options: BusOptions, service: str = SERVICE) -> int:
    """Serve plans as ``service`` (``global_planner.NAME`` for a replica) until
    SIGINT/SIGTERM; the exit status."""
    topics = options.topics
    shutdown = install_signal_handlers()
    began = time.perf_counter()
    with open_session(options) as session:
        counters = BusCounters()
        paths = RobotPaths(session, topics, counters)
        maps = MapHolder()
        server = PlannerServer(maps, topics, counters=counters, on_path=paths.publish)
        workers = PlanWorkers(server.handle_query)
        follower = MapFollower(session, topics, maps, counters=counters)
        replicas = TokenHolders(session, topics, SERVICE)
        share = ReplicaShare(str(session.info.zid()), replicas, workers.submit)

        def status_counters() -> dict[str, int]:
            return {**server.status_counters(), **workers.counters(), **share.counters()}

        with StatusReporter(session, topics, service, counters, status_counters) as status:
            follower.request()

            from services.global_planner.planner import warm_up

            warm_began = time.perf_counter()
            warm_up()
            log.info("planning kernels ready in %.2f s", time.perf_counter() - warm_began)

            last_log = time.monotonic()
            while not maps.ready.wait(MAP_RETRY_S):
                if shutdown.is_set():
                    break
                if time.monotonic() - last_log >= WAITING_LOG_PERIOD_S:
                    log.info("waiting for the map on %s", topics.map)
                    last_log = time.monotonic()
                follower.request()
            if not shutdown.is_set():
                # not complete: each replica answers only its share, so clients ask them all
                queryable = session.declare_queryable(topics.plan, share.submit, complete=False)
                with declare_alive(session, topics, SERVICE), contextlib.ExitStack() as tokens:
                    if service != SERVICE:
                        tokens.enter_context(declare_alive(session, topics, service))
                    held = maps.snapshot()
                    assert held is not None
                    log.info(
                        "%s answering %s on map revision %d (%d×%d), ready %.2f s after start (%s)",
                        service,
                        topics.plan,
                        held.revision,
                        held.grid.rows,
                        held.grid.cols,
                        time.perf_counter() - began,
                        describe(options),
                    )
                    freeze_startup_heap()
                    status.set_state("ready")
                    while not shutdown.wait(MAP_RETRY_S):
                        pass
                queryable.undeclare()
            workers.shutdown()
        replicas.undeclare()
        follower.undeclare()
        paths.undeclare()
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return service_main(
        SERVICE, argv, build_parser(), prepare, lambda _args, prepared: run(*prepared)
    )


if __name__ == "__main__":
    exit_process(main())
