"""Two global planner replicas on one ``{ns}/plan`` as real processes (with a real map server).

Each query is planned by one replica (the one its request id hashes to among the live
replicas, :mod:`services.global_planner.replicas`), and a replica SIGKILLed while it plans
costs the client one more attempt, answered by the other.  Which replica a request id goes
to depends on the replicas' Zenoh ids, random per run: with 24 requests both replicas get
some except with probability 2 · 2⁻²⁴.
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import zenoh

from common.bus import (
    LocalHub,
    TokenHolders,
    open_local_hub,
    unique_namespace,
    wait_for_services,
)
from common.grid import OccupancyGrid
from common.map_formats import format_text_grid
from common.messages import PlanRequest, PlanResultMsg, ServiceStatus, decode, encode
from common.topics import Topics, global_planner_service
from services.global_planner.replicas import owner_of, ownership_key
from services.local_planner.plan_queries import query_plan
from tests.services.helpers import REPO, Collector, ServiceProcess, collect, run_service

REPLICAS = ("a", "b")
SIDE = 141
"""An open map of 141 × 141 cells: the default colony (100 iterations × 50 ants) on it is
just within the planner's work budget, about a second of planning with a small reply."""
STARTUP_TIMEOUT_S = 60.0
QUERY_TIMEOUT_S = 30.0
PLAN_TIMEOUT_S = 10.0
"""How long one attempt waits (the local planner's default ``--plan-timeout-s``)."""
LONG_PLAN_DEADLINE_S = 120.0
WAIT_S = 10.0
CONCURRENT = 24


def short_request(request_id: str, col: int) -> PlanRequest:
    """A quick A* plan along the map's first rows."""
    return PlanRequest(request_id=request_id, algorithm="astar", start=(0, col), goal=(1, col + 3))


def long_request(request_id: str) -> PlanRequest:
    """The improved ACO's default colony from corner to corner: about a second of planning."""
    return PlanRequest(
        request_id=request_id, algorithm="improved-aco", start=(0, 0), goal=(SIDE - 1, SIDE - 1)
    )


# --- who owns a query (no network) ------------------------------------------------------------


def test_a_replica_leaving_moves_only_the_queries_it_owned() -> None:
    replicas = ["zid-a", "zid-b", "zid-c"]
    keys = [f"robot{i}:m0:p{i}" for i in range(300)]
    owners = {key: owner_of(key, replicas) for key in keys}
    assert owners == {key: owner_of(key, reversed(replicas)) for key in keys}  # any order
    shares = Counter(owners.values())
    assert all(60 <= shares[zid] <= 140 for zid in replicas), shares  # about 100 each
    after = {key: owner_of(key, ["zid-a", "zid-c"]) for key in keys}
    assert all(after[key] == owner for key, owner in owners.items() if owner != "zid-b")


def test_an_unreadable_query_is_owned_by_its_payload() -> None:
    assert ownership_key(encode(short_request("r:m0:p1", col=0))) == "r:m0:p1"
    assert ownership_key(b"not json") == ownership_key(b"not json") != ownership_key(b"other")
    assert ownership_key(None) == ""
    with pytest.raises(ValueError, match="no replica"):
        owner_of("r:m0:p1", [])


# --- two replicas as processes -----------------------------------------------------------------


@dataclass
class Replicas:
    hub: LocalHub
    processes: dict[str, ServiceProcess]
    statuses: Collector[ServiceStatus]
    """Every service's status on the bus (``{ns}/status/*``), in arrival order."""
    zids: dict[str, str]
    """Each replica's Zenoh id (from its own ``global_planner.NAME`` token)."""

    @property
    def topics(self) -> Topics:
        return self.hub.bus.topics

    @property
    def session(self) -> zenoh.Session:
        return self.hub.session

    def wait_for_status(
        self, name: str, predicate: Callable[[dict[str, int]], bool], timeout_s: float = WAIT_S
    ) -> dict[str, int]:
        """The counters of replica ``name``'s first status (from now on) that ``predicate``
        holds for; AssertionError after ``timeout_s``."""
        service = global_planner_service(name)
        seen = len(self.statuses.messages)
        found = self.statuses.wait_for(
            lambda msgs: any(m.service == service and predicate(m.counters) for m in msgs[seen:]),
            timeout_s,
        )
        mine = (m.counters for m in found[seen:] if m.service == service)
        return next(c for c in mine if predicate(c))


