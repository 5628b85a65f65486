"""`antnav up --foxglove PORT`: a Foxglove client watches the mission live."""

from __future__ import annotations

import json
import struct
import subprocess
import sys
import time

import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from common.bus import free_tcp_port
from tests.services.helpers import REPO

pytest.importorskip("foxglove", reason="foxglove-sdk is the optional 'viz' extra")

START_S = 120.0
WANTED = ("/viz/map", "/viz/scene")


def test_a_client_sees_the_grid_and_at_least_five_scene_frames_a_second() -> None:
    port = free_tcp_port()
    process = subprocess.Popen(
        [sys.executable, "-m", "antnav.cli", "up", "--scenario", "paper-20x20-dynamic",
         "--realtime", "--foxglove", str(port), "--no-record", "--quiet", "--json"],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    frames: dict[str, list[float]] = {topic: [] for topic in WANTED}
    schemas: dict[str, str] = {}
    try:
        deadline = time.monotonic() + START_S
        while True:  # the viewer is started first, before the mission
            assert process.poll() is None, process.communicate()[1][-2000:]
            assert time.monotonic() < deadline
            try:
                ws = connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"])  # type: ignore[list-item]
                break
            except OSError:
                time.sleep(0.2)
        with ws:
            topic_of: dict[int, str] = {}  # subscription id (= the channel's id) → topic
            while process.poll() is None and len(frames["/viz/scene"]) < 100:
                try:
                    message = ws.recv(timeout=1.0)
                except TimeoutError:
                    continue
                except ConnectionClosed:  # the run ended and stopped the viewer
                    break
                if isinstance(message, str):
                    op = json.loads(message)
                    for channel in op.get("channels", []) if op.get("op") == "advertise" else []:
                        if channel["topic"] in WANTED and channel["id"] not in topic_of:
                            topic_of[channel["id"]] = channel["topic"]
                            schemas[channel["topic"]] = channel["schemaName"]
                            subscription = {"id": channel["id"], "channelId": channel["id"]}
                            ws.send(
                                json.dumps({"op": "subscribe", "subscriptions": [subscription]})
                            )
                    continue
                if message[0] == 0x01:
                    (subscription_id,) = struct.unpack_from("<I", message, 1)
                    frames[topic_of[subscription_id]].append(time.monotonic())
    finally:
        process.terminate()
        process.wait(timeout=60)
    assert schemas == {"/viz/map": "foxglove.Grid", "/viz/scene": "foxglove.SceneUpdate"}
    scenes = frames["/viz/scene"]
    assert frames["/viz/map"] and len(scenes) >= 20, {t: len(f) for t, f in frames.items()}
    rate = (len(scenes) - 1) / (scenes[-1] - scenes[0])
    assert rate >= 5.0, rate
