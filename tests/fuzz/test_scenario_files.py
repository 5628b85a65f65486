"""Corrupt scenario files: always one ScenarioError naming file, field and value.

Two kinds of corruption of the shipped ``sim/scenarios/*.toml``: byte
mutations (broken TOML, broken maps), and typed mutations of one field at a
time (wrong types, missing fields, NaN and infinities, negative, zero and huge
numbers, cells off the map or blocked).  A file either loads — and then builds
a world whose messages all encode, as the simulator would send them — or
raises :class:`~sim.scenario.ScenarioError` with one line
``<file>: <field> = <value>: <problem>``; never another exception.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from common.messages import VelocityCommand, encode, map_to_msg
from services.simulator.core import SimulatorCore
from sim.scenario import (
    MAX_TICKS,
    SCENARIO_DIR,
    ScenarioError,
    load_scenario,
    scenario_grid,
    shipped_scenarios,
)
from tests.fuzz.mutations import mutated

FUZZ = settings(
    max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
SHIPPED = {path.stem: path for path in shipped_scenarios()}


def _absolute_map_file(data: dict[str, Any]) -> dict[str, Any]:
    """The scenario with ``map.file`` made absolute, so a copy loads from anywhere."""
    spec = data.get("map", {})
    if isinstance(spec, dict) and isinstance(spec.get("file"), str):
        data["map"] = {**spec, "file": str((SCENARIO_DIR / spec["file"]).resolve())}
    return data


def shipped_data(name: str) -> dict[str, Any]:
    return _absolute_map_file(tomllib.loads(SHIPPED[name].read_text()))


# --- a small TOML writer (tomllib only reads) ---------------------------------------------------


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string
    if isinstance(value, list):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"cannot write {value!r} as TOML")


def to_toml(data: dict[str, Any]) -> str:
    """TOML text for a scenario-shaped document (tables and arrays of tables one level deep)."""
    lines: list[str] = []
    tables: list[str] = []
    for key, value in data.items():
        name = json.dumps(key)
        if isinstance(value, dict):
            tables.append(f"\n[{name}]")
            tables += [f"{json.dumps(k)} = {_value(v)}" for k, v in value.items()]
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            for item in value:
                tables.append(f"\n[[{name}]]")
                tables += [f"{json.dumps(k)} = {_value(v)}" for k, v in item.items()]
        else:
            lines.append(f"{name} = {_value(value)}")
    return "\n".join(lines + tables) + "\n"


def test_the_writer_round_trips_every_shipped_scenario() -> None:
    for name in SHIPPED:
        data = shipped_data(name)
        assert tomllib.loads(to_toml(data)) == data, name


# --- what a corrupt file must do -----------------------------------------------------------------


def check_loads_or_names_the_problem(path: Path) -> ScenarioError | None:
    """Load ``path``: a usable scenario, or a one-line ScenarioError naming ``path``."""
    try:
        scenario = load_scenario(path)
    except ScenarioError as err:
        text = str(err)
        assert text.startswith(f"{path}: "), text
        assert "\n" not in text and err.field and err.problem, text
        return err
    # A scenario that loads must run: build the world and encode what the simulator sends.
    assert scenario.time_limit_s / scenario.control_period_s <= MAX_TICKS * (1 + 1e-9)
    core = SimulatorCore(scenario)
    limits = scenario.robot
    for tick in range(3):
        msgs = core.tick_messages()
        if msgs is None:
            break
        for msg in (msgs.sensed, msgs.ground_truth, msgs.clock, msgs.odometry):
            encode(msg)
        full = VelocityCommand(
            stamp=msgs.odometry.stamp,
            tick=tick,
            v_mps=limits.max_speed_mps,
            w_rps=limits.max_yaw_rate_rps,
        )
        core.apply(full, None)
    encode(core.outcome())
    encode(map_to_msg(scenario_grid(scenario), 0))  # the map server can serve its map
    return None


@pytest.mark.parametrize("name", sorted(SHIPPED))
@FUZZ
@given(data=st.data())
def test_a_byte_mutated_scenario_loads_or_names_the_problem(
    tmp_path: Path, name: str, data: st.DataObject
) -> None:
    text = to_toml(shipped_data(name)).encode()
    path = tmp_path / f"{name}.toml"
    path.write_bytes(data.draw(mutated(text)))
    check_loads_or_names_the_problem(path)


BAD_VALUES = st.one_of(
    st.sampled_from(
        [
            math.nan, math.inf, -math.inf, -1.0, -1, 0, 0.0, 1e300, -1e300, 10**30, 2**63,
            "fast", "", True, [], [1], [1, 2, 3], ["a", "b"], [-1, 0], [0, -1], [10**6, 10**6],
            [2**31, 0], {}, {"x": 1}, [[0, 0]], [[-5, -5], [1, 1]], 1e-300,
        ]
    ),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**64), max_value=2**64),
    st.lists(st.integers(-50, 50), min_size=2, max_size=2),
)  # fmt: skip
"""Values every field could be given: wrong types, non-finite, negative, zero, huge, cells off
the map, blocked or malformed."""


def _leaves(node: Any, path: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Paths to every value (tables, arrays and scalars alike)."""
    found: list[tuple[Any, ...]] = [path] if path else []
    if isinstance(node, dict):
        for key, value in node.items():
            found += _leaves(value, (*path, key))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            found += _leaves(value, (*path, i))
    return found


