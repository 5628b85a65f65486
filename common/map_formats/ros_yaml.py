"""ROS map_server metadata: the YAML file's fields, checked as nav2's ``loadMapYaml``."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from common.map_formats.errors import MapFormatError, PathLike
from common.map_formats.text_file import read_text_file
from common.messages import MIN_CELL_SIZE_M

ROS_MODES: tuple[str, ...] = ("trinary", "scale", "raw")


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
        raise field_error(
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


def field_error(path: PathLike, key: str, reason: str) -> MapFormatError:
    """The error for one YAML field: ``path: field 'key': reason``."""
    return MapFormatError(path, f"field '{key}': {reason}")


def _required(doc: dict[str, Any], key: str, path: PathLike) -> Any:
    if key not in doc or doc[key] is None:
        raise field_error(path, key, "missing (required by map_server)")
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
        raise field_error(path, key, f"must be a positive number, got {value!r}")
    return number


def _fraction(doc: dict[str, Any], key: str, path: PathLike) -> float:
    value = _required(doc, key, path)
    number = _as_float(value)
    if number is None or not 0.0 <= number <= 1.0:
        raise field_error(path, key, f"must be a number from 0 to 1, got {value!r}")
    return number


def _origin(doc: dict[str, Any], path: PathLike) -> tuple[float, float, float]:
    value = _required(doc, "origin", path)
    numbers = [_as_float(v) for v in value] if isinstance(value, list) else []
    if len(numbers) != 3 or any(n is None for n in numbers):
        raise field_error(path, "origin", f"must be a list [x, y, yaw] of 3 numbers, got {value!r}")
    x, y, yaw = (float(n) for n in numbers if n is not None)
    if yaw != 0.0:
        raise field_error(path, "origin", f"yaw {yaw!r} is not supported (rotated maps; use yaw 0)")
    return (x, y, yaw)


def _negate(doc: dict[str, Any], path: PathLike) -> bool:
    value = _required(doc, "negate", path)
    if not isinstance(value, int):  # bool is an int; nav2 reads an int, then a bool
        raise field_error(path, "negate", f"must be 0 or 1 (or true/false), got {value!r}")
    return bool(value)


def _mode(doc: dict[str, Any], path: PathLike) -> str:
    value = doc.get("mode", "trinary")
    if not isinstance(value, str) or value.lower() not in ROS_MODES:
        raise field_error(path, "mode", f"must be trinary, scale or raw, got {value!r}")
    return value.lower()


def _image_path(doc: dict[str, Any], path: PathLike) -> Path:
    value = _required(doc, "image", path)
    if not isinstance(value, str) or not value:
        raise field_error(path, "image", f"must be a non-empty file name, got {value!r}")
    image = Path(value)
    return image if image.is_absolute() else Path(path).parent / image
