"""Keeping the planner's map current from the bus: the map server's publications, and
a query for the whole map at start and after a missed update."""

from __future__ import annotations

import logging

import zenoh

from common.bus import FOREIGN, BusCounters, TokenHolders, TypedSubscriber
from common.messages import MapMsg, MapUpdate, MessageError, decode
from common.topics import Topics
from services.global_planner.map_holder import MapHolder

log = logging.getLogger("antnav.global_planner")

MAP_QUERY_TIMEOUT_S = 2.0
MAP_SERVER = "map_server"


class MapFollower:
    """Keeps a :class:`MapHolder` current from the bus: subscribes to ``{ns}/map`` and
    ``{ns}/map/updates`` and queries ``{ns}/map`` (at start, and after a missed update)."""

    def __init__(
        self,
        session: zenoh.Session,
        topics: Topics,
        maps: MapHolder,
        *,
        counters: BusCounters | None = None,
    ) -> None:
        self.session = session
        self.topics = topics
        self.maps = maps
        self.counters = counters
        self.queries = 0
        # The map has one authority: whoever holds the map server's token (issue 9).
        self.servers = TokenHolders(session, topics, MAP_SERVER)
        self._subscribers: list[TypedSubscriber[MapMsg] | TypedSubscriber[MapUpdate]] = [
            TypedSubscriber(
                session,
                topics.map,
                MapMsg,
                self.maps.on_map,
                counters=counters,
                logger=log,
                senders=self.servers,
            ),
            TypedSubscriber(
                session,
                topics.map_updates,
                MapUpdate,
                self._on_update,
                counters=counters,
                logger=log,
                senders=self.servers,
            ),
        ]

    def request(self) -> None:
        """Ask the map server for the whole map (answered asynchronously).

        Waits (up to the query timeout) until the map server's token is known, so its
        answer is not taken for a stranger's."""
        self.servers.wait(MAP_QUERY_TIMEOUT_S)
        self.queries += 1
        self.session.get(self.topics.map, self._on_reply, timeout=MAP_QUERY_TIMEOUT_S)

    def _on_update(self, update: MapUpdate) -> None:
        if self.maps.on_update(update) == "gap":
            log.info("missed a map update (got revision %d): fetching the map", update.revision)
            self.request()

    def _on_reply(self, reply: zenoh.Reply) -> None:
        try:
            sample = reply.ok
            if sample is None:
                return
            if not self.servers.replied(reply):
                if self.counters is not None:
                    self.counters.add_rejected(str(sample.key_expr), FOREIGN)
                log.warning("ignored a map reply from a session that is not the map server")
                return
            try:
                msg = decode(sample.payload.to_bytes(), MapMsg)
            except MessageError as err:
                if self.counters is not None:
                    self.counters.add_rejected(str(sample.key_expr))
                log.warning("rejected a map reply on %s: %s", sample.key_expr, err)
                return
            self.maps.on_map(msg, from_query=True)
        except Exception:  # never raise into Zenoh
            log.exception("could not take a map reply")

    def undeclare(self) -> None:
        for subscriber in self._subscribers:
            subscriber.undeclare()
        self.servers.undeclare()
