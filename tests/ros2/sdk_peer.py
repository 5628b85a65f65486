"""A ROS 2 peer made with zenoh-ros2-sdk, run by the peer venv's python (tests/ros2/peer_venv.py).

An independent rmw_zenoh implementation (zenoh-ros2-sdk 0.1.8), not a ROS 2 installation.
It imports nothing of antnav's: what it sends and reads is the SDK's own doing (its keys,
liveliness tokens, attachments, type hashes, rosbags CDR in its own type store, built
from the ``.msg`` files in ``--messages``).  It reports on stdout, one JSON object a line:

* ``{"event": "ready", "endpoints": [{"topic", "type", "key", "type_hash", "qos"}...]}``
  once its endpoints are declared;
* ``subscribe TOPIC=TYPE...``: ``{"event": "message", "topic", "type", "msg"}`` for each
  message received, ``msg`` the message as nested JSON;
* ``publish TOPIC=TYPE MESSAGE_JSON``: with ``--wait-subscriber NODE``, first
  ``{"event": "matched", "subscribers": [...]}`` once the SDK's graph API shows NODE
  subscribed (and Zenoh matches the publisher), then ``{"event": "published", "seq"}``
  after each put (``--count``, one every ``--period-s``);
* ``graph TOPIC...``: ``{"event": "graph", "topics": {name: [types]}, "info": {topic:
  {"publishers": [...], "subscribers": [...]}}}`` from the SDK's discovery functions,
  then it exits.

It runs until SIGTERM / SIGINT or ``--lifetime-s``; exit status 0, or 1 with an
``{"event": "error", "text"}`` line.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import signal
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

Message = Any  # a rosbags message object of the SDK's type store
TICK_S = 0.05


def emit(event: str, **fields: Any) -> None:
    print(json.dumps({"event": event, **fields}), flush=True)


def to_json(value: Any) -> Any:
    """A rosbags message (a dataclass) as nested dicts and lists."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        fields = [f.name for f in dataclasses.fields(value) if not f.name.startswith("__")]
        return {name: to_json(getattr(value, name)) for name in fields}
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [to_json(v) for v in value]
    return value


def build(store: Any, typename: str, value: dict[str, Any]) -> Message:
    """A message of ``typename`` from nested JSON, by the type store's field definitions
    (rosbags' node types: 1 a base type, 2 a message, 3 an array, 4 a sequence)."""
    import numpy as np

    _, fields = store.fielddefs[typename]
    kwargs: dict[str, Any] = {}
    for name, (nodetype, detail) in fields:
        given = value.get(name)
        if nodetype == 2:
            kwargs[name] = build(store, detail, given or {})
        elif nodetype == 1:
            kwargs[name] = _base(detail[0], given)
        else:
            (element_type, element), size = detail
            items = list(given or ([] if nodetype == 4 else [_base(element[0], None)] * size))
            if element_type == 2:
                kwargs[name] = [build(store, element, item) for item in items]
            elif element[0] == "string":
                kwargs[name] = [str(item) for item in items]
            else:
                kwargs[name] = np.array(items, dtype=_numpy_type(element[0]))
    return store.types[typename](**kwargs)


def _base(kind: str, given: Any) -> Any:
    if kind.startswith("float"):
        return float(given or 0.0)
    if kind in ("string", "wstring"):
        return str(given or "")
    if kind == "bool":
        return bool(given)
    return int(given or 0)


def _numpy_type(kind: str) -> str:
    return {"float32": "float32", "float64": "float64", "bool": "bool", "byte": "uint8",
            "char": "uint8", "octet": "uint8"}.get(kind, kind)  # fmt: skip


def endpoint_facts(endpoint: Any) -> dict[str, Any]:
    return {
        "topic": endpoint.topic, "type": endpoint.msg_type, "key": endpoint.keyexpr,
        "type_hash": endpoint.type_hash, "qos": endpoint.qos,
    }  # fmt: skip


def pair(text: str) -> tuple[str, str]:
    topic, sep, typename = text.partition("=")
    if not sep or not topic.startswith("/") or typename.count("/") != 2:
        raise argparse.ArgumentTypeError(f"expected /topic=pkg/msg/Type, got {text!r}")
    return topic, typename


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--router", required=True, help="tcp/HOST:PORT of the Zenoh router")
    parser.add_argument("--messages", required=True, help="directory of <pkg>/msg/<Type>.msg")
    parser.add_argument("--domain", type=int, default=0)
    parser.add_argument("--node", default=None, help="node name (default: the SDK's own)")
    parser.add_argument("--lifetime-s", type=float, default=300.0, help="exit after this long")
    modes = parser.add_subparsers(dest="mode", required=True)
    subscribe = modes.add_parser("subscribe")
    subscribe.add_argument("topics", nargs="+", type=pair)
    publish = modes.add_parser("publish")
    publish.add_argument("topic", type=pair)
    publish.add_argument("message", help="the message as JSON")
    publish.add_argument("--transient-local", action="store_true", help="latched QoS, depth 1")
    publish.add_argument("--wait-subscriber", metavar="NODE", help="publish once NODE subscribes")
    publish.add_argument("--wait-s", type=float, default=60.0)
    publish.add_argument("--count", type=int, default=1)
    publish.add_argument("--period-s", type=float, default=0.5)
    graph = modes.add_parser("graph")
    graph.add_argument("topics", nargs="+")
    graph.add_argument("--wait-s", type=float, default=30.0)
    return parser.parse_args(argv)


