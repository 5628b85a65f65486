"""Numbers as the text output shows them: metres and map-frame points, rounded for a reader.

JSON output never goes through here: it keeps full precision.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from common.grid import Cell


def coordinate(value: float) -> str:
    """A coordinate in metres to the millimetre, trailing zeros dropped: ``0.125``, ``19.5``."""
    if not math.isfinite(value):
        return str(value)
    text = f"{value:.3f}".rstrip("0").rstrip(".")
    return "0" if text == "-0" else text


def pair(xy: Sequence[float]) -> str:
    """A map-frame point without its unit: ``(0.5, 19.5)`` (for a column headed "(m)")."""
    return f"({coordinate(xy[0])}, {coordinate(xy[1])})"


def point(xy: Sequence[float]) -> str:
    """A map-frame point: ``(0.5, 19.5) m``."""
    return f"{pair(xy)} m"


def points(xys: Sequence[Sequence[float]]) -> str:
    """Several points on one line, the unit once: ``(0.5, 19.5) (3.5, 16.5) m``."""
    return " ".join(pair(xy) for xy in xys) + " m"


def cell(c: Cell) -> str:
    """``(row, col)``."""
    return f"({c[0]}, {c[1]})"


def cells(cs: Sequence[Cell]) -> str:
    return " ".join(f"({r},{c})" for r, c in cs)


def metres(value: float | None, digits: int = 2) -> str:
    """A length: ``7.45 m``; ``-`` for none."""
    return "-" if value is None or not math.isfinite(value) else f"{value:.{digits}f} m"


def milliseconds(seconds: float) -> str:
    """A duration in ms with about three significant digits: ``0.062 ms``, ``18.3 ms``."""
    ms = seconds * 1000.0
    if ms >= 100:
        return f"{ms:.0f} ms"
    if ms >= 10:
        return f"{ms:.1f} ms"
    if ms >= 1:
        return f"{ms:.2f} ms"
    return f"{ms:.3f} ms"
