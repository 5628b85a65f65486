"""The global planner service as a real process (with a real map server) on a loopback bus."""

from __future__ import annotations

import json
import shutil
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import zenoh

from common.bus import LocalHub, open_local_hub, unique_namespace, wait_for_services
from common.grid import OccupancyGrid
from common.map_formats import format_text_grid, load_map
from common.messages import (
    GlobalPath,
    MapUpdate,
    Odometry,
    PlanError,
    PlanRequest,
    PlanResultMsg,
    ServiceStatus,
    Time,
    decode,
    encode,
    map_to_msg,
)
from common.topics import Topics
from services.global_planner.planner import PlanResult, params_for, plan, warm_up
from services.global_planner.server import MapHolder, PlannerServer
from tests.services.helpers import REPO, ServiceProcess, collect, is_alive, run_service

SERVICE = "global_planner"
MAP_20 = REPO / "common" / "data" / "maps" / "paper-20x20.txt"
STARTUP_TIMEOUT_S = 15.0
QUERY_TIMEOUT_S = 10.0
WAIT_S = 5.0
START, GOAL = (0, 0), (19, 19)
BLOCKED_CELL = (0, 11)
CORNER_WALL = [(18, 18), (18, 19), (19, 18)]


def ask(session: zenoh.Session, topics: Topics, payload: bytes | None) -> PlanResultMsg | PlanError:
    """The one reply to a plan query."""
    replies = list(session.get(topics.plan, payload=payload, timeout=QUERY_TIMEOUT_S))
    assert len(replies) == 1, replies
    (reply,) = replies
    if reply.ok is not None:
        return decode(reply.ok.payload.to_bytes(), PlanResultMsg)
    assert reply.err is not None
    return decode(reply.err.payload.to_bytes(), PlanError)


def request(request_id: str = "r", **fields: object) -> PlanRequest:
    values: dict[str, object] = {"algorithm": "improved-aco", "start": START, "goal": GOAL}
    values.update(fields)
    return PlanRequest(request_id=request_id, **values)  # type: ignore[arg-type]


def in_process(grid: OccupancyGrid, req: PlanRequest) -> PlanResult:
    """What :func:`plan` gives for the same request in this process."""
    overrides = {k: v for k, v in (("iterations", req.iterations), ("ants", req.ants)) if v}
    params = None if req.algorithm == "astar" else params_for(req.algorithm, **overrides)
    grid = grid.with_blocked(list(req.extra_blocked)) if req.extra_blocked else grid
    return plan(
        grid,
        tuple(req.start),  # type: ignore[arg-type]
        tuple(req.goal),  # type: ignore[arg-type]
        req.algorithm,
        seed=req.seed,
        allow_corner_cutting=req.allow_corner_cutting,
        aco_params=params,
    )


def assert_same_plan(msg: PlanResultMsg | PlanError, expected: PlanResult) -> None:
    assert isinstance(msg, PlanResultMsg), msg
    assert msg.algorithm == expected.algorithm
    assert [tuple(c) for c in msg.path] == [tuple(c) for c in expected.path]
    assert [tuple(c) for c in msg.pruned_path] == [tuple(c) for c in expected.pruned_path]
    assert msg.length == pytest.approx(expected.length, abs=1e-12)
    assert msg.pruned_length == pytest.approx(expected.pruned_length, abs=1e-12)
    assert msg.turning_points == expected.turning_points
    assert msg.convergence_iteration == expected.convergence_iteration


@dataclass
class Running:
    hub: LocalHub
    planner: ServiceProcess
    grid: OccupancyGrid

    @property
    def topics(self) -> Topics:
        return self.hub.bus.topics

    @property
    def session(self) -> zenoh.Session:
        return self.hub.session


@pytest.fixture(scope="module")
def running(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Running]:
    """A hub, a map server on a copy of the 20×20 map, and the global planner."""
    warm_up()
    map_file = tmp_path_factory.mktemp("planner") / "map.txt"
    shutil.copy(MAP_20, map_file)
    with ExitStack() as stack:
        hub = stack.enter_context(open_local_hub(namespace=unique_namespace("planner-test")))
        stack.enter_context(run_service("services.map_server", ["--map", str(map_file)], hub))
        planner = stack.enter_context(run_service("services.global_planner", [], hub))
        wait_for_services(hub.session, hub.bus.topics, ["map_server", SERVICE], STARTUP_TIMEOUT_S)
        yield Running(hub, planner, load_map(map_file))


