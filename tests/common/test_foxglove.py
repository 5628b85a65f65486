"""Every Foxglove converter's output validates against the vendored well-known schema."""

from __future__ import annotations

import base64
import json
import math
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from common import foxglove
from common.grid import OccupancyGrid
from common.messages import (
    GlobalPath,
    GroundTruth,
    LocalPlan,
    MovingObstacle,
    Odometry,
    RobotState,
    SensedObstaclesMsg,
    Time,
    map_to_msg,
)

SHARED_SCHEMAS = Path(__file__).resolve().parents[3] / "shared" / "foxglove-schemas"


def _validate(message: dict, schema_name: str) -> None:
    schema = foxglove.load_schema(schema_name)
    jsonschema.validate(message, schema, cls=jsonschema.Draft202012Validator)
    json.dumps(message)  # plain JSON, nothing numpy left inside


def test_the_vendored_schemas_are_the_shared_ones_unchanged() -> None:
    if not SHARED_SCHEMAS.is_dir():
        pytest.skip("no ../shared beside the checkout")
    for shared in SHARED_SCHEMAS.glob("*.json"):
        assert (foxglove.SCHEMAS_DIR / shared.name).read_bytes() == shared.read_bytes()


def test_time_dict_splits_nanoseconds() -> None:
    assert foxglove.time_dict(3_000_000_007) == {"sec": 3, "nsec": 7}
    assert foxglove.time_dict(-5) == {"sec": 0, "nsec": 0}


def test_grid_validates_and_stores_rows_bottom_up() -> None:
    blocked = np.array([[1, 0, 0], [0, 0, 1]], dtype=bool)  # row 0 = top of the map
    message = foxglove.grid(blocked, 0.5, (1.0, -2.0), 1_500_000_000)
    _validate(message, foxglove.GRID)
    assert message["column_count"] == 3 and message["row_stride"] == 3
    assert message["cell_size"] == {"x": 0.5, "y": 0.5}
    assert message["pose"]["position"] == {"x": 1.0, "y": -2.0, "z": 0.0}
    cells = np.frombuffer(base64.b64decode(message["data"]), dtype=np.uint8).reshape(2, 3)
    assert cells.tolist() == [[0, 0, 100], [100, 0, 0]]  # first data row = lowest y


def test_grid_rejects_a_flat_array() -> None:
    with pytest.raises(ValueError, match="2-D"):
        foxglove.grid(np.zeros(4, dtype=bool), 1.0, (0.0, 0.0), 0)


def test_path_scene_validates_with_and_without_waypoints() -> None:
    points = [(0.5, 0.5), (1.5, 0.5), (2.5, 1.5)]
    plain = foxglove.path_scene("global_path", points, 10)
    _validate(plain, foxglove.SCENE_UPDATE)
    (entity,) = plain["entities"]
    assert entity["id"] == "global_path"
    assert [(p["x"], p["y"]) for p in entity["lines"][0]["points"]] == points
    marked = foxglove.path_scene("pruned_path", points, 10, waypoint_radius_m=0.1)
    _validate(marked, foxglove.SCENE_UPDATE)
    assert len(marked["entities"][0]["spheres"]) == 3


def test_an_empty_path_deletes_its_entity() -> None:
    message = foxglove.path_scene("local_plan", [], 10)
    _validate(message, foxglove.SCENE_UPDATE)
    assert message["entities"] == []
    assert message["deletions"][0]["id"] == "local_plan"


def test_poses_in_frame_face_the_next_vertex() -> None:
    message = foxglove.poses_in_frame([(0.0, 0.0), (0.0, 1.0), (1.0, 1.0)], 5)
    _validate(message, foxglove.POSES_IN_FRAME)
    yaw = [2 * math.atan2(p["orientation"]["z"], p["orientation"]["w"]) for p in message["poses"]]
    assert yaw == pytest.approx([math.pi / 2, 0.0, 0.0])
    _validate(foxglove.poses_in_frame([], 5), foxglove.POSES_IN_FRAME)


