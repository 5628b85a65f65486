"""Read every map format antnav accepts into an :class:`~common.grid.OccupancyGrid`.

:func:`load_map` dispatches on the file suffix:

``.map``
    MovingAI benchmark map (Sturtevant 2012): a header ``type octile``,
    ``height H``, ``width W``, ``map`` followed by H rows of W characters.
    ``.`` ``G`` ``S`` are passable; ``@`` ``O`` ``T`` ``W`` are blocked (water
    is impassable for a ground robot).
``.yaml`` / ``.yml``
    ROS map_server metadata plus an image (PGM P2/P5, PNG, anything Pillow
    reads).  Pixels are turned into occupancy exactly like nav2_map_server's
    ``map_io.cpp`` (see :func:`read_ros_occupancy`); for planning a cell is
    blocked unless map_server would call it free, so unknown cells are blocked.
anything else
    The project's text grid (:func:`parse_text_grid`).

Text grid syntax
----------------
One grid row per line, row 0 first.  A cell is one character: ``0`` or ``.``
for free, ``1`` or ``#`` for blocked.  Cells may be written contiguously
(``010``, ``..#.``), separated by spaces or tabs (``0 1 0``), or separated by
commas (``0,1,0``; a trailing comma is allowed, an empty field is not).
Blank lines are ignored.  Because ``#`` is a blocked cell, **comment lines
start with** ``//`` **or** ``;`` (leading spaces allowed); a comment must take
the whole line.  A UTF-8 byte-order mark and CRLF line endings are accepted.

Every problem with a file's content raises :class:`MapFormatError`, whose
message is one line naming the file and, where it applies, the line.

Size limits
-----------
A map holds at most :data:`MAX_MAP_CELLS` cells (4 000 000, e.g. 2000 × 2000:
the largest map a :class:`~common.messages.MapMsg` carries, so every map antnav
loads it can also serve and plan on), and a text file (map, YAML, ``.scen``)
is at most :data:`MAX_MAP_FILE_BYTES`.  Both are checked before the cells are
read (file size, MovingAI header, image size, rows so far), so a
10 000 × 10 000 map fails at once with a one-line error instead of filling
memory.  Only regular files are read (a FIFO or ``/dev/zero`` would never end).
"""

from __future__ import annotations

import math
import os
import re
import stat
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from PIL import Image

from common.grid import GridError, OccupancyGrid
from common.messages import MAX_MAP_CELLS, MIN_CELL_SIZE_M

PathLike = str | os.PathLike[str]

MAX_MAP_FILE_BYTES = 64 * 1024 * 1024
"""Largest text file :func:`read_text_file` reads (a 2000 × 2000 grid written ``0, 1, ...``
takes 12 MB)."""

COMMENT_PREFIXES: tuple[str, ...] = ("//", ";")
TEXT_FREE_CELLS = frozenset("0.")
TEXT_BLOCKED_CELLS = frozenset("1#")
_TEXT_CELLS = TEXT_FREE_CELLS | TEXT_BLOCKED_CELLS
_TEXT_SEPARATORS = " \t"

MOVINGAI_PASSABLE = frozenset(".GS")
MOVINGAI_BLOCKED = frozenset("@OTW")
_MOVINGAI_CELLS = MOVINGAI_PASSABLE | MOVINGAI_BLOCKED

ROS_MODES: tuple[str, ...] = ("trinary", "scale", "raw")
OCC_FREE = 0
OCC_OCCUPIED = 100
OCC_UNKNOWN = -1


class MapFormatError(GridError):
    """A map file that cannot be read; ``str()`` is ``path:line: reason`` (or ``path: reason``)."""

    def __init__(self, path: PathLike, reason: str, line: int | None = None) -> None:
        self.path: str = os.fspath(path)
        self.line: int | None = line
        self.reason: str = re.sub(r"\s*[\r\n]+\s*", " ", reason).strip()
        super().__init__(str(self))

    def __str__(self) -> str:
        where = self.path if self.line is None else f"{self.path}:{self.line}"
        return f"{where}: {self.reason}"

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.path, self.reason, self.line))


# --------------------------------------------------------------------------- dispatch


def load_map(path: PathLike, cell_size_m: float | None = None) -> OccupancyGrid:
    """Read any supported map file (dispatch by suffix, see the module docstring).

    ``cell_size_m`` overrides the cell size; ``None`` means the format's own
    (1.0 m for text grids and MovingAI maps, ``resolution`` for ROS YAML).
    """
    suffix = Path(path).suffix.lower()
    if suffix in (".yaml", ".yml"):
        return load_ros_map(path, cell_size_m)
    size = 1.0 if cell_size_m is None else cell_size_m
    text = read_text_file(path)
    if suffix == ".map":
        return parse_movingai_map(text, os.fspath(path), size)
    return parse_text_grid(text, os.fspath(path), size)