# --- plans ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "req",
    [
        request("default"),
        request("seeded", seed=7, iterations=30, ants=20),
        request("traditional", algorithm="aco", seed=1, iterations=20),
        request("paper", algorithm="improved-aco-paper", seed=2, iterations=20),
        request("astar", algorithm="astar"),
        request("sensed", seed=3, extra_blocked=[(4, 5), (4, 6), (5, 5), (99, 99), (-1, 0)]),
        request("same-cell", start=(3, 3), goal=(3, 3)),
        request("corners", algorithm="astar", allow_corner_cutting=True),
    ],
    ids=lambda r: r.request_id,
)
def test_plan_equals_the_in_process_plan_and_is_published(
    running: Running, req: PlanRequest
) -> None:
    with collect(running.session, running.topics.global_path, GlobalPath) as paths:
        answer = ask(running.session, running.topics, encode(req))
        assert_same_plan(answer, in_process(running.grid, req))
        assert isinstance(answer, PlanResultMsg) and answer.request_id == req.request_id
        (published,) = paths.wait_for(lambda msgs: len(msgs) >= 1, WAIT_S)
    assert published.request_id == req.request_id
    assert published.path == answer.path and published.pruned_path == answer.pruned_path
    assert published.revision >= 1


def test_concurrent_requests_are_each_answered_as_in_process(running: Running) -> None:
    requests = [request(f"c{seed}", seed=seed, iterations=40) for seed in range(4)]
    answers: dict[str, PlanResultMsg | PlanError] = {}

    def send(req: PlanRequest) -> None:
        answers[req.request_id] = ask(running.session, running.topics, encode(req))

    threads = [threading.Thread(target=send, args=(req,)) for req in requests]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=QUERY_TIMEOUT_S)
    for req in requests:
        assert_same_plan(answers[req.request_id], in_process(running.grid, req))


def test_a_quick_query_is_not_held_behind_a_slow_colony(running: Running) -> None:
    """Queries go to a pool of workers (one per CPU): an A* query asked right after a
    colony (the two in that order on one session) is answered first.  Only with two
    CPUs or more (one worker must queue them: the colony first)."""
    with collect(running.session, running.topics.status(SERVICE), ServiceStatus) as status:
        workers = status.wait_for(lambda m: len(m) >= 1, WAIT_S)[-1].counters["workers"]
    if workers < 2:
        pytest.skip(f"{workers} worker: plans are answered one after the other")
    order: list[str] = []
    lock = threading.Lock()
    slow = request("slow-colony", iterations=10_000, ants=25)  # at the work budget

    def on_reply(name: str) -> Callable[[zenoh.Reply], None]:
        def record(reply: zenoh.Reply) -> None:
            assert reply.ok is not None, reply.err
            with lock:
                order.append(name)

        return record

    finished = threading.Event()
    for name, req in (("slow", slow), ("quick", request("quick", algorithm="astar"))):
        running.session.get(  # sent at once, in this order; the replies come to callbacks
            running.topics.plan, on_reply(name), payload=encode(req), timeout=QUERY_TIMEOUT_S
        )
    deadline = time.monotonic() + QUERY_TIMEOUT_S
    while time.monotonic() < deadline and not finished.is_set():
        with lock:
            if len(order) == 2:
                finished.set()
        time.sleep(0.01)
    assert order == ["quick", "slow"], order


def test_each_robots_path_goes_to_its_own_key(running: Running) -> None:
    namespace = running.topics.namespace
    fleet_key = Topics(namespace, "r7").global_path
    with (
        collect(running.session, fleet_key, GlobalPath) as r7_paths,
        collect(running.session, running.topics.global_path, GlobalPath) as default_paths,
    ):
        answer = ask(running.session, running.topics, encode(request("r7:m0:p0")))
        assert isinstance(answer, PlanResultMsg), answer
        (published,) = r7_paths.wait_for(lambda m: len(m) >= 1, WAIT_S)
        assert published.request_id == "r7:m0:p0"
        odd = ask(running.session, running.topics, encode(request("a*b:m0:p0")))  # no key
        assert isinstance(odd, PlanResultMsg), odd
        default_paths.wait_for(lambda m: any(p.request_id == "a*b:m0:p0" for p in m), WAIT_S)


# --- bad requests --------------------------------------------------------------------------

ODOMETRY = Odometry(stamp=Time(sec=0, nsec=0), tick=0, x=0.0, y=0.0, theta=0.0, v=0.0, w=0.0)


def _json(**fields: object) -> bytes:
    base: dict[str, object] = {"request_id": "j", "algorithm": "aco", "start": [0, 0]}
    base["goal"] = [19, 19]
    base.update(fields)
    return json.dumps(base).encode()


NAN_GOAL = b'{"request_id": "n", "algorithm": "aco", "start": [0, 0], "goal": [NaN, 1]}'

