"""Pieces the simulator and local planner service tests share: a map server and a global
planner to talk to."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager

import zenoh

from antnav.mission import InProcessGlobalPlanner
from common.bus import LocalHub, Publisher, declare_alive
from common.grid import OccupancyGrid
from common.messages import (
    GlobalPath,
    MapMsg,
    MessageError,
    PlanError,
    PlanRequest,
    PlanResultMsg,
    decode,
    encode,
    map_to_msg,
)
from tests.services.helpers import REPO, run_service

REAL_GLOBAL_PLANNER = (REPO / "services" / "global_planner" / "__main__.py").is_file()


class MapServerStandIn:
    """The map server's part played by the test's hub session: it holds the ``map_server``
    token (the services take the map only from its holder), answers ``{ns}/map`` with the
    latest map and publishes each new one (:meth:`publish`)."""

    def __init__(self, hub: LocalHub, grid: OccupancyGrid) -> None:
        topics = hub.bus.topics
        self._lock = threading.Lock()
        self._payload = encode(map_to_msg(grid, revision=0))
        self._publisher = Publisher(hub.session, topics.map, MapMsg)
        self._queryable = hub.session.declare_queryable(topics.map, self._on_query)
        self._token = declare_alive(hub.session, topics, "map_server")
        self._key = topics.map

    def _on_query(self, query: zenoh.Query) -> None:
        with self._lock:
            payload = self._payload
        query.reply(self._key, payload)

    def publish(self, grid: OccupancyGrid, revision: int) -> None:
        """Replace the map (as the map server does when its file changes)."""
        msg = map_to_msg(grid, revision=revision)
        with self._lock:
            self._payload = encode(msg)
        self._publisher.publish(msg)

    def close(self) -> None:
        self._token.undeclare()
        self._queryable.undeclare()
        self._publisher.undeclare()


@contextmanager
def serve_map(hub: LocalHub, grid: OccupancyGrid) -> Iterator[MapServerStandIn]:
    """A :class:`MapServerStandIn` for the duration of the block."""
    server = MapServerStandIn(hub, grid)
    try:
        yield server
    finally:
        server.close()


@contextmanager
def fake_global_planner(hub: LocalHub, grid: OccupancyGrid) -> Iterator[None]:
    """The protocol's global planner in the test process: answers ``{ns}/plan`` with
    :func:`services.global_planner.planner.plan` and publishes each plan's GlobalPath."""
    topics = hub.bus.topics
    planner = InProcessGlobalPlanner(grid)
    paths = Publisher(hub.session, topics.global_path, GlobalPath)

    def on_query(query: zenoh.Query) -> None:
        try:
            request = decode(query.payload.to_bytes() if query.payload else b"", PlanRequest)
        except MessageError as err:
            query.reply_err(encode(PlanError(request_id="", code="bad_request", message=str(err))))
            return
        reply, path = planner.answer(request)
        if path is not None:
            paths.publish(path)
        if isinstance(reply, PlanResultMsg):
            query.reply(topics.plan, encode(reply))
        elif reply is not None:
            query.reply_err(encode(reply))

    queryable = hub.session.declare_queryable(topics.plan, on_query)
    token = declare_alive(hub.session, topics, "global_planner")
    try:
        yield
    finally:
        token.undeclare()
        queryable.undeclare()
        paths.undeclare()


@contextmanager
def global_planner(hub: LocalHub, grid: OccupancyGrid) -> Iterator[None]:
    """The real ``services.global_planner`` process when it exists, else the fake one
    (the real one gets its map from the test's ``{ns}/map`` queryable)."""
    if REAL_GLOBAL_PLANNER:
        with run_service("services.global_planner", [], hub):
            yield
    else:
        with fake_global_planner(hub, grid):
            yield
