"""Invalid payloads for every antnav key and queryable, and the session that sends them.

:func:`garbage_for` makes, for one message type, payloads that are not a valid
message of that type: random bytes, an empty payload, a truncated message,
JSON of the wrong type or shape, another type's message, ``NaN`` and
``1e999`` written as raw JSON text, out-of-range and absurd values (a pose
10^300 m away, a map reaching beyond ±10^7 m, a map whose ``cells`` do not
match its size), deeply nested JSON and huge arrays (a map claiming
10 000 × 10 000 cells, a path of 10^6 points).  Every one is checked against
:func:`common.messages.decode` when it is made, so a "garbage" payload that
happened to be valid can never make a test pass by accident.

:func:`plan_queries` adds the plan requests that decode but cannot be planned
(cells off the map or blocked, an unreachable goal, out-of-range settings),
each with the :class:`~common.messages.PlanError` code it must get.

:class:`GarbageSender` publishes on every key of :mod:`common.topics` (the
status and liveliness keys of every service included) and queries every
queryable, from a session of its own, and keeps count of what it sent per key
and of the replies it got.
"""

from __future__ import annotations

import random
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import msgspec
import numpy as np
import zenoh

from common.grid import Cell, OccupancyGrid
from common.messages import (
    MAX_COORDINATE_M,
    MESSAGE_TYPES,
    ClockTick,
    GlobalPath,
    GoalCancel,
    GroundTruth,
    LocalPlan,
    MapMsg,
    MapUpdate,
    MessageError,
    MissionOutcome,
    MovingObstacle,
    NavigationGoal,
    NavigationStatus,
    Odometry,
    PlanError,
    PlanErrorCode,
    PlanRequest,
    PlanResultMsg,
    RobotState,
    SensedObstaclesMsg,
    ServiceStatus,
    Time,
    VelocityCommand,
    decode,
    encode,
    map_to_msg,
)
from common.topics import SERVICE_NAMES, TOPIC_TYPES, Topics

HUGE_PATH_POINTS = 1_000_000
"""The "path of 10^6 points" (and the size of the other huge arrays of cells)."""
HUGE_ARRAY_ITEMS = 100_000
"""Items of the huge arrays of other types (poses, obstacles, counters)."""
DEEP_NESTING = 100_000
"""Levels of ``[`` in the deeply nested payload (far beyond any JSON decoder's recursion)."""
QUERY_TIMEOUT_S = 10.0
"""How long a garbage query may take to be answered before it counts as a hang."""

T0 = Time(sec=1, nsec=0)
DISC = MovingObstacle(id=0, x=1.5, y=2.5, vx=0.4, vy=0.0, shape="disc", size_m=0.3)


@dataclass(frozen=True)
class Garbage:
    """One invalid payload and what kind of garbage it is."""

    kind: str
    payload: bytes
    deep: bool = False
    """Deeply nested JSON: the one kind a plain (untyped) JSON decoder cannot even skip."""


# --- one valid message of each type (what the garbage is made from) -------------------------


def _sample_map() -> MapMsg:
    blocked = np.zeros((4, 6), dtype=bool)
    blocked[1, 2] = blocked[3, 5] = True
    return map_to_msg(OccupancyGrid(blocked, 0.5, (1.0, -2.0), "garbage.txt"), revision=1)


