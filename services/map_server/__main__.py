"""`python -m services.map_server (--map FILE | --scenario FILE|NAME)`: serve the map.

Loads the map (any format :func:`common.map_formats.load_map` reads, or a
scenario's static map), publishes it as a :class:`~common.messages.MapMsg` on
``{ns}/map`` once at start and answers queries on ``{ns}/map`` with the latest
one (latched: a late joiner asks for it; a query's payload means nothing to
it, so any payload, garbage included, is ignored and only counted).  Then it
announces the ``map_server`` liveliness token and polls the file(s) every
0.5 s (mtime, size, inode): when the map changed it publishes a
:class:`~common.messages.MapUpdate` on
``{ns}/map/updates`` (cells that became blocked or free, the new revision)
followed by the whole MapMsg.  A change that makes the file unreadable is
logged and the old map kept.  ``ServiceStatus`` on ``{ns}/status/map_server``
twice a second carries the published counters plus ``map_revision``,
``map_queries``, ``map_query_payloads_ignored``, ``reloads``,
``reloads_unchanged`` and ``reload_failures``.

Exit status: 0 after SIGINT/SIGTERM, 1 if the bus cannot be joined, 2 for bad
arguments or a map that cannot be read at start (one line on stderr naming the
file and line).
"""

from __future__ import annotations

import argparse
import logging
import math
import threading
from collections.abc import Sequence
from pathlib import Path

import zenoh

from common.bus import (
    BusCounters,
    BusOptions,
    Publisher,
    add_bus_arguments,
    declare_alive,
    describe,
    install_signal_handlers,
    open_session,
    options_from_args,
)
from common.heap import freeze_startup_heap
from common.messages import MapMsg, MapUpdate, Time
from common.process_exit import exit_process
from common.service_main import service_main
from common.service_status import StatusReporter
from services.map_server.core import (
    FileSignature,
    MapSource,
    MapSourceError,
    MapState,
    files_signature,
)

SERVICE = "map_server"
POLL_PERIOD_S = 0.5
MAP_ENCODING = zenoh.Encoding.APPLICATION_JSON.with_schema(MapMsg.SCHEMA)

log = logging.getLogger("antnav.map_server")


def _cell_size(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of metres, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"cell size must be a positive number, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m services.map_server",
        description="Serve the occupancy grid on the bus (latched) and publish its changes.",
        allow_abbrev=False,
    )
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument(
        "--map", metavar="FILE", help="map file: text grid, MovingAI .map, ROS .yaml"
    )
    source.add_argument(
        "--scenario",
        metavar="FILE|NAME",
        help="scenario TOML file, or a shipped scenario's name; serves its static map",
    )
    parser.add_argument(
        "--cell-size",
        type=_cell_size,
        metavar="M",
        help="cell size in metres for --map (default: the format's own)",
    )
    add_bus_arguments(parser)
    return parser


def source_from_args(args: argparse.Namespace) -> MapSource:
    """The :class:`MapSource` of the arguments; :class:`MapSourceError` for a bad choice."""
    if args.scenario is not None:
        if args.cell_size is not None:
            raise MapSourceError("--cell-size applies to --map; a scenario sets map.cell_size_m")
        from sim.scenario import ScenarioError
        from sim.shipped import resolve_scenario

        try:
            path = resolve_scenario(args.scenario)
        except ScenarioError as err:
            raise MapSourceError(str(err)) from None
        return MapSource(path, "scenario")
    return MapSource(Path(args.map), "map", args.cell_size)


