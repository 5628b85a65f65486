"""Any supported map file, by its suffix (:func:`load_map`)."""

from __future__ import annotations

import os
from pathlib import Path

from common.grid import OccupancyGrid
from common.map_formats.errors import PathLike
from common.map_formats.movingai import parse_movingai_map
from common.map_formats.ros_image import load_ros_map
from common.map_formats.text_file import read_text_file
from common.map_formats.text_grid import parse_text_grid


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
