"""`python -m services.viz [--port 8765]`: the run live in Foxglove, over a WebSocket.

Subscribes to every key of the namespace and serves, on a loopback WebSocket
(``foxglove-sdk``'s server, subprotocol ``foxglove.sdk.v1``), the ``/viz/...`` channels
the recorder writes (:mod:`services.viz.feed`: the same JSON, the same schemas) and with
``--raw`` every bus message on a channel named after its key.  Open Foxglove, *Open
connection*, ``ws://127.0.0.1:8765`` (``--port 0``: a free port, logged); the layout
``common/data/foxglove-layout.json`` arranges the 3D scene and the plots.

An observer never steers: the samples wait in a ring of the newest :data:`RING_SAMPLES`
(a slow viewer loses the oldest, the bus never waits for it), and each Foxglove client
has its own bounded queue in the SDK (the oldest dropped).  The latched map is asked for
once at start, so a viewer started late still draws it.  Status on ``{ns}/status/viz``:
``frames``, ``clients_seen``, and the feed's counters.  ``foxglove-sdk`` is an optional
extra (``pip install 'antnav[viz]'``, 54 MB); without it the service exits 2 saying so.

Exit status: 0 after SIGINT/SIGTERM, 1 if the bus cannot be joined, 2 for bad arguments,
a taken port or a missing foxglove-sdk.
"""

from __future__ import annotations

import argparse
import json
import logging
import threading
import time
from collections.abc import Sequence
from typing import Any

import zenoh

from common import foxglove
from common.bus import (
    BusCounters,
    BusOptions,
    add_bus_arguments,
    declare_alive,
    install_signal_handlers,
    open_session,
    options_from_args,
)
from common.process_exit import exit_process
from common.service_main import service_main
from common.service_status import StatusReporter
from services.recorder.viz_bridge import (
    VIZ_GLOBAL_PATH,
    VIZ_LOCAL_PLAN,
    VIZ_MAP,
    VIZ_PRUNED_PATH,
    VIZ_SCENE,
    VIZ_SENSED,
    VIZ_TF,
)
from services.viz.feed import Frame, VizFeed

SERVICE = "viz"
RING_SAMPLES = 4096
IDLE_WAIT_S = 0.005
MAP_QUERY_S = 2.0
LATCHED = frozenset({VIZ_MAP})
VIZ_CHANNELS = {
    VIZ_MAP: foxglove.GRID, VIZ_GLOBAL_PATH: foxglove.SCENE_UPDATE,
    VIZ_PRUNED_PATH: foxglove.SCENE_UPDATE, VIZ_LOCAL_PLAN: foxglove.SCENE_UPDATE,
    VIZ_SCENE: foxglove.SCENE_UPDATE, VIZ_SENSED: foxglove.SCENE_UPDATE,
    VIZ_TF: foxglove.FRAME_TRANSFORM,
}  # fmt: skip
"""The recorder's Foxglove channels, made when the viewer starts."""
RESEND_AFTER_S = (0.1, 1.0)
"""When, after a client subscribes to a latched channel, its latest frame goes out again."""

log = logging.getLogger("antnav.viz")


