"""Scenarios and maps by name: what every command and service accepts for ``--scenario``
and ``--map``.

A text is a file path when the file exists, when it has a suffix (``x.toml``,
``map.yaml``) or when it has a folder part (``maps/office``); otherwise it is
the name of a shipped file: ``sim/scenarios/NAME.toml`` for a scenario,
``common/data/maps/NAME.*`` for a map.  An unknown name is the loader's own
one-line error listing the shipped names, of the type a bad file raises
(:class:`ScenarioError`, :class:`MapFormatError`), so callers catch one type.
"""

from __future__ import annotations

import os
from pathlib import Path

from common.data import MAPS_DIR
from common.grid import OccupancyGrid
from common.map_formats import MapFormatError, load_map
from sim.scenario import SCENARIO_DIR, Scenario, ScenarioError, load_scenario, shipped_scenarios

PathLike = str | os.PathLike[str]


class UnknownScenarioError(ScenarioError):
    """Neither a scenario file nor a shipped scenario's name; ``str()`` lists the shipped ones."""

    def __init__(self, name: str) -> None:
        names = ", ".join(shipped_scenario_names())
        problem = f"no such scenario file or shipped scenario (shipped: {names})"
        super().__init__(name, "<file>", name, problem)

    def __str__(self) -> str:
        return f"{self.source}: {self.problem}"


def _is_path(text: str) -> bool:
    path = Path(text)
    return path.exists() or path.suffix != "" or len(path.parts) != 1


def resolve_scenario(text: PathLike) -> Path:
    """A scenario file path, or a shipped scenario's name (``sim/scenarios/NAME.toml``).

    :class:`UnknownScenarioError` (a :class:`ScenarioError`) for a name that is neither.
    """
    text = os.fspath(text)
    if _is_path(text):
        return Path(text)
    shipped = SCENARIO_DIR / f"{text}.toml"
    if shipped.is_file():
        return shipped
    raise UnknownScenarioError(text)


def load_named_scenario(text: PathLike) -> Scenario:
    """:func:`resolve_scenario`, then :func:`sim.scenario.load_scenario`; :class:`ScenarioError`."""
    return load_scenario(resolve_scenario(text))


def shipped_scenario_names() -> list[str]:
    """The names ``--scenario`` accepts besides files, sorted."""
    return [path.stem for path in shipped_scenarios()]


def shipped_maps() -> list[Path]:
    """The map files shipped in ``common/data/maps``, sorted by name."""
    return sorted(path for path in MAPS_DIR.iterdir() if path.is_file() and path.stem)


def shipped_map_names() -> list[str]:
    """The names ``--map`` accepts besides files, sorted (e.g. ``paper-20x20``)."""
    return [path.stem for path in shipped_maps()]


def resolve_map(text: PathLike) -> Path:
    """A map file path, or a shipped map's name (``common/data/maps/NAME.*``).

    :class:`MapFormatError` for a name that is neither (the message lists the shipped ones).
    """
    text = os.fspath(text)
    if _is_path(text):
        return Path(text)
    for path in shipped_maps():
        if path.stem == text:
            return path
    names = ", ".join(shipped_map_names())
    raise MapFormatError(text, f"no such map file or shipped map (shipped: {names})")


def load_named_map(text: PathLike, cell_size_m: float | None = None) -> OccupancyGrid:
    """:func:`resolve_map`, then :func:`common.map_formats.load_map`; :class:`MapFormatError`."""
    return load_map(resolve_map(text), cell_size_m)
