"""The wire messages: round trips, strict decoding, self-contained JSON Schemas, conversions."""

from __future__ import annotations

import base64
import json
import math
import re
from typing import get_args

import jsonschema
import msgspec
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from common import obstacles
from common.grid import OccupancyGrid
from common.messages import (
    MAX_MAP_CELLS,
    MAX_PAYLOAD_BYTES,
    MESSAGE_TYPES,
    Algorithm,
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
    NavState,
    Odometry,
    PlanError,
    PlanRequest,
    PlanResultMsg,
    RobotState,
    SensedObstaclesMsg,
    ServiceStatus,
    Time,
    VelocityCommand,
    decode,
    encode,
    json_schema,
    map_to_msg,
    msg_to_grid,
    msg_to_sensed,
    plan_result_to_msg,
    sensed_to_msg,
    type_for_schema,
)

T0 = Time(sec=12, nsec=500_000_000)
DISC = MovingObstacle(id=3, x=1.5, y=-2.0, vx=0.2, vy=0.0, shape="disc", size_m=0.4)


def _sample_map() -> MapMsg:
    blocked = np.zeros((3, 5), dtype=bool)
    blocked[1, 2] = blocked[2, 4] = True
    return map_to_msg(OccupancyGrid(blocked, 0.5, (1.0, -2.0), "tiny.txt"), revision=2)


SAMPLES: dict[type[msgspec.Struct], msgspec.Struct] = {
    MapMsg: _sample_map(),
    MapUpdate: MapUpdate(stamp=T0, revision=3, added=[(0, 1), (2, 2)]),
    PlanRequest: PlanRequest(
        request_id="r-1",
        algorithm="improved-aco",
        start=(0, 0),
        goal=(2, 4),
        seed=7,
        iterations=20,
        ants=None,
        extra_blocked=[(1, 1)],
    ),
    PlanResultMsg: PlanResultMsg(
        request_id="r-1",
        algorithm="astar",
        path=[(0, 0), (1, 1), (2, 2)],
        length=2 * math.sqrt(2),
        pruned_path=[(0, 0), (2, 2)],
        pruned_length=2 * math.sqrt(2),
        turning_points=0,
        convergence_iteration=None,
        runtime_s=0.001,
    ),
    PlanError: PlanError(request_id="r-2", code="no_path", message="no path from (0, 0)"),
    GlobalPath: GlobalPath(
        stamp=T0, revision=1, path=[(0, 0), (0, 1)], pruned_path=[(0, 0), (0, 1)], request_id="r"
    ),
    Odometry: Odometry(stamp=T0, tick=125, x=1.0, y=2.0, theta=-3.1, v=0.5, w=-0.1),
    SensedObstaclesMsg: SensedObstaclesMsg(stamp=T0, tick=125, cells=[(4, 5)], moving=[DISC]),
    VelocityCommand: VelocityCommand(stamp=T0, tick=125, v_mps=0.7, w_rps=0.05),
    LocalPlan: LocalPlan(
        stamp=T0, tick=125, poses=[(0.0, 0.0, 0.0), (0.1, 0.0, 0.01)], admissible=180, samples=400
    ),
    NavigationStatus: NavigationStatus(
        stamp=T0,
        tick=125,
        status="replanning",
        reason="path blocked",
        replans=1,
        distance_to_goal_m=4.2,
        goal_id="dock-3",
    ),
    NavigationGoal: NavigationGoal(
        stamp=T0, goal_id="dock-3", x=12.5, y=-3.25, theta_rad=1.5, tolerance_m=0.2
    ),
    GoalCancel: GoalCancel(stamp=T0, goal_id="dock-3"),
    ClockTick: ClockTick(stamp=T0, tick=125, mode="lockstep"),
    ServiceStatus: ServiceStatus(
        stamp=Time.now(), service="map_server", state="ready", counters={"published:x": 3}
    ),
    GroundTruth: GroundTruth(
        stamp=T0,
        tick=125,
        robot=RobotState(x=1.0, y=2.0, theta=0.3, v=0.5, w=0.0),
        moving=[DISC],
        collided=False,
        appeared=[(4, 5), (4, 6)],
    ),
    MissionOutcome: MissionOutcome(
        stamp=T0,
        reached=True,
        collisions=0,
        min_clearance_m=None,
        trajectory_length_m=12.5,
        time_to_goal_s=30.1,
        steps=301,
        replans=1,
        compute_ms_per_step=3.2,
        samples_per_step=400.0,
        reason="goal reached",
        scenario="paper-20x20",
        planner="improved",
        seed=1,
    ),
}

ALL = pytest.mark.parametrize("cls", MESSAGE_TYPES, ids=lambda c: c.SCHEMA)


def test_every_message_type_has_a_sample_and_a_unique_schema_name() -> None:
    assert set(SAMPLES) == set(MESSAGE_TYPES)
    names = [cls.SCHEMA for cls in MESSAGE_TYPES]
    assert len(set(names)) == len(names)
    assert all(name.startswith("antnav.") for name in names)
    assert all(isinstance(cls.VERSION, int) and cls.VERSION >= 1 for cls in MESSAGE_TYPES)


