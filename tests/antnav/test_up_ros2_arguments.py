"""`antnav up --ros2 --no-sim` starts its local planner without the command phase unless
asked (antnav/up_ros2.py): a ROS base acts on a command when it comes."""

from __future__ import annotations

import argparse
from pathlib import Path

from antnav.up_ros2 import service_arguments


def _args(**given: object) -> argparse.Namespace:
    base: dict[str, object] = dict(seed=None, ros_domain=None, planner="improved",
                                   ros2="tcp/127.0.0.1:7447", foxglove=None)  # fmt: skip
    return argparse.Namespace(**{**base, **given})


def test_a_ros_driven_planner_sends_at_once_by_default_and_as_told_otherwise() -> None:
    planner = service_arguments(_args(), Path("s.toml"), None)["local_planner"]
    assert planner[planner.index("--command-phase") + 1] == "0.0"
    told = service_arguments(_args(command_phase=0.5), Path("s.toml"), None)["local_planner"]
    assert told[told.index("--command-phase") + 1] == "0.5"
