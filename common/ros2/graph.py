"""rmw_zenoh's names: data key expressions, and the liveliness tokens of the ROS graph.

From rmw_zenoh's ``docs/design.md`` (Jazzy and later):

* a topic's samples go on ``<domain>/<topic>/<dds type>/<type hash>``, the topic's fully
  qualified name without its leading ``/`` (``/robot1/cmd_vel`` → ``robot1/cmd_vel``), the
  DDS type name ``geometry_msgs::msg::dds_::Twist_`` and the RIHS01 hash of the type;
* every node and every endpoint declares a liveliness token
  ``@ros2_lv/<domain>/<session zid>/<node id>/<entity id>/<kind>/<enclave>/<namespace>/<node>``
  and, for an endpoint, ``/<topic>/<dds type>/<type hash>/<qos>``; a name's ``/`` become
  ``%``, an empty name is ``%``.  ``ros2 node list`` and ``ros2 topic list`` are read from
  these tokens;
* QoS is written compactly, each field empty when it is the default: the reliability,
  durability, history kind and depth, deadline, lifespan, liveliness (see :class:`QoS`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

EndpointKind = Literal["MP", "MS", "SS", "SC"]
"""Publisher, subscription, service server, service client."""

LIVELINESS_PREFIX = "@ros2_lv"
EMPTY_NAME = "%"

RELIABLE, BEST_EFFORT = 1, 2
"""rmw's reliability policy values."""
TRANSIENT_LOCAL, VOLATILE = 1, 2
"""rmw's durability policy values."""


@dataclass(frozen=True)
class QoS:
    """The QoS an endpoint announces; None is "the default" (an empty field).

    ``depth`` is the history depth of KEEP_LAST.  Only what antnav's topics use is
    modelled: reliability, durability and depth; deadline, lifespan and liveliness are
    always the defaults.
    """

    reliability: int | None = None
    durability: int | None = None
    depth: int = 10

    def compact(self) -> str:
        """The token's QoS field, e.g. ``::,10:,:,:,,`` (the default) or ``:1:,1:,:,:,,``."""
        reliability = "" if self.reliability is None else str(self.reliability)
        durability = "" if self.durability is None else str(self.durability)
        return f"{reliability}:{durability}:,{self.depth}:,:,:,,"


DEFAULT_QOS = QoS()
LATCHED_QOS = QoS(durability=TRANSIENT_LOCAL, depth=1)
"""A transient-local topic keeping its last sample (``/map``)."""


def check_name(name: str, what: str) -> str:
    """A ROS name (``/a/b``) as given, or ValueError naming ``what`` and what is wrong."""
    if not name.startswith("/") or (name.endswith("/") and name != "/") or "//" in name:
        raise ValueError(f"{what} {name!r}: a ROS name starts with '/' and has no empty part")
    allowed = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_/~")
    bad = sorted(set(name) - allowed)
    if bad:
        raise ValueError(f"{what} {name!r}: characters {''.join(bad)!r} are not allowed")
    return name


def dds_type_name(typename: str) -> str:
    """``geometry_msgs/msg/Twist`` → ``geometry_msgs::msg::dds_::Twist_``."""
    package, kind, name = typename.split("/")
    return f"{package}::{kind}::dds_::{name}_"


def mangle(name: str) -> str:
    """A name inside a token: ``/`` → ``%``, empty (or the root ``/``) → ``%``."""
    return name.replace("/", "%") if name not in ("", "/") else EMPTY_NAME


def topic_key(domain: int, topic: str, typename: str, type_hash: str) -> str:
    """The key expression a topic's samples travel on (see the module docstring)."""
    check_name(topic, "topic")
    return f"{domain}/{topic.lstrip('/')}/{dds_type_name(typename)}/{type_hash}"


@dataclass(frozen=True)
class Node:
    """One ROS node of a session: its ids and names, what its tokens are built from."""

    domain: int
    zid: str
    """The Zenoh session's id (lowercase hex, as ``str(session.info.zid())``)."""
    node_id: int
    name: str
    namespace: str = "/"
    enclave: str = "/"

    def token(self) -> str:
        """The node's own liveliness token (kind ``NN``)."""
        return "/".join(self._head(self.node_id, "NN"))

    def endpoint_token(
        self,
        kind: EndpointKind,
        entity_id: int,
        topic: str,
        typename: str,
        type_hash: str,
        qos: QoS = DEFAULT_QOS,
    ) -> str:
        """The liveliness token of one of the node's publishers, subscriptions, services."""
        check_name(topic, "topic")
        head = self._head(entity_id, kind)
        tail = [mangle(topic), dds_type_name(typename), type_hash, qos.compact()]
        return "/".join([*head, *tail])

    def _head(self, entity_id: int, kind: str) -> list[str]:
        return [
            LIVELINESS_PREFIX, str(self.domain), self.zid, str(self.node_id), str(entity_id),
            kind, mangle(self.enclave), mangle(self.namespace), self.name,
        ]  # fmt: skip


__all__ = [
    "DEFAULT_QOS",
    "LATCHED_QOS",
    "EndpointKind",
    "Node",
    "QoS",
    "check_name",
    "dds_type_name",
    "mangle",
    "topic_key",
]
