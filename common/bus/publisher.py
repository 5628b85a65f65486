"""Typed publishing: one message type on one key, with its traffic class's QoS."""

from __future__ import annotations

import threading
from typing import Generic, TypeVar

import msgspec
import zenoh

from common.bus.counters import BusCounters
from common.messages import encode, schema_of
from common.qos import Qos, qos_of
from common.topics import topic_name_for_type

M = TypeVar("M", bound=msgspec.Struct)


class Publisher(Generic[M]):
    """Publishes one message type on one key and counts what it sent.

    QoS comes from the key's traffic class (:mod:`common.qos`; by the message
    type, which names the topic): congestion control DROP for every class, so
    no subscriber, however slow, holds back the publisher or the hub.  Each put
    carries Zenoh source info — this publisher's id and a sequence number
    counting from 0 — by which a receiver tells who sent it
    (:class:`TokenHolders`) and a recorder counts what it missed.
    """

    def __init__(
        self,
        session: zenoh.Session,
        key: str,
        cls: type[M],
        *,
        counters: BusCounters | None = None,
        qos: Qos | None = None,
    ) -> None:
        self.key = key
        self.cls = cls
        self.published = 0
        self.qos = qos or qos_of(topic_name_for_type(cls))
        self._counters = counters
        self._lock = threading.Lock()
        self._publisher = session.declare_publisher(
            key,
            encoding=zenoh.Encoding.APPLICATION_JSON.with_schema(schema_of(cls)),
            congestion_control=self.qos.congestion_control,
            priority=self.qos.priority,
            express=self.qos.express,
        )
        self._id = self._publisher.id

    def publish(self, msg: M, payload: bytes | None = None) -> None:
        """Encode (validating: :class:`MessageError` for e.g. a NaN) and put ``msg``;
        ``payload``: ``encode(msg)`` already made (one message on two keys is encoded once)."""
        if type(msg) is not self.cls:
            raise TypeError(f"{self.key} carries {self.cls.__name__}, not {type(msg).__name__}")
        if payload is None:
            payload = encode(msg)
        with self._lock:
            sequence = self.published
            self.published += 1
            self._publisher.put(payload, source_info=zenoh.SourceInfo(self._id, sequence))
        if self._counters is not None:
            self._counters.add_published(self.key)

    def undeclare(self) -> None:
        self._publisher.undeclare()

    def __enter__(self) -> Publisher[M]:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.undeclare()
