"""The fleet's announced trajectories on the bus, for one robot's local planner (issue 11).

:class:`PeerLinks` subscribes every other fleet robot's ``{ns}/{name}/local_plan``,
trusted only from the holder of ``local_planner.{name}``'s liveliness token, and hands
them to the core's :class:`~services.local_planner.behaviours.cooperation.PeerPlans`
(thread-safe: it keeps two per robot, so a flood costs nothing).  In lockstep,
:meth:`PeerLinks.wait` holds a tick until the fleet's plans of the tick before are in.
"""

from __future__ import annotations

import functools

import zenoh

from common.bus import BusCounters, TokenHolders, TypedSubscriber
from common.messages import LocalPlan
from common.topics import Topics, local_planner_service
from services.local_planner.core import LocalPlannerCore

PEER_PLAN_WAIT_S = 0.25
"""In lockstep, how long a tick waits for the fleet's plans of the tick before (see
``PeerPlans.wait_for_tick``)."""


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
                )
            )

    def wait(self, tick: int, clock_mode: str | None) -> None:
        """In lockstep, before stepping ``tick``: the fleet's plans of ``tick - 1``."""
        if clock_mode != "lockstep" or not self._subscribers or tick <= 0:
            return
        if not self.core.peers.wait_for_tick(tick - 1, PEER_PLAN_WAIT_S):
            self.late += 1

    def close(self) -> None:
        for holders in self._holders:
            holders.undeclare()
        for subscriber in self._subscribers:
            subscriber.undeclare()


__all__ = ["PEER_PLAN_WAIT_S", "PeerLinks"]
