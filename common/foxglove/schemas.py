"""The Foxglove well-known schemas antnav writes, as shipped in
``common/data/foxglove-schemas/`` (copied unchanged from ``@foxglove/schemas`` 2.1.0)."""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path
from typing import Any

SCHEMAS_DIR = Path(__file__).resolve().parent.parent / "data" / "foxglove-schemas"

GRID = "foxglove.Grid"
SCENE_UPDATE = "foxglove.SceneUpdate"
POSES_IN_FRAME = "foxglove.PosesInFrame"
FRAME_TRANSFORM = "foxglove.FrameTransform"


@cache
def _schema_text(name: str) -> str:
    return (SCHEMAS_DIR / f"{name}.json").read_text(encoding="utf-8")


def load_schema(name: str) -> dict[str, Any]:
    """The JSON Schema of a Foxglove well-known message, e.g. ``"foxglove.Grid"``."""
    schema: dict[str, Any] = json.loads(_schema_text(name))
    return schema