@ALL
def test_every_message_round_trips_byte_exact(cls: type[msgspec.Struct]) -> None:
    data = encode(SAMPLES[cls])
    assert decode(data, cls) == SAMPLES[cls]
    assert encode(decode(data, cls)) == data


@ALL
def test_every_message_is_frozen_keyword_only_and_strict(cls: type[msgspec.Struct]) -> None:
    config = cls.__struct_config__
    assert config.frozen and config.forbid_unknown_fields
    sample = SAMPLES[cls]
    with pytest.raises(TypeError):
        cls(*(getattr(sample, f) for f in cls.__struct_fields__))
    extra = json.loads(encode(sample))
    extra["unexpected"] = 1
    with pytest.raises(MessageError, match="unknown field `unexpected`"):
        decode(json.dumps(extra).encode(), cls)


@ALL
def test_schema_is_valid_self_contained_and_accepts_the_encoded_sample(
    cls: type[msgspec.Struct],
) -> None:
    schema = json_schema(cls)
    jsonschema.Draft202012Validator.check_schema(schema)
    assert schema["title"] == cls.SCHEMA
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    text = json.dumps(schema)
    assert "$ref" not in text and "$defs" not in text
    validator = jsonschema.Draft202012Validator(schema)
    validator.validate(json.loads(encode(SAMPLES[cls])))


@ALL
def test_schema_rejects_a_message_missing_a_required_field(cls: type[msgspec.Struct]) -> None:
    schema = json_schema(cls)
    instance = json.loads(encode(SAMPLES[cls]))
    del instance[schema["required"][0]]
    assert not jsonschema.Draft202012Validator(schema).is_valid(instance)


def test_schema_carries_the_constraints_readers_need() -> None:
    props = json_schema(Odometry)["properties"]
    assert props["stamp"]["properties"]["nsec"] == {
        "type": "integer",
        "minimum": 0,
        "maximum": 999_999_999,
    }
    assert props["x"] == {"type": "number"}  # finiteness needs no bound in JSON
    assert props["tick"]["maximum"] == 2**53 - 1  # exact in JavaScript
    cells = json_schema(MapMsg)["properties"]["cells"]
    assert cells["contentEncoding"] == "base64"


def test_literal_types_match_the_cores_they_describe() -> None:
    from services.global_planner.planner import ALGORITHMS
    from services.local_planner.navigator import NavStatus

    assert get_args(Algorithm) == ALGORITHMS
    assert set(get_args(NavState)) == set(get_args(NavStatus)) | {"idle", "ready", "canceled"}


@pytest.mark.parametrize(
    ("payload", "reason"),
    [
        (b"", "truncated"),
        (b"\xff\xfe\x00garbage", "malformed"),
        (b"[1, 2, 3]", "Expected `object`, got `array`"),
        (b'{"stamp": {"sec": 1, "nsec": 0}, "tick": 1, "x": "1.0"}', "`$.x`"),
        (b'{"stamp": {"sec": 1, "nsec": 2000000000}, "tick": 1}', "`$.stamp.nsec`"),
        (b'{"stamp": {"sec": 1, "nsec": 0}, "tick": -1}', "`$.tick`"),
        (b'{"stamp": {"sec": 1, "nsec": 0}, "tick": 1, "x": NaN}', "malformed"),
        (b'{"stamp": {"sec": 1, "nsec": 0}, "tick": 1, "x": 1e400}', "out of range"),
        (b'{"stamp": {"sec": 1, "nsec": 0}, "tick": 1, "x": null}', "got `null`"),
    ],
)
def test_decode_rejects_bad_payloads_with_one_line_reason(payload: bytes, reason: str) -> None:
    with pytest.raises(MessageError) as caught:
        decode(payload, Odometry)
    text = str(caught.value)
    assert text.startswith("antnav.Odometry: ")
    assert reason in text
    assert "\n" not in text


@given(st.binary(max_size=200))
def test_decode_of_random_bytes_raises_only_message_error(payload: bytes) -> None:
    try:
        decode(payload, Odometry)
    except MessageError as err:
        assert "\n" not in str(err)


def test_decode_refuses_an_oversized_payload_before_parsing() -> None:
    with pytest.raises(MessageError, match="exceeds"):
        decode(b" " * (MAX_PAYLOAD_BYTES + 1), MapMsg)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_encode_refuses_non_finite_floats_at_the_sender(bad: float) -> None:
    with pytest.raises(MessageError, match=r"finite `float` - at `\$\.v`"):
        encode(msgspec.structs.replace(SAMPLES[Odometry], v=bad))


def test_encode_refuses_nan_in_an_optional_field_instead_of_sending_null() -> None:
    with pytest.raises(MessageError, match="min_clearance_m"):
        encode(msgspec.structs.replace(SAMPLES[MissionOutcome], min_clearance_m=math.nan))


def test_encode_refuses_out_of_range_integers_and_non_messages() -> None:
    with pytest.raises(MessageError, match=r"`\$\.tick`"):
        encode(msgspec.structs.replace(SAMPLES[Odometry], tick=-1))
    with pytest.raises(MessageError, match="not an antnav message"):
        encode(T0)


