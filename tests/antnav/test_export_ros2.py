"""`antnav export --ros2`: a recording as a rosbag2 (MCAP, ros2msg, cdr), read back with
rosbags' own Reader; fleets, the skipped topics, and bad input (one line, exit 2)."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import msgspec
import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from rosbags.interfaces import QosDurability
from rosbags.rosbag2 import Reader

from antnav.ros2_export import path_poses
from antnav.ros2_topics import ros_name_token
from common.grid import OccupancyGrid
from common.messages import (
    ClockTick,
    GlobalPath,
    LocalPlan,
    MapMsg,
    NavigationGoal,
    Odometry,
    ServiceStatus,
    Time,
    VelocityCommand,
    decode,
    encode,
)
from common.messages.conversions import map_to_msg, msg_to_grid
from common.recording import McapRecorder, inspect_recording, iter_recorded
from common.ros2 import types

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "recordings" / "sample-small.mcap"
NS = "antnav"
SINGLE_TOPICS = {
    "/map": (f"{NS}/map", types.OCCUPANCY_GRID),
    "/cmd_vel": (f"{NS}/robot/cmd_vel", types.TWIST),
    "/odom": (f"{NS}/robot/odom", types.ODOMETRY),
    "/plan": (f"{NS}/robot/global_path", types.PATH),
    "/local_plan": (f"{NS}/robot/local_plan", types.PATH),
    "/goal_pose": (f"{NS}/robot/goal", types.POSE_STAMPED),
}
"""The bag's topics from recordings/sample-small.mcap → (recorded key, ROS 2 type)."""


