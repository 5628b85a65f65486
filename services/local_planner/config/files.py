"""Reading a :class:`PlannerConfig` from a TOML file or a dict, and writing one as TOML.

:func:`load_planner_config` is the edge where bad input stops: a file (or dict)
holds any subset of the configuration's tables, laid over a preset (``preset =
"improved"`` by default; also ``"traditional"``, ``"paper-traditional"``,
``"paper-improved"``).  Unknown fields, wrong types, out-of-range or non-finite
values raise :class:`PlannerConfigError`, whose message is one line naming the
source, the field and its value, as :class:`sim.scenario.ScenarioError` does.
:func:`planner_config_toml` writes a whole configuration, every field preceded
by its description, in a form :func:`load_planner_config` reads back unchanged.
"""

from __future__ import annotations

import json
import math
import re
import textwrap
import tomllib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import msgspec
import msgspec.inspect as mi

from services.local_planner.config.planner import PlannerConfig

PRESETS: dict[str, Callable[[], PlannerConfig]] = {
    "improved": PlannerConfig.improved,
    "traditional": PlannerConfig.traditional,
    "paper-traditional": lambda: PlannerConfig.paper("traditional"),
    "paper-improved": lambda: PlannerConfig.paper("improved"),
}
"""The presets a configuration file can start from (its ``preset`` key)."""

_AT = re.compile(r"^(?P<problem>.*?)(?: - at `\$(?P<path>[^`]*)`)?$")


class PlannerConfigError(ValueError):
    """A planner configuration that cannot be used; ``str()`` is one line: source, field, value."""

    def __init__(self, source: str, field: str, value: Any, problem: str) -> None:
        self.source, self.field, self.value, self.problem = source, field, value, problem
        self.has_value = value is not _MISSING
        """False when the field has no value (``value`` is then a placeholder)."""
        where = field if value is _MISSING else f"{field} = {_show(value)}"
        super().__init__(" ".join(f"{source}: {where}: {problem}".split()))


_MISSING: Any = type("_Missing", (), {"__repr__": lambda self: "<missing>"})()


def _show(value: Any, limit: int = 80) -> str:
    text = repr(list(value) if isinstance(value, tuple) else value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def load_planner_config(
    config: str | Path | Mapping[str, Any], *, source: str | None = None
) -> PlannerConfig:
    """A validated :class:`PlannerConfig` from a TOML file path or an already parsed dict:
    its fields laid over the ``preset`` it names (default ``"improved"``)."""
    if isinstance(config, Mapping):
        return _decode(dict(config), source or "<dict>")
    path = Path(config)
    source = source or str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise PlannerConfigError(
            source, "<file>", str(path), f"cannot read: {err.strerror}"
        ) from err
    except UnicodeDecodeError as err:
        raise PlannerConfigError(source, "<file>", _MISSING, "not a UTF-8 text file") from err
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise PlannerConfigError(source, "<toml>", _MISSING, f"TOML syntax error: {err}") from err
    return _decode(data, source)


def scenario_planner_config(
    table: Mapping[str, Any], variant: str, *, source: str = "<scenario>"
) -> PlannerConfig:
    """A scenario's ``[planner]`` table for the ``variant`` run: laid over that variant's
    preset, or over the paper's DWA of it with ``preset = "paper"``."""
    data = dict(table)
    data["preset"] = f"paper-{variant}" if data.get("preset") == "paper" else variant
    return load_planner_config(data, source=source)


def _decode(data: dict[str, Any], source: str) -> PlannerConfig:
    preset_name = data.pop("preset", "improved")
    if preset_name not in PRESETS:
        raise PlannerConfigError(
            source, "preset", preset_name, f"must be one of {', '.join(map(repr, PRESETS))}"
        )
    _reject_non_finite(data, source)
    merged = _merge(msgspec.to_builtins(PRESETS[preset_name]()), data)
    try:
        return msgspec.convert(merged, PlannerConfig)
    except msgspec.ValidationError as err:
        raise _from_validation_error(err, merged, source) from err


def _merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``override`` laid over it, table by table (unknown keys kept, to fail)."""
    merged = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = _merge(merged[key], value)
        else:
            merged[key] = value
    return merged


def _reject_non_finite(data: Any, source: str, path: str = "") -> None:
    if isinstance(data, float) and not math.isfinite(data):
        raise PlannerConfigError(source, path or "<root>", data, "must be a finite number")
    if isinstance(data, dict):
        for key, value in data.items():
            _reject_non_finite(value, source, f"{path}.{key}" if path else str(key))
    elif isinstance(data, list):
        for i, value in enumerate(data):
            _reject_non_finite(value, source, f"{path}[{i}]")


def _from_validation_error(
    err: msgspec.ValidationError, data: dict[str, Any], source: str
) -> PlannerConfigError:
    """msgspec's ``problem - at `$.a.b` `` (or a section's own check) as field, value, problem."""
    match = _AT.match(str(err))
    assert match is not None
    problem, field = match["problem"], (match["path"] or "").lstrip(".")
    unknown = re.match(r"Object contains unknown field `([^`]+)`", problem)
    if unknown:
        field = f"{field}.{unknown[1]}" if field else unknown[1]
        return PlannerConfigError(source, field, _lookup(data, field), "unknown field")
    own = re.match(r"^(?P<name>\w+): (?P<problem>.*) \(got .*\)$", problem)
    if own:  # a section's __post_init__ (ConfigFieldError): the field inside that section
        field = f"{field}.{own['name']}" if field else own["name"]
        problem = own["problem"]
    return PlannerConfigError(
        source, field or "<root>", _lookup(data, field), problem[0].lower() + problem[1:]
    )


def _lookup(data: Any, field: str) -> Any:
    value = data
    for key, index in re.findall(r"([^.\[\]]+)|\[(\d+)\]", field):
        try:
            value = value[key] if key else value[int(index)]
        except (KeyError, IndexError, TypeError):
            return _MISSING
    return value


def planner_config_toml(config: PlannerConfig) -> str:
    """The whole of ``config`` as TOML, each table and field preceded by its description."""
    lines = ["# antnav local planner configuration (every field; see PlannerConfig)"]
    _write_table(config, "", lines)
    return "\n".join(lines).rstrip() + "\n"


def _write_table(struct: msgspec.Struct, name: str, lines: list[str]) -> None:
    info = mi.type_info(type(struct))
    assert isinstance(info, mi.StructType)
    if name:
        lines.append("")
        summary = (type(struct).__doc__ or "").strip().splitlines()
        lines += _comment(summary[0] if summary else "")
        lines.append(f"[{name}]")
    tables = []
    for field in info.fields:
        value = getattr(struct, field.name)
        if isinstance(value, msgspec.Struct):
            tables.append((field.name, value))
            continue
        extra = field.type.extra_json_schema if isinstance(field.type, mi.Metadata) else None
        lines += _comment((extra or {}).get("description", ""))
        lines.append(f"{field.name} = {_toml_value(value)}")
    for table_name, table in tables:
        _write_table(table, f"{name}.{table_name}" if name else table_name, lines)


def _comment(text: str) -> list[str]:
    return [f"# {line}" for line in textwrap.wrap(text, 94)] if text else []


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"no TOML form for {value!r}")
