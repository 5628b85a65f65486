"""The claims file's types: what ``claims.json`` holds, one :class:`Claim` per claim."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import msgspec

Verdict = Literal["reproduced", "weaker", "contradicted"]
Rule = Literal["lower", "optimal", "safe"]


class Sample(msgspec.Struct, frozen=True, kw_only=True):
    """One variant's values over the seeds (the runs a metric exists for)."""

    label: str
    values: list[float]
    mean: float
    std: float
    """Population standard deviation (as every antnav table shows)."""
    n: int


class PaperNumbers(msgspec.Struct, frozen=True, kw_only=True):
    baseline: float | None
    improved: float
    change_pct: float | None
    """(improved − baseline) / baseline, % (None without a baseline)."""


class Claim(msgspec.Struct, frozen=True, kw_only=True):
    id: str
    claim: str
    source: str
    where: str
    """The map (global claims) or scenario (dynamic claims)."""
    metric: str
    rule: Rule
    paper: PaperNumbers | None
    baseline: Sample | None
    improved: Sample
    reference: float | None = None
    """A*'s length (rule ``optimal``)."""
    collisions: int | None = None
    """Collisions of the improved runs (rule ``safe``)."""
    change_pct: float | None = None
    z: float | None = None
    """None when the standard error is 0 (a difference then counts as significant)."""
    verdict: Verdict
    why: str
    evidence: dict[str, float] = {}


class Machine(msgspec.Struct, frozen=True, kw_only=True):
    cpus: int | None
    cpu_model: str
    load_before: list[float]
    """1, 5, 15 min load averages when the runs began."""
    load_after: list[float]


def machine(load_before: Sequence[float]) -> Machine:
    model = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return Machine(
        cpus=os.cpu_count(),
        cpu_model=model,
        load_before=[round(x, 2) for x in load_before],
        load_after=[round(x, 2) for x in os.getloadavg()],
    )


class ClaimsReport(msgspec.Struct, frozen=True, kw_only=True):
    command: str
    seeds: int
    maps: list[str]
    scenarios: list[str]
    machine: Machine
    verdict_rules: dict[str, str]
    claims: list[Claim]
