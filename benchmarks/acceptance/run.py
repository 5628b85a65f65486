"""Run the acceptance scenarios (``benchmarks/acceptance/*.toml``) with both DWA variants.

``nice -n 5 .venv/bin/python benchmarks/acceptance/run.py`` runs every scenario with
the improved and the traditional DWA for ACO seeds 0, 1 and 2, one run at a time, in
this process (``antnav.navigate``, what ``antnav navigate --json`` runs), and prints a
markdown table per scenario and variant plus totals per variant.  Each run's outcome is
also written, one JSON object per line, to ``--out`` (default
``benchmarks/acceptance/results.jsonl``); ``--from-results FILE`` prints the tables of
an earlier file without running anything.  ``--seed`` of ``antnav navigate`` (and so
each run here) changes only the ACO seed: the obstacles keep the phases of the file.
``--random-phases`` also draws the phases with the seed, as ``antnav experiment
dynamic`` does (results in ``results-random-phases.jsonl``).

A collision counts as *moving* when the robot's |v| at contact exceeds 0.01 m/s: the
rule of ``antnav experiment ablation`` (``MOVING_CONTACT_MPS``), where a run ends at its
first contact and the speed at contact is that of the trajectory's last row.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from sim.scenario import Scenario

HERE = Path(__file__).resolve().parent
VARIANTS = ("improved", "traditional")
MOVING_CONTACT_MPS = 0.01
"""|v| at contact above which a collision counts as "while moving" (antnav.ablation)."""


@dataclass(frozen=True)
class RunResult:
    """One run: a scenario, a DWA variant and an ACO seed."""

    scenario: str
    variant: str
    seed: int
    reached: bool
    collisions: int
    contact_speed_mps: float | None
    """|v| of the robot at the collision (None: no collision)."""
    contact_time_s: float | None
    contact_xy_m: tuple[float, float] | None
    reason: str
    time_to_goal_s: float | None
    trajectory_length_m: float
    min_clearance_m: float | None
    closest_moving_m: float | None
    """Smallest gap between the robot's footprint and any moving obstacle's over the run
    (None: the scenario has none)."""
    replans: int
    steps: int
    wall_s: float

    @property
    def moving_collision(self) -> bool:
        return self.contact_speed_mps is not None and self.contact_speed_mps > MOVING_CONTACT_MPS

    @property
    def failed(self) -> bool:
        return not self.reached or self.collisions > 0


def closest_moving_m(scenario: Scenario, trajectory: Sequence[Sequence[float]]) -> float | None:
    """The smallest gap between the robot's disc and a moving obstacle (disc, or axis-aligned
    square) at the trajectory's rows; None when the scenario has no moving obstacle."""
    from sim.collision import distance_to_box_m
    from sim.scenario import moving_obstacles, scenario_grid

    obstacles = moving_obstacles(scenario, scenario_grid(scenario))
    if not obstacles:
        return None
    radius_m = scenario.robot.radius_m
    best = math.inf
    for t_s, x_m, y_m, *_ in trajectory:
        for obstacle in obstacles:
            ox, oy, _, _ = obstacle.state_at(t_s)
            size = obstacle.size_m
            if obstacle.shape == "disc":
                gap = math.hypot(x_m - ox, y_m - oy) - size
            else:
                gap = distance_to_box_m(x_m, y_m, ox - size, oy - size, ox + size, oy + size)
            best = min(best, gap - radius_m)
    return best


def run_one(path: Path, variant: str, seed: int, *, random_phases: bool = False) -> RunResult:
    """Run ``path`` with ``variant`` and ACO ``seed``; a failed first plan is a failed run.

    ``random_phases``: the moving obstacles' phases are drawn with ``seed`` too
    (:func:`sim.scenario.randomized_phases`, as ``antnav experiment dynamic`` does)."""
    from antnav import NoPathError, load_scenario, navigate
    from sim.scenario import randomized_phases

    scenario = load_scenario(path)
    if random_phases:
        scenario = randomized_phases(scenario, seed)
    started = time.perf_counter()
    try:
        run = navigate(scenario, variant, seed)  # type: ignore[arg-type]
    except NoPathError as err:
        return RunResult(
            scenario=scenario.name, variant=variant, seed=seed, reached=False, collisions=0,
            contact_speed_mps=None, contact_time_s=None, contact_xy_m=None,
            reason=f"no path: {err}", time_to_goal_s=None, trajectory_length_m=0.0,
            min_clearance_m=None, closest_moving_m=None, replans=0, steps=0,
            wall_s=time.perf_counter() - started,
        )  # fmt: skip
    last = run.trajectory[-1] if run.trajectory else None
    collided = run.collisions > 0 and last is not None
    return RunResult(
        scenario=scenario.name,
        variant=variant,
        seed=seed,
        reached=run.reached,
        collisions=run.collisions,
        contact_speed_mps=abs(last[4]) if collided and last is not None else None,
        contact_time_s=last[0] if collided and last is not None else None,
        contact_xy_m=(last[1], last[2]) if collided and last is not None else None,
        reason=run.reason,
        time_to_goal_s=run.time_to_goal_s,
        trajectory_length_m=run.trajectory_length_m,
        min_clearance_m=run.min_clearance_m,
        closest_moving_m=closest_moving_m(scenario, run.trajectory),
        replans=run.replans,
        steps=run.steps,
        wall_s=time.perf_counter() - started,
    )