def test_frame_transform_places_base_link_in_world() -> None:
    message = foxglove.frame_transform(2.0, 3.0, math.pi / 2, 7)
    _validate(message, foxglove.FRAME_TRANSFORM)
    assert (message["parent_frame_id"], message["child_frame_id"]) == ("world", "base_link")
    assert message["rotation"]["z"] == pytest.approx(math.sqrt(0.5))


def test_robot_scene_has_robot_obstacles_detection_circle_and_sensed_cells() -> None:
    message = foxglove.robot_scene(
        1.0,
        2.0,
        0.3,
        0.25,
        42,
        detection_radius_m=3.0,
        moving_obstacles=[(4.0, 4.0, "disc", 0.5), (5.0, 1.0, "square", 0.4)],
        blocked_cells_xy=[(3.5, 3.5)],
        cell_size_m=1.0,
    )
    _validate(message, foxglove.SCENE_UPDATE)
    entities = {entity["id"]: entity for entity in message["entities"]}
    assert set(entities) == {"robot", "robot/detection", "robot/obstacles", "robot/cells"}
    loop = entities["robot/detection"]["lines"][0]
    assert loop["type"] == foxglove.LINE_LOOP
    radii = [math.hypot(p["x"] - 1.0, p["y"] - 2.0) for p in loop["points"]]
    assert radii == pytest.approx([3.0] * len(radii))
    obstacles = entities["robot/obstacles"]
    assert len(obstacles["cylinders"]) == 1 and len(obstacles["cubes"]) == 1
    assert obstacles["cylinders"][0]["size"]["x"] == pytest.approx(1.0)
    assert len(entities["robot/cells"]["cubes"]) == 1


def test_robot_scene_without_a_detection_radius_has_no_circle() -> None:
    message = foxglove.robot_scene(0.0, 0.0, 0.0, 0.0, 0)
    _validate(message, foxglove.SCENE_UPDATE)
    assert "robot/detection" not in {entity["id"] for entity in message["entities"]}


# --- the recorder's converters, from real antnav messages ------------------------------

STAMP = Time(sec=12, nsec=500)


def _grid_map() -> OccupancyGrid:
    blocked = np.zeros((4, 5), dtype=bool)
    blocked[1, 2] = True
    return OccupancyGrid(blocked, cell_size_m=0.5, origin_xy_m=(-1.0, 2.0))


def test_map_grid_of_a_map_message_matches_the_grid() -> None:
    grid_map = _grid_map()
    message = foxglove.map_grid(map_to_msg(grid_map, revision=3), 99)
    _validate(message, foxglove.GRID)
    cells = np.frombuffer(base64.b64decode(message["data"]), dtype=np.uint8).reshape(4, 5)
    assert (cells[::-1] == 100).tolist() == grid_map.blocked.tolist()
    assert message["column_count"] == 5 and message["cell_size"]["x"] == 0.5


def test_global_path_scenes_place_cells_at_their_centres() -> None:
    grid_map = _grid_map()
    msg = GlobalPath(
        stamp=STAMP, revision=1, path=[(3, 0), (2, 1), (2, 2)], pruned_path=[(3, 0), (2, 2)]
    )
    full, pruned = foxglove.global_path_scenes(msg, grid_map, 5, robot="r1")
    for message in (full, pruned):
        _validate(message, foxglove.SCENE_UPDATE)
    assert full["entities"][0]["id"] == "r1/global_path"
    first = full["entities"][0]["lines"][0]["points"][0]
    assert (first["x"], first["y"]) == grid_map.cell_center_xy((3, 0))
    assert pruned["entities"][0]["id"] == "r1/pruned_path"
    assert len(pruned["entities"][0]["spheres"]) == 2


def test_local_plan_scene_draws_the_trajectory() -> None:
    msg = LocalPlan(
        stamp=STAMP, tick=4, poses=[(0.0, 0.0, 0.0), (0.1, 0.0, 0.0)], admissible=3, samples=9
    )
    message = foxglove.local_plan_scene(msg, 5)
    _validate(message, foxglove.SCENE_UPDATE)
    assert len(message["entities"][0]["lines"][0]["points"]) == 2


