"""Pictures in the map frame: metre axes, row 0 on top, start and goal marked."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

from antnav import plotting
from common.grid import OccupancyGrid


@pytest.fixture
def grid() -> OccupancyGrid:
    """2 rows × 4 columns of 0.5 m, origin (10, -1)."""
    return OccupancyGrid(np.zeros((2, 4), dtype=bool), 0.5, (10.0, -1.0))


def kept_figures(monkeypatch: pytest.MonkeyPatch) -> list[Figure]:
    """The figures the plotting functions close, kept open to be looked at."""
    figures: list[Figure] = []
    monkeypatch.setattr(plotting.plt, "close", figures.append)
    return figures


def test_plot_paths_draws_metre_axes_and_marks_start_and_goal(
    grid: OccupancyGrid, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    figures = kept_figures(monkeypatch)
    plotting.plot_paths(grid, {"path": [(0, 0), (1, 1), (1, 3)]}, tmp_path / "p.png")
    ax = figures[0].axes[0]
    assert ax.get_xlim() == (10.0, 12.0)
    assert ax.get_ylim() == (-1.0, 0.0)
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x (m)", "y (m)")
    lines = {line.get_label(): line for line in ax.get_lines()}
    assert list(lines["path"].get_xdata()) == [10.25, 10.75, 11.75]
    assert list(lines["path"].get_ydata()) == [-0.25, -0.75, -0.75]  # row 0 on top
    assert (lines["start"].get_xdata()[0], lines["start"].get_ydata()[0]) == (10.25, -0.25)
    assert (lines["goal"].get_xdata()[0], lines["goal"].get_ydata()[0]) == (11.75, -0.75)
    legend = [text.get_text() for text in ax.get_legend().get_texts()]
    assert {"start", "goal"} <= set(legend)
    assert (tmp_path / "p.png").read_bytes()[:4] == b"\x89PNG"


def test_a_grey_cell_covers_its_square_in_metres(grid: OccupancyGrid) -> None:
    patch = plotting.cell_rectangle(grid, (0, 1))
    assert patch.get_xy() == (10.5, -0.5)
    assert (patch.get_width(), patch.get_height()) == (0.5, 0.5)


@pytest.mark.parametrize(
    ("end_s", "expected"),
    [(0.0, [0.0]), (2.5, [0.0, 1.0, 2.0, 2.5]), (3.0, [0.0, 1.0, 2.0, 3.0])],
)
def test_animation_frames_are_a_second_apart_and_end_at_the_end(
    end_s: float, expected: list[float]
) -> None:
    assert plotting.animation_frame_times(end_s, 1.0, 120) == expected


def test_a_long_run_is_spread_over_at_most_max_frames() -> None:
    times = plotting.animation_frame_times(1000.0, 1.0, 120)
    assert len(times) == 120
    assert times[-1] == 1000.0
