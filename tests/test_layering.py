"""The layers: `common/`, `sim/` and `services/` never import the `antnav` command line."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
LOWER_LAYERS = ("common", "sim", "services")


def antnav_imports(source: Path) -> list[str]:
    """``line: statement`` for every import of ``antnav`` (or a submodule) in ``source``,
    at any depth: inside functions too."""
    found = []
    for node in ast.walk(ast.parse(source.read_text(), filename=str(source))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        if any(name == "antnav" or name.startswith("antnav.") for name in names):
            found.append(f"{node.lineno}: {ast.unparse(node)}")
    return found


def lower_layer_modules() -> list[Path]:
    return sorted(path for layer in LOWER_LAYERS for path in (REPO / layer).rglob("*.py"))


def test_the_walk_finds_the_services_entry_points() -> None:
    modules = {path.relative_to(REPO).as_posix() for path in lower_layer_modules()}
    assert {
        "services/simulator/__main__.py",
        "sim/scenario/__init__.py",
        "common/grid.py",
    } <= modules


def test_the_check_sees_an_import_inside_a_function(tmp_path: Path) -> None:
    module = tmp_path / "m.py"
    module.write_text("def f():\n    from antnav.errors import CliError\n    import antnav\n")
    assert antnav_imports(module) == ["2: from antnav.errors import CliError", "3: import antnav"]


@pytest.mark.parametrize(
    "module", lower_layer_modules(), ids=lambda path: path.relative_to(REPO).as_posix()
)
def test_no_lower_layer_module_imports_antnav(module: Path) -> None:
    assert antnav_imports(module) == []