def read_text_file(path: PathLike) -> str:
    """A whole UTF-8 text file, or :class:`MapFormatError` (missing, directory, not a regular
    file, larger than :data:`MAX_MAP_FILE_BYTES`, binary, empty)."""
    try:
        info = os.stat(path)
        if stat.S_ISDIR(info.st_mode):
            raise IsADirectoryError(21, "Is a directory")
        if not stat.S_ISREG(info.st_mode):
            raise MapFormatError(path, "cannot read file: not a regular file")
        if info.st_size > MAX_MAP_FILE_BYTES:
            raise MapFormatError(path, _file_too_large(info.st_size))
        with open(path, "rb") as handle:
            data = handle.read()
    except MapFormatError:
        raise
    except OSError as err:
        raise MapFormatError(path, f"cannot read file: {err.strerror or err}") from err
    except ValueError as err:  # e.g. a NUL byte in the path
        raise MapFormatError(path, f"cannot read file: {err}") from err
    if len(data) > MAX_MAP_FILE_BYTES:  # grew since the stat
        raise MapFormatError(path, _file_too_large(len(data)))
    if not data.strip():
        raise MapFormatError(path, "file is empty")
    if b"\x00" in data:
        raise MapFormatError(path, "binary file (contains NUL bytes), not a text map")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise MapFormatError(
            path, f"not a UTF-8 text file (invalid byte at offset {err.start})"
        ) from err


def _file_too_large(size: int) -> str:
    return (
        f"file of {size} bytes is larger than the {MAX_MAP_FILE_BYTES}-byte limit "
        f"(maps hold at most {MAX_MAP_CELLS} cells)"
    )


def _too_many_cells(rows: int, cols: int) -> str:
    return (
        f"a {rows}×{cols} map has {rows * cols} cells, more than antnav's limit of "
        f"{MAX_MAP_CELLS} (e.g. 2000×2000)"
    )


def _numbered_lines(text: str) -> list[tuple[int, str]]:
    """``(1-based line number, line without its line ending)`` for every line."""
    return [(number, line.removesuffix("\r")) for number, line in enumerate(text.split("\n"), 1)]


# --------------------------------------------------------------------------- text grid


