"""The ROS 2 bridge against an independent rmw_zenoh implementation (zenoh-ros2-sdk 0.1.8),
not a ROS 2 installation.

The bridge runs as a real process (``python -m services.ros2_bridge``) between antnav's
bus (a LocalHub) and a Zenoh router on a free loopback port (``ros_system``).  The ROS
side is ``tests/ros2/sdk_peer.py`` run by the python of a venv of its own
(``tests/ros2/peer_venv.py``, built once and cached): the SDK's own keys, liveliness
tokens, attachments, type hashes (computed by the SDK from .msg files) and CDR, nothing of
antnav's.  What passes here is interoperability with that one implementation; it is not
a proof against rmw_zenoh_cpp itself.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import ExitStack, contextmanager, nullcontext
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from common.bus import (
    LocalHub,
    Publisher,
    open_local_hub,
    unique_namespace,
    wait_for_services,
)
from common.grid import OccupancyGrid
from common.messages import (
    GlobalPath,
    LocalPlan,
    MapMsg,
    NavigationGoal,
    Odometry,
    SensedObstaclesMsg,
    Time,
    VelocityCommand,
    map_to_msg,
)
from common.messages.conversions import msg_to_grid
from tests.ros2.peer_venv import (
    SDK_VERSION,
    PeerVenv,
    PeerVenvError,
    ensure_peer_venv,
    peer_environment,
)
from tests.ros2.test_bridge_service import ros_system
from tests.services.helpers import REPO, ServiceProcess, collect, run_service

SERVICE = "ros2_bridge"
NODE = "antnav_bridge"
WAIT_S = 60.0
"""Deadline of every wait: generous, the machines are busy; nothing here measures speed."""
SDK_PEER = Path(__file__).with_name("sdk_peer.py")
STORE = get_typestore(Stores.ROS2_JAZZY)
TWIST = "geometry_msgs/msg/Twist"
PATH = "nav_msgs/msg/Path"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
OCCUPANCY_GRID = "nav_msgs/msg/OccupancyGrid"
ODOMETRY = "nav_msgs/msg/Odometry"
LASER_SCAN = "sensor_msgs/msg/LaserScan"
DEFAULT_QOS = "::,10:,:,:,,"
T1 = Time(sec=1, nsec=0)

Event = dict[str, Any]


@pytest.fixture(scope="session")
def sdk_venv(pytestconfig: pytest.Config) -> PeerVenv:
    """The peer venv, built on first use (``$ANTNAV_ROS2_PEER_DIR``, else pytest's cache
    directory); the tests skip when it cannot be built here."""
    override = os.environ.get("ANTNAV_ROS2_PEER_DIR")
    cache = getattr(pytestconfig, "cache", None)
    if override:
        base = Path(override)
    elif cache is not None:
        base = Path(cache.mkdir("ros2-peer"))
    else:
        base = REPO / ".cache" / "ros2-peer"
    try:
        venv = ensure_peer_venv(base)
    except PeerVenvError as err:
        pytest.skip(f"zenoh-ros2-sdk {SDK_VERSION} cannot be installed on this machine: {err}")
    reporter = pytestconfig.pluginmanager.get_plugin("terminalreporter")
    capture = pytestconfig.pluginmanager.get_plugin("capturemanager")
    if reporter is not None:  # not under xdist's workers
        state = "built now" if venv.built_now else "cached"
        with capture.global_and_fixture_disabled() if capture else nullcontext():
            reporter.write_line(f"zenoh-ros2-sdk peer venv {state} ({venv.build_s:.1f} s to build)")
    return venv


class SdkPeer:
    """One run of sdk_peer.py and the JSON events it prints."""

    def __init__(self, venv: PeerVenv, endpoint: str, args: Sequence[str]) -> None:
        self.args = list(args)
        self.events: list[Event] = []
        self._changed = threading.Condition()
        self._stderr = tempfile.TemporaryFile(mode="w+", encoding="utf-8")  # noqa: SIM115
        self._final_stderr = ""
        self.process = subprocess.Popen(
            [str(venv.python), "-I", str(SDK_PEER), "--router", endpoint,
             "--messages", str(venv.messages_dir), "--lifetime-s", str(4 * WAIT_S), *args],
            stdout=subprocess.PIPE, stderr=self._stderr, text=True,
            env=peer_environment(venv), cwd=venv.root,
        )  # fmt: skip
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            try:
                event = json.loads(line)
            except ValueError:
                event = {"event": "unparsed", "line": line}
            with self._changed:
                self.events.append(event)
                self._changed.notify_all()
        with self._changed:
            self.events.append({"event": "exit"})
            self._changed.notify_all()

    def wait_for(self, predicate: Callable[[Event], bool], timeout_s: float = WAIT_S) -> Event:
        """The first event for which ``predicate`` holds; AssertionError with what the peer
        said when it exits or the deadline passes first."""

        def found() -> Event | None:
            return next((e for e in self.events if predicate(e)), None)

        with self._changed:
            self._changed.wait_for(
                lambda: found() is not None or self.events[-1:] == [{"event": "exit"}],
                timeout=timeout_s,
            )
            event = found()
        assert event is not None, self.report(f"no such event within {timeout_s} s")
        return event

    def event(self, name: str, timeout_s: float = WAIT_S) -> Event:
        event = self.wait_for(lambda e: e["event"] in (name, "error"), timeout_s)
        assert event["event"] == name, self.report("the peer failed")
        return event

    def messages(self, topic: str) -> list[dict[str, Any]]:
        with self._changed:
            return [
                e["msg"] for e in self.events if e["event"] == "message" and e["topic"] == topic
            ]

    def stderr(self) -> str:
        if self._stderr.closed:
            return self._final_stderr
        self._stderr.seek(0)
        return self._stderr.read()

    def report(self, what: str) -> str:
        stderr = self.stderr()[-3000:]
        with self._changed:
            said = "\n".join(json.dumps(e)[:600] for e in self.events[-30:])
        return f"sdk_peer {' '.join(self.args)[:300]}: {what}\nstdout:\n{said}\nstderr:\n{stderr}"

    def stop(self) -> int | None:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
        try:
            return self.process.wait(timeout=15)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
            return None
        finally:
            self._final_stderr = self.stderr()
            self._stderr.close()


@contextmanager
def sdk_peer(venv: PeerVenv, endpoint: str, *args: str) -> Iterator[SdkPeer]:
    peer = SdkPeer(venv, endpoint, args)
    try:
        yield peer
    finally:
        peer.stop()


@contextmanager
def bridge_system(*bridge_args: str) -> Iterator[tuple[str, LocalHub, ServiceProcess]]:
    """A ROS router, antnav's bus and the bridge between them, ready: (endpoint, hub, bridge)."""
    with (
        ros_system() as (endpoint, _),
        open_local_hub(namespace=unique_namespace("ros2-sdk")) as hub,
        run_service("services.ros2_bridge", ["--ros2", endpoint, *bridge_args], hub) as bridge,
    ):
        wait_for_services(hub.session, hub.bus.topics, [SERVICE], WAIT_S)
        yield endpoint, hub, bridge
        assert bridge.alive(), bridge.stderr()


