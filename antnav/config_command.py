"""`antnav config --defaults [--preset NAME]`: the local planner's whole configuration as TOML.

Every tuning value of the local planner lives in one frozen
:class:`~services.local_planner.config.PlannerConfig`; this prints a preset (default
``improved``) with each field's description, in the form ``--planner-config FILE.toml``
reads back unchanged (:func:`~services.local_planner.config.files.load_planner_config`).
``--check FILE.toml`` reads a file and says what it changes from its preset, or the one
line naming the bad field.
"""

from __future__ import annotations

import argparse

from antnav.errors import EXIT_OK, CliError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from services.local_planner.config.files import PRESETS

    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument(
        "--defaults", action="store_true", help="print a preset's every field as TOML"
    )
    what.add_argument("--check", metavar="FILE.toml", help="read a planner config file")
    parser.add_argument(
        "--preset",
        choices=sorted(PRESETS),
        default="improved",
        help="--defaults: which preset (default %(default)s)",
    )


def run(args: argparse.Namespace) -> int:
    from services.local_planner.config.files import (
        PRESETS,
        PlannerConfigError,
        load_planner_config,
        planner_config_toml,
    )

    if args.defaults:
        print(planner_config_toml(PRESETS[args.preset]()), end="")
        return EXIT_OK
    try:
        config = load_planner_config(args.check)
    except PlannerConfigError as err:
        raise CliError("bad_planner_config", str(err)) from None
    print(f"{args.check}: a valid planner configuration ({config.variant} DWA)")
    return EXIT_OK


__all__ = ["add_arguments", "run"]
