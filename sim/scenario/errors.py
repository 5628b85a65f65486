"""The one error a scenario file raises: :class:`ScenarioError`, one line naming the problem."""

from __future__ import annotations

from typing import Any


class ScenarioError(ValueError):
    """A scenario that cannot be used; ``str()`` is one line: file, field path, value, problem."""

    def __init__(self, source: str, field: str, value: Any, problem: str) -> None:
        self.source = source
        self.field = field
        self.value = value
        self.problem = problem
        where = f"{field} = {_show(value)}" if value is not MISSING else field
        super().__init__(" ".join(f"{source}: {where}: {problem}".split()))


MISSING: Any = type("_Missing", (), {"__repr__": lambda self: "<missing>"})()
"""The ``value`` of a :class:`ScenarioError` about a field that has none (the message then
names only the field)."""


def _show(value: Any, limit: int = 80) -> str:
    """A short one-line rendering of a bad value, arrays written as in TOML (``[1, 2]``)."""
    text = repr(_as_written(value))
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _as_written(value: Any) -> Any:
    if isinstance(value, tuple | list):
        return [_as_written(v) for v in value]
    if isinstance(value, dict):
        return {k: _as_written(v) for k, v in value.items()}
    return value
