"""Several global planners on one ``{ns}/plan``: which replica answers which query.

Every replica declares ``{ns}/plan`` as an ordinary (not *complete*) queryable and the local
planner asks with ``QueryTarget.ALL``, so each query reaches every replica.  A replica takes
a query only when the query's request id *rendezvous-hashes* to it among the live replicas
(the holders of the ``global_planner`` liveliness token, ``{ns}/alive/global_planner/{zid}``,
plus itself); the others drop it at once (a final with no reply).  So each query is planned
by one replica, the load spreads by request id, and every replica decides alone, from the
tokens it sees, with no coordination.

Why not Zenoh's own routing: with complete queryables and ``BEST_MATCHING`` the router
(eclipse-zenoh 1.10) sends every query to the first complete queryable of its route, the
same replica each time (40 of 40 queries in a measurement); the other one only stands by.

A replica killed while it plans: the router ends its pending queries at once (the get
returns with no reply, measured: the instant of the SIGKILL), its token goes, and the
client's next attempt (it asks again with a back-off) hashes among the replicas left.
While views differ (a replica joining or leaving), a query may be planned twice (the
client takes the first reply; duplicates are harmless) or by nobody (the client asks
again).  The same request id always goes to the same replica while the set is unchanged.
"""

from __future__ import annotations

import hashlib
import threading
from collections.abc import Callable, Iterable

import zenoh

from common.bus import TokenHolders
from services.global_planner.plan_requests import request_id_of

SCORE_BYTES = 8


def ownership_key(payload: bytes | None) -> str:
    """What a query is hashed by: its request id, else (unreadable, no id) its payload's digest,
    so every replica picks the same one to answer even a bad request."""
    if payload is None:
        return ""
    request_id = request_id_of(payload)
    if request_id:
        return request_id
    return "payload:" + hashlib.blake2b(payload, digest_size=16).hexdigest()


def owner_of(key: str, replicas: Iterable[str]) -> str:
    """The replica (a Zenoh id) that answers ``key``: highest random weight (rendezvous)
    hashing, so a replica leaving moves only its own keys.  ValueError for no replicas."""
    candidates = sorted(set(replicas))
    if not candidates:
        raise ValueError("no replica to own the query")
    return max(candidates, key=lambda zid: _score(key, zid))


def _score(key: str, zid: str) -> bytes:
    return hashlib.blake2b(f"{zid}\n{key}".encode(), digest_size=SCORE_BYTES).digest()


class ReplicaShare:
    """The queryable's callback: ``take(query)`` for this replica's share, drop the rest.

    ``replicas`` holds the ``global_planner`` token's holders (this replica's own token
    among them once declared); ``own_zid`` always counts, so a replica whose own token has
    not come back yet still answers its share (and a lone one answers everything).
    """

    def __init__(
        self, own_zid: str, replicas: TokenHolders, take: Callable[[zenoh.Query], None]
    ) -> None:
        self.own_zid = own_zid
        self._replicas = replicas
        self._take = take
        self._lock = threading.Lock()
        self.taken = 0
        self.left = 0

    def live(self) -> frozenset[str]:
        """The replicas this one sees now, itself included."""
        return self._replicas.zids | {self.own_zid}

    def submit(self, query: zenoh.Query) -> None:
        payload = query.payload
        key = ownership_key(None if payload is None else payload.to_bytes())
        mine = owner_of(key, self.live()) == self.own_zid
        with self._lock:
            if mine:
                self.taken += 1
            else:
                self.left += 1
        if mine:
            self._take(query)
        else:
            query.drop()  # another replica's: finalised here, with no reply

    def counters(self) -> dict[str, int]:
        """``replicas`` (seen live, itself included), ``queries_taken``, ``queries_left``
        (for another replica)."""
        with self._lock:
            taken, left = self.taken, self.left
        return {"replicas": len(self.live()), "queries_taken": taken, "queries_left": left}


__all__ = ["ReplicaShare", "owner_of", "ownership_key"]
