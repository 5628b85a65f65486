"""A scenario back to its file: :func:`scenario_toml`, the inverse of
:func:`sim.scenario.parse_scenario` (same types; fields at None and empty lists or tables
left out, which is what leaving them out of a file means).

The text is laid out as the shipped scenarios are: top-level fields, then one table per
section, each robot of a fleet as a ``[[robots]]`` table with inline ``start`` and
``goal``, an inline map as a multi-line literal string.  A ``map.file`` is written
relative to the folder the scenario file goes to (the format's rule: paths are relative
to the scenario file), or absolute when there is no folder (standard output) or no
relative path between them.
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path
from typing import Any

import msgspec

from sim.scenario.file_format import Scenario

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def scenario_toml(scenario: Scenario, folder: Path | None = None) -> str:
    """The TOML text of ``scenario``, its map file relative to ``folder`` when given (a
    loaded scenario's ``map.file`` is absolute; a relative one is taken from the working
    directory)."""
    spec = scenario.map
    if spec.file is not None:
        spec = msgspec.structs.replace(spec, file=_map_path(Path(spec.file), folder))
    plain = _without_empty(msgspec.to_builtins(msgspec.structs.replace(scenario, map=spec)))
    lines = [f"{_key(k)} = {_value(v)}" for k, v in plain.items() if not _is_section(v)]
    for key, value in plain.items():
        if isinstance(value, dict):
            lines += ["", f"[{_key(key)}]", *_entries(value)]
        elif _is_section(value):
            for table in value:
                lines += ["", f"[[{_key(key)}]]", *_entries(table)]
    return "\n".join(lines) + "\n"


def _is_section(value: Any) -> bool:
    """A ``[table]`` or an array of ``[[tables]]``, not an inline value."""
    return isinstance(value, dict) or (
        isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)
    )


def _entries(table: dict[str, Any]) -> list[str]:
    return [
        f"{_key(k)} = '''\n{v.strip(chr(10))}\n'''"
        if isinstance(v, str) and "\n" in v and "'''" not in v
        else f"{_key(k)} = {_value(v)}"
        for k, v in table.items()
    ]


def _value(value: Any) -> str:
    """One TOML value on one line (tables inline)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return repr(value) if math.isfinite(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a TOML basic string
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"no TOML for {type(value).__name__}")


def _key(key: str) -> str:
    return key if _BARE_KEY.fullmatch(key) else json.dumps(key)


def _map_path(map_file: Path, folder: Path | None) -> str:
    absolute = map_file.resolve()
    if folder is None:
        return str(absolute)
    try:
        return Path(os.path.relpath(absolute, folder.resolve())).as_posix()
    except ValueError:  # no relative path between them (another drive)
        return str(absolute)


def _without_empty(value: Any) -> Any:
    """TOML has no null: a field at None (or an empty list or table) is left out."""
    if isinstance(value, dict):
        kept = {key: _without_empty(item) for key, item in value.items()}
        return {key: item for key, item in kept.items() if item not in (None, [], {})}
    if isinstance(value, (list, tuple)):
        return [_without_empty(item) for item in value]
    return value


__all__ = ["scenario_toml"]