BAD_REQUESTS: list[tuple[str, bytes | None, str, str]] = [
    # (id, payload, code, request_id in the error)
    ("garbage", b"\x00\xff garbage", "bad_request", ""),
    ("empty", b"", "bad_request", ""),
    ("no-payload", None, "bad_request", ""),
    ("json-array", b"[1, 2, 3]", "bad_request", ""),
    ("other-message", encode(ODOMETRY), "bad_request", ""),
    ("nan", NAN_GOAL, "bad_request", ""),
    ("float-cell", _json(goal=[1.5, 2]), "bad_request", "j"),
    ("unknown-field", _json(speed=3), "bad_request", "j"),
    ("unknown-algorithm", _json(algorithm="dijkstra"), "bad_request", "j"),
    ("int64-iterations", _json(iterations=2**40), "bad_request", "j"),
    ("empty-id", encode(request("x")).replace(b'"x"', b'""'), "bad_request", ""),
    ("off-map", encode(request("off", goal=(20, 5))), "bad_cell", "off"),
    ("negative", encode(request("neg", start=(-1, 0))), "bad_cell", "neg"),
    ("blocked", encode(request("blk", goal=BLOCKED_CELL)), "bad_cell", "blk"),
    ("blocked-by-extra", encode(request("bx", extra_blocked=[GOAL])), "bad_cell", "bx"),
    ("unreachable", encode(request("u", extra_blocked=CORNER_WALL)), "no_path", "u"),
    ("zero-iterations", encode(request("z", iterations=0)), "bad_parameter", "z"),
    ("negative-ants", encode(request("a", ants=-3)), "bad_parameter", "a"),
    ("huge-iterations", encode(request("h", iterations=1_000_000)), "too_large", "h"),
    ("huge-ants", encode(request("ha", ants=10_001)), "too_large", "ha"),
    ("huge-product", encode(request("hp", iterations=5000, ants=1000)), "too_large", "hp"),
]


@pytest.mark.parametrize(
    ("payload", "code", "request_id"),
    [case[1:] for case in BAD_REQUESTS],
    ids=[case[0] for case in BAD_REQUESTS],
)
def test_a_bad_request_gets_its_error_code_and_the_service_stays_up(
    running: Running, payload: bytes | None, code: str, request_id: str
) -> None:
    answer = ask(running.session, running.topics, payload)
    assert isinstance(answer, PlanError), answer
    assert (answer.code, answer.request_id) == (code, request_id), answer.message
    assert answer.message and "\n" not in answer.message
    assert running.planner.alive() and is_alive(running.session, running.topics, SERVICE)
    good = request("after", iterations=10)
    assert_same_plan(
        ask(running.session, running.topics, encode(good)), in_process(running.grid, good)
    )


def test_rejected_requests_are_counted_in_the_status(running: Running) -> None:
    key = f"rejected:{running.topics.plan}"
    planned = ask(running.session, running.topics, encode(request("counted", iterations=5)))
    assert isinstance(planned, PlanResultMsg), planned  # a GlobalPath, whatever ran before
    with collect(running.session, running.topics.status(SERVICE), ServiceStatus) as status:
        before = status.wait_for(lambda msgs: len(msgs) >= 1, WAIT_S)[-1].counters.get(key, 0)
        assert ask(running.session, running.topics, b"not json").code == "bad_request"  # type: ignore[union-attr]
        last = status.wait_for(lambda msgs: msgs[-1].counters.get(key, 0) == before + 1, WAIT_S)[-1]
    assert last.state == "ready"
    assert last.counters["map_revision"] == 0
    assert last.counters["plan_errors:bad_request"] >= 1
    assert last.counters[f"published:{running.topics.global_path}"] >= 1


# --- start-up order and map changes ---------------------------------------------------------


def test_waits_for_the_map_and_follows_its_changes_during_a_slow_plan(tmp_path: Path) -> None:
    map_file = tmp_path / "map.txt"
    shutil.copy(MAP_20, map_file)
    original = load_map(map_file)
    target = (10, 10)
    assert not original.blocked[target]
    changed = OccupancyGrid(original.blocked | _only(target, original.shape))
    with ExitStack() as stack:
        hub = stack.enter_context(open_local_hub(namespace=unique_namespace("planner-test")))
        topics, session = hub.bus.topics, hub.session
        status = stack.enter_context(collect(session, topics.status(SERVICE), ServiceStatus))
        stack.enter_context(run_service("services.global_planner", [], hub))
        # No map server yet: the planner keeps asking, says "starting", holds no token.
        status.wait_for(lambda msgs: len(msgs) >= 3, STARTUP_TIMEOUT_S)
        assert {m.state for m in status.messages} == {"starting"}
        assert not is_alive(session, topics, SERVICE)
        stack.enter_context(run_service("services.map_server", ["--map", str(map_file)], hub))
        wait_for_services(session, topics, [SERVICE], STARTUP_TIMEOUT_S)

        # A slow plan (~1 s; 4000 × 50 ants × 400 cells stays within ACO's work budget,
        # so it is a colony, not the A* fallback) runs while the map changes under it.
        slow = request("slow", iterations=4000)
        answers: list[PlanResultMsg | PlanError] = []
        thread = threading.Thread(target=lambda: answers.append(ask(session, topics, encode(slow))))
        thread.start()
        map_file.write_text(format_text_grid(changed), encoding="utf-8")
        thread.join(timeout=QUERY_TIMEOUT_S)
        assert answers and isinstance(answers[0], PlanResultMsg), answers

        # The change reached the planner (the update, then the whole map) ...
        status.wait_for(lambda msgs: msgs[-1].counters.get("map_revision") == 1, WAIT_S)
        # ... and the next plans are made on it.
        blocked = ask(session, topics, encode(request("t", goal=target)))
        assert isinstance(blocked, PlanError) and blocked.code == "bad_cell", blocked
        assert "revision 1" in blocked.message
        after = request("after-change", seed=5, iterations=30)
        assert_same_plan(ask(session, topics, encode(after)), in_process(changed, after))


