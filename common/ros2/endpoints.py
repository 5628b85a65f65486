"""A ROS 2 node on a plain Zenoh session: its publishers and subscriptions as rmw_zenoh has them.

:class:`RosNode` declares the node's liveliness token, and for each endpoint its token and
its data key (:mod:`.graph`), so ``ros2 node list`` / ``ros2 topic list`` on an rmw_zenoh
system see it.  A :class:`RosPublisher` puts CDR bytes with the 33-byte attachment
(:mod:`.attachment`; its GID is the first 16 bytes of the SHA-256 of its token, so it is
stable and unique per endpoint); a latched one (``/map``) is Zenoh's advanced publisher
keeping its last sample for late subscribers, as rmw_zenoh does for transient-local QoS.
A :class:`RosSubscription` hands each sample's payload to a callback that must not raise
(the bridge counts what it cannot read); a latched one is an advanced subscriber that
asks the publishers' caches for history and detects late publishers.
"""

from __future__ import annotations

import hashlib
import logging
import threading
import time
from collections.abc import Callable

import zenoh

from common.ros2.attachment import encode_attachment
from common.ros2.graph import DEFAULT_QOS, LATCHED_QOS, Node, QoS, topic_key
from common.ros2.types import type_hash

log = logging.getLogger("antnav.ros2")

PayloadHandler = Callable[[bytes], None]


def _gid(token: str) -> bytes:
    return hashlib.sha256(token.encode()).digest()[:16]


class RosPublisher:
    """One topic's publisher: CDR in, a sample with rmw_zenoh's attachment out."""

    def __init__(self, session: zenoh.Session, key: str, token: str, latched: bool) -> None:
        self.key = key
        self.token_key = token
        self.published = 0
        self._gid = _gid(token)
        self._lock = threading.Lock()
        if latched:
            from zenoh.ext import CacheConfig, declare_advanced_publisher

            self._publisher: zenoh.Publisher | zenoh.ext.AdvancedPublisher = (
                declare_advanced_publisher(
                    session, key, cache=CacheConfig(max_samples=1), publisher_detection=True
                )
            )
        else:
            self._publisher = session.declare_publisher(
                key, congestion_control=zenoh.CongestionControl.DROP
            )
        # the token after the publisher, as rmw_zenoh does: a peer that sees it may publish
        self._token = session.liveliness().declare_token(token)

    def publish(self, cdr: bytes) -> None:
        with self._lock:
            attachment = encode_attachment(self.published, time.time_ns(), self._gid)
            self._publisher.put(cdr, attachment=attachment)
            self.published += 1

    def undeclare(self) -> None:
        self._publisher.undeclare()  # type: ignore[no-untyped-call]  # zenoh.ext stubs
        self._token.undeclare()


class RosSubscription:
    """One topic's subscription; ``handler`` gets each sample's CDR payload."""

    def __init__(
        self,
        session: zenoh.Session,
        key: str,
        token: str,
        handler: PayloadHandler,
        latched: bool,
    ) -> None:
        self.key = key
        self.received = 0
        self._handler = handler
        if latched:
            from zenoh.ext import HistoryConfig, declare_advanced_subscriber

            self._subscriber: zenoh.Subscriber[None] | zenoh.ext.AdvancedSubscriber[None] = (
                declare_advanced_subscriber(
                    session, key, self._on_sample,
                    history=HistoryConfig(detect_late_publishers=True, max_samples=1),
                )
            )  # fmt: skip
        else:
            self._subscriber = session.declare_subscriber(key, self._on_sample)
        self._token = session.liveliness().declare_token(token)  # once it can receive

    def _on_sample(self, sample: zenoh.Sample) -> None:
        if sample.kind != zenoh.SampleKind.PUT:
            return
        self.received += 1
        try:
            self._handler(sample.payload.to_bytes())
        except Exception:  # never into Zenoh; the handler counts what it refuses
            log.exception("handling a sample of %s failed", self.key)

    def undeclare(self) -> None:
        self._subscriber.undeclare()  # type: ignore[no-untyped-call]  # zenoh.ext stubs
        self._token.undeclare()


class RosNode:
    """A ROS 2 node of ``session`` on ``domain``: its token and its endpoints'."""

    def __init__(
        self, session: zenoh.Session, domain: int, name: str, namespace: str = "/"
    ) -> None:
        self.session = session
        self.node = Node(
            domain=domain, zid=str(session.info.zid()), node_id=0, name=name, namespace=namespace
        )
        self._token = session.liveliness().declare_token(self.node.token())
        self._next_entity = 1
        self._endpoints: list[RosPublisher | RosSubscription] = []

    def _entity(self) -> int:
        entity, self._next_entity = self._next_entity, self._next_entity + 1
        return entity

    def publisher(self, topic: str, typename: str, latched: bool = False) -> RosPublisher:
        digest = type_hash(typename)
        qos: QoS = LATCHED_QOS if latched else DEFAULT_QOS
        token = self.node.endpoint_token("MP", self._entity(), topic, typename, digest, qos)
        key = topic_key(self.node.domain, topic, typename, digest)
        publisher = RosPublisher(self.session, key, token, latched)
        self._endpoints.append(publisher)
        return publisher

    def subscription(
        self, topic: str, typename: str, handler: PayloadHandler, latched: bool = False
    ) -> RosSubscription:
        digest = type_hash(typename)
        qos: QoS = LATCHED_QOS if latched else DEFAULT_QOS
        token = self.node.endpoint_token("MS", self._entity(), topic, typename, digest, qos)
        key = topic_key(self.node.domain, topic, typename, digest)
        subscription = RosSubscription(self.session, key, token, handler, latched)
        self._endpoints.append(subscription)
        return subscription

    def undeclare(self) -> None:
        for endpoint in reversed(self._endpoints):
            endpoint.undeclare()
        self._endpoints.clear()
        self._token.undeclare()


__all__ = ["PayloadHandler", "RosNode", "RosPublisher", "RosSubscription"]
