"""rmw_zenoh's names and attachment, and the CDR of the standard types: golden values.

The expected strings are written out by hand from rmw_zenoh's design document
(``docs/design.md``: keys, tokens, QoS, the attachment) and from published type hashes
(std_msgs/String's RIHS01 hash as the design document prints it; Twist's as
/work/shared/ROS2.md measured it), not computed by the code under test.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest

from common.ros2 import types
from common.ros2.attachment import decode_attachment, encode_attachment
from common.ros2.graph import LATCHED_QOS, Node, QoS, dds_type_name, mangle, topic_key

TWIST_HASH = "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"
STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
ZID = "22363ddafe5dc19901b95b42cce0393b"


def test_type_hashes_are_the_published_ones() -> None:
    assert types.type_hash("geometry_msgs/msg/Twist") == TWIST_HASH
    assert types.type_hash("std_msgs/msg/String") == STRING_HASH


def test_a_topic_key_is_domain_topic_dds_type_and_hash() -> None:
    key = topic_key(0, "/cmd_vel", "geometry_msgs/msg/Twist", TWIST_HASH)
    assert key == f"0/cmd_vel/geometry_msgs::msg::dds_::Twist_/{TWIST_HASH}"
    assert topic_key(3, "/robot1/odom", "nav_msgs/msg/Odometry", "H") == (
        "3/robot1/odom/nav_msgs::msg::dds_::Odometry_/H"
    )
    assert dds_type_name("nav_msgs/msg/OccupancyGrid") == "nav_msgs::msg::dds_::OccupancyGrid_"


@pytest.mark.parametrize("bad", ["cmd_vel", "/cmd vel", "/a//b", "/a/", "/x*"])
def test_a_bad_topic_name_is_refused_with_the_name(bad: str) -> None:
    with pytest.raises(ValueError, match="topic"):
        topic_key(0, bad, "geometry_msgs/msg/Twist", TWIST_HASH)


def test_node_and_endpoint_tokens() -> None:
    node = Node(domain=0, zid=ZID, node_id=0, name="_ros2cli_1106")
    assert node.token() == f"@ros2_lv/0/{ZID}/0/0/NN/%/%/_ros2cli_1106"
    bridge = Node(domain=2, zid=ZID, node_id=4, name="antnav", namespace="/robot1")
    assert bridge.endpoint_token("MP", 7, "/robot1/cmd_vel", "geometry_msgs/msg/Twist", "H") == (
        f"@ros2_lv/2/{ZID}/4/7/MP/%/%robot1/antnav/%robot1%cmd_vel/"
        "geometry_msgs::msg::dds_::Twist_/H/::,10:,:,:,,"
    )
    latched = bridge.endpoint_token("MS", 8, "/map", "nav_msgs/msg/OccupancyGrid", "H", LATCHED_QOS)
    assert latched.endswith("/%map/nav_msgs::msg::dds_::OccupancyGrid_/H/:1:,1:,:,:,,")
    assert mangle("/") == "%" and mangle("") == "%"
    assert QoS(reliability=2, depth=5).compact() == "2::,5:,:,:,,"


def test_the_attachment_is_33_bytes_sequence_time_gid() -> None:
    gid = bytes(range(16))
    data = encode_attachment(5, 1_700_000_000_123_456_789, gid)
    assert data == struct.pack("<qq", 5, 1_700_000_000_123_456_789) + b"\x10" + gid
    assert decode_attachment(data) == (5, 1_700_000_000_123_456_789, gid)


@pytest.mark.parametrize(
    "data", [b"", b"\x00" * 32, b"\x00" * 34, b"\x00" * 16 + b"\x0f" + bytes(16)]
)
def test_a_foreign_attachment_is_refused(data: bytes) -> None:
    with pytest.raises(ValueError, match="attachment"):
        decode_attachment(data)


def test_twist_cdr_bytes() -> None:
    """Encapsulation 00 01 00 00 (little-endian), six float64: linear x, y, z, angular x, y, z."""
    want = bytes.fromhex("00010000") + struct.pack("<6d", 0.5, 0, 0, 0, 0, 0.25)
    assert types.encode_twist(0.5, 0.25) == want


def test_odometry_round_trip_and_a_garbage_payload() -> None:
    reading = types.OdometryReading(1.0, -2.0, 0.5, 1_234_000_001, "odom", 0.3, -0.1)
    got = types.decode_odometry(types.encode_odometry(reading))
    assert got.x == pytest.approx(1.0) and got.y == pytest.approx(-2.0)
    assert got.theta == pytest.approx(0.5) and (got.v, got.w) == (0.3, -0.1)
    assert (got.stamp_ns, got.frame_id) == (1_234_000_001, "odom")
    with pytest.raises(types.RosMessageError, match="nav_msgs/msg/Odometry"):
        types.decode_odometry(b"\x00\x01\x00\x00garbage")


def test_an_occupancy_grid_is_flipped_to_antnav_rows_and_thresholded() -> None:
    """ROS's first row is at the origin (lowest y), antnav's first row is the top one."""
    blocked = np.array([[True, False, False], [False, False, True]])
    grid = types.GridReading(blocked, 0.5, -1.0, 2.0, 0, "map")
    data = types.encode_occupancy_grid(grid)
    store = types._store()
    message = store.deserialize_cdr(data, types.OCCUPANCY_GRID)
    assert list(message.data) == [0, 0, 100, 100, 0, 0]  # the bottom row first
    back = types.decode_occupancy_grid(data)
    assert np.array_equal(back.blocked, blocked)
    assert (back.cell_size_m, back.origin_x_m, back.origin_y_m) == (0.5, -1.0, 2.0)


def test_unknown_cells_are_blocked_unless_told_otherwise() -> None:
    store = types._store()
    grid = types.GridReading(np.zeros((1, 2), dtype=bool), 1.0, 0.0, 0.0, 0, "map")
    message = store.deserialize_cdr(types.encode_occupancy_grid(grid), types.OCCUPANCY_GRID)
    message.data = np.array([-1, 64], dtype=np.int8)
    data = bytes(store.serialize_cdr(message, types.OCCUPANCY_GRID))
    assert types.decode_occupancy_grid(data).blocked.tolist() == [[True, False]]
    assert types.decode_occupancy_grid(data, unknown_blocked=False).blocked.tolist() == [
        [False, False]
    ]


def test_a_grid_whose_cells_disagree_with_its_size_names_the_fields() -> None:
    store = types._store()
    grid = types.GridReading(np.zeros((2, 2), dtype=bool), 1.0, 0.0, 0.0, 0, "map")
    message = store.deserialize_cdr(types.encode_occupancy_grid(grid), types.OCCUPANCY_GRID)
    message.info.width = 3
    data = bytes(store.serialize_cdr(message, types.OCCUPANCY_GRID))
    with pytest.raises(types.RosMessageError, match="data holds 4 cells, info says 3"):
        types.decode_occupancy_grid(data)


def test_path_and_goal_pose() -> None:
    poses = [(0.0, 0.0, 0.0), (1.0, 1.0, 1.0)]
    message = types._store().deserialize_cdr(types.encode_path(poses, 7, "map"), types.PATH)
    assert message.header.frame_id == "map" and len(message.poses) == 2
    assert types.yaw_of(message.poses[1].pose.orientation) == pytest.approx(1.0)
    goal = types.decode_pose_stamped(types.encode_pose_stamped(1.0, 2.0, 3.0, 9, "map"))
    assert (goal.x, goal.y, goal.frame_id) == (1.0, 2.0, "map")
    assert goal.theta == pytest.approx(3.0)
