"""The small pieces the fault handling rests on, without a bus: restart arguments, the
recorder's free file name, the simulator's "at rest"."""

from __future__ import annotations

import sys
from pathlib import Path

from antnav.launcher import RESTART_ARGS, Deployment
from antnav.navigate_command import load, resolve_scenario
from services.recorder.__main__ import free_output_path
from services.simulator.core import SimulatorCore


def test_a_restarted_service_gets_its_restart_arguments_and_a_first_start_does_not(
    tmp_path: Path,
) -> None:
    deployment = Deployment.build(
        ["--namespace", "n"],
        {"recorder": ["--output", "x.mcap"], "map_server": []},
        tmp_path,
        python=sys.executable,
    )
    recorder = deployment.services["recorder"]
    assert recorder.restart_args == RESTART_ARGS["recorder"] == ("--no-overwrite",)
    assert deployment.services["map_server"].restart_args == ()
    recorder.argv = [sys.executable, "-c", "import sys; print(sys.argv[1:])", *recorder.argv[3:]]
    recorder.start()
    assert recorder.process is not None and recorder.process.wait(timeout=30) == 0
    deployment.restart("recorder")
    assert recorder.process.wait(timeout=30) == 0
    first, second = recorder.log_path.read_text().splitlines()
    assert "--no-overwrite" not in first and second.endswith("'--no-overwrite']")
    assert recorder.restarts == 1


def test_the_recorder_starts_first_and_the_rest_start_once_each(tmp_path: Path) -> None:
    """antnav up starts the recorder alone and waits for it, so the recording has every
    once-only message (a slow recorder missed the first global path); then the rest."""
    deployment = Deployment.build(
        ["--namespace", "n"], {"recorder": [], "map_server": [], "simulator": []}, tmp_path
    )
    for service in deployment.services.values():
        service.argv = [sys.executable, "-c", f"print({service.name!r})"]
    assert deployment.start_first("recorder")
    assert [s.name for s in deployment.services.values() if s.process] == ["recorder"]
    recorder_process = deployment.services["recorder"].process
    deployment.start_all()
    assert deployment.services["recorder"].process is recorder_process  # not a second one
    for service in deployment.services.values():
        assert service.process is not None and service.process.wait(timeout=30) == 0
        assert service.log_path.read_text().split() == [service.name]
    assert not Deployment.build([], {"map_server": []}, tmp_path).start_first("recorder")


def test_the_recorder_keeps_an_existing_file_and_takes_the_first_free_number(
    tmp_path: Path,
) -> None:
    path = tmp_path / "run.mcap"
    assert free_output_path(path) == path
    path.write_bytes(b"crashed")
    assert free_output_path(path) == tmp_path / "run.1.mcap"
    (tmp_path / "run.1.mcap").write_bytes(b"crashed too")
    assert free_output_path(path) == tmp_path / "run.2.mcap"


def test_the_robot_is_at_rest_only_once_stopped_with_its_last_command_timed_out() -> None:
    core = SimulatorCore(load(str(resolve_scenario("u-trap"))))
    assert core.at_rest  # no command yet
    core.world.step(1.0, 0.0)
    assert not core.at_rest
    steps = 0
    while not core.at_rest:
        core.world.step_without_command()
        steps += 1
    # 0.5 s of the last command, then braking at 0.5 m/s² from 0.02 m/s: a few ticks.
    assert 5 <= steps <= 8 and core.world.pose.v == 0.0
