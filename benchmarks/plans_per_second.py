"""Plans per second through the global planner over the bus: 1, 4, 16 clients; 1 and 2 replicas.

Run with ``python -m benchmarks.plans_per_second`` (``--seconds``, ``--map``, ``--algorithm``,
``--clients``, ``--replicas``).  Everything runs on this machine through a loopback hub
(:func:`common.bus.open_local_hub`, the topology ``antnav up`` uses): a map server and R
global planner processes (``--replica 1`` … ``R`` for R over 1, one worker thread per CPU
each), started with :class:`antnav.launcher.Deployment`.  Each client is a thread with a
client session of its own that asks plans one after the other the way the local planner
does (:func:`services.local_planner.plan_queries.query_plan`, replies only from the
``global_planner`` token's holders, 10 s per attempt), each with a new request id and seed,
from the map's first free cell to its last, for ``--seconds`` (client k starting k × 10 ms
late: see :data:`STAGGER_S`).

The table: plans answered per second (all clients together), each plan's round trip
(p50 / p99), attempts that got no plan, and the share each replica planned (its status's
``queries_taken``).  The header gives one plan's time in this process (the work without
the bus) and the machine: the replicas, the clients and the hub share its CPUs.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from antnav.claims.report import machine
from antnav.launcher import Deployment
from common.bus import (
    LocalHub,
    TokenHolders,
    TypedSubscriber,
    open_local_hub,
    unique_namespace,
    wait_for_services,
)
from common.bus.session import open_unwatched_session
from common.grid import Cell, OccupancyGrid
from common.map_formats import load_map
from common.messages import PlanRequest, PlanResultMsg, ServiceStatus
from common.topics import global_planner_service
from services.global_planner.planner import plan, warm_up
from services.local_planner.plan_queries import query_plan
from sim.shipped import resolve_map

READY_TIMEOUT_S = 120.0
PLAN_TIMEOUT_S = 10.0
"""One attempt's wait (the local planner's default ``--plan-timeout-s``)."""
WARM_UP_PLANS = 10
STAGGER_S = 0.01
"""Client k asks its first plan k × 10 ms after the row starts.  When it was added, 16 first
queries in the same millisecond lost most of them on the way (plan queries are droppable,
express, 0.2 ms of wait: common/qos.py), each costing a 10 s timeout.  On 2026-12-24, with
``STAGGER_S = 0`` (a test suite running beside), 16 clients / 1 replica and 32 clients /
2 replicas lost none; the stagger stays so that rows compare with the earlier ones."""


@dataclass
class Row:
    replicas: int
    clients: int
    seconds: float
    latencies_s: list[float] = field(default_factory=list)
    failures: int = 0
    shares: list[int] = field(default_factory=list)
    """Queries each replica planned during the row, in replica order."""

    @property
    def plans_per_s(self) -> float:
        return len(self.latencies_s) / self.seconds


class Statuses:
    """The newest status of every service."""

    def __init__(self, hub: LocalHub) -> None:
        self._lock = threading.Lock()
        self._latest: dict[str, ServiceStatus] = {}
        self._subscriber = TypedSubscriber(
            hub.session, hub.bus.topics.all_status, ServiceStatus, self._on_status
        )

    def _on_status(self, status: ServiceStatus) -> None:
        with self._lock:
            self._latest[status.service] = status

    def counter(self, service: str, name: str) -> int:
        with self._lock:
            status = self._latest.get(service)
        return 0 if status is None else status.counters.get(name, 0)

    def newer_than(self, service: str, stamp_s: float) -> bool:
        with self._lock:
            status = self._latest.get(service)
        return status is not None and status.stamp.sec + status.stamp.nsec * 1e-9 > stamp_s

    def undeclare(self) -> None:
        self._subscriber.undeclare()


def corners(grid: OccupancyGrid) -> tuple[Cell, Cell]:
    """The first free cell (row by row) and the last one."""
    free = np.argwhere(~grid.blocked)
    if len(free) < 2:
        raise SystemExit("the map has fewer than two free cells")
    first, last = free[0], free[-1]
    return (int(first[0]), int(first[1])), (int(last[0]), int(last[1]))


def in_process_ms(grid: OccupancyGrid, start: Cell, goal: Cell, algorithm: str) -> float:
    """The median time of one plan in this process (no bus), over five seeds."""
    warm_up()
    times = []
    for seed in range(5):
        began = time.perf_counter()
        plan(grid, start, goal, algorithm, seed=seed, astar_fallback=True)
        times.append(time.perf_counter() - began)
    return 1000 * statistics.median(times)


@contextmanager
def planners(hub: LocalHub, map_file: Path, replicas: int, log_dir: Path) -> Iterator[list[str]]:
    """A map server and ``replicas`` global planners; their status names."""
    replica_names = [str(n) for n in range(1, replicas + 1)] if replicas > 1 else [None]
    service_args = {"map_server": ["--map", str(map_file)]}
    for replica in replica_names:
        own_args = [] if replica is None else ["--replica", replica]
        service_args[global_planner_service(replica)] = own_args
    deployment = Deployment.build(hub.bus.cli_args(), service_args, log_dir)
    deployment.start_all()
    try:
        wait_for_services(hub.session, hub.bus.topics, list(service_args), READY_TIMEOUT_S)
        yield [global_planner_service(replica) for replica in replica_names]
    finally:
        deployment.stop_all()


class Client:
    """A client session of the hub asking plans one after the other, as a local planner."""

    def __init__(self, hub: LocalHub, name: str, request: PlanRequest) -> None:
        self.topics = hub.bus.topics
        self.name = name
        self.request = request
        self.session = open_unwatched_session(hub.bus.client_options())
        self.holders = TokenHolders(self.session, self.topics, "global_planner")
        self.asked = 0

    def wait_for_planners(self, count: int) -> None:
        """Until this session sees ``count`` holders of the global planner's token (a reply
        from one it has not seen yet would be refused, as the local planner does)."""
        deadline = time.monotonic() + READY_TIMEOUT_S
        while len(self.holders.zids) < count:
            if time.monotonic() > deadline:
                raise SystemExit(f"{self.name} saw {len(self.holders.zids)} of {count} planners")
            time.sleep(0.01)

    def ask(self) -> tuple[bool, float]:
        """One plan with a new request id and seed: whether it came, and its round trip."""
        asked = PlanRequest(
            request_id=f"{self.name}:m0:p{self.asked}",
            algorithm=self.request.algorithm,
            start=self.request.start,
            goal=self.request.goal,
            seed=self.asked,
        )
        self.asked += 1
        began = time.perf_counter()
        reply = query_plan(self.session, self.topics, asked, PLAN_TIMEOUT_S, self.holders)
        return isinstance(reply, PlanResultMsg), time.perf_counter() - began

    def run(
        self,
        start: threading.Barrier,
        delay_s: float,
        seconds: float,
        row: Row,
        lock: threading.Lock,
    ) -> None:
        """Plans from ``delay_s`` after every client is ready until ``seconds`` after that."""
        start.wait()
        stop_at = time.monotonic() + seconds
        time.sleep(delay_s)
        while time.monotonic() < stop_at:
            planned, took_s = self.ask()
            with lock:
                if planned:
                    row.latencies_s.append(took_s)
                else:
                    row.failures += 1

    def close(self) -> None:
        self.holders.undeclare()
        self.session.close()


def measure(
    hub: LocalHub,
    names: list[str],
    statuses: Statuses,
    request: PlanRequest,
    clients: int,
    seconds: float,
) -> Row:
    """One row: ``clients`` clients asking for ``seconds``, started together."""
    row = Row(len(names), clients, seconds)
    lock = threading.Lock()
    opened = [Client(hub, f"c{k}", request) for k in range(clients)]
    for client in opened:
        client.wait_for_planners(len(names))
    taken_before = [statuses.counter(name, "queries_taken") for name in names]
    start = threading.Barrier(clients)
    threads = [
        threading.Thread(target=client.run, args=(start, k * STAGGER_S, seconds, row, lock))
        for k, client in enumerate(opened)
    ]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    ended = time.time()
    for client in opened:
        client.close()
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline and not all(statuses.newer_than(n, ended) for n in names):
        time.sleep(0.05)  # each replica's next status (twice a second) holds the row's count
    row.shares = [
        statuses.counter(name, "queries_taken") - before
        for name, before in zip(names, taken_before, strict=True)
    ]
    return row


def warm(hub: LocalHub, names: list[str], request: PlanRequest) -> None:
    """A few plans first (every replica's first plans, the first queries of a session)."""
    client = Client(hub, "warm-up", request)
    try:
        client.wait_for_planners(len(names))
        for _ in range(WARM_UP_PLANS):
            client.ask()
    finally:
        client.close()


def print_table(rows: list[Row], header: str) -> None:
    print(header)
    print()
    print(
        "| replicas | clients | plans | plans/s | p50 (ms) | p99 (ms) | no plan | share of each |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|---|")
    for row in rows:
        ms = np.asarray(row.latencies_s) * 1000
        p50, p99 = (np.percentile(ms, 50), np.percentile(ms, 99)) if len(ms) else (0.0, 0.0)
        total = sum(row.shares) or 1
        share = " / ".join(f"{100 * s / total:.0f}%" for s in row.shares)
        print(
            f"| {row.replicas} | {row.clients} | {len(row.latencies_s)} | {row.plans_per_s:.1f} "
            f"| {p50:.1f} | {p99:.1f} | {row.failures} | {share} |"
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.plans_per_second")
    parser.add_argument("--map", default="warehouse-64x64", help="map file or shipped name")
    parser.add_argument("--algorithm", default="improved-aco")
    parser.add_argument("--seconds", type=float, default=10.0, help="measured per row")
    parser.add_argument("--clients", default="1,4,16", help="comma-separated")
    parser.add_argument("--replicas", default="1,2", help="comma-separated")
    args = parser.parse_args(argv)
    load_before = os.getloadavg()
    map_path = resolve_map(args.map)
    grid = load_map(map_path)
    start, goal = corners(grid)
    request = PlanRequest(request_id="", algorithm=args.algorithm, start=start, goal=goal)
    one_plan_ms = in_process_ms(grid, start, goal, args.algorithm)
    rows: list[Row] = []
    with (
        tempfile.TemporaryDirectory(prefix="antnav-plans-") as folder,
        open_local_hub(namespace=unique_namespace("bench-plans")) as hub,
    ):
        statuses = Statuses(hub)
        for replicas in (int(r) for r in args.replicas.split(",")):
            with planners(hub, map_path, replicas, Path(folder) / f"r{replicas}") as names:
                warm(hub, names, request)
                for clients in (int(c) for c in args.clients.split(",")):
                    rows.append(measure(hub, names, statuses, request, clients, args.seconds))
                    print(f"replicas {replicas}, clients {clients}: done", file=sys.stderr)
        statuses.undeclare()
    box = machine(load_before)
    print_table(
        rows,
        f"Plans per second (python {platform.python_version()}, {platform.machine()}, "
        f"{box.cpus} CPUs {box.cpu_model}; load (1/5/15 min) {_load(box.load_before)} before, "
        f"{_load(box.load_after)} after), loopback hub; {args.algorithm} on {map_path.stem} "
        f"{start} → {goal}, {one_plan_ms:.1f} ms a plan in-process; {args.seconds:g} s per row",
    )
    return 0


def _load(averages: list[float]) -> str:
    return "/".join(f"{x:.1f}" for x in averages)


if __name__ == "__main__":
    sys.exit(main())
