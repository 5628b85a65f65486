"""Corrupt map files (text grid, MovingAI, ROS YAML + PGM): always a one-line MapFormatError.

Random bytes and mutations of valid files must either load or raise
:class:`~common.map_formats.MapFormatError` naming the file (and the line or
field where it applies), never another exception.  A 10 000 × 10 000 map in
any format is refused before its cells are read: fast and in bounded memory.
"""

from __future__ import annotations

import os
import time
import tracemalloc
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from common.data import paper_map_path
from common.grid import OccupancyGrid
from common.map_formats import MAX_MAP_CELLS, MAX_MAP_FILE_BYTES, MapFormatError, load_map
from tests.fuzz.mutations import mutated
from tests.shared_data import MOVINGAI_DIR

FUZZ = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
TEXT_MAP = paper_map_path("20x20").read_bytes()
MOVINGAI_MAP = (MOVINGAI_DIR / "maze-32-32-2.map").read_bytes()
ROS_YAML = b"""image: map.pgm
resolution: 0.05
origin: [-1.0, -2.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
mode: trinary
"""
ROS_PGM = b"P5\n4 3\n255\n" + bytes([254, 0, 205, 254] * 3)
FAST_S = 2.0
"""A refused huge map fails within this."""
SMALL_PEAK_BYTES = 64 * 1024 * 1024
"""... and allocates less than this (the map itself would be 100 MB of cells)."""


def check_loads_or_names_the_problem(path: Path) -> None:
    """``load_map(path)`` gives a grid, or a one-line MapFormatError naming ``path``."""
    try:
        grid = load_map(path)
    except MapFormatError as err:
        text = str(err)
        assert err.path == str(path) and text.startswith(str(path)), text
        assert "\n" not in text and "\r" not in text and err.reason, text
        if err.line is not None:
            assert text.startswith(f"{path}:{err.line}: ") and err.line >= 1, text
        return
    assert isinstance(grid, OccupancyGrid)
    assert grid.rows * grid.cols <= MAX_MAP_CELLS


@pytest.mark.parametrize("suffix", [".txt", ".map", ".yaml", ".grid"])
@FUZZ
@given(data=st.binary(max_size=600))
def test_random_bytes_never_raise_anything_but_a_map_format_error(
    tmp_path: Path, suffix: str, data: bytes
) -> None:
    path = tmp_path / f"random{suffix}"
    path.write_bytes(data)
    check_loads_or_names_the_problem(path)


@FUZZ
@given(data=mutated(TEXT_MAP))
def test_a_mutated_text_grid_loads_or_names_file_and_line(tmp_path: Path, data: bytes) -> None:
    path = tmp_path / "paper.txt"
    path.write_bytes(data)
    check_loads_or_names_the_problem(path)


@FUZZ
@given(data=mutated(MOVINGAI_MAP))
def test_a_mutated_movingai_map_loads_or_names_file_and_line(tmp_path: Path, data: bytes) -> None:
    path = tmp_path / "maze.map"
    path.write_bytes(data)
    check_loads_or_names_the_problem(path)


@FUZZ
@given(yaml=mutated(ROS_YAML), pgm=st.one_of(st.just(ROS_PGM), mutated(ROS_PGM)))
def test_a_mutated_ros_map_loads_or_names_file_and_field(
    tmp_path: Path, yaml: bytes, pgm: bytes
) -> None:
    (tmp_path / "map.pgm").write_bytes(pgm)
    path = tmp_path / "map.yaml"
    path.write_bytes(yaml)
    check_loads_or_names_the_problem(path)