def samples() -> dict[type[msgspec.Struct], msgspec.Struct]:
    """One valid message of every type in :data:`common.messages.MESSAGE_TYPES`."""
    made: dict[type[msgspec.Struct], msgspec.Struct] = {
        MapMsg: _sample_map(),
        MapUpdate: MapUpdate(stamp=T0, revision=2, added=[(0, 1)], removed=[(1, 2)]),
        PlanRequest: PlanRequest(
            request_id="garbage", algorithm="astar", start=(0, 0), goal=(3, 4), seed=1
        ),
        PlanResultMsg: PlanResultMsg(
            request_id="garbage",
            algorithm="astar",
            path=[(0, 0), (1, 1)],
            length=1.5,
            pruned_path=[(0, 0), (1, 1)],
            pruned_length=1.5,
            turning_points=0,
            convergence_iteration=None,
            runtime_s=0.001,
        ),
        PlanError: PlanError(request_id="garbage", code="no_path", message="none"),
        GlobalPath: GlobalPath(stamp=T0, revision=1, path=[(0, 0), (0, 1)], pruned_path=[(0, 0)]),
        Odometry: Odometry(stamp=T0, tick=3, x=1.0, y=2.0, theta=0.5, v=0.2, w=0.0),
        SensedObstaclesMsg: SensedObstaclesMsg(stamp=T0, tick=3, cells=[(1, 1)], moving=[DISC]),
        VelocityCommand: VelocityCommand(stamp=T0, tick=3, v_mps=0.2, w_rps=0.1),
        LocalPlan: LocalPlan(stamp=T0, tick=3, poses=[(0.0, 0.0, 0.0)], admissible=1, samples=2),
        NavigationStatus: NavigationStatus(
            stamp=T0, tick=3, status="following", reason="", replans=0, distance_to_goal_m=4.0
        ),
        NavigationGoal: NavigationGoal(stamp=T0, goal_id="garbage", x=1.5, y=2.5),
        GoalCancel: GoalCancel(stamp=T0, goal_id="garbage"),
        ClockTick: ClockTick(stamp=T0, tick=3, mode="lockstep"),
        ServiceStatus: ServiceStatus(
            stamp=T0, service="garbage", state="ready", counters={"published:x": 1}
        ),
        GroundTruth: GroundTruth(
            stamp=T0,
            tick=3,
            robot=RobotState(x=1.0, y=2.0, theta=0.5, v=0.2, w=0.0),
            moving=[DISC],
            collided=False,
            appeared=[(1, 1)],
        ),
        MissionOutcome: MissionOutcome(
            stamp=T0,
            reached=True,
            collisions=0,
            min_clearance_m=1.0,
            trajectory_length_m=3.0,
            time_to_goal_s=4.0,
            steps=40,
            replans=0,
            compute_ms_per_step=1.0,
            samples_per_step=100.0,
            reason="goal reached",
        ),
    }
    assert set(made) == set(MESSAGE_TYPES)
    return made


# --- making garbage --------------------------------------------------------------------------

_MARK = "\u0000garbage-mark\u0000"
"""A string value that stands for raw JSON text to splice in (NaN, 1e999, a huge array)."""


def _builtins(msg: msgspec.Struct) -> dict[str, Any]:
    return msgspec.json.decode(encode(msg))


def _leaves(node: Any, path: tuple[Any, ...] = ()) -> Iterator[tuple[tuple[Any, ...], Any]]:
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _leaves(value, (*path, key))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from _leaves(value, (*path, i))
    else:
        yield path, node


def _set(node: Any, path: tuple[Any, ...], value: Any) -> Any:
    """A copy of ``node`` with the leaf at ``path`` replaced."""
    if not path:
        return value
    head, rest = path[0], path[1:]
    copy = list(node) if isinstance(node, list) else dict(node)
    copy[head] = _set(node[head], rest, value)
    return copy


def _spliced(data: Any, raw: str) -> bytes:
    """``data`` as JSON with the :data:`_MARK` string replaced by the raw JSON text ``raw``."""
    text = msgspec.json.encode(data).decode()
    marked = msgspec.json.encode(_MARK).decode()
    assert text.count(marked) == 1
    return text.replace(marked, raw).encode()


def _numbers(data: Any, kind: type) -> list[tuple[Any, ...]]:
    return [
        path
        for path, leaf in _leaves(data)
        if isinstance(leaf, kind) and not isinstance(leaf, bool) and path[0] != "stamp"
    ]


