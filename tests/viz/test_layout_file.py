"""The shipped Foxglove layout names only channels a recording has, and fields they carry."""

from __future__ import annotations

import json
import re
from pathlib import Path

from mcap.reader import make_reader

from common.messages import schema_of
from common.topics import Topics, type_for_key

REPO = Path(__file__).resolve().parents[2]
LAYOUT = REPO / "common" / "data" / "foxglove-layout.json"
RECORDING = REPO / "recordings" / "sample-small.mcap"


def test_every_panel_topic_and_plotted_field_exists_in_a_recording() -> None:
    layout = json.loads(LAYOUT.read_text(encoding="utf-8"))
    with RECORDING.open("rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    channels = {c.topic for c in summary.channels.values()}
    scene = layout["configById"]["3D!antnav"]["topics"]
    assert set(scene) <= channels
    plotted = [
        p["value"]
        for key, c in layout["configById"].items()
        if key.startswith("Plot!")
        for p in c["paths"]
    ]
    assert plotted
    for path in plotted:
        topic, field = re.fullmatch(r'"([^"]+)"\.(\w+)', path).groups()  # type: ignore[union-attr]
        assert topic in channels, path
        cls = type_for_key(Topics(), topic)
        assert cls is not None and field in cls.__struct_fields__, (
            path,
            schema_of(cls) if cls else None,
        )
    for panel in (
        layout["layout"]["first"],
        layout["layout"]["second"]["first"],
        layout["layout"]["second"]["second"],
    ):
        assert panel in layout["configById"]