def _other_reason(r: RunResult) -> str | None:
    """The reason of a run that neither reached the goal nor collided."""
    if r.reached or r.collisions:
        return None
    return "time limit" if r.reason == "time limit" else "stuck"


def _row(label: str, variant: str, results: Sequence[RunResult]) -> str:
    times = [r.time_to_goal_s for r in results if r.time_to_goal_s is not None]
    others = Counter(reason for r in results if (reason := _other_reason(r)) is not None)
    other_text = ", ".join(f"{n} {reason}" for reason, n in sorted(others.items())) or "–"
    time_text = f"{statistics.fmean(times):.1f}" if times else "–"
    gaps = [r.closest_moving_m for r in results if r.closest_moving_m is not None]
    gap_text = f"{min(gaps):.2f}" if gaps else "–"
    return (
        f"| {label} | {variant} | {len(results)} | {sum(r.reached for r in results)} "
        f"| {sum(r.collisions for r in results)} | {sum(r.moving_collision for r in results)} "
        f"| {other_text} | {time_text} | {gap_text} |"
    )


def format_tables(results: Sequence[RunResult]) -> str:
    """The per-scenario-and-variant table, the per-variant totals and the failing runs."""
    header = (
        "| scenario | DWA | runs | reached | collisions | collisions while moving "
        "| stuck / other | mean time to goal (s) | closest to a moving obstacle (m) |\n"
        "|---|---|---|---|---|---|---|---|---|"
    )
    scenarios = list(dict.fromkeys(r.scenario for r in results))
    lines = [header]
    for name in scenarios:
        for variant in VARIANTS:
            group = [r for r in results if r.scenario == name and r.variant == variant]
            if group:
                lines.append(_row(name, variant, group))
    lines += ["", "Totals per variant:", "", header]
    for variant in VARIANTS:
        group = [r for r in results if r.variant == variant]
        if group:
            lines.append(_row(f"all {len(scenarios)} scenarios", variant, group))
    failing = [r for r in results if r.failed]
    lines += ["", f"Failing runs ({len(failing)}):", ""]
    for r in failing:
        contact = (
            f", contact at t={r.contact_time_s:.1f} s, |v|={r.contact_speed_mps:.2f} m/s, "
            f"({r.contact_xy_m[0]:.2f}, {r.contact_xy_m[1]:.2f}) m"
            if r.contact_xy_m is not None
            and r.contact_time_s is not None
            and r.contact_speed_mps is not None
            else ""
        )
        lines.append(
            f"- {r.scenario} / {r.variant} / seed {r.seed}: {r.reason}{contact}, "
            f"replans {r.replans}"
        )
    return "\n".join(lines)


def _load(path: Path) -> list[RunResult]:
    results = []
    for line in path.read_text().splitlines():
        if line.strip():
            data = json.loads(line)
            xy = data.get("contact_xy_m")
            data["contact_xy_m"] = tuple(xy) if xy is not None else None
            results.append(RunResult(**data))
    return results


def run_all(
    scenarios: Iterable[Path],
    variants: Sequence[str],
    seeds: Sequence[int],
    out: Path,
    *,
    random_phases: bool = False,
) -> list[RunResult]:
    results = []
    with out.open("w") as sink:
        for path in scenarios:
            for variant in variants:
                for seed in seeds:
                    result = run_one(path, variant, seed, random_phases=random_phases)
                    results.append(result)
                    sink.write(json.dumps(asdict(result)) + "\n")
                    sink.flush()
                    print(
                        f"{result.scenario} {variant} seed {seed}: {result.reason}, "
                        f"collisions {result.collisions}, {result.wall_s:.1f} s wall",
                        file=sys.stderr,
                        flush=True,
                    )
    return results


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "scenarios", nargs="*", type=Path,
        help="scenario files (default: every *.toml next to this script)",
    )  # fmt: skip
    parser.add_argument("--variants", nargs="+", choices=VARIANTS, default=list(VARIANTS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument(
        "--random-phases", action="store_true",
        help="draw the moving obstacles' phases with each seed too (as experiment dynamic)",
    )  # fmt: skip
    parser.add_argument(
        "--out", type=Path, default=None, help="default: results[-random-phases].jsonl"
    )
    parser.add_argument("--from-results", type=Path, default=None, metavar="FILE.jsonl")
    args = parser.parse_args(argv)
    if args.from_results is not None:
        results = _load(args.from_results)
    else:
        scenarios = args.scenarios or sorted(HERE.glob("*.toml"))
        out = args.out or HERE / (
            "results-random-phases.jsonl" if args.random_phases else "results.jsonl"
        )
        results = run_all(
            scenarios, args.variants, args.seeds, out, random_phases=args.random_phases
        )
    print(format_tables(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