@given(st.floats(min_value=0.0, max_value=4e9, allow_nan=False))
def test_time_from_seconds_is_within_half_a_nanosecond_plus_float_error(seconds: float) -> None:
    stamp = Time.from_seconds(seconds)
    assert 0 <= stamp.nsec < 1_000_000_000
    assert abs(stamp.to_seconds() - seconds) <= 1e-9 + abs(seconds) * 4e-16


@given(st.integers(min_value=0, max_value=(2**32 - 1) * 10**9))
def test_time_nanoseconds_round_trip_exactly(nanoseconds: int) -> None:
    assert Time.from_nanoseconds(nanoseconds).to_nanoseconds() == nanoseconds


def test_time_rejects_negative_and_non_finite_seconds() -> None:
    for bad in (-0.1, math.nan, math.inf):
        with pytest.raises(ValueError):
            Time.from_seconds(bad)
    assert Time.from_seconds(2.9999999999) == Time(sec=3, nsec=0)


@given(
    st.integers(min_value=1, max_value=23),
    st.integers(min_value=1, max_value=23),
    st.integers(min_value=0, max_value=2**32 - 1),
)
def test_map_round_trips_any_shape(rows: int, cols: int, seed: int) -> None:
    blocked = np.random.default_rng(seed).random((rows, cols)) < 0.4
    grid = OccupancyGrid(blocked, cell_size_m=0.25, origin_xy_m=(-1.0, 3.5), source="m.map")
    msg = decode(encode(map_to_msg(grid, revision=5)), MapMsg)
    back = msg_to_grid(msg)
    assert np.array_equal(back.blocked, grid.blocked)
    assert (back.cell_size_m, back.origin_xy_m) == (0.25, (-1.0, 3.5))
    assert msg.revision == 5 and len(msg.cells) == (rows * cols + 7) // 8


def test_map_cells_are_packed_row_major_most_significant_bit_first() -> None:
    blocked = np.zeros((2, 5), dtype=bool)
    blocked[0, 0] = blocked[1, 4] = True  # cells 0 and 9 of 10
    msg = map_to_msg(OccupancyGrid(blocked), revision=0)
    assert msg.cells == bytes([0b1000_0000, 0b0100_0000])


def _b64(data: bytes) -> str:
    return base64.b64encode(data).decode()


@pytest.mark.parametrize(
    ("changes", "reason"),
    [
        ({"cells": _b64(b"\x00")}, "needs 2"),  # 3 × 5 = 15 cells need 2 bytes
        ({"cells": _b64(b"\x00\x00\x00")}, "needs 2"),
        ({"rows": 1, "cols": 3, "cells": _b64(b"\x01")}, "padding bits"),
        ({"rows": 0}, "`$.rows`"),
        ({"cell_size_m": 0.0}, "`$.cell_size_m`"),
        ({"rows": 2001, "cols": 2000, "cells": ""}, "exceeds 4000000"),
    ],
)
def test_map_decode_rejects_inconsistent_maps(changes: dict[str, object], reason: str) -> None:
    bad = {**json.loads(encode(_sample_map())), **changes}
    with pytest.raises(MessageError, match=re.escape(reason)):
        decode(json.dumps(bad).encode(), MapMsg)


def test_map_to_msg_refuses_a_grid_beyond_the_cell_limit() -> None:
    grid = OccupancyGrid(np.zeros((MAX_MAP_CELLS // 1000 + 1, 1000), dtype=bool))
    with pytest.raises(MessageError, match="limit"):
        map_to_msg(grid, revision=0)


def test_plan_result_to_msg_carries_the_planner_fields() -> None:
    from services.global_planner.planner import PlanResult

    result = PlanResult(
        algorithm="improved-aco",
        path=[(0, 0), (1, 1)],
        length=math.sqrt(2),
        pruned_path=[(0, 0), (1, 1)],
        pruned_length=math.sqrt(2),
        turning_points=0,
        convergence_iteration=np.int64(4),  # type: ignore[arg-type]
        history=[1.0],
        runtime_s=0.01,
    )
    msg = decode(encode(plan_result_to_msg("q-9", result)), PlanResultMsg)
    assert msg.request_id == "q-9" and msg.convergence_iteration == 4
    assert msg.path == [(0, 0), (1, 1)] and msg.length == pytest.approx(math.sqrt(2))


def test_sensed_obstacles_convert_both_ways() -> None:
    sensed = obstacles.SensedObstacles(
        time_s=3.2,
        cells=[(1, 2), (1, 3)],
        moving=[obstacles.MovingObstacleEstimate(1, 0.5, 0.5, 0.1, -0.1, "square", 0.3)],
    )
    msg = decode(encode(sensed_to_msg(sensed, tick=32)), SensedObstaclesMsg)
    assert msg.tick == 32 and msg.stamp == Time(sec=3, nsec=200_000_000)
    assert msg_to_sensed(msg) == sensed


def test_type_for_schema_finds_each_message_type() -> None:
    for cls in MESSAGE_TYPES:
        assert type_for_schema(cls.SCHEMA) is cls
    assert type_for_schema("antnav.Nope") is None
