"""The fleet's announced trajectories on the bus, for one robot's local planner (issue 11).

:class:`PeerLinks` subscribes every other fleet robot's ``{ns}/{name}/local_plan``,
trusted only from the holder of ``local_planner.{name}``'s liveliness token, and hands
them to the core's :class:`~services.local_planner.behaviours.cooperation.PeerPlans`
(it keeps two per robot, so a flood costs nothing).  The plans wait in a small ring per
peer (the newest :data:`PEER_PLAN_RING` of them) and are taken on the control thread
right before each step (:meth:`PeerLinks.wait`): a fleet of N robots sends each robot
N - 1 plans a tick, and a Zenoh thread taking the interpreter lock for each of them cost
a thread switch each on a loaded machine (32 robots on 2 cores: the cooperative
planners' CPU was 2.5× the anonymous ones').  In lockstep the step waits until the
fleet's plans of the tick before are in.  In realtime the robot subscribes to the map
tiles around it instead of to every peer (:mod:`services.local_planner.peer_tiles`).
"""

from __future__ import annotations

import functools
import time

import zenoh

from common.bus import BusCounters, TokenHolders, TokenHoldersByKey, TypedSubscriber
from common.messages import LocalPlan, Odometry
from common.topics import Topics, local_planner_service
from services.local_planner.core import LocalPlannerCore
from services.local_planner.peer_tiles import NearPlanLinks, tile_side_m
from services.local_planner.tile_exchange import TileExchange

PEER_PLAN_WAIT_S = 0.25
"""In lockstep, how long a tick waits for the fleet's plans of the tick before (see
``PeerPlans.wait_for_tick``)."""
PEER_PLAN_RING = 4
"""Plans kept per peer between two steps (the newest; one comes per tick)."""
PEER_PLAN_POLL_S = 0.0005
"""In lockstep, how often a step that waits for plans looks again."""


class PeerLinks:
    """Subscriptions to the other robots' plans (none when cooperation is off): one per
    peer in lockstep (and before the clock says), the tiles around the robot in realtime
    (:mod:`services.local_planner.peer_tiles`)."""

    def __init__(
        self,
        session: zenoh.Session,
        topics: Topics,
        core: LocalPlannerCore,
        counters: BusCounters,
        tiles: TileExchange | None = None,
    ) -> None:
        """``tiles``: the process's tile subscriptions (hosted robots share them); None:
        the robot's own."""
        self.core = core
        self._tiles = tiles
        self.late = 0
        """Lockstep ticks stepped before every plan of the tick before came."""
        self._session = session
        self._topics = topics
        self._counters = counters
        self._holders: dict[str, TokenHolders] = {}
        self._subscribers: list[TypedSubscriber[LocalPlan]] = []
        self.near: NearPlanLinks | None = None
        """The tile subscriptions, while the clock runs in realtime."""
        if not core.peers.enabled:
            return
        peers = [peer for peer in core.settings.fleet if peer != core.settings.robot]
        for peer in peers:
            self._holders[peer] = TokenHolders(session, topics, local_planner_service(peer))
        self._by_key = TokenHoldersByKey(
            self._holders, topics.robot_of_near_plan, "local planner the key names"
        )
        self._side_m = tile_side_m(core.peer_reach_m, core.announced_reach_m)
        self._subscribe_each()

    def _subscribe_each(self) -> None:
        for peer, holders in self._holders.items():
            self._subscribers.append(
                TypedSubscriber(
                    self._session,
                    Topics(self._topics.namespace, peer).local_plan,
                    LocalPlan,
                    functools.partial(self.core.on_peer_plan, peer),
                    counters=self._counters,
                    senders=holders,
                    polled=PEER_PLAN_RING,
                )
            )

    def _use_tiles(self, realtime: bool) -> None:
        """Switch between one subscription per peer and the tiles."""
        if realtime and self.near is None:
            for subscriber in self._subscribers:
                subscriber.undeclare()
            self._subscribers.clear()
            self.near = NearPlanLinks(
                self._session, self._topics, self._by_key, self.core.on_peer_plan,
                self._counters, self._side_m, max(8, 2 * len(self._holders)), self._tiles,
            )  # fmt: skip
        elif not realtime and self.near is not None:
            self.near.undeclare()
            self.near = None
            self._subscribe_each()

    @property
    def tiles(self) -> int:
        """How many map tiles the robot hears the fleet's plans from (0: every peer's key)."""
        return 0 if self.near is None else self.near.subscribed

    def shared_counters(self) -> dict[str, int]:
        """What the process's tile subscriptions refused (every hosted robot reports the
        same: the process's, not the robot's); empty when the robot has its own."""
        return {} if self._tiles is None else self._tiles.counters.as_status_counters()

    def poll(self) -> int:
        """Hand every plan that came since the last poll to the core; how many came."""
        taken = sum(subscriber.poll() for subscriber in self._subscribers)
        return taken + (self.near.poll() if self.near is not None else 0)

    def wait(self, odom: Odometry, clock_mode: str | None) -> None:
        """Before stepping ``odom``'s tick: the plans that came; in lockstep, until the
        fleet's plans of the tick before are in (or :data:`PEER_PLAN_WAIT_S` passed)."""
        if not self._holders:
            return
        self._use_tiles(clock_mode == "realtime")
        if self.near is not None:
            self.near.follow(odom.x, odom.y)
        self.poll()
        tick = odom.tick
        if clock_mode != "lockstep" or tick <= 0:
            return
        deadline = time.monotonic() + PEER_PLAN_WAIT_S
        while not self.core.peers.wait_for_tick(tick - 1, 0.0):
            if time.monotonic() >= deadline:  # also under a flood that keeps every poll busy
                self.late += 1
                return
            if self.poll() == 0:
                time.sleep(PEER_PLAN_POLL_S)

    def announce(self, plan: LocalPlan, payload: bytes | None = None) -> None:
        """In realtime, this robot's plan on its tile's key too (see :meth:`wait`);
        ``payload``: the plan already encoded."""
        if self.near is not None:
            self.near.announce(plan, payload)

    def close(self) -> None:
        if self.near is not None:
            self.near.undeclare()
        for subscriber in self._subscribers:
            subscriber.undeclare()
        for holders in self._holders.values():
            holders.undeclare()


__all__ = ["PEER_PLAN_POLL_S", "PEER_PLAN_RING", "PEER_PLAN_WAIT_S", "PeerLinks"]
