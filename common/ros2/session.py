"""The Zenoh session on a ROS 2 system's side: a client of its rmw_zenoh router.

rmw_zenoh's sessions meet at a router (``rmw_zenohd``, ``tcp/[::]:7447`` by default) with
multicast scouting off; the bridge joins it as a client of ``endpoint``, timestamping on
(Zenoh's advanced publisher and subscriber, which transient-local topics such as ``/map``
use, need it).  antnav's own loopback mesh also meets at 127.0.0.1:7447 by default: with
a ROS router on that port, give antnav another one (``antnav up --ros2`` does, see its
docstring) — the two networks stay apart, the bridge is their only joint.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager

import zenoh

from common.bus.errors import BusError, zenoh_reason

CONNECT_TIMEOUT_MS = 5000


def ros_session_config(endpoint: str, connect_timeout_ms: int = CONNECT_TIMEOUT_MS) -> zenoh.Config:
    """A client of ``endpoint`` with rmw_zenoh's settings (see the module docstring)."""
    config = zenoh.Config()
    settings: dict[str, object] = {
        "mode": "client",
        "connect/endpoints": [endpoint],
        "connect/timeout_ms": connect_timeout_ms,
        "listen/endpoints": [],
        "scouting/multicast/enabled": False,
        "timestamping/enabled": True,
    }
    for key, value in settings.items():
        try:
            config.insert_json5(key, json.dumps(value))
        except zenoh.ZError as err:
            raise BusError(f"ROS 2 endpoint {endpoint!r}: {key}: {zenoh_reason(err)}") from None
    return config


@contextmanager
def open_ros_session(endpoint: str) -> Iterator[zenoh.Session]:
    """The session, closed on exit; :class:`BusError` when the router does not answer."""
    try:
        session = zenoh.open(ros_session_config(endpoint))
    except zenoh.ZError as err:
        raise BusError(f"cannot join the ROS 2 system at {endpoint}: {zenoh_reason(err)}") from None
    try:
        yield session
    finally:
        session.close()


__all__ = ["open_ros_session", "ros_session_config"]
