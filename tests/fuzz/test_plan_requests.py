"""Bad plan requests, in process: the server's request handler and the planner facade.

Whatever a plan query carries — cells off the map or blocked, NaN, floats,
huge numbers, unknown algorithms, an unreachable goal, out-of-range ACO
settings — :meth:`PlannerServer.answer` returns a plan or one
:class:`~common.messages.PlanError` with the right code and a one-line
message, quickly.  :func:`~services.global_planner.planner.plan` raises only
its documented errors.  A 10 000 × 10 000 map is refused before anything is
allocated (``PlanTooLargeError``, the limit :data:`MAX_PLAN_CELLS` = 4 000 000
cells = the largest map files load and messages carry); the largest allowed
map plans with A* in bounded time and refuses ACO colonies it cannot hold.
"""

from __future__ import annotations

import itertools
import math
import time
import tracemalloc
from typing import Any

import msgspec
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from common.geometry import MOVE_DCOL, MOVE_DROW
from common.grid import GridError, OccupancyGrid
from common.messages import (
    MessageError,
    PlanError,
    PlanRequest,
    PlanResultMsg,
    decode,
    encode,
    map_to_msg,
)
from common.topics import Topics
from services.global_planner.planner import (
    MAX_PLAN_CELLS,
    NoPathError,
    PlanTooLargeError,
    plan,
    warm_up,
)
from services.global_planner.server import MapHolder, PlannerServer

FUZZ = settings(max_examples=150, deadline=None)
CODES = {"bad_cell", "no_path", "bad_parameter", "bad_request", "too_large", "no_map"}
ANSWER_WITHIN_S = 60.0
"""A hang guard, not a speed limit: every fuzzed request is answered (they are kept cheap
when valid; 60 s is generous on a busy machine)."""
MAP = """\
............
..####......
..#.........
..#...####..
......#.....
......#.....
.####.#.###.
............
.......#....
..###..#....
.......#....
............
"""
GRID = OccupancyGrid(np.array([[c == "#" for c in row] for row in MAP.split()], dtype=bool))


@pytest.fixture(scope="module")
def server() -> PlannerServer:
    warm_up()
    maps = MapHolder()
    maps.on_map(map_to_msg(GRID, revision=0))
    return PlannerServer(maps, Topics("fuzz"))


# --- request payloads ----------------------------------------------------------------------

NAN = "\u0000nan\u0000"
"""Stands for a raw ``NaN`` in the JSON text (JSON itself cannot hold one)."""

COORDINATE = st.one_of(
    st.integers(-3, 14),
    st.sampled_from([-(2**31), 2**31 - 1, 2**31, -(2**63), 10**30]),
    st.floats(allow_nan=False, allow_infinity=False, width=32),
    st.just(NAN),
    st.sampled_from(["3", None, True]),
)
CELL = st.one_of(
    st.tuples(COORDINATE, COORDINATE).map(list),
    st.lists(st.integers(0, 11), max_size=3),
    st.sampled_from([None, "0,0", {"row": 1}]),
)
SMALL_COUNT = st.one_of(
    st.none(), st.integers(-2, 4), st.sampled_from([10_001, 2**31 - 1, 2**31, 10**12])
)
"""ACO settings that are cheap when valid (and out of range otherwise)."""


@st.composite
def request_payloads(draw: st.DrawFn) -> bytes:
    fields: dict[str, Any] = {
        "request_id": draw(st.one_of(st.text(max_size=20), st.text(min_size=129, max_size=140))),
        "algorithm": draw(
            st.sampled_from(["astar", "aco", "improved-aco", "improved-aco-paper", "dijkstra", ""])
        ),
        "start": draw(CELL),
        "goal": draw(CELL),
    }
    optional: dict[str, Any] = {
        "seed": st.one_of(st.integers(-5, 2**64), st.just(NAN)),
        "iterations": SMALL_COUNT,
        "ants": SMALL_COUNT,
        "allow_corner_cutting": st.one_of(st.booleans(), st.just(1)),
        "extra_blocked": st.lists(CELL, max_size=30),
        "unexpected": st.integers(),
    }
    for name, strategy in optional.items():
        if draw(st.booleans()):
            fields[name] = draw(strategy)
    for name in draw(st.lists(st.sampled_from(list(fields)), max_size=2)):
        fields.pop(name, None)  # a missing field
    text = msgspec.json.encode(fields).decode()
    return text.replace(msgspec.json.encode(NAN).decode(), "NaN").encode()


def _is_path(path: list[tuple[int, int]], grid: OccupancyGrid) -> bool:
    moves = set(zip(MOVE_DROW, MOVE_DCOL, strict=True))
    return all(grid.is_free(c) for c in path) and all(
        (b[0] - a[0], b[1] - a[1]) in moves for a, b in itertools.pairwise(path)
    )


@FUZZ
@given(payload=request_payloads())
def test_every_request_gets_a_plan_or_one_plan_error_with_the_right_code(
    server: PlannerServer, payload: bytes
) -> None:
    began = time.perf_counter()
    answer = server.answer(payload)
    assert time.perf_counter() - began < ANSWER_WITHIN_S
    encode(answer)  # always sendable
    try:
        request: PlanRequest | None = decode(payload, PlanRequest)
    except MessageError:
        request = None
    if isinstance(answer, PlanError):
        assert answer.code in CODES and answer.message, answer
        assert "\n" not in answer.message and len(answer.message) <= 4096
        assert (answer.code == "bad_request") == (request is None), (answer, payload)
        if request is not None:
            assert answer.request_id == request.request_id
        return
    assert isinstance(answer, PlanResultMsg) and request is not None
    assert answer.request_id == request.request_id
    start, goal = tuple(request.start), tuple(request.goal)
    assert tuple(answer.path[0]) == start and tuple(answer.path[-1]) == goal
    assert _is_path([tuple(c) for c in answer.path], GRID.with_blocked(request.extra_blocked))  # type: ignore[misc]