def _absurd(cls: type[msgspec.Struct], data: dict[str, Any]) -> list[Garbage]:
    """Finite values no map or robot has, and a map whose size and cells disagree."""
    far = 1e300
    cases: list[tuple[str, dict[str, Any]]] = []
    if cls is Odometry:
        cases += [
            ("pose 1e300 m away", {**data, "x": far}),
            ("pose 1e8 m away", {**data, "y": 1e8}),
            ("speed 1e300 m/s", {**data, "v": far}),
        ]
    if cls is VelocityCommand:
        cases += [("command of 1e300 m/s", {**data, "v_mps": far})]
        cases += [("command of 1e300 rad/s", {**data, "w_rps": -far})]
    if cls in (SensedObstaclesMsg, GroundTruth):
        cases += [("obstacle 1e300 m away", {**data, "moving": [{**data["moving"][0], "x": far}]})]
    if cls is GroundTruth:
        cases += [("robot 1e300 m away", {**data, "robot": {**data["robot"], "y": far}})]
    if cls is LocalPlan:
        cases += [("pose 1e300 m away", {**data, "poses": [[far, 0.0, 0.0]]})]
    if cls is MapMsg:
        cases += [
            ("cells of 1e300 m", {**data, "cell_size_m": far}),
            ("origin beyond ±1e7 m", {**data, "origin_x_m": 2 * MAX_COORDINATE_M}),
            ("cells shorter than rows × cols", {**data, "rows": 40}),
            ("10000×10000 map claimed", {**data, "rows": 10_000, "cols": 10_000}),
            ("negative size", {**data, "rows": -4}),
        ]
    if cls is PlanRequest:
        cases += [("cell beyond int32", {**data, "start": [2**31, 0]})]
        cases += [("unknown algorithm", {**data, "algorithm": "dijkstra"})]
    if cls is PlanError:
        cases += [("unknown code", {**data, "code": "oops"})]
        cases += [("message over 4096 chars", {**data, "message": "x" * 5000})]
    if cls in (NavigationStatus, MissionOutcome):
        cases += [("reason over 4096 chars", {**data, "reason": "x" * 5000})]
    return [Garbage(kind, _encoded(value)) for kind, value in cases]