def quaternion(yaw: float) -> dict[str, float]:
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}


def xy(pose_stamped: dict[str, Any]) -> tuple[float, float]:
    position = pose_stamped["pose"]["position"]
    return position["x"], position["y"]


def hash_of(typename: str) -> str:
    return str(STORE.hash_rihs01(typename))


def test_the_sdk_subscriber_gets_commands_and_paths_from_the_bridge(sdk_venv: PeerVenv) -> None:
    """An independent rmw_zenoh implementation (zenoh-ros2-sdk 0.1.8), not a ROS 2
    installation: its ROS2Subscriber of /cmd_vel, /plan and /local_plan decodes what the
    bridge makes of antnav's VelocityCommand, GlobalPath and LocalPlan."""
    with (
        bridge_system() as (endpoint, hub, _),
        sdk_peer(
            sdk_venv, endpoint, "subscribe",
            f"/cmd_vel={TWIST}", f"/plan={PATH}", f"/local_plan={PATH}",
        ) as peer,
    ):  # fmt: skip
        ready = peer.event("ready")
        hashes = {e["topic"]: e["type_hash"] for e in ready["endpoints"]}
        assert hashes == {t: hash_of(TWIST if t == "/cmd_vel" else PATH) for t in hashes}
        assert sorted(hashes) == ["/cmd_vel", "/local_plan", "/plan"]
        session, topics = hub.session, hub.bus.topics
        grid = OccupancyGrid(np.zeros((4, 6), dtype=bool), 0.5, (1.0, 2.0))
        Publisher(session, topics.map, MapMsg).publish(map_to_msg(grid, 1))
        cmd = Publisher(session, topics.cmd_vel, VelocityCommand)
        path = Publisher(session, topics.global_path, GlobalPath)
        local = Publisher(session, topics.local_plan, LocalPlan)
        deadline = time.monotonic() + WAIT_S
        wanted = ("/cmd_vel", "/plan", "/local_plan")
        while time.monotonic() < deadline and not all(peer.messages(t) for t in wanted):
            cmd.publish(VelocityCommand(stamp=T1, tick=3, v_mps=0.4, w_rps=-0.2))
            cells = [(3, 0), (2, 1)]
            path.publish(GlobalPath(stamp=T1, revision=1, path=cells, pruned_path=cells))
            local.publish(
                LocalPlan(stamp=T1, tick=3, poses=[(1.0, 2.0, 0.5)], admissible=1, samples=1)
            )
            time.sleep(0.2)
        assert all(peer.messages(t) for t in wanted), peer.report("not every topic came")

    twist = peer.messages("/cmd_vel")[0]
    assert twist == {
        "linear": {"x": 0.4, "y": 0.0, "z": 0.0},
        "angular": {"x": 0.0, "y": 0.0, "z": -0.2},
    }
    plan = peer.messages("/plan")[0]
    assert plan["header"] == {"stamp": {"sec": 1, "nanosec": 0}, "frame_id": "map"}
    # cell (3, 0) of a 4-row grid of 0.5 m at (1, 2): the bottom-left cell's centre
    assert [xy(p) for p in plan["poses"]] == [(1.25, 2.25), (1.75, 2.75)]
    assert all(p["header"]["frame_id"] == "map" for p in plan["poses"])
    local_plan = peer.messages("/local_plan")[0]
    assert local_plan["header"]["frame_id"] == "map"
    (pose,) = local_plan["poses"]
    assert xy(pose) == (1.0, 2.0)
    assert pose["pose"]["orientation"] == pytest.approx(quaternion(0.5))


