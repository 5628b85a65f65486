"""Where the shipped scenario files live, and which they are."""

from __future__ import annotations

from pathlib import Path

SCENARIO_DIR = Path(__file__).parent.parent / "scenarios"
"""Where the shipped scenario files live."""


def shipped_scenarios() -> list[Path]:
    """The scenario files shipped in :data:`SCENARIO_DIR`, sorted by name."""
    return sorted(SCENARIO_DIR.glob("*.toml"))
