"""Every production module stays small enough to read in one sitting: at most
:data:`MAX_MODULE_LINES` lines (aim for under 400; split by job, as `common/` is)."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PRODUCTION_FOLDERS = ("common", "sim", "services", "antnav")
MAX_MODULE_LINES = 450

BEING_SPLIT: set[str] = set()
"""Modules skipped while someone splits them (none now); remove an entry once its module is
under the limit."""


def production_modules() -> list[Path]:
    return sorted(path for folder in PRODUCTION_FOLDERS for path in (REPO / folder).rglob("*.py"))


def line_count(path: Path) -> int:
    with path.open("rb") as source:
        return sum(1 for _ in source)


def test_the_walk_finds_modules_in_every_folder() -> None:
    modules = {path.relative_to(REPO).as_posix() for path in production_modules()}
    assert {"common/grid.py", "sim/world.py", "antnav/cli.py"} <= modules
    assert "services/global_planner/server.py" in modules


def test_modules_being_split_still_exist() -> None:
    """An entry for a module that was moved or renamed would skip nothing, silently."""
    assert all((REPO / name).is_file() for name in BEING_SPLIT)


def test_line_count_counts_a_last_line_without_a_newline(tmp_path: Path) -> None:
    module = tmp_path / "m.py"
    module.write_text("a = 1\nb = 2")
    assert line_count(module) == 2


@pytest.mark.parametrize(
    "module", production_modules(), ids=lambda path: path.relative_to(REPO).as_posix()
)
def test_no_module_is_longer_than_the_limit(module: Path) -> None:
    if module.relative_to(REPO).as_posix() in BEING_SPLIT:
        pytest.skip("being split (see BEING_SPLIT)")
    assert line_count(module) <= MAX_MODULE_LINES
