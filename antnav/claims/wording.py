"""How a change reads, in a claim's *why* and in the table."""

from __future__ import annotations

from antnav.claims.report import PaperNumbers


def pct(value: float | None) -> str:
    """A change in percent, signed to one decimal (``+3.2 %``); ``–`` for none."""
    return "–" if value is None else f"{value:+.1f} %"


def versus(change: float | None, paper: PaperNumbers | None) -> str:
    """antnav's change, and the paper's beside it when there is one."""
    if paper is None or paper.change_pct is None:
        return pct(change)
    return f"{pct(change)} against the paper's {pct(paper.change_pct)}"
