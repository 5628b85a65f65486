"""Reading a scenario: bytes → TOML → :class:`Scenario`, every problem one :class:`ScenarioError`.

msgspec's own messages (``... - at `$.a[0].b` ``) become a field path and the value
found there, so the error names what the file says, not what the decoder saw.
"""

from __future__ import annotations

import math
import os
import re
import stat
import tomllib
from pathlib import Path
from typing import Any

import msgspec

from common.map_formats import MAX_MAP_FILE_BYTES
from sim.scenario.errors import MISSING, ScenarioError
from sim.scenario.file_format import Scenario
from sim.scenario.validation import validate_scenario


def load_scenario(path: str | Path) -> Scenario:
    """Read, decode and validate a scenario file; ``map.file`` comes back as an absolute path."""
    path = Path(path)
    source = str(path)
    try:
        info = os.stat(path)
        if stat.S_ISDIR(info.st_mode):
            raise IsADirectoryError(21, "Is a directory")
        if not stat.S_ISREG(info.st_mode):  # a FIFO would block, /dev/zero never end
            raise ScenarioError(source, "<file>", source, "cannot read: not a regular file")
        if info.st_size > MAX_MAP_FILE_BYTES:
            raise ScenarioError(
                source,
                "<file>",
                source,
                f"file of {info.st_size} bytes is larger than the {MAX_MAP_FILE_BYTES}-byte limit",
            )
        data = path.read_bytes()
    except OSError as err:
        raise ScenarioError(source, "<file>", source, f"cannot read: {err.strerror}") from err
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ScenarioError(
            source,
            "<file>",
            MISSING,
            f"not a UTF-8 text file (invalid byte at offset {err.start})",
        ) from err
    return parse_scenario(text, source=source, base_dir=path.parent)


def parse_scenario(
    text: str, *, source: str = "<string>", base_dir: Path | None = None
) -> Scenario:
    """Decode and validate scenario TOML text.

    A relative ``map.file`` is resolved against ``base_dir`` (default: the working directory).
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        problem = re.sub(r"\s*\(at line \d+, column \d+\)", "", str(err))
        raise ScenarioError(
            source, _toml_where(str(err)), MISSING, f"TOML syntax error: {problem}"
        ) from err
    _reject_non_finite(data, source)
    try:
        scenario = msgspec.convert(data, Scenario)
    except msgspec.ValidationError as err:
        raise _from_validation_error(err, data, source) from err
    if scenario.map.file is not None:
        map_path = Path(scenario.map.file)
        if not map_path.is_absolute():
            map_path = (base_dir or Path.cwd()) / map_path
        scenario = msgspec.structs.replace(
            scenario, map=msgspec.structs.replace(scenario.map, file=str(map_path.resolve()))
        )
    validate_scenario(scenario, source=source)
    return scenario


def _toml_where(message: str) -> str:
    match = re.search(r"line (\d+), column (\d+)", message)
    return f"line {match[1]}, column {match[2]}" if match else "<toml>"


def _reject_non_finite(data: Any, source: str, path: str = "") -> None:
    """TOML allows ``nan`` and ``inf``; no scenario number may be either."""
    if isinstance(data, float) and not math.isfinite(data):
        raise ScenarioError(source, path or "<root>", data, "must be a finite number")
    if isinstance(data, dict):
        for key, value in data.items():
            _reject_non_finite(value, source, f"{path}.{key}" if path else str(key))
    elif isinstance(data, list):
        for i, value in enumerate(data):
            _reject_non_finite(value, source, f"{path}[{i}]")


_AT = re.compile(r"^(?P<problem>.*?)(?: - at `\$(?P<path>[^`]*)`)?$", re.DOTALL)
"""msgspec's message; DOTALL: a key may hold a newline (``"\\name"`` in TOML)."""


_NAMED_FIELD = r"Object (missing required|contains unknown) field `([^`]+)`"


def _from_validation_error(err: msgspec.ValidationError, data: Any, source: str) -> ScenarioError:
    """Turn msgspec's message (``... - at `$.a[0].b` ``) into field path + offending value.

    A key may hold any character (``"\\name"`` in TOML is a newline): the field is shown
    with unprintable characters escaped, so the error stays one line.
    """
    match = _AT.match(str(err))
    assert match is not None
    problem = _printable(match["problem"])
    field = (match["path"] or "").lstrip(".")
    named = re.match(
        r"Object (missing required|contains unknown) field `([^`]+)`", match["problem"]
    )
    if named:
        field = f"{field}.{named[2]}" if field else named[2]
        if named[1] == "missing required":
            return ScenarioError(source, _printable(field), MISSING, "missing required field")
        return ScenarioError(source, _printable(field), _lookup(data, field), "unknown field")
    return ScenarioError(
        source,
        _printable(field) or "<root>",
        _lookup(data, field),
        problem[0].lower() + problem[1:],
    )


def _printable(text: str) -> str:
    """``text`` with every unprintable character escaped (``\\n``, ``\\x00``)."""
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode() for c in text)


def _lookup(data: Any, field: str) -> Any:
    """The raw TOML value at a msgspec-style path such as ``moving_obstacles[0].speed_mps``."""
    value = data
    for key, index in re.findall(r"([^.\[\]]+)|\[(\d+)\]", field):
        try:
            value = value[key] if key else value[int(index)]
        except (KeyError, IndexError, TypeError):
            return MISSING
    return value
