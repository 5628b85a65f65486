"""`python -m services.local_planner`'s process: for each robot it hosts, the session, the
status reporter, the map wait, the liveliness token, then :class:`LocalPlannerService`'s
loop; one numba warm-up for them all.

One robot (``--robot NAME``, the default): everything on the main thread.  Several
(``--robots r1,r2,...`` of a fleet scenario): one thread per robot, each on the wire
exactly what a process of its own would be (its keys ``{ns}/{name}/...``, its service
name ``local_planner.{name}`` for liveliness and status, its own subscribers and
publishers; their DWA steps one at a time, oldest tick first, :mod:`.turns`), all on ONE
Zenoh session: one set of Zenoh's threads and one connection
to the hub for the process, and a sample several hosted robots subscribe to (a map
tile's plans, the clock) crosses the network once.  Under ``--secure`` the process
joins as one user holding every hosted robot's rights (:mod:`antnav.up_secure`).  The
kernels are compiled (or loaded) once, on the main thread, while the robots wait for
the map, and no robot declares its token before that.  A session that cannot be opened
stops the process (exit 1, as a single robot's would); so does one robot's failure.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import logging
import sys
import threading
import time
from collections.abc import Callable, Sequence
from contextlib import nullcontext

import zenoh

from common.bus import (
    BusCounters,
    BusOptions,
    declare_alive,
    describe,
    install_signal_handlers,
    open_session,
)
from common.heap import freeze_startup_heap
from common.process_exit import exit_process
from common.service_status import StatusReporter
from common.topics import local_planner_service
from services.local_planner.command_release import COMMAND_PHASE, CommandRelease
from services.local_planner.core import LocalPlannerSettings
from services.local_planner.plan_asking import FIRST_PLAN_PATIENCE_S, REPLAN_PATIENCE_S
from services.local_planner.service import LocalPlannerService
from services.local_planner.tile_exchange import TileExchange
from services.local_planner.turns import TickTurns
from services.local_planner.warm_up import warm_up

log = logging.getLogger("antnav.local_planner")

JOIN_POLL_S = 0.2
"""How often the main thread wakes while the robots' threads run (signals are handled
on the main thread between waits)."""


def run(
    args: argparse.Namespace, options: BusOptions, settings: Sequence[LocalPlannerSettings]
) -> int:
    """Serve every robot of ``settings`` until SIGINT/SIGTERM; the exit status."""
    shutdown = install_signal_handlers()
    if len(settings) == 1:
        own = dataclasses.replace(options, robot=settings[0].robot)
        return serve_robot(args, own, settings[0], shutdown, lambda: _warm_up(settings))
    # Every robot's thread ends by closing its session; the process leaves without the
    # interpreter's finalisation (common.process_exit) even when called in process.
    exit_process(_serve_robots(args, options, settings, shutdown))


def _warm_up(settings: Sequence[LocalPlannerSettings]) -> None:
    began = time.perf_counter()
    warm_up(settings[0])  # the kernels are the process's: compiled once for every robot
    frozen = freeze_startup_heap()
    log.info("DWA kernels ready in %.2f s (%d objects frozen)", time.perf_counter() - began, frozen)


def serve_robot(
    args: argparse.Namespace,
    options: BusOptions,
    settings: LocalPlannerSettings,
    shutdown: threading.Event,
    kernels_ready: Callable[[], object],
    shared: zenoh.Session | None = None,
    turns: TickTurns | None = None,
    release: CommandRelease | None = None,
    tiles: TileExchange | None = None,
) -> int:
    """One robot's local planner until ``shutdown``, on its own session or the process's
    ``shared`` one (and the hosted robots' ``turns``, command ``release`` and ``tiles``);
    ``kernels_ready`` returns once the DWA kernels are compiled (it compiles them, for a
    single robot)."""
    topics = options.topics
    service_name = local_planner_service(topics.robot)
    began = time.perf_counter()
    with _session(options, shared) as session:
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
            turns=turns,
            release=release,
            tiles=tiles,
            command_phase=getattr(args, "command_phase", COMMAND_PHASE),
        )
        try:
            # The last status, with the final counters, on every way out (a signal while
            # waiting for the map too).
            with StatusReporter(
                session, topics, service_name, counters, service.status_counters
            ) as status:
                if not service.wait_for_map():
                    return 0
                kernels_ready()
                if shutdown.is_set():
                    return 0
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


def _serve_robots(
    args: argparse.Namespace,
    options: BusOptions,
    settings: Sequence[LocalPlannerSettings],
    shutdown: threading.Event,
) -> int:
    """Each robot on a thread of its own, one session for them all (see the module
    docstring)."""
    _name_robots_in_the_log()
    with open_session(options) as session:
        return _serve_on(args, options, settings, shutdown, session)


def _serve_on(
    args: argparse.Namespace,
    options: BusOptions,
    settings: Sequence[LocalPlannerSettings],
    shutdown: threading.Event,
    session: zenoh.Session,
) -> int:
    warmed = threading.Event()
    failures: list[BaseException] = []
    turns = TickTurns()
    release = CommandRelease()  # one thread sends every hosted robot's commands
    tiles = TileExchange.for_fleet(session, options.topics, settings[0].fleet)

    def kernels_ready() -> None:
        while not warmed.wait(JOIN_POLL_S) and not shutdown.is_set():
            pass

    def serve(robot: LocalPlannerSettings) -> None:
        try:
            own = dataclasses.replace(options, robot=robot.robot)
            serve_robot(args, own, robot, shutdown, kernels_ready, session, turns, release, tiles)
        except BaseException as err:  # one robot's failure stops the process
            failures.append(err)
            shutdown.set()

    threads = [
        threading.Thread(target=serve, args=(robot,), name=robot.robot, daemon=True)
        for robot in settings
    ]
    for thread in threads:
        thread.start()
    try:
        _warm_up(settings)
    finally:
        warmed.set()
    log.info("%d robots in this process: %s", len(settings),
             ", ".join(robot.robot for robot in settings))  # fmt: skip
    for thread in threads:
        while thread.is_alive():
            thread.join(JOIN_POLL_S)
    release.close()
    tiles.close()
    if failures:
        raise failures[0]
    return 0


def _session(
    options: BusOptions, shared: zenoh.Session | None
) -> contextlib.AbstractContextManager[zenoh.Session]:
    """The process's shared session (closed by its opener), or one of the robot's own."""
    return open_session(options) if shared is None else nullcontext(shared)


def _name_robots_in_the_log() -> None:
    """Each line says which robot's planner wrote it (``local_planner.r1: ...``)."""
    formatter = logging.Formatter("local_planner.%(threadName)s: %(message)s")
    for handler in logging.getLogger().handlers:
        handler.setFormatter(formatter)
    if not logging.getLogger().handlers:  # pragma: no cover - service_main configures it
        logging.basicConfig(level=logging.INFO, stream=sys.stderr)


__all__ = ["run", "serve_robot"]