def parse_text_grid(text: str, source: str, cell_size_m: float = 1.0) -> OccupancyGrid:
    """Parse the project's text grid (syntax in the module docstring)."""
    rows: list[list[bool]] = []
    first_row_line = 0
    for number, line in _numbered_lines(text):
        content = line.strip(_TEXT_SEPARATORS)
        if not content or content.startswith(COMMENT_PREFIXES):
            continue
        cells = _parse_text_row(line, source, number)
        if (len(rows) + 1) * len(cells) > MAX_MAP_CELLS:
            raise MapFormatError(
                source, _too_many_cells(len(rows) + 1, len(cells)) + " at this row", number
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


# --------------------------------------------------------------------------- MovingAI


@dataclass(frozen=True)
class _MovingAIHeader:
    height: int
    width: int
    height_line: int
    first_row_index: int  # index into the numbered lines of the first map row


def parse_movingai_map(text: str, source: str, cell_size_m: float = 1.0) -> OccupancyGrid:
    """Parse a MovingAI ``.map`` file (header ``type octile / height / width / map``)."""
    lines = _numbered_lines(text)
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
        raise MapFormatError(source, _too_many_cells(height, width), values["height"][1])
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


# --------------------------------------------------------------------------- ROS map_server


@dataclass(frozen=True)
class RosMapParams:
    """The fields of a ROS map_server YAML file (``image`` already resolved)."""

    image: Path
    resolution: float
    origin: tuple[float, float, float]
    negate: bool
    occupied_thresh: float
    free_thresh: float
    mode: str = "trinary"


def read_ros_map_yaml(path: PathLike) -> RosMapParams:
    """Parse and check a map_server YAML file (keys as nav2's ``loadMapYaml``)."""
    doc = _load_yaml_mapping(path)
    origin = _origin(doc, path)
    resolution = _positive_number(doc, "resolution", path)
    if resolution < MIN_CELL_SIZE_M:
        raise _field_error(
            path,
            "resolution",
            f"{resolution!r} m is below the smallest cell, {MIN_CELL_SIZE_M:g} m",
        )
    return RosMapParams(
        image=_image_path(doc, path),
        resolution=resolution,
        origin=origin,
        negate=_negate(doc, path),
        occupied_thresh=_fraction(doc, "occupied_thresh", path),
        free_thresh=_fraction(doc, "free_thresh", path),
        mode=_mode(doc, path),
    )


def _load_yaml_mapping(path: PathLike) -> dict[str, Any]:
    text = read_text_file(path)
    try:
        doc = yaml.safe_load(text)
    except yaml.MarkedYAMLError as err:
        line = err.problem_mark.line + 1 if err.problem_mark is not None else None
        raise MapFormatError(path, f"invalid YAML: {err.problem or err}", line) from err
    except (yaml.YAMLError, ValueError, OverflowError, RecursionError) as err:
        raise MapFormatError(path, f"invalid YAML: {err}") from err
    if not isinstance(doc, dict):
        raise MapFormatError(path, "not a map_server YAML file (top level is not a mapping)")
    return doc


def _field_error(path: PathLike, key: str, reason: str) -> MapFormatError:
    return MapFormatError(path, f"field '{key}': {reason}")


def _required(doc: dict[str, Any], key: str, path: PathLike) -> Any:
    if key not in doc or doc[key] is None:
        raise _field_error(path, key, "missing (required by map_server)")
    return doc[key]


def _as_float(value: Any) -> float | None:
    """``value`` as a finite float, or ``None`` if it is not a finite real number."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    try:
        number = float(value)
    except OverflowError:
        return None
    return number if math.isfinite(number) else None


def _positive_number(doc: dict[str, Any], key: str, path: PathLike) -> float:
    value = _required(doc, key, path)
    number = _as_float(value)
    if number is None or number <= 0:
        raise _field_error(path, key, f"must be a positive number, got {value!r}")
    return number


def _fraction(doc: dict[str, Any], key: str, path: PathLike) -> float:
    value = _required(doc, key, path)
    number = _as_float(value)
    if number is None or not 0.0 <= number <= 1.0:
        raise _field_error(path, key, f"must be a number from 0 to 1, got {value!r}")
    return number


def _origin(doc: dict[str, Any], path: PathLike) -> tuple[float, float, float]:
    value = _required(doc, "origin", path)
    numbers = [_as_float(v) for v in value] if isinstance(value, list) else []
    if len(numbers) != 3 or any(n is None for n in numbers):
        raise _field_error(
            path, "origin", f"must be a list [x, y, yaw] of 3 numbers, got {value!r}"
        )
    x, y, yaw = (float(n) for n in numbers if n is not None)
    if yaw != 0.0:
        raise _field_error(
            path, "origin", f"yaw {yaw!r} is not supported (rotated maps; use yaw 0)"
        )
    return (x, y, yaw)


def _negate(doc: dict[str, Any], path: PathLike) -> bool:
    value = _required(doc, "negate", path)
    if not isinstance(value, int):  # bool is an int; nav2 reads an int, then a bool
        raise _field_error(path, "negate", f"must be 0 or 1 (or true/false), got {value!r}")
    return bool(value)


def _mode(doc: dict[str, Any], path: PathLike) -> str:
    value = doc.get("mode", "trinary")
    if not isinstance(value, str) or value.lower() not in ROS_MODES:
        raise _field_error(path, "mode", f"must be trinary, scale or raw, got {value!r}")
    return value.lower()


def _image_path(doc: dict[str, Any], path: PathLike) -> Path:
    value = _required(doc, "image", path)
    if not isinstance(value, str) or not value:
        raise _field_error(path, "image", f"must be a non-empty file name, got {value!r}")
    image = Path(value)
    return image if image.is_absolute() else Path(path).parent / image


def _read_image(params: RosMapParams, path: PathLike) -> tuple[np.ndarray, np.ndarray | None]:
    """``(rgb, alpha)``: shades 0..1 of shape (H, W, 3) and (H, W) (``None`` without alpha)."""
    try:
        if not stat.S_ISREG(os.stat(params.image).st_mode):
            raise _field_error(path, "image", f"'{params.image}' is not a regular file")
        with warnings.catch_warnings():  # the size check below says it in one line
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            img = Image.open(params.image)
        with img:
            width, height = img.size
            if width * height > MAX_MAP_CELLS:
                raise _field_error(
                    path, "image", f"'{params.image}': {_too_many_cells(height, width)}"
                )
            img.load()
            return _image_channels(img)
    except MapFormatError:
        raise
    except FileNotFoundError as err:
        raise _field_error(path, "image", f"image file '{params.image}' not found") from err
    except Exception as err:  # Pillow raises many types for corrupt files
        raise _field_error(
            path, "image", f"cannot read image '{params.image}': {type(err).__name__}: {err}"
        ) from err


def _image_channels(img: Image.Image) -> tuple[np.ndarray, np.ndarray | None]:
    if img.mode.startswith("I"):  # 16/32-bit greyscale, e.g. a PGM with maxval > 255
        gray = np.clip(np.asarray(img, dtype=np.float64) / 65535.0, 0.0, 1.0)
        return np.repeat(gray[:, :, None], 3, axis=2), None
    has_alpha = img.mode in ("LA", "PA", "RGBA", "La", "RGBa") or (
        img.mode == "P" and "transparency" in img.info
    )
    data = np.asarray(img.convert("RGBA" if has_alpha else "RGB"), dtype=np.float64) / 255.0
    return data[:, :, :3], (data[:, :, 3] if has_alpha else None)


def ros_occupancy(rgb: np.ndarray, alpha: np.ndarray | None, params: RosMapParams) -> np.ndarray:
    """nav2 map_io's occupancy values (int8: 0 free, 100 occupied, -1 unknown, 1..99 scale).

    Row 0 is the image's top row (nav2 itself stores the bottom row first).
    """
    if params.mode == "raw":
        percent = np.floor(rgb.mean(axis=2) * 255.0 + 0.5)  # std::round, no negate
        inside = (percent >= OCC_FREE) & (percent <= OCC_OCCUPIED)
        return np.where(inside, percent, OCC_UNKNOWN).astype(np.int8)
    channels = [rgb[:, :, 0], rgb[:, :, 1], rgb[:, :, 2]]
    if params.mode == "trinary" and alpha is not None:
        channels.append(alpha)  # map_server averages opacity in with the colours
    shade = np.mean(channels, axis=0)
    occ = shade if params.negate else 1.0 - shade
    occupied = params.occupied_thresh < occ
    free = occ < params.free_thresh
    if params.mode == "trinary":
        values = np.full(occ.shape, OCC_UNKNOWN, dtype=np.int8)
    else:  # scale: between the thresholds, linearly 0..100
        span = params.occupied_thresh - params.free_thresh
        with np.errstate(divide="ignore", invalid="ignore"):
            scaled = np.rint((occ - params.free_thresh) / span * 100.0)
        values = np.nan_to_num(scaled, nan=OCC_UNKNOWN).clip(-1, 100).astype(np.int8)
    values[occupied] = OCC_OCCUPIED
    values[free] = OCC_FREE
    if params.mode == "scale" and alpha is not None:
        values[alpha < 1.0] = OCC_UNKNOWN
    return values


def ros_blocked(
    rgb: np.ndarray, alpha: np.ndarray | None, params: RosMapParams
) -> tuple[np.ndarray, np.ndarray]:
    """``(blocked, unknown)`` masks for planning.

    trinary / scale: a cell is free only where map_server reports it free
    (occupancy below ``free_thresh``, and opaque in scale mode); occupied,
    unknown and scale's in-between cells are blocked.  raw: the pixel value is
    the occupancy percentage; blocked if unknown or ``>= occupied_thresh * 100``.
    """
    values = ros_occupancy(rgb, alpha, params)
    unknown = values == OCC_UNKNOWN
    if params.mode == "raw":
        blocked = unknown | (values >= params.occupied_thresh * 100.0)
    else:
        blocked = values != OCC_FREE
    return blocked, unknown


def read_ros_occupancy(path: PathLike) -> tuple[RosMapParams, np.ndarray]:
    """The YAML fields and nav2's int8 occupancy values (row 0 = image top row)."""
    params = read_ros_map_yaml(path)
    rgb, alpha = _read_image(params, path)
    return params, ros_occupancy(rgb, alpha, params)


def load_ros_map_with_unknown(
    path: PathLike, cell_size_m: float | None = None
) -> tuple[OccupancyGrid, np.ndarray]:
    """A ROS map_server map and its boolean mask of unknown cells (also blocked in the grid)."""
    params = read_ros_map_yaml(path)
    rgb, alpha = _read_image(params, path)
    blocked, unknown = ros_blocked(rgb, alpha, params)
    size = params.resolution if cell_size_m is None else cell_size_m
    grid = OccupancyGrid(
        blocked, size, (params.origin[0], params.origin[1]), source=os.fspath(path)
    )
    return grid, unknown


def load_ros_map(path: PathLike, cell_size_m: float | None = None) -> OccupancyGrid:
    """A ROS map_server YAML + image map; unknown cells are blocked."""
    return load_ros_map_with_unknown(path, cell_size_m)[0]
