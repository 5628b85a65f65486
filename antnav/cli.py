"""The `antnav` command line: plan, navigate, experiment, demo."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from antnav.errors import EXIT_BAD_INPUT, CliError, report


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr (and JSON with --json), exit 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise CliError("bad_argument", f"{self.prog}: {message}", EXIT_BAD_INPUT)


def build_parser() -> argparse.ArgumentParser:
    from antnav import (
        ablation,
        claims_experiment,
        config_command,
        demo_command,
        dynamic_experiment,
        experiment_command,
        export_command,
        fleet_experiment,
        goal_command,
        inspect_command,
        navigate_command,
        plan_command,
        random_fleet_command,
        replay_command,
        up_command,
    )

    parser = OneLineParser(prog="antnav", description=__doc__, allow_abbrev=False)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    plan_parser = sub.add_parser("plan", help="plan a global path on a map", allow_abbrev=False)
    plan_command.add_arguments(plan_parser)
    plan_parser.set_defaults(handler=plan_command.run)
    exp_parser = sub.add_parser("experiment", help="reproduce the paper's tables over many seeds")
    experiment_command.add_arguments(exp_parser)
    experiments = next(a for a in exp_parser._actions if isinstance(a, argparse._SubParsersAction))
    dynamic_experiment.add_arguments(experiments)
    claims_experiment.add_arguments(experiments)
    ablation.add_arguments(experiments)
    fleet_experiment.add_arguments(experiments)
    nav_parser = sub.add_parser(
        "navigate", help="run one dynamic scenario: global plan + DWA", allow_abbrev=False
    )
    navigate_command.add_arguments(nav_parser)
    nav_parser.set_defaults(handler=navigate_command.run)
    for name, module, text in (
        ("inspect", inspect_command, "summarise an MCAP recording (also a crashed one)"),
        ("replay", replay_command, "republish a recording onto Zenoh"),
        ("export", export_command, "write a recording's standard-typed topics as a ROS 2 bag"),
        ("up", up_command, "start every service as its own process and run a mission"),
        ("goal", goal_command, "send a running deployment a goal (or --cancel it)"),
        ("config", config_command, "print or check the local planner's configuration"),
        ("random-fleet", random_fleet_command, "write a seeded random fleet scenario file"),
    ):
        sub_parser = sub.add_parser(name, help=text, allow_abbrev=False)
        module.add_arguments(sub_parser)
        sub_parser.set_defaults(handler=module.run)
    demo_parser = sub.add_parser("demo", help="the default demonstration (what `make demo` runs)")
    demo_command.add_arguments(demo_parser)
    demo_parser.set_defaults(handler=demo_command.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    as_json = "--json" in argv
    try:
        args = build_parser().parse_args(argv)
        return int(args.handler(args))
    except CliError as err:
        return report(err, as_json)
    except KeyboardInterrupt:
        print("antnav: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went (`antnav inspect FILE | head`): not an error here
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # so the interpreter's last flush cannot fail
        return 0


if __name__ == "__main__":
    sys.exit(main())