def test_a_goal_pose_from_the_sdk_becomes_a_navigation_goal(sdk_venv: PeerVenv) -> None:
    """An independent rmw_zenoh implementation (zenoh-ros2-sdk 0.1.8), not a ROS 2
    installation: its ROS2Publisher of /goal_pose waits until the SDK's graph API shows the
    bridge's node subscribed, then publishes once; antnav gets the NavigationGoal."""
    position = {"x": 2.5, "y": 3.0, "z": 0.0}
    goal_pose = {
        "header": {"stamp": {"sec": 5, "nanosec": 0}, "frame_id": "map"},
        "pose": {"position": position, "orientation": quaternion(math.pi / 2)},
    }
    with (
        bridge_system() as (endpoint, hub, _),
        collect(hub.session, hub.bus.topics.goal, NavigationGoal) as goals,
        sdk_peer(
            sdk_venv, endpoint, "publish", f"/goal_pose={POSE_STAMPED}", json.dumps(goal_pose),
            "--wait-subscriber", NODE, "--wait-s", str(WAIT_S),
        ) as peer,
    ):  # fmt: skip
        matched = peer.event("matched")
        (subscriber,) = [s for s in matched["subscribers"] if s["node_name"] == NODE]
        assert subscriber["type_hash"] == hash_of(POSE_STAMPED)
        peer.event("published")
        goal = goals.wait_for(bool, WAIT_S)[0]
    assert (goal.x, goal.y) == (2.5, 3.0)
    assert goal.theta_rad == pytest.approx(math.pi / 2)
    assert goal.goal_id.startswith("ros2-")


