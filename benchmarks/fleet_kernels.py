"""The DWA kernels on the moving rows a fleet gives them: calls recorded from a real fleet.

Run with ``python -m benchmarks.fleet_kernels [--robots 32] [--seconds 15]``.  Fleet seed
0 of ``--robots`` robots on the warehouse map (``sim.random_fleet``) runs in one process
in lockstep (``antnav.navigation.navigate_fleet``, the improved preset, cooperation on)
for ``--seconds`` of simulated time; every call of the rollout and contact-time kernels
with more than ``--min-rows`` moving rows (an announced route is many legs, each holding
from one time to the next) is kept.  Then every kept call is replayed and timed, and the
table gives, per kernel: the calls, their mean rows, the rows that hold at a step's time
on average (what the kernels ask since they look only at those), and the mean time per
call.  The outputs of the replay equal the fleet's own calls (checked).  The contact
calls are also replayed asking the map at every held pose again (``static_clear_steps``
0): passive safety vouches for the poses its rollout found free; the results must
not change (checked), only the time.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import services.local_planner.rollout as rollout_module
from antnav.navigation import navigate_fleet
from sim.random_fleet import random_fleet

KERNELS = {"rollout": "rollout_kernel", "contact": "contact_time_kernel"}
"""Name in the table → the kernel's name in :mod:`services.local_planner.rollout`."""
ROWS_STEP_STEPS = {"rollout": (18, 5, 6), "contact": (21, 5, 7)}
"""Where each kernel's arguments hold the packed rows, the step and the number of steps."""

Call = tuple[tuple[Any, ...], Any]


def record_calls(robots: int, seconds: float, min_rows: int) -> dict[str, list[Call]]:
    """The kernel calls (arguments, result) of the fleet's first ``seconds`` with more than
    ``min_rows`` rows."""
    kept: dict[str, list[Call]] = {name: [] for name in KERNELS}
    originals = {name: getattr(rollout_module, attr) for name, attr in KERNELS.items()}

    def recording(name: str) -> Callable[..., Any]:
        kernel, rows_at = originals[name], ROWS_STEP_STEPS[name][0]

        def call(*args: Any) -> Any:
            result = kernel(*args)
            if args[rows_at].shape[0] > min_rows:
                copied = tuple(np.copy(a) if isinstance(a, np.ndarray) else a for a in args)
                kept[name].append((copied, result))
            return result

        return call

    try:
        for name, attr in KERNELS.items():
            setattr(rollout_module, attr, recording(name))
        fleet = random_fleet("warehouse-64x64", robots, 0, time_limit_s=seconds)
        navigate_fleet(fleet, "improved", 0)
    finally:
        for name, attr in KERNELS.items():
            setattr(rollout_module, attr, originals[name])
    return kept


def rows_holding(moving: np.ndarray, step_s: float, n_steps: int) -> float:
    """Mean over the steps k ≤ ``n_steps`` of the rows whose prediction holds at k·step."""
    times = step_s * np.arange(n_steps + 1)[:, None]
    return float(((times <= moving[None, :, 6]) & (times >= moving[None, :, 7])).sum(1).mean())


def same(a: Any, b: Any) -> bool:
    if isinstance(a, tuple):
        return all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    return bool(np.array_equal(a, b))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--robots", type=int, default=32)
    parser.add_argument("--seconds", type=float, default=15.0, help="simulated time recorded")
    parser.add_argument("--min-rows", type=int, default=20)
    args = parser.parse_args(argv)
    calls = record_calls(args.robots, args.seconds, args.min_rows)
    print(
        f"machine: {os.cpu_count()} CPUs, {platform.processor() or platform.machine()}, "
        f"load {os.getloadavg()[0]:.2f}; fleet of {args.robots}, {args.seconds:g} s recorded"
    )
    print()
    print("| kernel | calls | rows (mean) | rows holding per step (mean) | ms per call |")
    print("|---|---:|---:|---:|---:|")
    for name, attr in KERNELS.items():
        kept, kernel = calls[name], getattr(rollout_module, attr)
        if not kept:
            print(f"| {name} | 0 | – | – | – |")
            continue
        rows_at, step_at, steps_at = ROWS_STEP_STEPS[name]
        rows = statistics.fmean(a[rows_at].shape[0] for a, _ in kept)
        holding = statistics.fmean(
            rows_holding(a[rows_at], a[step_at], a[steps_at]) for a, _ in kept
        )
        variants = {name: kept}
        if name == "contact":  # the same calls asking the map at every held pose too
            variants["contact, held poses asked again"] = [((*a[:-1], 0), r) for a, r in kept]
        for label, replayed in variants.items():
            per_call_ms = replay_ms(kernel, replayed, label)
            print(f"| {label} | {len(kept)} | {rows:.1f} | {holding:.2f} | {per_call_ms:.3f} |")
    return 0


def replay_ms(kernel: Callable[..., Any], calls: list[Call], label: str) -> float:
    """Mean ms per call of replaying ``calls``; exits if a result differs from the recorded."""
    began = time.perf_counter()
    results = [kernel(*call_args) for call_args, _ in calls]
    per_call_ms = 1000.0 * (time.perf_counter() - began) / len(calls)
    if not all(same(result, want) for result, (_, want) in zip(results, calls, strict=True)):
        raise SystemExit(f"{label}: the replay differs from the fleet's own calls")
    return per_call_ms


if __name__ == "__main__":
    raise SystemExit(main())