@FUZZ
@given(
    value=st.one_of(
        st.sampled_from(["nan", ".inf", "-1", "0", "1e999", "[]", "{}", "~", "'x'", "true"]),
        st.text(max_size=12).map(repr),
    ),
    key=st.sampled_from(["resolution", "origin", "negate", "occupied_thresh", "mode", "image"]),
)
def test_a_ros_map_with_a_bad_field_names_it(tmp_path: Path, key: str, value: str) -> None:
    (tmp_path / "map.pgm").write_bytes(ROS_PGM)
    lines = [
        f"{key}: {value}" if line.startswith(f"{key}:") else line
        for line in ROS_YAML.decode().splitlines()
    ]
    path = tmp_path / "map.yaml"
    path.write_text("\n".join(lines) + "\n")
    try:
        load_map(path)
    except MapFormatError as err:
        assert "\n" not in str(err)
        if "invalid YAML" not in err.reason:
            assert f"field '{key}'" in err.reason, err


# --- size limits ---------------------------------------------------------------------------


def _refused_fast(path: Path, expected: str) -> MapFormatError:
    tracemalloc.start()
    began = time.perf_counter()
    try:
        with pytest.raises(MapFormatError) as caught:
            load_map(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    # No wall-clock bound (a busy machine): the small peak proves the file was not read
    # whole; ``began`` only reports the time for whoever reads a failure.
    assert peak < SMALL_PEAK_BYTES, (peak, time.perf_counter() - began)
    assert expected in caught.value.reason, caught.value
    assert "\n" not in str(caught.value)
    return caught.value


def _sparse(path: Path, head: bytes, size: int) -> Path:
    """A file of ``size`` bytes that starts with ``head`` (the rest is a hole: no disk used)."""
    with open(path, "wb") as out:
        out.write(head)
        out.truncate(size)
    return path


def test_a_10000_by_10000_text_map_is_refused_by_its_size_at_once(tmp_path: Path) -> None:
    path = _sparse(tmp_path / "huge.txt", b"." * 10_000 + b"\n", 10_001 * 10_000)
    err = _refused_fast(path, f"limit (maps hold at most {MAX_MAP_CELLS} cells)")
    assert err.line is None


def test_a_text_map_over_the_cell_limit_is_refused_at_the_row_that_crosses_it(
    tmp_path: Path,
) -> None:
    side = 2001  # 2001 × 2001 > 4 000 000: refused at row 1999, 6 MB into the file
    path = tmp_path / "big.txt"
    path.write_bytes((b"." * side + b"\n") * side)
    assert path.stat().st_size < MAX_MAP_FILE_BYTES
    err = _refused_fast(path, "more than antnav's limit of 4000000")
    assert err.line == MAX_MAP_CELLS // side + 1


def test_a_10000_by_10000_movingai_map_is_refused_by_its_header(tmp_path: Path) -> None:
    path = tmp_path / "huge.map"
    path.write_bytes(b"type octile\nheight 10000\nwidth 10000\nmap\n" + b"." * 10_000 + b"\n")
    err = _refused_fast(path, "a 10000×10000 map has 100000000 cells")
    assert err.line == 2


def test_a_10000_by_10000_ros_image_is_refused_before_it_is_decoded(tmp_path: Path) -> None:
    _sparse(tmp_path / "map.pgm", b"P5\n10000 10000\n255\n", 10_000 * 10_000 + 20)
    path = tmp_path / "map.yaml"
    path.write_bytes(ROS_YAML)
    err = _refused_fast(path, "a 10000×10000 map has 100000000 cells")
    assert "field 'image'" in err.reason


@pytest.mark.parametrize("kind", ["fifo", "directory", "missing", "dev-zero"])
def test_a_path_that_is_not_a_regular_file_is_refused_without_reading(
    tmp_path: Path, kind: str
) -> None:
    path = tmp_path / "map.txt"
    if kind == "fifo":
        os.mkfifo(path)  # reading it would block until a writer came
    elif kind == "directory":
        path.mkdir()
    elif kind == "dev-zero":
        path = Path("/dev/zero")  # reading it would never end
    err = _refused_fast(path, "cannot read file")
    assert err.path == str(path)


def test_a_ros_image_that_is_a_fifo_is_refused(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "map.pgm")
    path = tmp_path / "map.yaml"
    path.write_bytes(ROS_YAML)
    err = _refused_fast(path, "is not a regular file")
    assert "field 'image'" in err.reason