def _counters(msgs: Sequence[ServiceStatus], service: str) -> dict[str, int] | None:
    latest = [m for m in msgs if m.service == service]
    return latest[-1].counters if latest else None


@pytest.fixture(scope="module")
def bus_with_map(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LocalHub]:
    map_file = tmp_path_factory.mktemp("replicas") / "open.txt"
    open_map = OccupancyGrid(np.zeros((SIDE, SIDE), dtype=bool))
    map_file.write_text(format_text_grid(open_map), encoding="utf-8")
    with ExitStack() as stack:
        hub = stack.enter_context(open_local_hub(namespace=unique_namespace("replicas-test")))
        stack.enter_context(run_service("services.map_server", ["--map", str(map_file)], hub))
        wait_for_services(hub.session, hub.bus.topics, ["map_server"], STARTUP_TIMEOUT_S)
        yield hub


@pytest.fixture
def replicas(bus_with_map: LocalHub) -> Iterator[Replicas]:
    """Two replicas, each seeing the other (``replicas`` = 2 in both statuses)."""
    hub = bus_with_map
    topics = hub.bus.topics
    services = [global_planner_service(name) for name in REPLICAS]
    with ExitStack() as stack:
        statuses = stack.enter_context(collect(hub.session, topics.all_status, ServiceStatus))
        processes = {
            name: stack.enter_context(
                run_service("services.global_planner", ["--replica", name], hub)
            )
            for name in REPLICAS
        }
        wait_for_services(hub.session, topics, services, STARTUP_TIMEOUT_S)
        statuses.wait_for(
            lambda msgs: all(
                (_counters(msgs, service) or {}).get("replicas") == 2 for service in services
            ),
            WAIT_S,
        )
        zids = {}
        for name, service in zip(REPLICAS, services, strict=True):
            holders = TokenHolders(hub.session, topics, service)
            assert holders.wait(WAIT_S)
            (zids[name],) = holders.zids
            holders.undeclare()
        yield Replicas(hub, processes, statuses, zids)


def test_concurrent_requests_are_each_planned_once_and_spread_over_both_replicas(
    replicas: Replicas,
) -> None:
    requests = [short_request(f"r{i}:m0:p{i}", col=i) for i in range(CONCURRENT)]
    replies: dict[str, list[str]] = {r.request_id: [] for r in requests}
    """Each request's replies, by the replier's Zenoh id."""
    lock = threading.Condition()

    def on_reply(reply: zenoh.Reply) -> None:
        assert reply.ok is not None and reply.replier_id is not None, reply.err
        answer = decode(reply.ok.payload.to_bytes(), PlanResultMsg)
        with lock:
            replies[answer.request_id].append(str(reply.replier_id.zid))
            lock.notify_all()

    for req in requests:  # all at once; every replica is asked, each reply comes as it is sent
        replicas.session.get(
            replicas.topics.plan,
            on_reply,
            payload=encode(req),
            target=zenoh.QueryTarget.ALL,
            consolidation=zenoh.ConsolidationMode.NONE,
            timeout=QUERY_TIMEOUT_S,
        )
    with lock:
        assert lock.wait_for(lambda: all(replies.values()), QUERY_TIMEOUT_S), replies
    # once a replica's status counts every query it was handed, it has answered its share
    counters = {
        name: replicas.wait_for_status(
            name, lambda c: c.get("queries_taken", 0) + c.get("queries_left", 0) == CONCURRENT
        )
        for name in REPLICAS
    }
    with lock:
        answered = {request_id: list(zids) for request_id, zids in replies.items()}
    assert all(len(zids) == 1 for zids in answered.values()), answered  # planned once each
    name_of = {zid: name for name, zid in replicas.zids.items()}
    per_replica = Counter(name_of[zid] for (zid,) in answered.values())
    assert set(per_replica) == set(REPLICAS), per_replica  # both took a share
    for name in REPLICAS:
        assert counters[name]["plans"] == counters[name]["queries_taken"] == per_replica[name]
        assert counters[name]["queries_left"] == CONCURRENT - per_replica[name]