def _replaced(node: Any, path: tuple[Any, ...], value: Any) -> Any:
    if not path:
        return value
    copy = list(node) if isinstance(node, list) else dict(node)
    if value is _DELETE and len(path) == 1:
        del copy[path[0]]
        return copy
    copy[path[0]] = _replaced(node[path[0]], path[1:], value)
    return copy


_DELETE = object()


@pytest.mark.parametrize("name", sorted(SHIPPED))
@FUZZ
@given(data=st.data())
def test_one_bad_field_gives_an_error_naming_file_field_and_value(
    tmp_path: Path, name: str, data: st.DataObject
) -> None:
    original = shipped_data(name)
    path = data.draw(st.sampled_from(_leaves(original)), label="field")
    value = data.draw(st.one_of(st.just(_DELETE), BAD_VALUES), label="value")
    changed = _replaced(original, path, value)
    file = tmp_path / f"{name}.toml"
    file.write_text(to_toml(changed))
    check_loads_or_names_the_problem(file)


# --- start and goal off the map or blocked ------------------------------------------------------


@FUZZ
@given(row=st.integers(-(2**40), 2**40), col=st.integers(-(2**40), 2**40))
def test_a_goal_off_the_map_or_blocked_is_named_with_its_value(
    tmp_path: Path, row: int, col: int
) -> None:
    data = shipped_data("u-trap")
    grid = scenario_grid(load_scenario(SHIPPED["u-trap"]))
    data["goal"] = {"cell": [row, col]}
    path = tmp_path / "goal.toml"
    path.write_text(to_toml(data))
    err = check_loads_or_names_the_problem(path)
    if grid.is_free((row, col)):
        assert err is None
    else:
        assert err is not None and err.field == "goal.cell", err
        assert str(err).startswith(f"{path}: goal.cell = [{row}, {col}]: "), err
        problem = "is a blocked cell" if grid.contains((row, col)) else "off the map"
        assert problem in err.problem, err


@pytest.mark.parametrize(
    ("cell", "problem"),
    [([-1, 0], "off the map"), ([20, 0], "off the map"), ([5, 7], "is a blocked cell")],
)
def test_a_start_off_the_map_or_blocked_is_named_with_its_value(
    tmp_path: Path, cell: list[int], problem: str
) -> None:
    data = shipped_data("u-trap")
    data["start"] = {"cell": cell}
    path = tmp_path / "start.toml"
    path.write_text(to_toml(data))
    err = check_loads_or_names_the_problem(path)
    assert err is not None and err.field == "start.cell" and problem in err.problem, err


@pytest.mark.parametrize(
    ("field", "value", "problem"),
    [
        ("time_limit_s", 1e9, "control ticks"),
        ("control_period_s", 1e-9, "control ticks"),
        ("control_period_s", 60.0, "must be <= 1 s"),
        ("detection_radius_m", 1e300, "must be <="),
    ],
)
def test_a_run_that_would_never_end_is_refused(
    tmp_path: Path, field: str, value: float, problem: str
) -> None:
    data = {**shipped_data("u-trap"), field: value}
    path = tmp_path / "long.toml"
    path.write_text(to_toml(data))
    err = check_loads_or_names_the_problem(path)
    assert err is not None and problem in err.problem, err


@pytest.mark.parametrize(
    ("table", "field", "value"),
    [
        ("robot", "max_speed_mps", 1e300),
        ("robot", "accel_mps2", 5e3),
        ("robot", "min_speed_mps", -1e300),
        ("map", "cell_size_m", 1e300),
    ],
)
def test_absurd_robot_limits_and_cell_sizes_are_refused(
    tmp_path: Path, table: str, field: str, value: float
) -> None:
    data = shipped_data("u-trap")
    data[table] = {**data.get(table, {}), field: value}
    path = tmp_path / "absurd.toml"
    path.write_text(to_toml(data))
    err = check_loads_or_names_the_problem(path)
    assert err is not None and err.field == f"{table}.{field}", err


def test_an_obstacle_faster_than_any_message_can_say_is_refused(tmp_path: Path) -> None:
    data = shipped_data("paper-20x20-dynamic")
    data["moving_obstacles"][0]["speed_mps"] = 1e300
    path = tmp_path / "fast.toml"
    path.write_text(to_toml(data))
    err = check_loads_or_names_the_problem(path)
    assert err is not None and err.field == "moving_obstacles[0].speed_mps", err


def test_a_key_with_a_newline_is_named_on_one_line(tmp_path: Path) -> None:
    """Found by the byte mutations: ``"\\name"`` is a key holding a newline; msgspec's
    message then spans two lines, and the error must still be one (the key escaped)."""
    data = shipped_data("sample-small")
    path = tmp_path / "newline.toml"
    path.write_text(
        '"\\name" = "sample"\n' + to_toml({k: v for k, v in data.items() if k != "name"})
    )
    err = check_loads_or_names_the_problem(path)
    assert err is not None and str(err) == f"{path}: \\name = 'sample': unknown field", err
