"""`antnav experiment claims`: run for real on a couple of seeds; every verdict follows from
its numbers by the documented rule (recomputed here independently)."""

from __future__ import annotations

import json
import math
import statistics
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from antnav.claims_experiment import (
    NEAR_OPTIMAL_PCT,
    OPTIMAL_SHARE,
    PAPER_SHARE,
    SIGNIFICANT_Z,
    colony_convergence_iteration,
    heading_change_rad,
    late_improvements,
    lower_verdict,
    mean_distance_to_path_m,
    optimal_verdict,
    safe_verdict,
    sample,
)

REPO = Path(__file__).resolve().parents[2]
GLOBAL_IDS = [
    "aco-length",
    "aco-optimal",
    "aco-convergence-best-so-far",
    "aco-convergence-colony",
    "aco-turning-points",
    "aco-runtime",
    "pruning-length",
    "pruning-turning-points",
]
DYNAMIC_IDS = [
    "dwa-length",
    "dwa-time",
    "dwa-compute",
    "dwa-safe",
    "dwa-smoothness",
    "dwa-path-deviation",
    "dwa-initial-turn",
]


def antnav(*args: str, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "antnav.cli", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[subprocess.CompletedProcess[str], Path]:
    out = tmp_path_factory.mktemp("claims")
    proc = antnav(
        "experiment", "claims", "--seeds", "2", "--maps", "20x20", "--scenarios", "sample-small",
        "--out", str(out), "--no-progress",
    )  # fmt: skip
    return proc, out


@pytest.fixture(scope="module")
def report(run: tuple[subprocess.CompletedProcess[str], Path]) -> dict[str, Any]:
    proc, out = run
    assert proc.returncode == 0, proc.stderr
    return json.loads((out / "claims.json").read_text())


def expected_verdict(claim: dict[str, Any]) -> str:
    """The rule of the module docstring, written again from scratch."""
    imp = claim["improved"]
    if claim["rule"] == "safe":
        if claim["collisions"] > 0:
            return "contradicted"
        return "reproduced" if all(v == 1.0 for v in imp["values"]) else "weaker"
    if claim["rule"] == "optimal":
        ref = claim["reference"]
        share = sum(v <= ref + 1e-6 for v in imp["values"]) / len(imp["values"])
        if share >= OPTIMAL_SHARE:
            return "reproduced"
        return "weaker" if 100 * (imp["mean"] - ref) / ref <= NEAR_OPTIMAL_PCT else "contradicted"
    base = claim["baseline"]
    if imp["mean"] >= base["mean"]:
        return "contradicted"
    variance = sum(s["std"] ** 2 / (s["n"] - 1) if s["n"] > 1 else math.inf for s in (base, imp))
    diff = imp["mean"] - base["mean"]
    if math.isinf(variance) or (variance > 0 and abs(diff) / math.sqrt(variance) < SIGNIFICANT_Z):
        return "weaker"
    paper = claim["paper"]
    if paper and paper["change_pct"] is not None and base["mean"] != 0:
        ours = 100 * (base["mean"] - imp["mean"]) / base["mean"]
        if ours < PAPER_SHARE * -paper["change_pct"]:
            return "weaker"
    return "reproduced"


def test_the_command_writes_and_prints_one_row_per_claim(
    run: tuple[subprocess.CompletedProcess[str], Path], report: dict[str, Any]
) -> None:
    proc, out = run
    table = (out / "claims.md").read_text()
    assert table in proc.stdout
    assert "Traceback" not in proc.stderr
    ids = [c["id"] for c in report["claims"]]
    assert ids[: len(GLOBAL_IDS)] == [f"{i}/20x20" for i in GLOBAL_IDS]
    assert ids[len(GLOBAL_IDS) :] == [f"{i}/sample-small" for i in DYNAMIC_IDS]
    rows = [line for line in table.splitlines() if line.startswith("| ") and "**" in line]
    assert len(rows) == len(ids)
    for row, claim in zip(rows, report["claims"], strict=True):
        assert f"**{claim['verdict']}**" in row
        assert claim["why"].replace("|", "\\|") in row
    assert report["seeds"] == 2
    assert report["command"].startswith("antnav experiment claims --seeds 2 --maps 20x20")
    assert report["machine"]["cpus"] >= 1 and len(report["machine"]["load_before"]) == 3
    assert set(report["verdict_rules"]) == {"lower", "optimal", "safe"}


def test_every_verdict_follows_from_its_numbers(report: dict[str, Any]) -> None:
    for claim in report["claims"]:
        assert claim["verdict"] in ("reproduced", "weaker", "contradicted"), claim["id"]
        assert claim["why"].endswith("."), claim["id"]
        for side in ("baseline", "improved"):
            s = claim[side]
            if s is None:
                continue
            assert s["n"] == len(s["values"]) and s["n"] >= 1, claim["id"]
            assert s["mean"] == pytest.approx(statistics.fmean(s["values"]))
            assert s["std"] == pytest.approx(statistics.pstdev(s["values"]), abs=1e-9)
        assert claim["verdict"] == expected_verdict(claim), claim["id"]


def test_paper_numbers_are_those_of_table_1(report: dict[str, Any]) -> None:
    by_id = {c["id"]: c for c in report["claims"]}
    assert by_id["aco-length/20x20"]["paper"] == {
        "baseline": 34.48,
        "improved": 28.62,
        "change_pct": pytest.approx(-16.995, abs=1e-3),
    }
    convergence = by_id["aco-convergence-best-so-far/20x20"]
    assert convergence["paper"]["baseline"] == 42 and convergence["paper"]["improved"] == 8
    assert by_id["aco-optimal/20x20"]["reference"] == pytest.approx(29.799, abs=1e-3)
    assert by_id["dwa-length/sample-small"]["paper"] is None  # not one of the paper's maps
    # the A* reference is the optimum: no ACO run is shorter
    assert min(by_id["aco-length/20x20"]["improved"]["values"]) >= 29.799 - 1e-3


def test_bad_seeds_exit_2_before_any_output(tmp_path: Path) -> None:
    proc = antnav("experiment", "claims", "--seeds", "0", "--out", str(tmp_path), "--no-progress")
    assert proc.returncode == 2, proc.stderr
    assert len(proc.stderr.splitlines()) == 1
    assert not (tmp_path / "claims.json").exists()


# --- the rules and measurements, one case each ------------------------------------------


def test_lower_verdict_needs_the_direction_significance_and_half_the_papers_gain() -> None:
    base = sample("b", [10.0, 10.2, 9.8, 10.0])
    assert lower_verdict(base, sample("i", [10.5, 10.4, 10.6, 10.5]), -20.0)[0] == "contradicted"
    assert lower_verdict(base, sample("i", [9.9, 10.1, 9.7, 10.1]), None)[0] == "weaker"
    assert lower_verdict(base, sample("i", [9.0, 9.1, 8.9, 9.0]), -40.0)[0] == "weaker"
    verdict, change, z = lower_verdict(base, sample("i", [9.0, 9.1, 8.9, 9.0]), -15.0)
    assert verdict == "reproduced" and change == pytest.approx(-10.0) and z is not None and z < -2
    same = sample("i", [10.0, 10.0])
    assert lower_verdict(same, sample("i", [9.0, 9.0]), None) == ("reproduced", -10.0, None)
    assert lower_verdict(sample("b", [10.0]), sample("i", [5.0]), None)[0] == "weaker"  # n = 1
    assert lower_verdict(sample("b", [0.0, 0.0]), sample("i", [0.0, 0.0]), -5.0)[:2] == (
        "contradicted",
        None,
    )


def test_optimal_and_safe_verdicts() -> None:
    assert optimal_verdict(sample("i", [10.0] * 9 + [11.0]), 10.0)[0] == "reproduced"
    assert optimal_verdict(sample("i", [10.0, 10.6]), 10.0) == ("weaker", pytest.approx(3.0))
    assert optimal_verdict(sample("i", [12.0, 12.0]), 10.0)[0] == "contradicted"
    assert safe_verdict(sample("i", [1.0, 1.0]), 0) == "reproduced"
    assert safe_verdict(sample("i", [1.0, 0.0]), 0) == "weaker"
    assert safe_verdict(sample("i", [1.0, 1.0]), 1) == "contradicted"


def test_colony_convergence_is_where_the_iteration_best_stops_changing() -> None:
    assert colony_convergence_iteration([5.0, 4.0, 4.5, 4.0, 4.0]) == 4
    assert colony_convergence_iteration([3.0, 3.0]) == 1
    assert colony_convergence_iteration([]) is None
    cut = 2.0 - math.sqrt(2.0)
    history = [40.0] * 11 + [40.0 - cut, 40.0 - 3 * cut, 38.0]
    assert late_improvements(history) == (3, 2)  # two corner-cut steps, one that is not


def test_heading_change_wraps_and_distance_is_to_the_segments() -> None:
    trajectory = [[0.0, 0, 0, 3.1, 0, 0], [0.1, 0, 0, -3.1, 0, 0], [20.0, 0, 0, -2.1, 0, 0]]
    assert heading_change_rad(trajectory) == pytest.approx(2 * math.pi - 6.2 + 1.0)
    assert heading_change_rad(trajectory, until_s=10.0) == pytest.approx(2 * math.pi - 6.2)
    points = [[0.0, 1.0, 1.0], [0.0, 3.0, -2.0]]
    assert mean_distance_to_path_m(points, [(0.0, 0.0), (2.0, 0.0)]) == pytest.approx(
        (1.0 + math.hypot(1.0, 2.0)) / 2
    )