@pytest.mark.parametrize(
    ("fields", "code"),
    [
        ({"start": [-1, 0]}, "bad_cell"),
        ({"goal": [12, 0]}, "bad_cell"),
        ({"start": [2**31 - 1, 0]}, "bad_cell"),
        ({"start": [1, 2]}, "bad_cell"),  # blocked
        ({"goal": [9, 3]}, "bad_cell"),  # blocked
        ({"extra_blocked": [[11, 11]]}, "bad_cell"),  # the goal, blocked by the request
        ({"extra_blocked": [[10, 10], [10, 11], [11, 10]]}, "no_path"),
        ({"algorithm": "aco", "iterations": 0}, "bad_parameter"),
        ({"algorithm": "aco", "ants": 10_001}, "too_large"),
        ({"algorithm": "aco", "iterations": 10_000, "ants": 101}, "too_large"),
        ({"start": [1.5, 0]}, "bad_request"),
        ({"start": [0]}, "bad_request"),
        ({"algorithm": "dijkstra"}, "bad_request"),
    ],
)
def test_each_kind_of_unplannable_request_gets_its_code(
    server: PlannerServer, fields: dict[str, Any], code: str
) -> None:
    payload = {"request_id": "r", "algorithm": "astar", "start": [0, 0], "goal": [11, 11]}
    answer = server.answer(msgspec.json.encode({**payload, **fields}))
    assert isinstance(answer, PlanError) and answer.code == code, answer


def test_a_nan_cell_and_a_payload_over_the_size_limit_are_bad_requests(
    server: PlannerServer,
) -> None:
    nan = b'{"request_id": "n", "algorithm": "astar", "start": [NaN, 0], "goal": [1, 1]}'
    answer = server.answer(nan)
    assert isinstance(answer, PlanError) and answer.code == "bad_request", answer
    assert answer.request_id == ""  # not even the id can be read from malformed JSON
    huge = b'{"request_id": "h", "extra_blocked": [' + b"[0,0]," * 3_000_000 + b"[0,0]]}"
    answer = server.answer(huge)
    assert isinstance(answer, PlanError) and answer.code == "bad_request", answer
    assert "exceeds" in answer.message  # refused by its size, not parsed


# --- the planner facade -----------------------------------------------------------------------

ANY_CELL = st.one_of(
    st.tuples(st.integers(-20, 20), st.integers(-20, 20)),
    st.tuples(st.floats(allow_nan=True), st.integers(0, 5)),
    st.tuples(st.booleans(), st.booleans()),
    st.tuples(st.integers(0, 5)),
    st.tuples(st.integers(0, 5), st.integers(0, 5), st.integers(0, 5)),
    st.sampled_from([None, "0,0", (np.int64(0), np.int64(0)), [0, 0], (2**70, 0)]),
)


@FUZZ
@given(start=ANY_CELL, goal=ANY_CELL, algorithm=st.sampled_from(["astar", "aco", "bogus"]))
def test_the_planner_facade_raises_only_its_documented_errors(
    server: PlannerServer, start: Any, goal: Any, algorithm: str
) -> None:
    try:
        result = plan(GRID, start, goal, algorithm, aco_params=None)
    except (GridError, NoPathError, ValueError) as err:
        assert "\n" not in str(err) and str(err), err
        return
    assert result.path[0] == tuple(start) and result.path[-1] == tuple(goal)


def test_a_10000_by_10000_map_is_refused_at_once_without_allocating() -> None:
    huge = OccupancyGrid(np.zeros((10_000, 10_000), dtype=bool))  # lazily zeroed pages
    for algorithm in ("astar", "improved-aco"):
        tracemalloc.start()
        began = time.perf_counter()
        try:
            with pytest.raises(PlanTooLargeError, match="10000×10000 map") as caught:
                plan(huge, (0, 0), (9_999, 9_999), algorithm)
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
        assert peak < 1_000_000, (peak, time.perf_counter() - began)  # refused before any array
        assert f"limit {MAX_PLAN_CELLS} cells" in str(caught.value)
    with pytest.raises(MessageError, match="exceeds"):
        map_to_msg(huge, 0)  # and no planner can be sent one


def test_the_largest_map_plans_with_astar_even_when_a_colony_is_asked_for() -> None:
    """A colony ACO's budget cannot hold is answered with an A* path (issue 9: a mission on
    a large map must plan or end, never brake forever on ``too_large``)."""
    side = math.isqrt(MAX_PLAN_CELLS)
    maps = MapHolder()
    maps.on_map(map_to_msg(OccupancyGrid(np.zeros((side, side), dtype=bool)), revision=0))
    big = PlannerServer(maps, Topics("fuzz"))
    corner = [side - 1, side - 1]
    request = {"request_id": "big", "start": [0, 0], "goal": corner}
    answer = big.answer(msgspec.json.encode({**request, "algorithm": "astar"}))
    assert isinstance(answer, PlanResultMsg) and len(answer.path) == side
    answer = big.answer(msgspec.json.encode({**request, "algorithm": "improved-aco"}))
    assert isinstance(answer, PlanResultMsg) and answer.algorithm == "astar", answer
    assert len(answer.path) == side and big.status_counters()["fallbacks:astar"] == 1
