"""`antnav up --robots-per-process auto` (the default): a process per robot, but a realtime
fleet denser than the machine shares as many processes as cores (antnav/up_fleet.py)."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from antnav.up_command import add_arguments, service_arguments
from antnav.up_fleet import (
    AUTO,
    DENSE_ROBOTS_PER_CORE,
    auto_robots_per_process,
    planner_processes,
    resolve_robots_per_process,
    usable_cores,
)


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    return parser.parse_args(list(argv))


@pytest.mark.parametrize(
    ("robots", "realtime", "cores", "expected"),
    [
        (32, True, 2, 16),  # the 32-robot fleet on this 2-core machine: two processes
        (DENSE_ROBOTS_PER_CORE * 2, True, 2, 1),  # 16 on 2 cores: still one per robot
        (17, True, 2, 9),  # one more than that: two processes, 9 and 8 robots
        (32, False, 2, 1),  # lockstep waits for every answer: one per robot
        (32, True, 4, 1),
        (33, True, 4, 9),
        (3, True, 1, 1),
    ],
)
def test_auto_hosts_robots_together_only_in_a_dense_realtime_fleet(
    robots: int, realtime: bool, cores: int, expected: int
) -> None:
    assert auto_robots_per_process(robots, realtime=realtime, cores=cores) == expected


def test_auto_never_leaves_more_processes_than_cores_in_a_dense_fleet() -> None:
    for cores in (1, 2, 3, 4, 8):
        for robots in range(DENSE_ROBOTS_PER_CORE * cores + 1, 200):
            names = [f"r{i:03d}" for i in range(robots)]
            per_process = auto_robots_per_process(robots, realtime=True, cores=cores)
            processes = planner_processes(names, per_process)
            assert len(processes) == cores, (robots, cores)
            assert sorted(r for hosted in processes.values() for r in hosted) == names


def test_the_default_is_auto_and_an_explicit_count_is_kept() -> None:
    assert parse().robots_per_process == AUTO
    explicit = parse("--realtime", "--robots-per-process", "1", "--quiet")
    assert resolve_robots_per_process(explicit, 500) == 1
    assert resolve_robots_per_process(parse("--robots-per-process", "3"), 5) == 3


def test_resolving_auto_says_what_it_chose(capsys: pytest.CaptureFixture[str]) -> None:
    robots = DENSE_ROBOTS_PER_CORE * usable_cores() + 1
    chosen = resolve_robots_per_process(parse("--realtime"), robots)
    assert chosen > 1
    said = capsys.readouterr().err
    assert f"{robots} robots in realtime" in said and "--robots-per-process 1" in said
    assert resolve_robots_per_process(parse("--realtime", "--quiet"), robots) == chosen
    assert capsys.readouterr().err == ""
    assert resolve_robots_per_process(parse(), robots) == 1  # lockstep


@pytest.mark.parametrize("text", ["0", "-2", "many", "1.5"])
def test_a_bad_count_is_refused_by_the_parser(text: str) -> None:
    with pytest.raises(SystemExit):
        parse("--robots-per-process", text)


def test_the_services_arguments_take_auto_as_the_launcher_does() -> None:
    """A caller that builds the deployment from parsed arguments without ``run()`` (the
    network-namespace fleet test) gets the same processes."""
    few = [f"r{i}" for i in range(3)]
    processes = service_arguments(parse(), Path("fleet.toml"), None, few)
    assert {f"local_planner.{name}" for name in few} <= set(processes)
    dense = [f"r{i:03d}" for i in range(DENSE_ROBOTS_PER_CORE * usable_cores() + 1)]
    hosted = service_arguments(parse("--realtime", "--quiet"), Path("fleet.toml"), None, dense)
    groups = [name for name in hosted if name.startswith("local_planners.")]
    assert len(groups) == usable_cores()
    assert not any(name.startswith("local_planner.") for name in hosted)
