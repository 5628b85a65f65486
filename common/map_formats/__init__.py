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

The package, one format per module: :mod:`~common.map_formats.text_grid`,
:mod:`~common.map_formats.movingai`, :mod:`~common.map_formats.ros_yaml` and
:mod:`~common.map_formats.ros_image`; :mod:`~common.map_formats.loading`
(:func:`load_map`), :mod:`~common.map_formats.text_file` (reading a text file
safely) and :mod:`~common.map_formats.errors`.  Every name is importable from
``common.map_formats`` itself.
"""

from __future__ import annotations

from common.map_formats.errors import MapFormatError, PathLike
from common.map_formats.loading import load_map
from common.map_formats.movingai import (
    MOVINGAI_BLOCKED,
    MOVINGAI_PASSABLE,
    parse_movingai_map,
)
from common.map_formats.ros_image import (
    OCC_FREE,
    OCC_OCCUPIED,
    OCC_UNKNOWN,
    load_ros_map,
    load_ros_map_with_unknown,
    read_ros_occupancy,
    ros_blocked,
    ros_occupancy,
)
from common.map_formats.ros_yaml import ROS_MODES, RosMapParams, read_ros_map_yaml
from common.map_formats.text_file import MAX_MAP_FILE_BYTES, read_text_file
from common.map_formats.text_grid import (
    COMMENT_PREFIXES,
    TEXT_BLOCKED_CELLS,
    TEXT_FREE_CELLS,
    format_text_grid,
    parse_text_grid,
    write_text_grid,
)
from common.messages import MAX_MAP_CELLS, MIN_CELL_SIZE_M

__all__ = [
    "COMMENT_PREFIXES",
    "MAX_MAP_CELLS",
    "MAX_MAP_FILE_BYTES",
    "MIN_CELL_SIZE_M",
    "MOVINGAI_BLOCKED",
    "MOVINGAI_PASSABLE",
    "OCC_FREE",
    "OCC_OCCUPIED",
    "OCC_UNKNOWN",
    "ROS_MODES",
    "TEXT_BLOCKED_CELLS",
    "TEXT_FREE_CELLS",
    "MapFormatError",
    "PathLike",
    "RosMapParams",
    "format_text_grid",
    "load_map",
    "load_ros_map",
    "load_ros_map_with_unknown",
    "parse_movingai_map",
    "parse_text_grid",
    "read_ros_map_yaml",
    "read_ros_occupancy",
    "read_text_file",
    "ros_blocked",
    "ros_occupancy",
    "write_text_grid",
]
