"""MovingAI benchmark maps (Sturtevant 2012): ``type octile``, ``height``, ``width``,
``map``, then the rows; ``.`` ``G`` ``S`` passable, ``@`` ``O`` ``T`` ``W`` blocked."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from common.grid import OccupancyGrid
from common.map_formats.errors import MapFormatError, too_many_cells
from common.map_formats.text_file import numbered_lines
from common.messages import MAX_MAP_CELLS

MOVINGAI_PASSABLE = frozenset(".GS")
MOVINGAI_BLOCKED = frozenset("@OTW")
_MOVINGAI_CELLS = MOVINGAI_PASSABLE | MOVINGAI_BLOCKED


@dataclass(frozen=True)
class _MovingAIHeader:
    height: int
    width: int
    height_line: int
    first_row_index: int  # index into the numbered lines of the first map row


def parse_movingai_map(text: str, source: str, cell_size_m: float = 1.0) -> OccupancyGrid:
    """Parse a MovingAI ``.map`` file (header ``type octile / height / width / map``)."""
    lines = numbered_lines(text)
    while lines and not lines[-1][1].strip():
        lines.pop()  # blank lines at the end are not map rows
    header = _parse_movingai_header(lines, source)
    rows = lines[header.first_row_index : header.first_row_index + header.height]
    if len(rows) < header.height:
        raise MapFormatError(
            source,
            f"height is {header.height} but only {len(rows)} map rows follow",
            header.height_line,
        )
    cleaned = [_movingai_row(line, number, header.width, source) for number, line in rows]
    for number, line in lines[header.first_row_index + header.height :]:
        if line.strip():
            raise MapFormatError(
                source,
                f"extra line after the {header.height} map rows (height {header.height})",
                number,
            )
    codes = np.frombuffer("".join(cleaned).encode("ascii"), dtype=np.uint8)
    blocked_lut = np.zeros(256, dtype=np.bool_)
    blocked_lut[[ord(ch) for ch in MOVINGAI_BLOCKED]] = True
    blocked = blocked_lut[codes].reshape(header.height, header.width)
    return OccupancyGrid(blocked, cell_size_m, source=source)


def _parse_movingai_header(lines: list[tuple[int, str]], source: str) -> _MovingAIHeader:
    values: dict[str, tuple[str, int]] = {}
    for index, (number, line) in enumerate(lines):
        tokens = line.split()
        if not tokens:
            continue
        if tokens == ["map"]:
            return _finish_movingai_header(values, number, index + 1, source)
        key = tokens[0].lower()
        if len(tokens) != 2 or key not in ("type", "height", "width"):
            raise MapFormatError(
                source,
                f"bad header line {line.strip()!r} "
                "(expected 'type octile', 'height H', 'width W', then 'map')",
                number,
            )
        if key in values:
            raise MapFormatError(source, f"duplicate header field '{key}'", number)
        values[key] = (tokens[1], number)
    raise MapFormatError(source, "header has no 'map' line (not a MovingAI map?)")


def _finish_movingai_header(
    values: dict[str, tuple[str, int]], map_line: int, first_row_index: int, source: str
) -> _MovingAIHeader:
    for key in ("type", "height", "width"):
        if key not in values:
            raise MapFormatError(source, f"header has no '{key}' line before 'map'", map_line)
    map_type, type_line = values["type"]
    if map_type != "octile":
        raise MapFormatError(
            source, f"unsupported map type {map_type!r} (only 'octile')", type_line
        )
    height = _positive_header_int(values["height"], "height", source)
    width = _positive_header_int(values["width"], "width", source)
    if height * width > MAX_MAP_CELLS:
        raise MapFormatError(source, too_many_cells(height, width), values["height"][1])
    return _MovingAIHeader(height, width, values["height"][1], first_row_index)


def _positive_header_int(entry: tuple[str, int], key: str, source: str) -> int:
    text, number = entry
    if not (text.isascii() and text.isdigit() and len(text) < 19) or int(text) <= 0:
        raise MapFormatError(source, f"{key} must be a positive integer, got {text!r}", number)
    return int(text)


def _movingai_row(line: str, number: int, width: int, source: str) -> str:
    row = line.rstrip(" \t")
    for column, char in enumerate(row, 1):
        if char not in _MOVINGAI_CELLS:
            raise MapFormatError(
                source,
                f"unknown character {char!r} at column {column} (passable . G S, blocked @ O T W)",
                number,
            )
    if len(row) != width:
        raise MapFormatError(
            source, f"row has {len(row)} characters, expected width {width}", number
        )
    return row
