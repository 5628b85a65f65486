"""What one process pays to hear its hosted robots' tile plans, per tick (issue 11/13).

``python -m benchmarks.tile_polling [--hosted 16] [--fleet 32] [--ticks 200]`` — a real
Zenoh hub; one session hosts ``--hosted`` robots (as ``python -m services.local_planner
--robots ...`` does), another session the rest of the fleet; robots stand on a grid over
a 64 m map like the warehouse fleet's.  Each tick every robot announces one 31-pose plan
on its tile's key, then every hosted robot polls the nine tiles around it.  Printed: the
polling thread's CPU per tick and per hosted robot, for each robot subscribing on its own
and for the process's shared :class:`~services.local_planner.tile_exchange.TileExchange`,
and the plans each way handed to the robots (they must be equal).
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable

import numpy as np

from common.bus import (
    BusCounters,
    TokenHolders,
    TokenHoldersByKey,
    declare_alive,
    open_local_hub,
    unique_namespace,
)
from common.bus.session import open_unwatched_session
from common.messages import LocalPlan, Time
from common.topics import Topics, local_planner_service
from services.local_planner.peer_tiles import NearPlanLinks
from services.local_planner.tile_exchange import TileExchange

MAP_M = 64.0
SIDE_M = 16.25
"""The warehouse fleet's tile side (robots allowed 1.5 m/s: ``tile_side_m`` of its reach)."""
SETTLE_S = 1.0


def _plan(x: float, y: float, tick: int) -> LocalPlan:
    steps = np.linspace(0.0, 1.5, 31)
    return LocalPlan(
        stamp=Time(sec=tick, nsec=0), tick=tick,
        poses=[(float(x + d), float(y), 0.0) for d in steps],
        admissible=1, samples=1, step_s=0.1, radius_m=0.2,
    )  # fmt: skip


def _positions(fleet: int) -> list[tuple[float, float]]:
    per_row = math.ceil(math.sqrt(fleet))
    pitch = MAP_M / per_row
    return [((i % per_row + 0.5) * pitch, (i // per_row + 0.5) * pitch) for i in range(fleet)]


def measure(hosted: int, fleet: int, ticks: int, shared: bool) -> tuple[float, int]:
    """(polling CPU per tick in ms, plans handed to the hosted robots)."""
    names = [f"r{i:02d}" for i in range(fleet)]
    where = dict(zip(names, _positions(fleet), strict=True))
    with open_local_hub(namespace=unique_namespace("tile-polling")) as hub:
        ns = hub.bus.namespace
        host = open_unwatched_session(hub.bus.client_options())
        other = open_unwatched_session(hub.bus.client_options())
        sessions = {n: host if i < hosted else other for i, n in enumerate(names)}
        tokens = [declare_alive(sessions[n], Topics(ns), local_planner_service(n)) for n in names]
        holders = {n: TokenHolders(host, Topics(ns), local_planner_service(n)) for n in names}
        for h in holders.values():
            h.wait(10.0)
        exchange = TileExchange.for_fleet(host, Topics(ns), names) if shared else None
        heard = [0]

        def count(_robot: str, _msg: LocalPlan) -> None:
            heard[0] += 1

        links: dict[str, NearPlanLinks] = {}
        for name in names:
            peers = {n: h for n, h in holders.items() if n != name}
            senders = TokenHoldersByKey(peers, Topics(ns, name).robot_of_near_plan, "planner")
            on: Callable[[str, LocalPlan], None] = count if name in names[:hosted] else _ignore
            links[name] = NearPlanLinks(
                sessions[name], Topics(ns, name), senders, on, BusCounters(), SIDE_M,
                max(8, 2 * fleet), exchange if sessions[name] is host else None,
            )  # fmt: skip
            if name in names[:hosted]:
                links[name].follow(*where[name])
        time.sleep(SETTLE_S)  # the hub routes each tile's puts
        spent = 0.0
        for tick in range(ticks):
            for name in names:
                links[name].announce(_plan(*where[name], tick))
            time.sleep(0.01)
            began = time.thread_time()
            for name in names[:hosted]:
                links[name].poll()
            spent += time.thread_time() - began
        for link in links.values():
            link.undeclare()
        if exchange is not None:
            exchange.close()
        for t in tokens:
            t.undeclare()
        for h in holders.values():
            h.undeclare()
        host.close()
        other.close()
    return 1000.0 * spent / ticks, heard[0]


def _ignore(_robot: str, _msg: LocalPlan) -> None:
    pass


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.tile_polling")
    parser.add_argument("--hosted", type=int, default=16)
    parser.add_argument("--fleet", type=int, default=32)
    parser.add_argument("--ticks", type=int, default=200)
    args = parser.parse_args(argv)
    rows = []
    for shared in (False, True, False, True):  # alternating: the machine drifts
        rows.append((shared, *measure(args.hosted, args.fleet, args.ticks, shared)))
    print(f"{args.hosted} hosted robots of {args.fleet}, {args.ticks} ticks, tile {SIDE_M:.2f} m")
    print("| subscriptions | polling CPU per tick (ms) | per hosted robot (ms) | plans handed on |")
    print("|---|---|---|---|")
    for shared, ms, heard in rows:
        kind = "one per tile for the process" if shared else "each robot its own"
        print(f"| {kind} | {ms:.2f} | {ms / args.hosted:.3f} | {heard} |")
    own = [ms for shared, ms, _ in rows if not shared]
    one = [ms for shared, ms, _ in rows if shared]
    print(f"shared ÷ own: {sum(one) / sum(own):.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
