"""The fleet's plans by map tile (services/local_planner/peer_tiles.py): the nine tiles
around a robot hold every peer its prediction keeps, and over a real Zenoh hub a robot
hears the plans of those tiles only, from the robot each key names only."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np
import pytest

from common.bus import (
    FOREIGN,
    BusCounters,
    Publisher,
    TokenHolders,
    TokenHoldersByKey,
    declare_alive,
    open_local_hub,
    unique_namespace,
)
from common.bus.session import open_unwatched_session
from common.messages import LocalPlan, Time
from common.topics import Topics, local_planner_service
from services.local_planner.behaviours.cooperation import PeerPlans
from services.local_planner.config.navigator_sections import CooperationConfig
from services.local_planner.peer_tiles import (
    NearPlanLinks,
    tile_of,
    tile_side_m,
    tiles_around,
)
from services.local_planner.tile_exchange import TileExchange

REACH_M, ROUTE_M = 4.2, 1.5  # a fleet at 0.5 m/s with a 3 s window, radius 0.2 m
WAIT_S = 30.0


def _plan(x: float, y: float, heading: float, tick: int = 1, radius_m: float = 0.2) -> LocalPlan:
    """A straight announced route of ROUTE_M from (x, y) along ``heading``."""
    steps = np.linspace(0.0, ROUTE_M, 31)
    poses = [(x + d * np.cos(heading), y + d * np.sin(heading), heading) for d in steps]
    return LocalPlan(
        stamp=Time(sec=tick, nsec=0), tick=tick, poses=[tuple(map(float, p)) for p in poses],
        admissible=1, samples=1, step_s=0.1, radius_m=radius_m,
    )  # fmt: skip


def test_every_peer_the_prediction_keeps_stands_in_one_of_the_nine_tiles() -> None:
    side = tile_side_m(REACH_M, ROUTE_M)
    rng = np.random.default_rng(7)
    kept = 0
    for _ in range(4000):
        me = rng.uniform(-30.0, 30.0, 2)
        other = me + rng.uniform(-2 * side, 2 * side, 2)
        radius = float(rng.uniform(0.1, 1.0))
        plan = _plan(float(other[0]), float(other[1]), float(rng.uniform(-np.pi, np.pi)),
                     radius_m=radius)  # fmt: skip
        peers = PeerPlans(CooperationConfig(), "me", ["me", "other"], 0.5, 0.1)
        peers.on_plan("other", plan)
        predicted = peers.predict(1.0, 2, [], (float(me[0]), float(me[1]), REACH_M)).peers
        if predicted:
            kept += 1
            mine = tile_of(float(me[0]), float(me[1]), side)
            assert tile_of(*plan.poses[0][:2], side) in tiles_around(mine), (me, other)
    assert kept > 200  # the check met many kept peers, near every edge of the cover


def test_tiles_are_floor_cells_and_their_neighbours() -> None:
    assert tile_of(-0.1, 7.3, 7.2) == (-1, 1)
    assert tile_of(0.0, 0.0, 7.2) == (0, 0)
    around = tiles_around((2, -1))
    assert len(set(around)) == 9 and (2, -1) in around and (3, 0) in around


class _Heard:
    def __init__(self) -> None:
        self.plans: list[tuple[str, LocalPlan]] = []
        self.changed = threading.Condition()

    def __call__(self, robot: str, msg: LocalPlan) -> None:
        with self.changed:
            self.plans.append((robot, msg))
            self.changed.notify_all()


def _poll_until(links: NearPlanLinks, heard: _Heard, predicate: object) -> bool:
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline:
        links.poll()
        with heard.changed:
            if predicate(heard.plans):  # type: ignore[operator]
                return True
        time.sleep(0.02)
    return False


def _until(links: NearPlanLinks, done: Callable[[], bool], act: Callable[[], object]) -> None:
    """``act()`` every 0.1 s, polling ``links``, until ``done()``."""
    deadline = time.monotonic() + WAIT_S
    while not done():
        assert time.monotonic() < deadline, "timed out"
        act()
        links.poll()
        time.sleep(0.1)


def _foreign(counters: BusCounters) -> int:
    return sum(v for k, v in counters.as_status_counters().items() if "foreign" in k)


def test_a_robot_hears_the_plans_of_its_tiles_only_and_only_from_their_robots() -> None:
    side = tile_side_m(REACH_M, ROUTE_M)
    with open_local_hub(namespace=unique_namespace("peer-tiles")) as hub:
        ns = hub.bus.namespace
        me = open_unwatched_session(hub.bus.client_options())
        outsider = open_unwatched_session(hub.bus.client_options())  # holds no token
        peers = {name: open_unwatched_session(hub.bus.client_options()) for name in ("a", "b")}
        tokens = [declare_alive(s, Topics(ns), local_planner_service(n)) for n, s in peers.items()]
        tokens.append(declare_alive(me, Topics(ns), local_planner_service("me")))
        holders = {
            n: TokenHolders(me, Topics(ns), local_planner_service(n)) for n in (*peers, "me")
        }
        senders = TokenHoldersByKey(holders, Topics(ns, "me").robot_of_near_plan, "planner")
        heard, counters = _Heard(), BusCounters()
        links = NearPlanLinks(me, Topics(ns, "me"), senders, heard, counters, side, ring=16)
        try:
            for holder in holders.values():
                assert holder.wait(WAIT_S)
            links.follow(1.0, 1.0)
            near_a = NearPlanLinks(peers["a"], Topics(ns, "a"), senders, heard, counters, side, 8)
            far_b = NearPlanLinks(peers["b"], Topics(ns, "b"), senders, heard, counters, side, 8)
            stranger = Publisher(outsider, Topics(ns, "a").near_plan((0, 0)), LocalPlan)
            # Until the hub routes each sender's puts to the tiles: a plan of tick 0 heard,
            # a stranger's refused (after its wait for a token).
            _until(links, lambda: any(m.tick == 0 for _, m in heard.plans),
                   lambda: near_a.announce(_plan(side + 1.0, 1.0, 0.0, 0)))  # fmt: skip
            _until(links, lambda: _foreign(counters) >= 1,
                   lambda: stranger.publish(_plan(1.0, 1.0, 0.0, 0)))  # fmt: skip
            for tick in range(1, 6):
                near_a.announce(_plan(side + 1.0, 1.0, 0.0, tick))  # the next tile: heard
                far_b.announce(_plan(3 * side, 1.0, 0.0, tick))  # two tiles on: not
                stranger.publish(_plan(1.0, 1.0, 0.0, tick))  # a's key, not a's session
                links.announce(_plan(1.0, 1.0, 0.0, tick))  # its own: neither heard nor foreign
            assert _poll_until(links, heard, lambda p: sum(m.tick > 0 for _, m in p) >= 5)
            links.poll()
            foreign = [k for k in counters.as_status_counters() if k.startswith("foreign:")]
            assert foreign == [f"foreign:{Topics(ns, 'a').near_plan((0, 0))}"], foreign
            assert {robot for robot, _ in heard.plans} == {"a"}  # neither b, nor its own
            assert sorted(m.tick for _, m in heard.plans if m.tick > 0) == [1, 2, 3, 4, 5]

            links.follow(3 * side + 1.0, 1.0)  # moved on: now b's tile is around, a's is not
            _until(links, lambda: any(r == "b" for r, _ in heard.plans),
                   lambda: far_b.announce(_plan(3 * side, 1.0, 0.0, 6)))  # fmt: skip
            near_a.undeclare()
            far_b.undeclare()
            stranger.undeclare()
        finally:
            links.undeclare()
            for t in tokens:
                t.undeclare()
            for h in holders.values():
                h.undeclare()
            for s in (*peers.values(), outsider, me):
                s.close()


def test_robots_hosted_on_one_session_hear_each_other_but_not_themselves() -> None:
    """The robots one process hosts share its session (``--robots``): each hears the
    others' tile plans (session 15: they were filtered out by origin, so co-hosted robots
    saw each other only as sensed discs and two of them met head-on), not its own."""
    side = tile_side_m(REACH_M, ROUTE_M)
    with open_local_hub(namespace=unique_namespace("peer-tiles-hosted")) as hub:
        ns = hub.bus.namespace
        host = open_unwatched_session(hub.bus.client_options())
        names = ("a", "b")
        tokens = [declare_alive(host, Topics(ns), local_planner_service(n)) for n in names]
        holders = {n: TokenHolders(host, Topics(ns), local_planner_service(n)) for n in names}
        heard = {n: _Heard() for n in names}
        counters = BusCounters()
        links = {}
        try:
            for holder in holders.values():
                assert holder.wait(WAIT_S)
            for name in names:
                peers = {n: h for n, h in holders.items() if n != name}
                senders = TokenHoldersByKey(peers, Topics(ns, name).robot_of_near_plan, "planner")
                links[name] = NearPlanLinks(
                    host, Topics(ns, name), senders, heard[name], counters, side, ring=16
                )
                links[name].follow(1.0, 1.0)
            deadline = time.monotonic() + WAIT_S
            tick = 0
            while not all(heard[n].plans for n in names):
                assert time.monotonic() < deadline, "timed out waiting for the plans"
                tick += 1
                links["a"].announce(_plan(1.0, 1.0, 0.0, tick))
                links["b"].announce(_plan(2.0, 1.0, 0.0, tick))
                for link in links.values():
                    link.poll()
                time.sleep(0.1)
            assert {robot for robot, _ in heard["a"].plans} == {"b"}
            assert {robot for robot, _ in heard["b"].plans} == {"a"}
            assert _foreign(counters) == 0  # its own plans are not refused as a stranger's
        finally:
            for link in links.values():
                link.undeclare()
            for t in tokens:
                t.undeclare()
            for h in holders.values():
                h.undeclare()
            host.close()


def test_hosted_robots_share_one_subscription_per_tile_and_each_plan_is_taken_once() -> None:
    """The process's :class:`TileExchange` (``--robots``): one subscription per tile any
    hosted robot listens to; a plan is taken off its ring once and handed to every hosted
    robot whose nine tiles hold its tile, never to its sender; a stranger's plan on a
    robot's key is refused once, in the process's counters."""
    side = tile_side_m(REACH_M, ROUTE_M)
    with open_local_hub(namespace=unique_namespace("tile-exchange")) as hub:
        ns = hub.bus.namespace
        host = open_unwatched_session(hub.bus.client_options())
        outsider = open_unwatched_session(hub.bus.client_options())  # holds no token
        names = ("a", "b", "c")
        tokens = [declare_alive(host, Topics(ns), local_planner_service(n)) for n in names]
        exchange = TileExchange.for_fleet(host, Topics(ns), names)
        heard = {n: _Heard() for n in names}
        links: dict[str, NearPlanLinks] = {}
        try:
            for name in names:
                senders = TokenHoldersByKey({}, Topics(ns, name).robot_of_near_plan, "planner")
                links[name] = NearPlanLinks(host, Topics(ns, name), senders, heard[name],
                                            BusCounters(), side, 8, exchange)  # fmt: skip
            links["a"].follow(1.0, 1.0)  # tile (0, 0)
            links["b"].follow(side + 1.0, 1.0)  # (1, 0): a's tile is around b, and b's is a's
            links["c"].follow(2 * side + 1.0, 1.0)  # (2, 0): b's tile is around c, a's is not
            assert exchange.subscribed == 5 * 3  # the union: columns -1..3, rows -1..1
            stranger = Publisher(outsider, Topics(ns, "b").near_plan((0, 0)), LocalPlan)
            deadline = time.monotonic() + WAIT_S
            tick, taken = 0, 0
            while not (heard["a"].plans and heard["b"].plans and heard["c"].plans):
                assert time.monotonic() < deadline, "timed out waiting for the plans"
                tick += 1
                links["a"].announce(_plan(1.0, 1.0, 0.0, tick))
                links["b"].announce(_plan(side + 1.0, 1.0, 0.0, tick))
                time.sleep(0.1)
                taken += links["c"].poll()  # whoever polls delivers to every robot
            _until(links["a"], lambda: exchange.counters.refusals(FOREIGN) >= 1,
                   lambda: stranger.publish(_plan(1.0, 1.0, 0.0, 0)))  # fmt: skip
            assert {robot for robot, _ in heard["a"].plans} == {"b"}
            assert {robot for robot, _ in heard["b"].plans} == {"a"}
            assert {robot for robot, _ in heard["c"].plans} == {"b"}
            delivered = sum(len(h.plans) for h in heard.values())
            assert 0 < taken < delivered  # b's plans taken once, handed to a and to c
            stranger.undeclare()
        finally:
            for link in links.values():
                link.undeclare()
            exchange.close()
            for t in tokens:
                t.undeclare()
            for s in (outsider, host):
                s.close()


@pytest.mark.parametrize("key", ["ns/@near/1/2/r1", "ns/@near/-1/0/r1"])
def test_a_near_plan_key_names_its_robot(key: str) -> None:
    topics = Topics("ns", "r1")
    assert topics.robot_of_near_plan(key) == "r1"
    assert topics.near_plan((1, 2)) == "ns/@near/1/2/r1"
    assert topics.robot_of_near_plan("ns/r1/local_plan") is None
    assert topics.robot_of_near_plan("ns/@near/1/r1") is None
