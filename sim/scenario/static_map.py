"""A scenario's static map: loaded from ``map.file`` or parsed from ``map.inline``."""

from __future__ import annotations

from common.grid import OccupancyGrid
from common.map_formats import MapFormatError, load_map, parse_text_grid
from sim.scenario.errors import MISSING, ScenarioError
from sim.scenario.file_format import Scenario


def scenario_grid(scenario: Scenario, *, source: str | None = None) -> OccupancyGrid:
    """The scenario's static map, loaded from ``map.file`` or parsed from ``map.inline``."""
    source = source or f"scenario {scenario.name!r}"
    spec = scenario.map
    if (spec.file is None) == (spec.inline is None):
        given = {"file": spec.file, "inline": spec.inline}
        raise ScenarioError(source, "map", given, "give exactly one of `file` or `inline`")
    if spec.inline is not None:
        try:
            return parse_text_grid(spec.inline, f"{source}: map.inline", spec.cell_size_m or 1.0)
        except MapFormatError as err:
            where = f"line {err.line} of the inline map: " if err.line is not None else ""
            raise ScenarioError(source, "map.inline", MISSING, where + err.reason) from err
    assert spec.file is not None
    try:
        return load_map(spec.file, spec.cell_size_m)
    except (MapFormatError, OSError) as err:
        reason = err.reason if isinstance(err, MapFormatError) else str(err)
        line = f"line {err.line}: " if isinstance(err, MapFormatError) and err.line else ""
        raise ScenarioError(source, "map.file", spec.file, line + reason) from err