def test_ground_truth_scene_shows_robot_obstacles_circle_and_appeared_cells() -> None:
    msg = GroundTruth(
        stamp=STAMP,
        tick=7,
        robot=RobotState(x=0.5, y=3.0, theta=1.0, v=0.2, w=0.0),
        moving=[MovingObstacle(id=1, x=1.0, y=3.5, vx=0.4, vy=0.0, shape="disc", size_m=0.3)],
        collided=False,
        appeared=[(0, 0)],
    )
    message = foxglove.ground_truth_scene(msg, _grid_map(), 5, detection_radius_m=2.0)
    _validate(message, foxglove.SCENE_UPDATE)
    entities = {entity["id"]: entity for entity in message["entities"]}
    assert len(entities["robot/obstacles"]["cylinders"]) == 1
    assert len(entities["robot/cells"]["cubes"]) == 1
    assert "robot/detection" in entities
    without_map = foxglove.ground_truth_scene(msg, None, 5)
    _validate(without_map, foxglove.SCENE_UPDATE)


def test_sensed_scene_and_odometry_transform_validate() -> None:
    sensed = SensedObstaclesMsg(
        stamp=STAMP,
        tick=2,
        cells=[(1, 1)],
        moving=[MovingObstacle(id=2, x=0.0, y=0.0, vx=0.0, vy=0.0, shape="square", size_m=0.2)],
    )
    message = foxglove.sensed_scene(sensed, _grid_map(), 5)
    _validate(message, foxglove.SCENE_UPDATE)
    assert {e["id"] for e in message["entities"]} == {
        "robot/sensed/obstacles",
        "robot/sensed/cells",
    }
    odom = Odometry(stamp=STAMP, tick=2, x=1.0, y=2.0, theta=0.5, v=0.0, w=0.0)
    transform = foxglove.odometry_transform(odom, 5)
    _validate(transform, foxglove.FRAME_TRANSFORM)
    assert transform["translation"]["x"] == 1.0


def test_each_robot_of_a_fleet_is_drawn_in_its_own_colours() -> None:
    from common.topics import Topics
    from services.recorder.viz_bridge import VIZ_LOCAL_PLAN, VIZ_SCENE, VizBridge

    bridge = VizBridge(Topics("ns"))
    plan = LocalPlan(stamp=STAMP, tick=1, poses=[(0.0, 0.0, 0.0), (0.1, 0.0, 0.0)],
                     admissible=1, samples=1)  # fmt: skip
    truth = GroundTruth(stamp=STAMP, tick=1, robot=RobotState(x=0.5, y=0.5, theta=0.0, v=0.0,
                        w=0.0), moving=[], collided=False, appeared=[])  # fmt: skip
    body, line = {}, {}
    for robot in ("robot", "r1", "r2", "r3"):
        (scene,) = bridge.convert("ground_truth", f"ns/{robot}/ground_truth", truth, 5)
        (path,) = bridge.convert("local_plan", f"ns/{robot}/local_plan", plan, 5)
        assert scene[0] == VIZ_SCENE and path[0] == VIZ_LOCAL_PLAN
        _validate(scene[2], foxglove.SCENE_UPDATE)
        entity = next(e for e in scene[2]["entities"] if e["id"] == robot)
        body[robot] = tuple(entity["cylinders"][0]["color"].values())
        line[robot] = tuple(path[2]["entities"][0]["lines"][0]["color"].values())
    assert body["robot"] == foxglove.ROBOT_COLOR and line["robot"] == foxglove.LOCAL_PLAN_COLOR
    assert len(set(body.values())) == 4 and len(set(line.values())) == 4
    assert bridge.colors_of("r2") == foxglove.fleet_robot_colors(1)  # the order of appearance
    hues = {foxglove.fleet_robot_colors(i).body for i in range(32)}
    assert len(hues) == 32