def _export(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "antnav.cli", "export", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _ok(*args: str) -> dict[str, Any]:
    done = _export(*args, "--json")
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    result: dict[str, Any] = json.loads(done.stdout)
    return result


def _bad(*args: str) -> str:
    """Run an export that must fail on bad input: its one stderr line."""
    done = _export(*args)
    assert done.returncode == 2, (done.stdout, done.stderr)
    assert "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("antnav: error: ")
    return lines[0]


def _bag(path: Path) -> dict[str, list[tuple[int, Any]]]:
    """Every message of the bag, decoded, by topic: (timestamp, message)."""
    store = types.typestore()
    out: dict[str, list[tuple[int, Any]]] = {}
    with Reader(path) as reader:
        for connection, timestamp, raw in reader.messages():
            message = store.deserialize_cdr(raw, connection.msgtype)
            out.setdefault(connection.topic, []).append((timestamp, message))
    return out


def _connections(path: Path) -> dict[str, tuple[str, int]]:
    with Reader(path) as reader:
        return {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}


def _recorded(path: Path, key: str) -> list[tuple[int, bytes]]:
    return [(r.log_time_ns, r.payload) for r in iter_recorded(path, topics=[key])]


def _stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


@pytest.fixture(scope="module")
def sample_bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    out = tmp_path_factory.mktemp("sample") / "bag"
    return out, _ok("--ros2", str(SAMPLE), str(out))


def test_the_sample_exports_its_standard_topics_with_their_types_and_counts(
    sample_bag: tuple[Path, dict[str, Any]],
) -> None:
    out, result = sample_bag
    counts = inspect_recording(SAMPLE).counts()
    connections = _connections(out)
    assert {topic: msgtype for topic, (msgtype, _) in connections.items()} == {
        topic: msgtype for topic, (_, msgtype) in SINGLE_TOPICS.items()
    }
    for topic, (key, _) in SINGLE_TOPICS.items():
        assert connections[topic][1] == counts[key] > 0, topic
    assert {t["topic"]: t["messages"] for t in result["topics"]} == {
        topic: counts[key] for topic, (key, _) in SINGLE_TOPICS.items()
    }
    assert result["bag"] == str(out) and result["version"] == 9 and result["storage"] == "mcap"
    assert result["messages"] == sum(counts[key] for key, _ in SINGLE_TOPICS.values())
    # Every other key is skipped, and said so.
    skipped = {s["key"]: s for s in result["skipped"]}
    assert set(skipped) == set(counts) - {key for key, _ in SINGLE_TOPICS.values()}
    assert skipped[f"{NS}/robot/sensed"]["reason"] == "no standard ROS 2 type"
    assert skipped[f"{NS}/clock"]["kind"] == "clock"
    assert skipped["/viz/tf"]["kind"] == "viz"
    assert skipped[f"{NS}/robot/nav_status"]["messages"] == counts[f"{NS}/robot/nav_status"]


def test_the_bag_is_a_ros2_profile_rosbag2_version_9(sample_bag: tuple[Path, Any]) -> None:
    out, _ = sample_bag
    info = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["bag.mcap"]
    by_name = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert by_name["/cmd_vel"]["topic_metadata"]["serialization_format"] == "cdr"
    assert by_name["/cmd_vel"]["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
    with (out / "bag.mcap").open("rb") as fh:
        reader = make_reader(fh)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    with Reader(out) as bag:
        qos = {c.topic: c.ext.offered_qos_profiles for c in bag.connections}  # type: ignore[union-attr]
    assert [q.durability for q in qos["/map"]] == [QosDurability.TRANSIENT_LOCAL]
    assert [q.depth for q in qos["/map"]] == [1]
    assert [q.durability for q in qos["/cmd_vel"]] == [QosDurability.VOLATILE]


def test_messages_keep_their_log_times_and_values(sample_bag: tuple[Path, Any]) -> None:
    out, _ = sample_bag
    bag = _bag(out)
    for topic, (key, _) in SINGLE_TOPICS.items():
        assert [t for t, _ in bag[topic]] == [t for t, _ in _recorded(SAMPLE, key)], topic
    commands = _recorded(SAMPLE, f"{NS}/robot/cmd_vel")
    for (t, twist), (log_ns, payload) in zip(bag["/cmd_vel"], commands, strict=True):
        command = decode(payload, VelocityCommand)
        assert t == log_ns
        assert (twist.linear.x, twist.angular.z) == (command.v_mps, command.w_rps)
        assert (twist.linear.y, twist.linear.z, twist.angular.x) == (0.0, 0.0, 0.0)
    assert any(twist.linear.x > 0 for _, twist in bag["/cmd_vel"])
    odom_key = f"{NS}/robot/odom"
    (_, odom), (_, first) = bag["/odom"][-1], _recorded(SAMPLE, odom_key)[-1]
    recorded = decode(first, Odometry)
    assert (odom.header.frame_id, odom.child_frame_id) == ("map", "base_link")
    assert (odom.pose.pose.position.x, odom.pose.pose.position.y) == (recorded.x, recorded.y)
    assert math.isclose(types.yaw_of(odom.pose.pose.orientation), recorded.theta, abs_tol=1e-9)
    assert odom.twist.twist.linear.x == recorded.v


def test_plan_poses_are_the_cell_centres_in_metres_in_the_map_frame(
    sample_bag: tuple[Path, Any],
) -> None:
    out, _ = sample_bag
    bag = _bag(out)
    (map_log_ns, map_payload), *_ = _recorded(SAMPLE, f"{NS}/map")
    grid = msg_to_grid(decode(map_payload, MapMsg))
    paths = _recorded(SAMPLE, f"{NS}/robot/global_path")
    for (t, plan), (log_ns, payload) in zip(bag["/plan"], paths, strict=True):
        cells = decode(payload, GlobalPath).path
        assert len(cells) >= 2
        assert plan.header.frame_id == "map" and _stamp_ns(plan.header.stamp) == t == log_ns
        xy = [(p.pose.position.x, p.pose.position.y) for p in plan.poses]
        assert xy == [grid.cell_center_xy((row, col)) for row, col in cells]
        assert all(p.header.frame_id == "map" for p in plan.poses)
        (x0, y0), (x1, y1) = xy[0], xy[1]
        heading = types.yaw_of(plan.poses[0].pose.orientation)
        assert math.isclose(heading, math.atan2(y1 - y0, x1 - x0), abs_tol=1e-9)
    # Metres, not cell indexes: the centres of a 1 m grid are at .5.
    assert all(p.pose.position.x % 1.0 == 0.5 for _, plan in bag["/plan"] for p in plan.poses)
    # /map: the same grid, as an OccupancyGrid (its first row at the origin).
    (t, occupancy) = bag["/map"][0]
    assert t == map_log_ns and occupancy.header.frame_id == "map"
    assert (occupancy.info.width, occupancy.info.height) == (grid.cols, grid.rows)
    assert occupancy.info.resolution == grid.cell_size_m
    data = np.asarray(occupancy.data).reshape(grid.rows, grid.cols)[::-1]
    assert np.array_equal(data == 100, grid.blocked)
    assert set(np.unique(data)) <= {0, 100}
    # /local_plan: the trajectory's poses as they are.
    local_plans = _recorded(SAMPLE, f"{NS}/robot/local_plan")
    for (_, local), (_, payload) in zip(bag["/local_plan"], local_plans, strict=True):
        recorded_poses = decode(payload, LocalPlan).poses
        assert local.header.frame_id == "map" and len(local.poses) == len(recorded_poses)
        for pose, (x, y, theta) in zip(local.poses, recorded_poses, strict=True):
            assert (pose.pose.position.x, pose.pose.position.y) == (x, y)
            turn = types.yaw_of(pose.pose.orientation) - theta
            assert math.isclose(math.cos(turn), 1.0, abs_tol=1e-9)
    assert any(len(local.poses) > 1 for _, local in bag["/local_plan"])


def test_a_fresh_recording_also_exports_its_goal(tmp_path: Path) -> None:
    recording = tmp_path / "run.mcap"
    up = subprocess.run(
        [sys.executable, "-m", "antnav.cli", "up", "--scenario", "sample-small", "--quiet",
         "--record", str(recording)],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert up.returncode == 0, up.stderr
    out = tmp_path / "bag"
    result = _ok("--ros2", str(recording), str(out))
    counts = inspect_recording(recording).counts()
    topics = {**SINGLE_TOPICS, "/goal_pose": (f"{NS}/robot/goal", types.POSE_STAMPED)}
    assert _connections(out) == {
        topic: (msgtype, counts[key]) for topic, (key, msgtype) in topics.items()
    }
    assert result["messages"] == sum(counts[key] for key, _ in topics.values())
    goals = _recorded(recording, f"{NS}/robot/goal")
    goal = decode(goals[0][1], NavigationGoal)
    (t, pose), *_ = _bag(out)["/goal_pose"]
    assert t == goals[0][0] and pose.header.frame_id == "map"
    assert (pose.pose.position.x, pose.pose.position.y) == (goal.x, goal.y)


def _stamp(i: int) -> Time:
    return Time.from_seconds(0.1 * i)


def _grid() -> OccupancyGrid:
    blocked = np.zeros((4, 6), dtype=np.bool_)
    blocked[0, 0] = True  # the top-left cell
    return OccupancyGrid(blocked, cell_size_m=0.5, origin_xy_m=(-1.0, 2.0), source="test")


def _write(path: Path, namespace: str, messages: list[tuple[str, msgspec.Struct]]) -> None:
    """A recording of ``messages``, one per 100 ms, as the recorder writes them."""
    with McapRecorder(path, metadata={"namespace": namespace}) as recorder:
        added: set[str] = set()
        for i, (key, message) in enumerate(messages):
            if key not in added:
                recorder.add_topic(key, type(message).SCHEMA, {"type": "object"})  # type: ignore[attr-defined]
                added.add(key)
            t = 1_000_000_000 + i * 100_000_000
            recorder.write(key, encode(message), t, t)


def _status(i: int) -> ServiceStatus:
    return ServiceStatus(stamp=_stamp(i), service="simulator", state="ready", counters={})


def test_a_fleet_gets_one_namespace_per_robot_and_one_shared_map(tmp_path: Path) -> None:
    recording, ns = tmp_path / "fleet.mcap", "lab/run7"
    path = GlobalPath(stamp=_stamp(0), revision=1, path=[(3, 1), (2, 1), (2, 2)], pruned_path=[])
    odom = Odometry(stamp=_stamp(1), tick=1, x=0.25, y=2.75, theta=0.5, v=0.3, w=0.1)
    _write(recording, ns, [
        (f"{ns}/r-1/global_path", path),  # before the map: placed by the recording's first map
        (f"{ns}/map", map_to_msg(_grid(), 1)),
        (f"{ns}/east/cmd_vel", VelocityCommand(stamp=_stamp(2), tick=2, v_mps=0.4, w_rps=-0.2)),
        (f"{ns}/r-1/odom", odom),
        (f"{ns}/clock", ClockTick(stamp=_stamp(3), tick=3, mode="lockstep")),
        (f"{ns}/status/simulator", _status(4)),
    ])  # fmt: skip
    out = tmp_path / "bag"
    result = _ok("--ros2", str(recording), str(out), "--stamped-cmd-vel")
    assert result["namespace"] == ns
    assert _connections(out) == {
        "/r_1/plan": (types.PATH, 1),
        "/map": (types.OCCUPANCY_GRID, 1),
        "/east/cmd_vel": (types.TWIST_STAMPED, 1),
        "/r_1/odom": (types.ODOMETRY, 1),
    }
    bag = _bag(out)
    plan = bag["/r_1/plan"][0][1]
    centres = [(p.pose.position.x, p.pose.position.y) for p in plan.poses]
    assert centres == [(-0.25, 2.25), (-0.25, 2.75), (0.25, 2.75)]
    headings = [types.yaw_of(p.pose.orientation) for p in plan.poses]
    assert headings == pytest.approx([math.pi / 2, 0.0, 0.0])
    twist = bag["/east/cmd_vel"][0][1]
    assert twist.header.frame_id == "east/base_link"
    assert (twist.twist.linear.x, twist.twist.angular.z) == (0.4, -0.2)
    reading = bag["/r_1/odom"][0][1]
    assert (reading.header.frame_id, reading.child_frame_id) == ("map", "r_1/base_link")
    occupancy = bag["/map"][0][1]
    top_left = (occupancy.info.height - 1) * occupancy.info.width  # the last row of data
    assert occupancy.data[top_left] == 100 and int(np.sum(occupancy.data)) == 100
    assert (occupancy.info.origin.position.x, occupancy.info.origin.position.y) == (-1.0, 2.0)
    skipped = {s["key"]: s["reason"] for s in result["skipped"]}
    assert set(skipped) == {f"{ns}/clock", f"{ns}/status/simulator"}


def test_paths_without_any_map_are_skipped_and_said_so(tmp_path: Path) -> None:
    recording = tmp_path / "nomap.mcap"
    path = GlobalPath(stamp=_stamp(0), revision=1, path=[(0, 0), (0, 1)], pruned_path=[])
    _write(recording, NS, [
        (f"{NS}/robot/global_path", path),
        (f"{NS}/robot/cmd_vel", VelocityCommand(stamp=_stamp(1), tick=1, v_mps=0.1, w_rps=0.0)),
    ])  # fmt: skip
    out = tmp_path / "bag"
    result = _ok("--ros2", str(recording), str(out))
    assert _connections(out) == {"/cmd_vel": (types.TWIST, 1)}
    assert result["skipped"] == [
        {
            "key": f"{NS}/robot/global_path",
            "kind": "global_path",
            "messages": 1,
            "reason": "no map in the recording to place its cells",
        }
    ]
    human = _export("--ros2", str(recording), str(tmp_path / "bag2"))
    assert human.returncode == 0
    assert "/cmd_vel" in human.stdout and "no map in the recording" in human.stdout
    assert f"bag:      {tmp_path / 'bag2'}" in human.stdout


def test_a_recording_with_a_torn_tail_exports_what_it_holds(tmp_path: Path) -> None:
    torn = tmp_path / "torn.mcap"
    shutil.copyfile(SAMPLE, torn)
    with torn.open("r+b") as fh:
        fh.truncate(torn.stat().st_size * 2 // 3)
    done = _export("--ros2", str(torn), str(tmp_path / "bag"))
    assert done.returncode == 0, done.stderr
    assert "antnav: warning:" in done.stderr and "Traceback" not in done.stderr
    counts = inspect_recording(torn).counts()
    connections = _connections(tmp_path / "bag")
    assert connections["/cmd_vel"][1] == counts[f"{NS}/robot/cmd_vel"]


def test_a_message_that_does_not_decode_is_left_out_and_counted(tmp_path: Path) -> None:
    recording = tmp_path / "bad.mcap"
    key = f"{NS}/robot/cmd_vel"
    command = encode(VelocityCommand(stamp=_stamp(0), tick=0, v_mps=0.2, w_rps=0.0))
    with McapRecorder(recording, metadata={"namespace": NS}) as recorder:
        recorder.add_topic(key, VelocityCommand.SCHEMA, {"type": "object"})
        recorder.write(key, command, 1_000, 1_000)
        recorder.write(key, b'{"stamp": "not one"}', 2_000, 2_000)
        recorder.write(key, command, 3_000, 3_000)
    out = tmp_path / "bag"
    done = _export("--ros2", str(recording), str(out), "--json")
    assert done.returncode == 0, done.stderr
    assert f"left out: {key} 1" in done.stderr and "Traceback" not in done.stderr
    assert json.loads(done.stdout)["unreadable"] == {key: 1}
    assert [t for t, _ in _bag(out)["/cmd_vel"]] == [1_000, 3_000]


def test_an_out_folder_that_cannot_be_made_is_one_line(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    line = _bad("--ros2", str(SAMPLE), str(blocker / "bag"))
    assert f"cannot create bag {blocker / 'bag'}" in line and "Not a directory" in line


def test_a_missing_recording_is_one_line(tmp_path: Path) -> None:
    line = _bad("--ros2", str(tmp_path / "nope.mcap"), str(tmp_path / "bag"))
    assert "cannot read" in line and "nope.mcap" in line and "No such file" in line
    assert not (tmp_path / "bag").exists()


def test_a_fifo_is_refused_without_blocking(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe.mcap"
    os.mkfifo(fifo)
    assert "not a regular file" in _bad("--ros2", str(fifo), str(tmp_path / "bag"))


def test_a_file_that_is_not_mcap_is_one_line(tmp_path: Path) -> None:
    text = tmp_path / "notes.mcap"
    text.write_text("not a recording\n")
    line = _bad("--ros2", str(text), str(tmp_path / "bag"))
    assert "is not an MCAP file" in line
    assert not (tmp_path / "bag").exists()


def test_an_existing_out_folder_is_refused_and_left_alone(tmp_path: Path) -> None:
    out = tmp_path / "bag"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    line = _bad("--ros2", str(SAMPLE), str(out) + "/")
    assert f"{out} exists already" in line and "new folder" in line
    assert [p.name for p in out.iterdir()] == ["keep.txt"]
    done = _export("--ros2", str(SAMPLE), str(out), "--json")
    assert done.returncode == 2
    assert json.loads(done.stdout)["error"]["code"] == "bad_output"


def test_a_recording_without_standard_topics_is_one_line(tmp_path: Path) -> None:
    recording = tmp_path / "status.mcap"
    _write(recording, NS, [
        (f"{NS}/status/simulator", _status(0)),
        (f"{NS}/clock", ClockTick(stamp=_stamp(1), tick=1, mode="lockstep")),
    ])  # fmt: skip
    line = _bad("--ros2", str(recording), str(tmp_path / "bag"))
    assert "no topic with a standard ROS 2 type" in line and str(recording) in line
    assert not (tmp_path / "bag").exists()
    paths_only = tmp_path / "paths.mcap"
    path = GlobalPath(stamp=_stamp(0), revision=1, path=[(0, 0)], pruned_path=[])
    _write(paths_only, NS, [(f"{NS}/robot/global_path", path)])
    line = _bad("--ros2", str(paths_only), str(tmp_path / "bag"))
    assert "no topic with a standard ROS 2 type" in line and "no map to place them" in line
    viz_only = tmp_path / "viz.mcap"
    with McapRecorder(viz_only) as recorder:
        recorder.add_topic("/viz/tf", "foxglove.FrameTransform", {"type": "object"})
        recorder.write("/viz/tf", b"{}", 1, 1)
    line = _bad("--ros2", str(viz_only), str(tmp_path / "bag"))
    assert "no topic with a standard ROS 2 type (no bus messages)" in line
    assert not (tmp_path / "bag").exists()


def test_the_format_must_be_named() -> None:
    line = _bad(str(SAMPLE), "/tmp/never-written-bag")
    assert "--ros2" in line and "required" in line


def test_path_headings_and_ros_names() -> None:
    assert path_poses([]) == []
    assert path_poses([(0.0, 0.0)]) == [(0.0, 0.0, 0.0)]
    assert path_poses([(0.0, 0.0), (0.0, 1.0)]) == [
        (0.0, 0.0, math.pi / 2),
        (0.0, 1.0, math.pi / 2),
    ]
    assert ros_name_token("east") == "east"
    assert ros_name_token("robot-2.b") == "robot_2_b"
    assert ros_name_token("7up") == "r7up"
