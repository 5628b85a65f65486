"""One process's subscriptions to the map tiles' plans, shared by every robot it hosts.

In realtime each robot hears the plans of the nine tiles around it
(:mod:`services.local_planner.peer_tiles`).  Subscribed robot by robot, a process
hosting 16 robots took each plan off up to 16 rings, checked its sender 16 times and
handed it on 16 times: 272 samples a tick for the 32-robot warehouse fleet's 17 plans
a robot, about a fifth of the process's interpreter time (py-spy, session 17).  Here
the process subscribes once to each tile any of its robots wants, takes each plan off
once, checks its sender once, and hands it to every hosted robot whose nine tiles hold
that tile — not to the robot that sent it.  Whoever polls first delivers to all; the
others find nothing new.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from functools import partial

import zenoh

from common.bus import BusCounters, TokenHolders, TokenHoldersByKey, TypedSubscriber
from common.messages import LocalPlan
from common.topics import Topics, local_planner_service

Tile = tuple[int, int]
Deliver = Callable[[str, LocalPlan], None]
"""A hosted robot's handler: (the sending robot's name, its plan)."""


@dataclass(frozen=True)
class _Member:
    tiles: frozenset[Tile]
    deliver: Deliver


class TileExchange:
    """The tile subscriptions of one session, and the robots that listen to them."""

    def __init__(
        self,
        session: zenoh.Session,
        topics: Topics,
        senders: TokenHoldersByKey,
        counters: BusCounters,
        ring: int,
        ignored_key: Callable[[str], bool] | None = None,
        owned: Sequence[TokenHolders] = (),
    ) -> None:
        """``senders``: who may put a plan on a tile key (by the robot the key names);
        ``ignored_key``: keys dropped before that check (a single robot's own plans);
        ``owned``: token watchers this exchange undeclares when closed."""
        self.counters = counters
        """Plans refused on the tile keys (a stranger's, a malformed one): the process's."""
        self._session = session
        self._topics = topics
        self._senders = senders
        self._ring = ring
        self._ignored_key = ignored_key
        self._owned = list(owned)
        self._lock = threading.Lock()
        self._members: dict[str, _Member] = {}
        self._subscribers: dict[Tile, TypedSubscriber[LocalPlan]] = {}

    @classmethod
    def for_fleet(
        cls, session: zenoh.Session, topics: Topics, fleet: Iterable[str]
    ) -> TileExchange:
        """An exchange for the robots one process hosts: a plan counts as sent when its
        session holds the token of the fleet robot its key names (hosted ones too: they
        hear each other)."""
        holders = {name: TokenHolders(session, topics, local_planner_service(name))
                   for name in fleet}  # fmt: skip
        senders = TokenHoldersByKey(
            holders, topics.robot_of_near_plan, "local planner the key names"
        )
        ring = max(8, 2 * len(holders))
        return cls(session, topics, senders, BusCounters(), ring, owned=list(holders.values()))

    @property
    def subscribed(self) -> int:
        """How many tiles the process subscribes to now."""
        with self._lock:
            return len(self._subscribers)

    def follow(self, robot: str, tiles: Iterable[Tile], deliver: Deliver) -> None:
        """``robot`` listens to ``tiles`` now (instead of the tiles it listened to)."""
        with self._lock:
            self._members[robot] = _Member(frozenset(tiles), deliver)
            self._resubscribe()

    def leave(self, robot: str) -> None:
        """``robot`` listens to no tile any more."""
        with self._lock:
            if self._members.pop(robot, None) is not None:
                self._resubscribe()

    def _resubscribe(self) -> None:
        wanted = frozenset().union(*(member.tiles for member in self._members.values()))
        for old in [tile for tile in self._subscribers if tile not in wanted]:
            self._subscribers.pop(old).undeclare()
        for new in sorted(wanted - self._subscribers.keys()):
            self._subscribers[new] = TypedSubscriber(
                self._session,
                self._topics.near_plans(new),
                LocalPlan,
                partial(self._dispatch, new),
                counters=self.counters,
                senders=self._senders,
                polled=self._ring,
                keyed=True,
                ignored_key=self._ignored_key,
            )

    def _dispatch(self, tile: Tile, key: str, msg: LocalPlan) -> None:
        """One plan off ``tile``'s ring (under the lock, from :meth:`poll`)."""
        sender = self._topics.robot_of_near_plan(key)
        if sender is None:
            return
        for name, member in self._members.items():
            if name != sender and tile in member.tiles:
                member.deliver(sender, msg)

    def poll(self) -> int:
        """Hand every plan that came since the last poll to the robots listening to its
        tile; how many came (each counted once, however many robots it went to)."""
        with self._lock:
            return sum(subscriber.poll() for subscriber in self._subscribers.values())

    def close(self) -> None:
        """Undeclare every subscription and token watcher."""
        with self._lock:
            self._members.clear()
            for subscriber in self._subscribers.values():
                subscriber.undeclare()
            self._subscribers.clear()
            for holders in self._owned:
                holders.undeclare()
            self._owned.clear()


__all__ = ["Deliver", "Tile", "TileExchange"]
