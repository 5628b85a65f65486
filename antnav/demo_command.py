"""`antnav demo` (what `make demo` runs): the default scenario over Zenoh, a recording, a plot."""

from __future__ import annotations

import argparse
from pathlib import Path

from antnav import up_command


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default="out/demo", help="folder for the plot")
    parser.add_argument("--scenario", default=up_command.DEFAULT_SCENARIO)


def run(args: argparse.Namespace) -> int:
    from antnav.recording_plot import plot_recording

    record = up_command.default_recording_path(Path(args.scenario).stem)
    # `antnav up`'s own parser fills every option it has (new ones included) with its default
    up_parser = argparse.ArgumentParser(prog="antnav up")
    up_command.add_arguments(up_parser)
    up_args = up_parser.parse_args(
        ["--scenario", args.scenario, "--lockstep", "--record", str(record)]
    )
    status = up_command.run(up_args)
    png = plot_recording(record, Path(args.out) / f"{record.stem}.png")
    print(f"plot                  {png}")
    print(f"inspect it with       antnav inspect {record}")
    return status