def test_the_sdk_graph_api_sees_the_bridge_node(sdk_venv: PeerVenv) -> None:
    """An independent rmw_zenoh implementation (zenoh-ros2-sdk 0.1.8), not a ROS 2
    installation: its discovery functions (``ros2 topic list -t`` / ``topic info -v``)
    read the bridge's liveliness tokens: node, namespace, types, hashes and QoS."""
    wanted = {
        "/cmd_vel": ("publishers", TWIST), "/plan": ("publishers", PATH),
        "/local_plan": ("publishers", PATH), "/goal_pose": ("subscribers", POSE_STAMPED),
    }  # fmt: skip
    with (
        bridge_system() as (endpoint, _, _),
        sdk_peer(sdk_venv, endpoint, "graph", *wanted, "--wait-s", str(WAIT_S)) as peer,
    ):
        graph = peer.event("graph")
    for topic, (side, typename) in wanted.items():
        assert graph["topics"].get(topic) == [typename], graph["topics"]
        info = graph["info"][topic]
        assert info is not None, f"{topic} not in the SDK's graph: {graph}"
        other = "subscribers" if side == "publishers" else "publishers"
        assert info[other] == [], info
        (endpoint_info,) = info[side]
        assert endpoint_info == {
            "node_name": NODE, "node_namespace": "/", "topic_type": typename,
            "type_hash": hash_of(typename), "qos": DEFAULT_QOS, "gid": None,
        }  # fmt: skip


def test_map_odom_and_scan_from_the_sdk_drive_the_bridge_as_base(sdk_venv: PeerVenv) -> None:
    """An independent rmw_zenoh implementation (zenoh-ros2-sdk 0.1.8), not a ROS 2
    installation: with ``--as-base``, the SDK's transient-local /map (published once the
    bridge subscribes), /scan and /odom become antnav's map, sensed obstacles and odometry;
    the bridge's /map subscription announces the same QoS as the SDK's latched publisher."""
    occupancy = np.zeros((10, 10), dtype=np.int8)  # ROS rows: row 0 at the origin (lowest y)
    occupancy[9, 9] = 100  # x 4.5–5, y 4.5–5
    occupancy[0, 9] = -1  # unknown: blocked for antnav
    occupancy[5, 0] = 50  # below map_server's occupied_thresh: free
    grid_msg = {
        "header": {"frame_id": "map"},
        "info": {"resolution": 0.5, "width": 10, "height": 10,
                 "origin": {"position": {"x": 0.0, "y": 0.0}, "orientation": {"w": 1.0}}},
        "data": occupancy.ravel().tolist(),
    }  # fmt: skip
    x, y, theta = 1.25, 1.25, 0.5
    odom = {
        "header": {"frame_id": "odom"}, "child_frame_id": "base_link",
        "pose": {"pose": {"position": {"x": x, "y": y}, "orientation": quaternion(theta)}},
        "twist": {"twist": {"linear": {"x": 0.2}, "angular": {"z": 0.1}}},
    }  # fmt: skip
    scan = {
        "header": {"frame_id": "base_link"}, "angle_min": -0.02, "angle_max": 0.02,
        "angle_increment": 0.02, "range_min": 0.1, "range_max": 10.0, "ranges": [1.5] * 3,
    }  # fmt: skip
    hit = (x + 1.5 * math.cos(theta), y + 1.5 * math.sin(theta))  # free in the map
    wait = ("--wait-subscriber", NODE, "--wait-s", str(WAIT_S))
    repeat = ("--count", str(int(2 * WAIT_S / 0.2)), "--period-s", "0.2")
    with ExitStack() as stack:
        endpoint, hub, _ = stack.enter_context(bridge_system("--as-base"))
        topics = hub.bus.topics
        maps = stack.enter_context(collect(hub.session, topics.map, MapMsg))
        odoms = stack.enter_context(collect(hub.session, topics.odom, Odometry))
        sensed = stack.enter_context(collect(hub.session, topics.sensed, SensedObstaclesMsg))
        map_peer = stack.enter_context(
            sdk_peer(sdk_venv, endpoint, "publish", f"/map={OCCUPANCY_GRID}",
                     json.dumps(grid_msg), "--transient-local", *wait)
        )  # fmt: skip
        matched = map_peer.event("matched")["subscribers"]
        (subscriber,) = [s for s in matched if s["node_name"] == NODE]
        sdk_latched_qos = map_peer.event("ready")["endpoints"][0]["qos"]
        assert subscriber["qos"] == sdk_latched_qos == ":1:,1:,:,:,,"
        msg = maps.wait_for(bool, WAIT_S)[0]
        grid = msg_to_grid(msg)
        scan_peer = stack.enter_context(
            sdk_peer(sdk_venv, endpoint, "publish", f"/scan={LASER_SCAN}", json.dumps(scan),
                     *wait, *repeat)
        )  # fmt: skip
        scan_peer.event("published")
        stack.enter_context(
            sdk_peer(sdk_venv, endpoint, "publish", f"/odom={ODOMETRY}", json.dumps(odom),
                     *wait, *repeat)
        )  # fmt: skip
        pose = odoms.wait_for(bool, WAIT_S)[0]

        def saw_the_hit(seen: list[SensedObstaclesMsg]) -> bool:
            discs = [(o.x, o.y) for s in seen for o in s.moving]
            cells = [grid.cell_center_xy(c) for s in seen for c in s.cells]
            return any(math.dist(p, hit) < 0.5 for p in discs + cells)

        sensed.wait_for(saw_the_hit, WAIT_S)

    assert (msg.rows, msg.cols, msg.cell_size_m, msg.origin_x_m, msg.origin_y_m) == (
        10, 10, 0.5, 0.0, 0.0,
    )  # fmt: skip
    expected = np.zeros((10, 10), dtype=bool)
    expected[0, 9] = True  # ROS row 9 is antnav's top row 0
    expected[9, 9] = True  # the unknown cell
    assert (grid.blocked == expected).all(), np.argwhere(grid.blocked)
    assert (pose.x, pose.y, pose.v, pose.w) == pytest.approx((x, y, 0.2, 0.1))
    assert pose.theta == pytest.approx(theta)