class Watcher:
    """Polls the source's files and reloads the map when their signature changes."""

    def __init__(
        self, source: MapSource, state: MapState, files: tuple[Path, ...], publish: _Publish
    ) -> None:
        self.source = source
        self.state = state
        self.files = files
        self.signature: tuple[FileSignature, ...] = files_signature(files)
        self.publish = publish
        self.reloads = 0
        self.reloads_unchanged = 0
        self.reload_failures = 0

    def poll(self) -> None:
        """Reload if a watched file changed; never raises."""
        before = files_signature(self.files)
        if before == self.signature:
            return
        try:
            loaded = self.source.load()
        except MapSourceError as err:
            self.signature = before
            self.reload_failures += 1
            log.warning("%s; keeping map revision %d", err, self.state.revision)
            return
        except Exception:  # pragma: no cover - load wraps everything; stay up regardless
            self.signature = before
            self.reload_failures += 1
            log.exception("reloading %s failed; keeping the old map", self.source.describe())
            return
        if files_signature(self.files) != before:
            return  # written while we read it: read it again at the next poll
        self.files = loaded.files
        self.signature = files_signature(loaded.files)
        try:
            change = self.state.apply(loaded.grid, Time.now())
        except MapSourceError as err:
            self.reload_failures += 1
            log.warning("%s; keeping map revision %d", err, self.state.revision)
            return
        if change is None:
            self.reloads_unchanged += 1
            log.info("%s changed on disk but the map did not", self.source.describe())
            return
        self.reloads += 1
        if change.update is not None:
            log.info(
                "map revision %d: %d cells blocked, %d freed",
                change.msg.revision,
                len(change.update.added),
                len(change.update.removed),
            )
        else:
            log.info(
                "map revision %d: now %d×%d cells",
                change.msg.revision,
                change.msg.rows,
                change.msg.cols,
            )
        self.publish(change.update, change.msg)


class _Publish:
    """Publishes a change: the MapUpdate (if any) first, then the whole MapMsg."""

    def __init__(self, maps: Publisher[MapMsg], updates: Publisher[MapUpdate]) -> None:
        self.maps = maps
        self.updates = updates

    def __call__(self, update: MapUpdate | None, msg: MapMsg) -> None:
        try:
            if update is not None:
                self.updates.publish(update)
            self.maps.publish(msg)
        except Exception:
            log.exception("could not publish map revision %d", msg.revision)


def run(source: MapSource, options: BusOptions) -> int:
    """Serve the map until SIGINT/SIGTERM; the exit status."""
    loaded = source.load()
    state = MapState(loaded.grid)
    topics = options.topics
    shutdown = install_signal_handlers()
    queries = 0
    payloads_ignored = 0
    queries_lock = threading.Lock()

    def on_query(query: zenoh.Query) -> None:
        nonlocal queries, payloads_ignored
        try:
            with query:
                _, payload = state.snapshot()
                query.reply(topics.map, payload, encoding=MAP_ENCODING)
                ignored = query.payload is not None and len(query.payload) > 0
            with queries_lock:
                queries += 1
                payloads_ignored += ignored
        except Exception:  # never raise into Zenoh
            log.exception("could not answer a map query")

    with open_session(options) as session:
        counters = BusCounters()
        maps = Publisher(session, topics.map, MapMsg, counters=counters)
        updates = Publisher(session, topics.map_updates, MapUpdate, counters=counters)
        watcher = Watcher(source, state, loaded.files, _Publish(maps, updates))

        def own_counters() -> dict[str, int]:
            with queries_lock:
                answered, ignored = queries, payloads_ignored
            return {
                "map_revision": state.revision,
                "map_queries": answered,
                "map_query_payloads_ignored": ignored,
                "reloads": watcher.reloads,
                "reloads_unchanged": watcher.reloads_unchanged,
                "reload_failures": watcher.reload_failures,
            }

        with StatusReporter(session, topics, SERVICE, counters, own_counters) as status:
            queryable = session.declare_queryable(topics.map, on_query, complete=True)
            maps.publish(state.snapshot()[0])
            grid = state.grid
            with declare_alive(session, topics, SERVICE):
                log.info(
                    "serving %s (%d×%d cells of %g m) on %s (%s)",
                    source.describe(),
                    grid.rows,
                    grid.cols,
                    grid.cell_size_m,
                    topics.map,
                    describe(options),
                )
                freeze_startup_heap()
                status.set_state("ready")
                while not shutdown.wait(POLL_PERIOD_S):
                    watcher.poll()
            queryable.undeclare()
        for publisher in (maps, updates):
            publisher.undeclare()
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return service_main(
        SERVICE,
        argv,
        build_parser(),
        lambda args: (source_from_args(args), options_from_args(args)),
        lambda _args, prepared: run(*prepared),
        input_errors=(MapSourceError,),
    )


if __name__ == "__main__":
    exit_process(main())
