"""`antnav up --foxglove PORT`: a Foxglove client watches the mission live."""

from __future__ import annotations

import json
import re
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from tests.services.helpers import REPO

pytest.importorskip("foxglove", reason="foxglove-sdk is the optional 'viz' extra")

START_S = 120.0
WANTED = ("/viz/map", "/viz/scene")


def served_port(log: Path) -> int | None:
    """The port the viewer says it serves on (``--foxglove 0``: the system chose it, so no
    other test can have taken it in between)."""
    text = log.read_text(encoding="utf-8", errors="replace") if log.exists() else ""
    found = re.search(r"serving Foxglove on ws://127\.0\.0\.1:(\d+)", text)
    return int(found.group(1)) if found else None


def test_a_client_sees_the_grid_and_at_least_five_scene_frames_a_second(tmp_path: Path) -> None:
    process = subprocess.Popen(
        [sys.executable, "-m", "antnav.cli", "up", "--scenario", "paper-20x20-dynamic",
         "--realtime", "--foxglove", "0", "--log-dir", str(tmp_path), "--no-record",
         "--quiet", "--json"],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    frames: dict[str, list[float]] = {topic: [] for topic in WANTED}
    schemas: dict[str, str] = {}
    try:
        deadline = time.monotonic() + START_S
        while (port := served_port(tmp_path / "viz.log")) is None:  # started before the mission
            assert process.poll() is None, process.communicate()[1][-2000:]
            assert time.monotonic() < deadline
            time.sleep(0.1)
        ws = connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"])  # type: ignore[list-item]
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