class VizSetupError(ValueError):
    """foxglove-sdk is missing, or the WebSocket server cannot start."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m services.viz",
        description="Serve the run live to Foxglove on a loopback WebSocket.",
        allow_abbrev=False,
    )
    parser.add_argument("--port", type=int, default=8765, help="WebSocket port (0: a free one)")
    parser.add_argument("--host", default="127.0.0.1", help="address to serve on (%(default)s)")
    parser.add_argument("--raw", action="store_true", help="also every bus message as-is")
    add_bus_arguments(parser)
    return parser


def _foxglove() -> Any:
    try:
        import foxglove
    except ImportError:
        raise VizSetupError(
            "foxglove-sdk is not installed (an optional extra): pip install 'antnav[viz]'"
        ) from None
    return foxglove


class Channels:
    """One foxglove-sdk channel per topic, made on its first frame.

    The SDK's server keeps nothing for a client that subscribes later, so the map
    (:data:`LATCHED`) is logged again to whoever subscribes to it: :meth:`on_subscribe`
    (the SDK's thread) marks it, :meth:`resend_latched` (the worker) sends it.
    """

    def __init__(self, sdk: Any) -> None:
        self._sdk = sdk
        self._channels: dict[str, Any] = {}
        self._latest: dict[str, Frame] = {}
        self._due: list[tuple[float, str]] = []
        self._lock = threading.Lock()

    def on_subscribe(self, client: Any, channel: Any) -> None:
        """The SDK calls this before the new subscription takes messages: the map goes out
        a little later, twice (a Grid sent again only replaces itself)."""
        if channel.topic in LATCHED:
            now = time.monotonic()
            with self._lock:
                self._due += [(now + delay, channel.topic) for delay in RESEND_AFTER_S]

    def resend_latched(self, now_ns: int) -> int:
        now = time.monotonic()
        with self._lock:
            due = [topic for when, topic in self._due if when <= now]
            self._due = [(when, topic) for when, topic in self._due if when > now]
        frames = [self._latest[topic] for topic in dict.fromkeys(due) if topic in self._latest]
        for frame in frames:
            self.log(frame, now_ns)
        return len(frames)

    def open(self, topics: dict[str, str]) -> None:
        """Make the channels of ``topics`` (topic → Foxglove schema name) now, before any
        client connects: a client that subscribes right after a channel is advertised can
        be refused it ("unknown channel") while the SDK is still adding it."""
        for topic, schema_name in topics.items():
            self._channel(topic, schema_name, foxglove.load_schema(schema_name))

    def log(self, frame: Frame, now_ns: int) -> None:
        if frame.topic in LATCHED:
            self._latest[frame.topic] = frame
        channel = self._channel(frame.topic, frame.schema_name, frame.schema)
        channel.log(frame.payload, log_time=now_ns)

    def _channel(self, topic: str, schema_name: str, schema: dict[str, Any]) -> Any:
        channel = self._channels.get(topic)
        if channel is None:
            description = self._sdk.Schema(
                name=schema_name, encoding="jsonschema", data=json.dumps(schema).encode()
            )
            channel = self._sdk.Channel(topic, schema=description, message_encoding="json")
            self._channels[topic] = channel
        return channel


def listener_for(sdk: Any, channels: Channels) -> Any:
    """The SDK's ServerListener (its other callbacks keep their defaults: the SDK calls
    every one of them) that tells ``channels`` of each subscription."""

    class Listener(sdk.websocket.ServerListener):  # type: ignore[misc]
        def on_subscribe(self, client: Any, channel: Any) -> None:
            channels.on_subscribe(client, channel)

    return Listener()


def run(args: argparse.Namespace, options: BusOptions) -> int:
    sdk = _foxglove()
    channels = Channels(sdk)
    channels.open(VIZ_CHANNELS)
    try:
        server = sdk.start_server(
            name="antnav", host=args.host, port=args.port,
            server_listener=listener_for(sdk, channels),
        )  # fmt: skip
    except Exception as err:  # the SDK raises its own error types (a port in use ...)
        raise VizSetupError(f"cannot serve on {args.host}:{args.port}: {err}") from None
    topics = options.topics
    feed = VizFeed(topics, raw=args.raw)
    frames = 0
    shutdown = install_signal_handlers()
    try:
        with open_session(options) as session:
            ring = session.declare_subscriber(
                f"{topics.namespace}/**", zenoh.handlers.RingChannel(RING_SAMPLES)
            )
            replies: Any = session.get(
                topics.map, zenoh.handlers.RingChannel(1), timeout=MAP_QUERY_S
            )  # the latched map, for a viewer started after the map server

            def own_counters() -> dict[str, int]:
                return {"frames": frames, **feed.counts}

            counters = BusCounters()
            reporter = StatusReporter(session, topics, SERVICE, counters, own_counters)
            # said before the token: whoever sees the token can read the port in the log
            log.info(
                "serving Foxglove on ws://%s:%d (%s)", args.host, server.port, topics.namespace
            )
            with reporter as status, declare_alive(session, topics, SERVICE):
                status.set_state("ready")
                while not shutdown.is_set():
                    sample = None
                    if replies is not None:
                        try:
                            reply = replies.try_recv()
                        except zenoh.ZError:  # the query is over
                            reply, replies = None, None
                        sample = None if reply is None else reply.ok
                    if sample is None:
                        sample = ring.try_recv()
                    frames += channels.resend_latched(time.time_ns())
                    if sample is None:
                        shutdown.wait(IDLE_WAIT_S)
                        continue
                    now_ns = time.time_ns()
                    try:
                        drawn = feed.frames(str(sample.key_expr), sample.payload.to_bytes(), now_ns)
                    except Exception as err:  # one message it cannot draw never stops it
                        feed.counts["draw_failed"] += 1
                        if feed.counts["draw_failed"] == 1:  # once: a flood must not flood the log
                            log.warning("could not draw a sample of %s: %r", sample.key_expr, err)
                        continue
                    for frame in drawn:
                        channels.log(frame, now_ns)
                        frames += 1
            ring.undeclare()
    finally:
        server.stop()
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return service_main(
        SERVICE,
        argv,
        build_parser(),
        options_from_args,
        run,
        input_errors=(VizSetupError,),
    )


if __name__ == "__main__":
    exit_process(main())
