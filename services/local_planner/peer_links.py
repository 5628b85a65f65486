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
fleet's plans of the tick before are in.
"""

from __future__ import annotations

import functools
import time

import zenoh

from common.bus import BusCounters, TokenHolders, TypedSubscriber
from common.messages import LocalPlan
from common.topics import Topics, local_planner_service
from services.local_planner.core import LocalPlannerCore

PEER_PLAN_WAIT_S = 0.25
"""In lockstep, how long a tick waits for the fleet's plans of the tick before (see
``PeerPlans.wait_for_tick``)."""
PEER_PLAN_RING = 4
"""Plans kept per peer between two steps (the newest; one comes per tick)."""
PEER_PLAN_POLL_S = 0.0005
"""In lockstep, how often a step that waits for plans looks again."""


class PeerLinks:
    """Subscriptions to the other robots' plans (none when cooperation is off)."""

    def __init__(
        self,
        session: zenoh.Session,
        topics: Topics,
        core: LocalPlannerCore,
        counters: BusCounters,
    ) -> None:
        self.core = core
        self.late = 0
        """Lockstep ticks stepped before every plan of the tick before came."""
        self._holders: list[TokenHolders] = []
        self._subscribers: list[TypedSubscriber[LocalPlan]] = []
        if not core.peers.enabled:
            return
        for peer in core.settings.fleet:
            if peer == core.settings.robot:
                continue
            holders = TokenHolders(session, topics, local_planner_service(peer))
            self._holders.append(holders)
            self._subscribers.append(
                TypedSubscriber(
                    session,
                    Topics(topics.namespace, peer).local_plan,
                    LocalPlan,
                    functools.partial(core.on_peer_plan, peer),
                    counters=counters,
                    senders=holders,
                    polled=PEER_PLAN_RING,
                )
            )

    def poll(self) -> int:
        """Hand every plan that came since the last poll to the core; how many came."""
        return sum(subscriber.poll() for subscriber in self._subscribers)

    def wait(self, tick: int, clock_mode: str | None) -> None:
        """Before stepping ``tick``: the plans that came; in lockstep, until the fleet's
        plans of ``tick - 1`` are in (or :data:`PEER_PLAN_WAIT_S` passed)."""
        self.poll()
        if clock_mode != "lockstep" or not self._subscribers or tick <= 0:
            return
        deadline = time.monotonic() + PEER_PLAN_WAIT_S
        while not self.core.peers.wait_for_tick(tick - 1, 0.0):
            if time.monotonic() >= deadline:  # also under a flood that keeps every poll busy
                self.late += 1
                return
            if self.poll() == 0:
                time.sleep(PEER_PLAN_POLL_S)

    def close(self) -> None:
        for holders in self._holders:
            holders.undeclare()
        for subscriber in self._subscribers:
            subscriber.undeclare()


__all__ = ["PEER_PLAN_POLL_S", "PEER_PLAN_RING", "PEER_PLAN_WAIT_S", "PeerLinks"]
