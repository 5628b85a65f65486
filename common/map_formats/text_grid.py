"""The project's text grid: ``0``/``.`` free, ``1``/``#`` blocked, contiguous, spaced or
comma-separated, ``//`` and ``;`` comment lines (syntax in :mod:`common.map_formats`)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from common.grid import OccupancyGrid
from common.map_formats.errors import MapFormatError, PathLike, too_many_cells
from common.map_formats.text_file import numbered_lines
from common.messages import MAX_MAP_CELLS

COMMENT_PREFIXES: tuple[str, ...] = ("//", ";")
TEXT_FREE_CELLS = frozenset("0.")
TEXT_BLOCKED_CELLS = frozenset("1#")
_TEXT_CELLS = TEXT_FREE_CELLS | TEXT_BLOCKED_CELLS
_TEXT_SEPARATORS = " \t"


def parse_text_grid(text: str, source: str, cell_size_m: float = 1.0) -> OccupancyGrid:
    """Parse the project's text grid (syntax in the module docstring)."""
    rows: list[list[bool]] = []
    first_row_line = 0
    for number, line in numbered_lines(text):
        content = line.strip(_TEXT_SEPARATORS)
        if not content or content.startswith(COMMENT_PREFIXES):
            continue
        cells = _parse_text_row(line, source, number)
        if (len(rows) + 1) * len(cells) > MAX_MAP_CELLS:
            raise MapFormatError(
                source, too_many_cells(len(rows) + 1, len(cells)) + " at this row", number
            )
        if not rows:
            first_row_line = number
        elif len(cells) != len(rows[0]):
            raise MapFormatError(
                source,
                f"row has {len(cells)} cells, expected {len(rows[0])} "
                f"(as in the first row, line {first_row_line})",
                number,
            )
        rows.append(cells)
    if not rows:
        raise MapFormatError(source, "no grid rows (only blank or comment lines)")
    return OccupancyGrid(np.array(rows, dtype=np.bool_), cell_size_m, source=source)


def _parse_text_row(line: str, source: str, number: int) -> list[bool]:
    if "," in line:
        return _parse_comma_row(line, source, number)
    cells = line.translate({ord(sep): None for sep in _TEXT_SEPARATORS})
    if not set(cells) <= _TEXT_CELLS:
        column, char = next(
            (col, ch) for col, ch in enumerate(line, 1) if ch not in _TEXT_CELLS | {" ", "\t"}
        )
        raise MapFormatError(source, _unknown_text_char(char, column), number)
    return [ch in TEXT_BLOCKED_CELLS for ch in cells]


def _parse_comma_row(line: str, source: str, number: int) -> list[bool]:
    fields = line.split(",")
    if len(fields) > 1 and not fields[-1].strip(_TEXT_SEPARATORS):
        fields.pop()  # one trailing comma is allowed
    cells: list[bool] = []
    column = 1
    for field_text in fields:
        value = field_text.strip(_TEXT_SEPARATORS)
        value_column = column + len(field_text) - len(field_text.lstrip(_TEXT_SEPARATORS))
        if not value:
            raise MapFormatError(source, f"empty cell between commas at column {column}", number)
        for offset, char in enumerate(value):
            if char not in _TEXT_CELLS and char not in _TEXT_SEPARATORS:
                raise MapFormatError(
                    source, _unknown_text_char(char, value_column + offset), number
                )
        if len(value) != 1:
            raise MapFormatError(
                source,
                f"comma-separated cell {value!r} at column {value_column} "
                "must be a single character",
                number,
            )
        cells.append(value in TEXT_BLOCKED_CELLS)
        column += len(field_text) + 1
    return cells


def _unknown_text_char(char: str, column: int) -> str:
    return f"unknown character {char!r} at column {column} (cells are 0 . free, 1 # blocked)"


def format_text_grid(grid: OccupancyGrid) -> str:
    """The grid as text-grid rows of ``.`` (free) and ``#`` (blocked), one per line."""
    lut = np.array([ord("."), ord("#")], dtype=np.uint8)
    chars = lut[grid.blocked.astype(np.uint8)]
    return "".join(row.tobytes().decode("ascii") + "\n" for row in chars)


def write_text_grid(grid: OccupancyGrid, path: PathLike) -> None:
    """Write ``grid`` as a ``.``/``#`` text grid that :func:`load_map` reads back unchanged.

    Only the cells are stored (not cell size or origin).  The path must not end
    in a suffix :func:`load_map` reads as another format (``.map``, ``.yaml``).
    """
    suffix = Path(path).suffix.lower()
    if suffix in (".map", ".yaml", ".yml"):
        raise ValueError(f"{os.fspath(path)}: a text grid must not be named *{suffix}")
    with open(path, "w", encoding="utf-8", newline="\n") as out:
        out.write(format_text_grid(grid))