def _huge(cls: type[msgspec.Struct], data: dict[str, Any]) -> list[Garbage]:
    """Huge arrays, each with one bad item at its very end (so the whole array is read)."""
    cells = "[" + "[0,0]," * (HUGE_PATH_POINTS - 1) + "[0,2147483648]]"
    poses = "[" + "[0.0,0.0,0.0]," * HUGE_ARRAY_ITEMS + "[0.0,0.0,0.0]]"  # over MAX_POSES
    cell_lists = [k for k in ("path", "cells", "added", "appeared", "extra_blocked") if k in data]
    if cls is MapMsg:
        side = 10_000
        full = _encoded({**data, "rows": side, "cols": side, "cells": bytes(side * side // 8)})
        return [Garbage(f"{side}×{side} map with all its cells", full)]
    if cell_lists:
        key = cell_lists[0]
        return [
            Garbage(f"{key} of 10^6 cells, the last bad", _spliced({**data, key: _MARK}, cells))
        ]
    if cls is LocalPlan:
        return [Garbage("10^5 + 1 poses", _spliced({**data, "poses": _MARK}, poses))]
    if cls is ServiceStatus:
        counters = "{" + "".join(f'"c{i}":1,' for i in range(HUGE_ARRAY_ITEMS)) + '"bad":-1}'
        return [
            Garbage("10^5 counters, the last bad", _spliced({**data, "counters": _MARK}, counters))
        ]
    first = next(iter(k for k in data if k != "stamp"))
    array = "[" + "0," * HUGE_ARRAY_ITEMS + "0]"
    return [Garbage(f"10^5-item array as {first}", _spliced({**data, first: _MARK}, array))]


def garbage_for(cls: type[msgspec.Struct], seed: int = 0) -> list[Garbage]:
    """Payloads that are not a valid ``cls`` message (each one checked)."""
    rng = random.Random(f"{cls.__name__}:{seed}")
    all_samples = samples()
    sample = all_samples[cls]
    valid = encode(sample)
    data = _builtins(sample)
    other = next(c for c in MESSAGE_TYPES if c is not cls and c is not PlanResultMsg)
    nested = b"[" * DEEP_NESTING + b"]" * DEEP_NESTING
    made = [
        Garbage("random bytes (16)", rng.randbytes(16)),
        Garbage("random bytes (4096)", rng.randbytes(4096)),
        Garbage("empty payload", b""),
        Garbage("truncated message", valid[: len(valid) // 2]),
        Garbage("message cut one byte short", valid[:-1]),
        Garbage("JSON null", b"null"),
        Garbage("JSON number", b"42"),
        Garbage("JSON string", b'"odometry"'),
        Garbage("JSON array", b"[1, 2, 3]"),
        Garbage("JSON empty object", b"{}"),
        Garbage(f"a {other.SCHEMA} message", encode(all_samples[other])),  # type: ignore[attr-defined]
        Garbage("unknown field", _encoded({**data, "injected": True})),
        Garbage("UTF-8 garbage in a string", valid.replace(b'"', b'"\xff\xfe', 1)),
        Garbage("deeply nested", nested, deep=True),
        Garbage("deeply nested field", b'{"stamp": ' + nested + b"}", deep=True),
        Garbage("deeply nested unknown field", b'{"injected": ' + nested + b"}", deep=True),
    ]
    required = [name for name in data if name in _required_fields(cls)]
    if required:
        missing = {k: v for k, v in data.items() if k != required[-1]}
        made.append(Garbage(f"missing field {required[-1]}", _encoded(missing)))
    floats, ints = _numbers(data, float), _numbers(data, int)
    for raw in ("NaN", "Infinity", "1e999", "-1e999"):
        path = (floats or ints)[0] if (floats or ints) else None
        if path is not None:
            made.append(Garbage(f"{raw} at {_show(path)}", _spliced(_set(data, path, _MARK), raw)))
    for value in (-1, 2**64):
        path = _first_rejected(cls, data, ints, value)
        if path is not None:
            made.append(Garbage(f"{value} at {_show(path)}", _encoded(_set(data, path, value))))
    first = next(iter(data))
    wrong: Any = 7 if isinstance(data[first], str) else "seven"
    made.append(Garbage(f"{type(wrong).__name__} as {first}", _encoded({**data, first: wrong})))
    made += _absurd(cls, data)
    made += _huge(cls, data)
    for garbage in made:
        try:
            decode(garbage.payload, cls)
        except MessageError:
            continue
        raise AssertionError(f"{cls.__name__} garbage {garbage.kind!r} decodes: it is not garbage")
    return made


def _encoded(data: Any) -> bytes:
    return msgspec.json.encode(data)


def _first_rejected(
    cls: type[msgspec.Struct], data: Any, paths: list[tuple[Any, ...]], value: Any
) -> tuple[Any, ...] | None:
    """The first of ``paths`` where ``value`` makes ``data`` an invalid ``cls``, if any."""
    for path in paths:
        try:
            decode(_encoded(_set(data, path, value)), cls)
        except MessageError:
            return path
    return None


def _required_fields(cls: type[msgspec.Struct]) -> set[str]:
    info = msgspec.inspect.type_info(cls)
    return {f.encode_name for f in info.fields if f.required}  # type: ignore[attr-defined]


def _show(path: tuple[Any, ...]) -> str:
    return "$" + "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path)


# --- plan requests that decode but cannot be planned -------------------------------------------


@dataclass(frozen=True)
class PlanQuery:
    """A plan query payload and the PlanError code its answer must carry."""

    kind: str
    payload: bytes | None
    code: PlanErrorCode
    decodes: bool
    """True for a valid PlanRequest that cannot be planned (not a rejected payload)."""


def plan_queries(grid: OccupancyGrid, goal: Cell, seed: int = 0) -> list[PlanQuery]:
    """Every kind of bad plan request for a planner holding ``grid``."""
    free = [(int(r), int(c)) for r, c in np.argwhere(~grid.blocked)]
    blocked = [(int(r), int(c)) for r, c in np.argwhere(grid.blocked)]
    assert blocked, "the map needs a blocked cell"
    start = next(c for c in free if c != goal)
    walled = [
        (goal[0] + dr, goal[1] + dc)
        for dr in (-1, 0, 1)
        for dc in (-1, 0, 1)
        if (dr, dc) != (0, 0) and grid.contains((goal[0] + dr, goal[1] + dc))
    ]

    def request(kind: str, code: PlanErrorCode, **fields: Any) -> PlanQuery:
        values: dict[str, Any] = {
            "request_id": f"garbage-{kind}",
            "algorithm": "astar",
            "start": start,
            "goal": goal,
            **fields,
        }
        return PlanQuery(kind, encode(PlanRequest(**values)), code, decodes=True)

    queries = [
        request("start off the map (row -1)", "bad_cell", start=(-1, 0)),
        request("goal off the map", "bad_cell", goal=(grid.rows, grid.cols)),
        request("start at int32 max", "bad_cell", start=(2**31 - 1, 2**31 - 1)),
        request("start blocked", "bad_cell", start=blocked[0]),
        request("goal blocked", "bad_cell", goal=blocked[-1]),
        request("start blocked by extra_blocked", "bad_cell", extra_blocked=[start]),
        request("goal walled in", "no_path", extra_blocked=walled),
        request("iterations 0", "bad_parameter", algorithm="improved-aco", iterations=0),
        request("ants 10^9", "too_large", algorithm="improved-aco", ants=10**9),
        request(
            "iterations × ants too costly",
            "too_large",
            algorithm="aco",
            iterations=10_000,
            ants=10_000,
        ),
        PlanQuery("no payload", None, "bad_request", decodes=False),
    ]
    valid = msgspec.json.decode(queries[0].payload or b"")
    nan_start = _spliced({**valid, "start": _MARK}, "[NaN, 0]")
    float_start = msgspec.json.encode({**valid, "start": [1.5, 2.0]})
    queries += [
        PlanQuery("NaN start", nan_start, "bad_request", decodes=False),
        PlanQuery("start of floats", float_start, "bad_request", decodes=False),
    ]
    queries += [
        PlanQuery(g.kind, g.payload, "bad_request", decodes=False)
        for g in garbage_for(PlanRequest, seed)
    ]
    return queries


# --- sending ----------------------------------------------------------------------------------


@dataclass
class QueryAnswer:
    """What one garbage query got back."""

    key: str
    kind: str
    oks: list[bytes] = field(default_factory=list)
    errors: list[bytes] = field(default_factory=list)
    wall_s: float = 0.0


@dataclass
class GarbageReport:
    """What a :class:`GarbageSender` sent: payloads per key and the answers to its queries."""

    sent: Counter[str] = field(default_factory=Counter)
    deep_sent: Counter[str] = field(default_factory=Counter)
    plan_answers: list[tuple[PlanQuery, QueryAnswer]] = field(default_factory=list)
    map_answers: list[QueryAnswer] = field(default_factory=list)
    wildcard_answers: list[QueryAnswer] = field(default_factory=list)
    off_map_odometry_sent: int = 0
    """Valid odometry messages of a robot off the map (not garbage to the decoder)."""
    step_done_at: list[float] = field(default_factory=list)
    """``time.monotonic()`` when each step of :meth:`GarbageSender.rounds` was done."""
    wall_s: float = 0.0


def garbage_keys(topics: Topics) -> dict[str, type[msgspec.Struct] | None]:
    """Every key of :mod:`common.topics` a payload can be put on, and the type it carries:
    each shared and robot topic (the plan queryable's key too), each service's status key,
    each service's liveliness key (None: no message) and one key outside the layout."""
    keys: dict[str, type[msgspec.Struct] | None] = {}
    for name, cls in TOPIC_TYPES.items():
        if name != "status":
            keys[getattr(topics, name)] = cls
    for service in SERVICE_NAMES:
        keys[topics.status(service)] = ServiceStatus
        keys[topics.alive(service)] = None
    keys[f"{topics.namespace}/{topics.robot}/not_a_topic"] = None
    return keys


class GarbageSender:
    """Puts garbage on every key and sends garbage queries, from its own session."""

    def __init__(self, session: zenoh.Session, topics: Topics, grid: OccupancyGrid, goal: Cell):
        self.session = session
        self.topics = topics
        self.keys = garbage_keys(topics)
        # a key without a message type (liveliness, outside the layout) gets any garbage
        self.garbage = {key: garbage_for(cls or Odometry) for key, cls in self.keys.items()}
        self.plan_queries = plan_queries(grid, goal)
        self.map_garbage = [g for g in garbage_for(MapMsg) if g.payload]
        self.report = GarbageReport()
        self._publishers = {
            key: session.declare_publisher(
                key,
                congestion_control=zenoh.CongestionControl.BLOCK,
                reliability=zenoh.Reliability.RELIABLE,
            )
            for key in self.keys
        }

    def rounds(self) -> Iterator[Callable[[], None]]:
        """The work in small steps (one kind of garbage on every key, or one query), so a
        caller can spread it over a mission."""
        longest = max(len(g) for g in self.garbage.values())
        for i in range(longest):
            yield lambda i=i: self._put_round(i)
        yield self._off_map_odometry
        for query in self.plan_queries:
            yield lambda query=query: self._plan_query(query)
        for garbage in self.map_garbage:
            yield lambda garbage=garbage: self._map_query(garbage)
        yield self._wildcard_query

    def _put_round(self, i: int) -> None:
        for key, garbage in self.garbage.items():
            if i < len(garbage):
                self._publishers[key].put(garbage[i].payload)
                self.report.sent[key] += 1
                if garbage[i].deep:
                    self.report.deep_sent[key] += 1

    def _off_map_odometry(self) -> None:
        """Odometry that decodes but cannot be the mission's robot: far off the map, with a
        new mission's tick 0, a tick inside the mission and one from far ahead."""
        for tick in (0, 5, 10**6):
            odom = Odometry(
                stamp=Time(sec=0, nsec=0), tick=tick, x=5000.0, y=-3000.0, theta=0.0, v=0.0, w=0.0
            )
            self._publishers[self.topics.odom].put(encode(odom))
            self.report.off_map_odometry_sent += 1

    def _query(self, key: str, kind: str, payload: bytes | None) -> QueryAnswer:
        answer = QueryAnswer(key, kind)
        began = time.monotonic()
        for reply in self.session.get(key, payload=payload, timeout=QUERY_TIMEOUT_S):
            if reply.ok is not None:
                answer.oks.append(reply.ok.payload.to_bytes())
            elif reply.err is not None:
                answer.errors.append(reply.err.payload.to_bytes())
        answer.wall_s = time.monotonic() - began
        return answer

    def _plan_query(self, query: PlanQuery) -> None:
        answer = self._query(self.topics.plan, query.kind, query.payload)
        self.report.plan_answers.append((query, answer))

    def _map_query(self, garbage: Garbage) -> None:
        self.report.map_answers.append(self._query(self.topics.map, garbage.kind, garbage.payload))

    def _wildcard_query(self) -> None:
        key = f"{self.topics.namespace}/**"
        self.report.wildcard_answers.append(self._query(key, "random bytes on **", b"\xff\x00"))

    def send_all(self) -> GarbageReport:
        """Every step of :meth:`rounds`, as fast as the bus takes them."""
        began = time.monotonic()
        for step in self.rounds():
            step()
            self.report.step_done_at.append(time.monotonic())
        self.report.wall_s = time.monotonic() - began
        return self.report

    def close(self) -> None:
        for publisher in self._publishers.values():
            publisher.undeclare()


def plan_error_of(payload: bytes) -> PlanError:
    """The PlanError a plan query's error reply carries (MessageError if it is none)."""
    return decode(payload, PlanError)


__all__ = [
    "Garbage",
    "GarbageReport",
    "GarbageSender",
    "PlanQuery",
    "QueryAnswer",
    "garbage_for",
    "garbage_keys",
    "plan_error_of",
    "plan_queries",
    "samples",
]