@pytest.mark.xfail(
    strict=True,
    raises=AssertionError,
    reason="zenoh-ros2-sdk 0.1.8's ROS2Publisher keeps no transient-local cache: a "
    "transient-local QoS only sets express=True on a plain Zenoh publisher (no "
    "AdvancedPublisher, no queryable under <key>/@adv/pub/...), so a subscriber that joins "
    "later gets nothing from it, the bridge's advanced subscriber included.  Strict: when "
    "a release gains the cache this passes, fails as XPASS, and the mark must go.",
)
def test_a_latched_map_published_before_the_bridge_starts_still_reaches_it(
    sdk_venv: PeerVenv,
) -> None:
    """An independent rmw_zenoh implementation (zenoh-ros2-sdk 0.1.8), not a ROS 2
    installation: its transient-local /map, published once before the bridge (``--as-base``)
    starts, should become antnav's ``{ns}/map`` (a late joiner's history)."""
    grid_msg = {
        "header": {"frame_id": "map"},
        "info": {"resolution": 0.5, "width": 4, "height": 3, "origin": {"orientation": {"w": 1.0}}},
        "data": [0, 0, 0, 100, 0, 0, 0, 0, 0, 0, 0, 0],
    }  # fmt: skip
    with (
        ros_system() as (endpoint, _),
        sdk_peer(
            sdk_venv, endpoint, "publish", f"/map={OCCUPANCY_GRID}", json.dumps(grid_msg),
            "--transient-local",
        ) as peer,
    ):  # fmt: skip
        peer.event("published")
        with (
            open_local_hub(namespace=unique_namespace("ros2-sdk")) as hub,
            collect(hub.session, hub.bus.topics.map, MapMsg) as maps,
            run_service("services.ros2_bridge", ["--ros2", endpoint, "--as-base"], hub) as bridge,
        ):
            wait_for_services(hub.session, hub.bus.topics, [SERVICE], WAIT_S)
            msg = maps.wait_for(bool, WAIT_S / 4)[0]  # the history comes at once, if at all
            assert bridge.alive()
    assert (msg.rows, msg.cols) == (3, 4)
    assert msg_to_grid(msg).blocked[2, 3]
