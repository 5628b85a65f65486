"""`antnav random-fleet`: write a seeded random fleet scenario (:mod:`sim.random_fleet`).

The fleets of ``antnav experiment fleet`` as files, to run with ``antnav navigate`` or
``antnav up`` (e.g. the 32-robot realtime fleet)::

    antnav random-fleet --robots 32 --seed 0 --out fleet32.toml
    antnav up --scenario fleet32.toml --realtime

Without ``--out`` the TOML goes to standard output (its map file as an absolute path).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from antnav.errors import EXIT_OK, CliError
from antnav.fleet_experiment import DEFAULT_MAP
from common.arguments import non_negative_int, positive_float, positive_int


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--robots", type=positive_int, required=True, metavar="N")
    parser.add_argument("--seed", type=non_negative_int, default=0, help="which fleet (default 0)")
    parser.add_argument(
        "--map", default=DEFAULT_MAP, help=f"map file or shipped map name (default {DEFAULT_MAP})"
    )
    parser.add_argument(
        "--time-limit-s", type=positive_float, help="the scenario's time limit (default 300)"
    )
    parser.add_argument("--out", help="scenario file to write (default: standard output)")


def run(args: argparse.Namespace) -> int:
    from antnav.fleet_experiment import draw_fleet
    from sim.scenario.encoding import scenario_toml

    options = {} if args.time_limit_s is None else {"time_limit_s": args.time_limit_s}
    scenario = draw_fleet(args.map, args.robots, args.seed, **options)
    if args.out is None:
        sys.stdout.write(scenario_toml(scenario))
        return EXIT_OK
    out = Path(args.out)
    try:
        out.write_text(scenario_toml(scenario, out.parent))
    except OSError as err:
        raise CliError("bad_output", f"cannot write {out}: {err.strerror}") from None
    print(f"wrote {out} ({scenario.name}: {args.robots} robots on {Path(args.map).stem})")
    return EXIT_OK


__all__ = ["add_arguments", "run"]
