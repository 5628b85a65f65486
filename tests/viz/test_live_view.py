"""The live view as a real process: a WebSocket client speaking ``foxglove.sdk.v1`` sees the
advertised channels, subscribes, and every frame it gets validates against the shipped
schema."""

from __future__ import annotations

import json
import re
import struct
import time

import jsonschema
import numpy as np
import pytest
from websockets.sync.client import connect

from common import foxglove
from common.bus import Publisher, open_local_hub, unique_namespace, wait_for_services
from common.grid import OccupancyGrid
from common.messages import GroundTruth, MapMsg, RobotState, Time, map_to_msg
from tests.services.helpers import run_service

pytest.importorskip("foxglove", reason="foxglove-sdk is the optional 'viz' extra")

SERVICE = "viz"
WAIT_S = 30.0
SUBPROTOCOL = "foxglove.sdk.v1"


def served_port(stderr: str) -> int | None:
    found = re.search(r"serving Foxglove on ws://127\.0\.0\.1:(\d+)", stderr)
    return int(found.group(1)) if found else None


def test_a_client_gets_the_grid_and_scene_channels_and_valid_frames() -> None:
    with open_local_hub(namespace=unique_namespace("viz")) as hub:
        topics, session = hub.bus.topics, hub.session
        grid = OccupancyGrid(np.zeros((5, 5), dtype=bool), 1.0)
        Publisher(session, topics.map, MapMsg).publish(map_to_msg(grid, 1))
        with run_service("services.viz", ["--port", "0"], hub) as viz:
            wait_for_services(session, topics, [SERVICE], WAIT_S)
            deadline = time.monotonic() + WAIT_S
            while (port := served_port(viz.stderr())) is None:  # logged before its token
                assert time.monotonic() < deadline, viz.stderr()
                time.sleep(0.05)
            truth = Publisher(session, topics.ground_truth, GroundTruth)
            maps = Publisher(session, topics.map, MapMsg)
            with connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL]) as ws:  # type: ignore[list-item]
                channels: dict[str, dict[str, object]] = {}
                deadline = time.monotonic() + WAIT_S
                subscribed = False
                by_id: dict[int, str] = {}
                frames: dict[str, int] = {}
                while (
                    time.monotonic() < deadline
                    and min(frames.get(t, 0) for t in ("/viz/map", "/viz/scene")) < 3
                ):
                    maps.publish(map_to_msg(grid, 1))
                    truth.publish(
                        GroundTruth(
                            stamp=Time(sec=1, nsec=0),
                            tick=1,
                            robot=RobotState(x=2.5, y=2.5, theta=0.0, v=0.0, w=0.0),
                            moving=[],
                            collided=False,
                            appeared=[],
                        )
                    )
                    end = time.monotonic() + 0.2
                    while time.monotonic() < end:
                        try:
                            message = ws.recv(timeout=0.05)
                        except TimeoutError:
                            continue
                        if isinstance(message, str):
                            op = json.loads(message)
                            if op.get("op") == "advertise":
                                for channel in op["channels"]:
                                    channels[channel["topic"]] = channel
                            continue
                        assert message[0] == 0x01  # a message data frame
                        sub_id, _log_time = struct.unpack_from("<IQ", message, 1)
                        topic = by_id[sub_id]
                        payload = json.loads(message[13:])
                        jsonschema.validate(
                            payload, foxglove.load_schema(channels[topic]["schemaName"])
                        )  # type: ignore[arg-type]
                        frames[topic] = frames.get(topic, 0) + 1
                    if not subscribed and {"/viz/map", "/viz/scene"} <= set(channels):
                        by_id = {n: t for n, t in enumerate(("/viz/map", "/viz/scene"), start=1)}
                        ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                            {"id": n, "channelId": channels[t]["id"]} for n, t in by_id.items()
                        ]}))  # fmt: skip
                        subscribed = True
            assert channels["/viz/map"]["schemaName"] == "foxglove.Grid"
            assert channels["/viz/scene"]["schemaName"] == "foxglove.SceneUpdate"
            assert frames["/viz/map"] >= 3 and frames["/viz/scene"] >= 3, frames
