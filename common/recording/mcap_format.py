"""What every antnav recording is: MCAP with JSON messages and JSON Schema schemas, and
the name of the recorder's closing metadata record."""

from __future__ import annotations

MCAP_MAGIC = b"\x89MCAP0\r\n"
"""The eight bytes every MCAP file starts (and, when finished, ends) with."""

MESSAGE_ENCODING = "json"
SCHEMA_ENCODING = "jsonschema"

RECORDER_METADATA = "antnav.recorder"
"""Name of the metadata record the recorder service writes at close: per-key counts
``received:<key>``, ``dropped:<key>``, ``missed:<key>``, ``recorded:<key>`` (decimal
strings) and ``state`` (see :func:`recorder_counts`)."""
