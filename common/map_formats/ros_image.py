"""ROS map_server images: pixels to occupancy exactly like nav2_map_server's ``map_io.cpp``,
and to the blocked cells a planner needs (unknown cells are blocked)."""

from __future__ import annotations

import os
import stat
import warnings

import numpy as np
from PIL import Image

from common.grid import OccupancyGrid
from common.map_formats.errors import MapFormatError, PathLike, too_many_cells
from common.map_formats.ros_yaml import RosMapParams, field_error, read_ros_map_yaml
from common.messages import MAX_MAP_CELLS

OCC_FREE = 0
OCC_OCCUPIED = 100
OCC_UNKNOWN = -1


def _read_image(params: RosMapParams, path: PathLike) -> tuple[np.ndarray, np.ndarray | None]:
    """``(rgb, alpha)``: shades 0..1 of shape (H, W, 3) and (H, W) (``None`` without alpha)."""
    try:
        if not stat.S_ISREG(os.stat(params.image).st_mode):
            raise field_error(path, "image", f"'{params.image}' is not a regular file")
        with warnings.catch_warnings():  # the size check below says it in one line
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            img = Image.open(params.image)
        with img:
            width, height = img.size
            if width * height > MAX_MAP_CELLS:
                raise field_error(
                    path, "image", f"'{params.image}': {too_many_cells(height, width)}"
                )
            img.load()
            return _image_channels(img)
    except MapFormatError:
        raise
    except FileNotFoundError as err:
        raise field_error(path, "image", f"image file '{params.image}' not found") from err
    except Exception as err:  # Pillow raises many types for corrupt files
        raise field_error(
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
