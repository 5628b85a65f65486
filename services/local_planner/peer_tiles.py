"""The fleet's announced plans by map tile: in realtime a robot hears only the robots near it.

Every robot of a cooperative fleet announces its local plan on ``{ns}/NAME/local_plan``
and, in realtime, a copy on the key of the map tile it stands in,
``{ns}/@near/X/Y/NAME`` (:meth:`common.topics.Topics.near_plan`; the verbatim ``@near``
chunk keeps the copies away from ``{ns}/**``, so the recorder and viewers get each plan
once).  A robot listens to the 3 × 3 tiles around its own and moves on when it changes
tile (:class:`NearPlanLinks`); the robots one process hosts share one subscription per
tile (:mod:`services.local_planner.tile_exchange`).

Why: subscribed to every peer, each of N robots received N - 1 plans a tick — in the
32-robot realtime fleet on 2 cores about 0.9 ms of each planner's ~2 ms a tick (poll,
decode, sender check, keep), and the hub routed N² plans a tick.  A plan only matters
to the robots it can meet: :meth:`PeerPlans.predict` drops a peer whose announced route
stays farther than ``peer_reach_m`` (+ its radius) from the robot.  The tile side is
that reach plus an announced route's length plus :data:`TILE_MARGIN_M` (peer radii, the
plan's age), so every peer ``predict`` would keep stands in one of the nine tiles: the
prediction is the one the full subscription gives (``tests/local_planner/test_peer_tiles.py``
checks the cover).  Lockstep keeps one subscription per peer: it waits for every plan
of the tick before, and a peer that left the tiles would be waited for.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import zenoh

from common.bus import BusCounters, Publisher, TokenHoldersByKey
from common.messages import LocalPlan
from common.topics import Topics
from services.local_planner.tile_exchange import Tile, TileExchange

TILE_MARGIN_M = 1.5
"""Added to the tile side beyond reach and route length: the peers' radii (up to 1 m
beyond this robot's) and how far a robot moves while its plan is on its way."""
PUBLISHERS_KEPT = 4
"""Tile keys a robot keeps a publisher for (it moves on; a new one is declared)."""


def tile_side_m(peer_reach_m: float, announced_reach_m: float) -> float:
    """The side of a tile: reach + an announced route's length + the margin."""
    return peer_reach_m + announced_reach_m + TILE_MARGIN_M


def tile_of(x_m: float, y_m: float, side_m: float) -> Tile:
    """The tile holding (x, y) in the map frame (floor, so negative positions work too)."""
    return (math.floor(x_m / side_m), math.floor(y_m / side_m))


def tiles_around(tile: Tile) -> list[Tile]:
    """``tile`` and its eight neighbours: every point within one side of any point in
    ``tile`` (Chebyshev distance) lies in one of them."""
    return [(tile[0] + dx, tile[1] + dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)]


class NearPlanLinks:
    """The robot's nine tiles in the process's :class:`TileExchange`, and its own tile
    announcements."""

    def __init__(
        self,
        session: zenoh.Session,
        topics: Topics,
        senders: TokenHoldersByKey,
        on_plan: Callable[[str, LocalPlan], None],
        counters: BusCounters,
        side_m: float,
        ring: int,
        exchange: TileExchange | None = None,
    ) -> None:
        """``exchange``: the process's (hosted robots share one); None: one of its own,
        with this robot's ``senders``, ``counters`` and ``ring``."""
        self.side_m = side_m
        self.tile: Tile | None = None
        self._session = session
        self._topics = topics
        self._on_plan = on_plan
        self._own_suffix = f"/{topics.robot}"
        self._owns_exchange = exchange is None
        self._exchange = exchange or TileExchange(
            # Its own plan goes on its tile too: not a peer's.  Not by origin (the robots
            # one process hosts share its session, and hear each other).
            session, topics, senders, counters, ring, ignored_key=self._own_key,
        )  # fmt: skip
        self._publishers: dict[Tile, Publisher[LocalPlan]] = {}

    def follow(self, x_m: float, y_m: float) -> None:
        """Listen to the tiles around (x, y), leaving those no longer around."""
        tile = tile_of(x_m, y_m, self.side_m)
        if tile == self.tile:
            return
        self._exchange.follow(self._topics.robot, tiles_around(tile), self._on_plan)
        self.tile = tile

    @property
    def subscribed(self) -> int:
        """How many tiles the robot listens to now."""
        return 0 if self.tile is None else len(tiles_around(self.tile))

    def _own_key(self, key: str) -> bool:
        """Its own announcement: a tile key ends in the sender's name (no '/' in names)."""
        return key.endswith(self._own_suffix)

    def poll(self) -> int:
        """Hand every plan that came since the last poll on (to every robot of the
        exchange); how many came."""
        return self._exchange.poll()

    def announce(self, plan: LocalPlan, payload: bytes | None = None) -> None:
        """Put this robot's ``plan`` (``payload``: already encoded) on the key of the tile
        its first pose is in."""
        if not plan.poses:
            return
        x, y, _ = plan.poses[0]
        tile = tile_of(x, y, self.side_m)
        publisher = self._publishers.pop(tile, None)
        if publisher is None:
            publisher = Publisher(self._session, self._topics.near_plan(tile), LocalPlan)
            if len(self._publishers) >= PUBLISHERS_KEPT:
                self._publishers.pop(next(iter(self._publishers))).undeclare()
        self._publishers[tile] = publisher  # the newest last: the oldest goes first
        publisher.publish(plan, payload)

    def close(self) -> None:
        """Leave the tiles (the robot may listen again with :meth:`follow`)."""
        self._exchange.leave(self._topics.robot)
        self.tile = None

    def undeclare(self) -> None:
        """:meth:`close`, and the tile publishers too."""
        self.close()
        if self._owns_exchange:
            self._exchange.close()
        for publisher in self._publishers.values():
            publisher.undeclare()
        self._publishers.clear()


__all__ = [
    "PUBLISHERS_KEPT",
    "TILE_MARGIN_M",
    "NearPlanLinks",
    "Tile",
    "tile_of",
    "tile_side_m",
    "tiles_around",
]