def test_a_replica_killed_mid_plan_loses_no_plan(replicas: Replicas) -> None:
    """The client asks as the local planner does (a new request id per attempt, a back-off
    between attempts, replies only from the global planner's token holders); the replica
    that takes the long plan is killed once its status shows it planning; the next attempt
    is planned by the other one."""
    both_seen = threading.Event()
    planners = TokenHolders(
        replicas.session,
        replicas.topics,
        "global_planner",
        lambda zids: both_seen.set() if len(zids) == len(REPLICAS) else None,
    )
    assert both_seen.wait(WAIT_S)  # a reply from a holder not seen yet would be refused
    attempts: list[str] = []
    answers: list[PlanResultMsg] = []

    def ask_until_planned() -> None:
        backoff_s = 0.05
        deadline = time.monotonic() + LONG_PLAN_DEADLINE_S
        while time.monotonic() < deadline:
            attempts.append(f"robot:m0:p{len(attempts)}")
            request = long_request(attempts[-1])
            reply = query_plan(replicas.session, replicas.topics, request, PLAN_TIMEOUT_S, planners)
            if isinstance(reply, PlanResultMsg):
                answers.append(reply)
                return
            time.sleep(backoff_s)
            backoff_s = min(1.0, 2 * backoff_s)

    seen = len(replicas.statuses.messages)
    client = threading.Thread(target=ask_until_planned, daemon=True)
    client.start()
    found = replicas.statuses.wait_for(
        lambda msgs: any(_planning(m) for m in msgs[seen:]), QUERY_TIMEOUT_S
    )
    victim_service = next(m.service for m in found[seen:] if _planning(m))
    (victim,) = [name for name in REPLICAS if global_planner_service(name) == victim_service]
    (survivor,) = set(REPLICAS) - {victim}
    replicas.processes[victim].kill()

    client.join(LONG_PLAN_DEADLINE_S)
    planners.undeclare()
    assert answers, f"no plan after {len(attempts)} attempts: {attempts}"
    (answer,) = answers
    assert answer.request_id == attempts[-1] and len(attempts) >= 2, attempts
    assert tuple(answer.path[-1]) == (SIDE - 1, SIDE - 1)
    counters = replicas.wait_for_status(survivor, lambda c: c.get("plans", 0) >= 1)
    assert counters["plans"] == 1 and counters["replicas"] == 1, counters


def _planning(status: ServiceStatus) -> bool:
    return status.service.startswith("global_planner.") and status.counters.get("in_flight", 0) > 0


def test_a_replica_name_that_is_no_key_segment_is_refused(bus_with_map: LocalHub) -> None:
    argv = [sys.executable, "-m", "services.global_planner", *bus_with_map.bus.cli_args()]
    done = subprocess.run(
        [*argv, "--replica", "a/b"], cwd=REPO, capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 2, done.stderr
    assert "replica name 'a/b' must not contain '/'" in done.stderr, done.stderr
    assert "Traceback" not in done.stderr


@pytest.mark.parametrize(
    "extra",
    [[], ["--secure"], ["--scenario", "sim/scenarios/fleet/fleet-open-crossing.toml", "--secure"]],
    ids=["plain", "secure", "secure-fleet"],
)
def test_antnav_up_runs_its_global_planner_as_replicas(extra: list[str], tmp_path: Path) -> None:
    """``antnav up --planner-replicas 2``: two global planner processes on the one plan key
    (``global_planner.1`` and ``.2``, each its own user under ``--secure``) plan the
    missions' queries between them, and the missions end as with one."""
    scenario = [] if "--scenario" in extra else ["--scenario", "sample-small"]
    done = subprocess.run(
        [sys.executable, "-m", "antnav.cli", "up", *scenario, *extra, "--planner-replicas",
         "2", "--json", "--no-record", "--quiet", "--log-dir", str(tmp_path / "logs")],
        cwd=REPO, capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    result = json.loads(done.stdout)
    robots = result.get("robots", [result])
    assert robots and all(robot["reached"] for robot in robots)
    codes = result["exit_codes"]
    assert {"global_planner.1", "global_planner.2"} <= set(codes) and "global_planner" not in codes
    assert set(codes.values()) == {0}
    logs = [(tmp_path / "logs" / f"global_planner.{n}.log").read_text() for n in (1, 2)]
    assert all("ready" in log for log in logs)
