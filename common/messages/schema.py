"""The JSON Schema of a message type, self-contained (what an MCAP channel carries)."""

from __future__ import annotations

import copy
from typing import Any

import msgspec

from common.messages.limits import FLOAT_MAX
from common.messages.registry import schema_of, version_of

JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"


def json_schema(cls: type[msgspec.Struct]) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a message type, self-contained.

    ``msgspec.json.schema`` refers to nested structs through ``$defs``; here
    every ``$ref`` is inlined so a reader (an MCAP viewer) can validate with
    this one document.  ``title`` is the schema name, ``$comment`` carries
    the version.
    """
    raw = msgspec.json.schema(cls)
    defs = raw.get("$defs", {})
    schema = _inline(raw, defs, ())
    schema.pop("$defs", None)
    schema["title"] = schema_of(cls)
    schema["$comment"] = f"{schema_of(cls)} version {version_of(cls)}"
    return {"$schema": JSON_SCHEMA_DIALECT, **schema}


def _inline(node: Any, defs: dict[str, Any], seen: tuple[str, ...]) -> Any:
    if isinstance(node, dict):
        ref = node.get("$ref")
        if isinstance(ref, str):
            name = ref.removeprefix("#/$defs/")
            if name in seen:
                raise ValueError(f"recursive message type {name} cannot be inlined")
            target = _inline(copy.deepcopy(defs[name]), defs, (*seen, name))
            extra = {k: _inline(v, defs, seen) for k, v in node.items() if k != "$ref"}
            return {**target, **extra}
        out = {k: _inline(v, defs, seen) for k, v in node.items() if k != "$defs"}
        # The ±float-max bounds of Finite only exclude NaN/inf, which JSON cannot hold anyway.
        if out.get("minimum") == -FLOAT_MAX:
            del out["minimum"]
        if out.get("maximum") == FLOAT_MAX:
            del out["maximum"]
        return out
    if isinstance(node, list):
        return [_inline(v, defs, seen) for v in node]
    return node