def _only(cell: tuple[int, int], shape: tuple[int, int]) -> np.ndarray:
    mask = np.zeros(shape, dtype=bool)
    mask[cell] = True
    return mask


# --- the shell without a network ----------------------------------------------------------------


def test_no_map_yet_is_no_map() -> None:
    server = PlannerServer(MapHolder(), Topics())
    answer = server.answer(encode(request("early")))
    assert isinstance(answer, PlanError)
    assert (answer.code, answer.request_id) == ("no_map", "early")


@pytest.mark.parametrize(
    ("timeout_s", "waited_s", "planned"),
    [(1.0, 2.0, False), (1.0, 1.0, False), (1.0, 0.5, True), (0.0, 100.0, True)],
)
def test_a_request_that_waited_its_askers_whole_timeout_is_dropped_unplanned(
    timeout_s: float, waited_s: float, planned: bool
) -> None:
    """``timeout_s`` 0 is "not said": always answered (here: no_map, which it has not)."""
    server = PlannerServer(MapHolder(), Topics())
    payload = encode(request("late", timeout_s=timeout_s))
    answer, path = server.answer_with_path(payload, waited_s)
    assert path is None
    if planned:
        assert isinstance(answer, PlanError) and answer.code == "no_map"
        assert server.status_counters().get("queries_expired", 0) == 0
    else:
        assert answer is None
        assert server.status_counters()["queries_expired"] == 1


def test_the_workers_tell_each_query_how_long_it_waited_for_a_worker() -> None:
    from services.global_planner.workers import PlanWorkers

    hold_s = 0.3
    release = threading.Event()
    waits: dict[str, float] = {}
    done = threading.Event()

    def answer(query: object, waited_s: float) -> None:
        waits[str(query)] = waited_s
        if query == "first":
            release.wait(30.0)
        else:
            done.set()

    workers = PlanWorkers(answer, workers=1)
    try:
        workers.submit("first")  # type: ignore[arg-type]
        workers.submit("second")  # type: ignore[arg-type]
        time.sleep(hold_s)
        release.set()
        assert done.wait(30.0)
    finally:
        workers.shutdown()
    assert waits["first"] >= 0.0
    assert waits["second"] >= hold_s * 0.9  # queued behind the first for at least that


def test_map_holder_applies_updates_in_order_and_asks_again_after_a_gap() -> None:
    grid = OccupancyGrid(np.zeros((3, 4), dtype=bool))
    holder = MapHolder()
    stamp = Time(sec=1, nsec=0)
    assert holder.on_update(MapUpdate(stamp=stamp, revision=1, added=[])) == "gap"
    assert holder.on_map(map_to_msg(grid, 0))
    update = MapUpdate(stamp=stamp, revision=1, added=[(0, 1), (2, 3)], removed=[])
    assert holder.on_update(update) == "applied"
    assert holder.on_update(update) == "stale"
    undo = MapUpdate(stamp=stamp, revision=2, added=[], removed=[(0, 1)])
    assert holder.on_update(undo) == "applied"
    held = holder.snapshot()
    assert held is not None and held.revision == 2
    assert np.argwhere(held.grid.blocked).tolist() == [[2, 3]]
    assert holder.on_update(MapUpdate(stamp=stamp, revision=4, added=[])) == "gap"
    assert holder.on_update(MapUpdate(stamp=stamp, revision=3, added=[(9, 9)])) == "gap"
    # A query answer older than the held map is ignored; a publication always wins.
    assert not holder.on_map(map_to_msg(grid, 1), from_query=True)
    assert holder.on_map(map_to_msg(grid, 0))
    assert holder.revision == 0