def wait_until(stop: threading.Event, deadline: float, ready: Callable[[], bool]) -> bool:
    while not stop.is_set() and time.monotonic() < deadline:
        if ready():
            return True
        stop.wait(TICK_S * 4)
    return False


def graph(
    args: argparse.Namespace, router: dict[str, Any], stop: threading.Event
) -> dict[str, Any]:
    """What the SDK's discovery functions say, once every topic asked for is in it (or
    ``--wait-s`` has passed: a session that has just joined may not see every token yet)."""
    from zenoh_ros2_sdk import get_topic_info, get_topic_names_and_types

    found: dict[str, Any] = {}

    def complete() -> bool:
        found["topics"] = dict(
            get_topic_names_and_types(domain_id=args.domain, timeout=1.0, **router)
        )
        info: dict[str, Any] = {}
        for topic in args.topics:
            one = get_topic_info(topic, args.domain, timeout=1.0, verbose=True, **router)
            info[topic] = None if one is None else {
                "publishers": [dataclasses.asdict(p) for p in one.publishers],
                "subscribers": [dataclasses.asdict(s) for s in one.subscribers],
            }  # fmt: skip
        found["info"] = info
        return all(info.values())

    wait_until(stop, time.monotonic() + args.wait_s, complete)
    return found


def run(args: argparse.Namespace, stop: threading.Event) -> int:
    from zenoh_ros2_sdk import ROS2Publisher, ROS2Subscriber, ZenohSession, get_topic_info
    from zenoh_ros2_sdk.message_registry import get_registry
    from zenoh_ros2_sdk.qos import QosDurability, QosProfile

    get_registry(args.messages)  # before any endpoint: the SDK reads .msg files from here
    host, _, port_text = args.router.removeprefix("tcp/").rpartition(":")
    router = {"router_ip": host, "router_port": int(port_text)}
    session = ZenohSession.get_instance(**router)
    endpoints: list[Any] = []
    try:
        if args.mode == "graph":
            emit("graph", **graph(args, router, stop))
            return 0
        if args.mode == "subscribe":
            for topic, typename in args.topics:

                def on_message(msg: Message, topic: str = topic, typename: str = typename) -> None:
                    emit("message", topic=topic, type=typename, msg=to_json(msg))

                endpoints.append(
                    ROS2Subscriber(
                        topic, typename, on_message, node_name=args.node,
                        domain_id=args.domain, **router,
                    )
                )  # fmt: skip
            emit("ready", endpoints=[endpoint_facts(e) for e in endpoints])
            stop.wait()
            return 0
        topic, typename = args.topic
        qos = QosProfile(durability=QosDurability.TRANSIENT_LOCAL, history_depth=1)
        publisher = ROS2Publisher(
            topic, typename, node_name=args.node, domain_id=args.domain,
            qos=qos if args.transient_local else None, **router,
        )  # fmt: skip
        endpoints.append(publisher)
        message = build(session.store, typename, json.loads(args.message))
        fields = {f.name: getattr(message, f.name) for f in dataclasses.fields(message)}
        fields.pop("__msgtype__", None)  # rosbags' type name, a defaulted field
        emit("ready", endpoints=[endpoint_facts(publisher)])
        if args.wait_subscriber:
            deadline = time.monotonic() + args.wait_s
            seen: list[dict[str, Any]] = []

            def subscribed() -> bool:
                found = get_topic_info(topic, args.domain, timeout=1.0, verbose=True, **router)
                seen[:] = (
                    [] if found is None else [dataclasses.asdict(s) for s in found.subscribers]
                )
                return any(s["node_name"] == args.wait_subscriber for s in seen)

            matched = wait_until(stop, deadline, subscribed) and wait_until(
                stop, deadline, lambda: bool(publisher.pub.matching_status.matching)
            )
            if not matched:
                emit("error", text=f"no subscriber {args.wait_subscriber} on {topic}", seen=seen)
                return 1
            emit("matched", subscribers=seen)
        for seq in range(args.count):
            if stop.is_set():
                break
            publisher.publish(**fields)
            emit("published", seq=seq)
            stop.wait(args.period_s)
        stop.wait()
        return 0
    finally:
        for endpoint in endpoints:
            endpoint.close()
        session.close()


def main(argv: list[str]) -> int:
    args = parse_args(argv)
    stop = threading.Event()
    for signum in (signal.SIGTERM, signal.SIGINT):
        signal.signal(signum, lambda *_: stop.set())
    threading.Timer(args.lifetime_s, stop.set).start()
    try:
        return run(args, stop)
    except Exception as err:  # reported to the test, which shows it
        emit("error", text=f"{type(err).__name__}: {err}")
        return 1
    finally:
        stop.set()
        for timer in threading.enumerate():
            if isinstance(timer, threading.Timer):
                timer.cancel()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
