"""Zenoh configuration and sessions: isolation, typed pub/sub, liveliness, shutdown.

Every networked test joins one hub on a free loopback port with a namespace of
its own, so parallel test runs (pytest-xdist) never see each other.
"""

from __future__ import annotations

import argparse
import json
import logging
import queue
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import AbstractContextManager
from pathlib import Path

import pytest
import zenoh

from common.bus import (
    ANY_LOOPBACK_PORT,
    DEFAULT_HUB_ENDPOINT,
    DEFAULT_MESH_ENDPOINT,
    LEASE_MS,
    MESH_ENV,
    BusCounters,
    BusError,
    BusOptions,
    LocalHub,
    Publisher,
    ServicesNotReadyError,
    TypedSubscriber,
    add_bus_arguments,
    declare_alive,
    free_tcp_port,
    make_config,
    open_local_hub,
    open_session,
    options_from_args,
    unique_namespace,
    wait_for_services,
)
from common.bus import publisher as publisher_module
from common.messages import MessageError, Odometry, Time, encode
from common.topics import Topics
from tests.proc_sockets import LISTEN, LOOPBACK_HEX, inet_sockets

REPO_ROOT = Path(__file__).resolve().parents[2]
ODOM = Odometry(stamp=Time(sec=1, nsec=5), tick=10, x=1.0, y=2.0, theta=0.5, v=0.3, w=0.0)
WAIT_S = 5.0
"""Upper bound for events that normally take milliseconds."""


def _json(config: zenoh.Config, key: str) -> object:
    return json.loads(config.get_json(key))


# --- configuration (no network) --------------------------------------------------------


def test_default_config_is_a_loopback_mesh_without_multicast_and_with_a_short_lease() -> None:
    options = BusOptions()
    assert options.is_mesh and options.mesh_endpoint == DEFAULT_MESH_ENDPOINT
    joiner = make_config(options)
    meeting = make_config(options, meeting_point=True)
    for config in (joiner, meeting):
        assert _json(config, "mode") == "peer"
        assert _json(config, "scouting/gossip/enabled") is True
        assert _json(config, "scouting/multicast/enabled") is False
        assert _json(config, "transport/link/tx/lease") == LEASE_MS
        assert _json(config, "transport/link/tx/keep_alive") == 4
    # the meeting point listens on the meeting endpoint; everyone else connects to it
    assert _json(meeting, "listen/endpoints") == [DEFAULT_MESH_ENDPOINT]
    assert _json(meeting, "connect/endpoints") == []
    assert _json(joiner, "listen/endpoints") == [ANY_LOOPBACK_PORT]
    assert _json(joiner, "connect/endpoints") == [DEFAULT_MESH_ENDPOINT]
    assert _json(joiner, "connect/timeout_ms") == -1  # a late meeting point is still found
    assert _json(joiner, "connect/exit_on_failure") is False


def test_a_client_connects_to_its_hub_and_listens_on_nothing() -> None:
    config = make_config(BusOptions(connect=(DEFAULT_HUB_ENDPOINT,)))
    assert not BusOptions(connect=(DEFAULT_HUB_ENDPOINT,)).is_mesh
    assert _json(config, "mode") == "client"
    assert _json(config, "connect/endpoints") == [DEFAULT_HUB_ENDPOINT]
    assert _json(config, "listen/endpoints") == []
    assert _json(config, "scouting/multicast/enabled") is False
    assert _json(config, "transport/link/tx/lease") == LEASE_MS


def test_mesh_endpoint_comes_from_the_option_then_the_environment(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    parser = argparse.ArgumentParser()
    add_bus_arguments(parser)
    monkeypatch.delenv(MESH_ENV, raising=False)
    assert options_from_args(parser.parse_args([])).mesh_endpoint == DEFAULT_MESH_ENDPOINT
    monkeypatch.setenv(MESH_ENV, "tcp/127.0.0.1:7500")
    assert options_from_args(parser.parse_args([])).mesh_endpoint == "tcp/127.0.0.1:7500"
    mesh = options_from_args(parser.parse_args(["--mesh", "tcp/127.0.0.1:7501"]))
    assert mesh == BusOptions(mesh="tcp/127.0.0.1:7501")
    assert _json(make_config(mesh), "connect/endpoints") == ["tcp/127.0.0.1:7501"]
    # a process given its own topology ignores the environment variable
    client = options_from_args(parser.parse_args(["--connect", "tcp/127.0.0.1:7502"]))
    assert client.mesh is None and not client.is_mesh
    with pytest.raises(BusError, match="cannot be combined"):
        options_from_args(parser.parse_args(["--mesh", "tcp/127.0.0.1:1", "--mode", "peer"]))
    with pytest.raises(BusError, match="<protocol>/<address>"):
        BusOptions(mesh="127.0.0.1:7447")


def test_peer_config_listens_on_a_loopback_port_with_gossip() -> None:
    config = make_config(BusOptions(mode="peer", connect=("tcp/127.0.0.1:9000",)))
    assert _json(config, "listen/endpoints") == [ANY_LOOPBACK_PORT]
    assert _json(config, "connect/endpoints") == ["tcp/127.0.0.1:9000"]
    assert _json(config, "scouting/gossip/enabled") is True
    assert _json(config, "scouting/multicast/enabled") is False


def test_config_file_is_loaded_then_explicit_endpoints_replace_its_own(tmp_path: Path) -> None:
    path = tmp_path / "zenoh.json5"
    path.write_text(
        "{\n  mode: 'peer', // JSON5: comments, single quotes, trailing commas\n"
        "  connect: { endpoints: ['tcp/10.0.0.1:7447'] },\n"
        "  listen: { endpoints: ['tcp/127.0.0.1:7999'] },\n"
        "  scouting: { multicast: { enabled: false } },\n}\n"
    )
    config = make_config(BusOptions(config_file=str(path), connect=("tcp/127.0.0.1:7448",)))
    assert _json(config, "mode") == "peer"
    assert _json(config, "connect/endpoints") == ["tcp/127.0.0.1:7448"]
    assert _json(config, "listen/endpoints") == ["tcp/127.0.0.1:7999"]


def test_config_problems_are_one_line_bus_errors(tmp_path: Path) -> None:
    with pytest.raises(BusError, match=r"cannot read Zenoh config .*missing\.json5") as caught:
        make_config(BusOptions(config_file=str(tmp_path / "missing.json5")))
    assert "\n" not in str(caught.value) and ".rs:" not in str(caught.value)
    with pytest.raises(BusError, match="<protocol>/<address>"):
        BusOptions(connect=("localhost:7447",))
    with pytest.raises(BusError, match="client does not listen"):
        make_config(BusOptions(listen=("tcp/127.0.0.1:0",)))
    with pytest.raises(BusError, match="cannot be combined"):
        BusOptions(connect=(DEFAULT_HUB_ENDPOINT,), mesh="tcp/127.0.0.1:7500")


def test_bus_arguments_parse_into_options() -> None:
    parser = argparse.ArgumentParser()
    add_bus_arguments(parser)
    args = parser.parse_args(
        [
            "--connect", "tcp/127.0.0.1:1", "--connect", "tcp/127.0.0.1:2",
            "--mode", "peer", "--listen", "tcp/127.0.0.1:3",
            "--namespace", "ns/x", "--robot", "r2",
        ]
    )  # fmt: skip
    options = options_from_args(args)
    assert options == BusOptions(
        namespace="ns/x",
        robot="r2",
        connect=("tcp/127.0.0.1:1", "tcp/127.0.0.1:2"),
        listen=("tcp/127.0.0.1:3",),
        mode="peer",
    )
    assert options.topics == Topics("ns/x", "r2")
    assert options_from_args(parser.parse_args(["--mesh", DEFAULT_MESH_ENDPOINT])) == BusOptions(
        mesh=DEFAULT_MESH_ENDPOINT
    )


# --- real sessions ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def hub() -> Iterator[LocalHub]:
    with open_local_hub(namespace=unique_namespace()) as opened:
        yield opened


def test_two_sessions_exchange_a_typed_message_on_an_isolated_bus(hub: LocalHub) -> None:
    topics = hub.bus.topics
    received: queue.Queue[Odometry] = queue.Queue()
    counters = BusCounters()
    with (
        open_session(hub.bus.client_options()) as sender,
        open_session(hub.bus.client_options()) as listener,
        TypedSubscriber(listener, topics.odom, Odometry, received.put, counters=counters),
        declare_alive(listener, topics, "exchange-listener"),  # after the subscriber
    ):
        wait_for_services(sender, topics, ["exchange-listener"], WAIT_S)
        publisher = Publisher(sender, topics.odom, Odometry, counters=counters)
        publisher.publish(ODOM)
        publisher.publish(ODOM)
        assert received.get(timeout=WAIT_S) == ODOM
        assert received.get(timeout=WAIT_S) == ODOM
    assert publisher.published == 2
    assert counters.as_status_counters() == {f"published:{topics.odom}": 2}


def test_peers_meeting_at_the_hub_exchange_messages_directly(hub: LocalHub) -> None:
    topics = hub.bus.topics
    peer = BusOptions(hub.bus.namespace, connect=(hub.bus.endpoint,), mode="peer")
    received: queue.Queue[Odometry] = queue.Queue()
    with (
        open_session(peer) as sender,
        open_session(peer) as listener,
        TypedSubscriber(listener, topics.odom, Odometry, received.put),
        declare_alive(listener, topics, "peer-listener"),
    ):
        wait_for_services(sender, topics, ["peer-listener"], WAIT_S)
        Publisher(sender, topics.odom, Odometry).publish(ODOM)
        assert received.get(timeout=WAIT_S) == ODOM


def _mesh_exchange(
    sender: zenoh.Session, listener: zenoh.Session, topics: Topics, name: str
) -> bool:
    """Whether ``sender``'s odometry reaches ``listener`` (once its token is seen)."""
    received: queue.Queue[Odometry] = queue.Queue()
    with (
        TypedSubscriber(listener, topics.odom, Odometry, received.put),
        declare_alive(listener, topics, name),
    ):
        wait_for_services(sender, topics, [name], WAIT_S)
        Publisher(sender, topics.odom, Odometry).publish(ODOM)
        return received.get(timeout=WAIT_S) == ODOM


def test_mesh_peers_meet_at_the_first_one_and_stay_meshed_when_it_leaves() -> None:
    mesh = BusOptions(unique_namespace(), mesh=f"tcp/127.0.0.1:{free_tcp_port()}")
    topics = mesh.topics
    with open_session(mesh) as a, open_session(mesh) as b:  # a binds the endpoint, b joins
        with open_session(mesh) as leaver:
            assert _mesh_exchange(a, b, topics, "b1")
            assert _mesh_exchange(leaver, b, topics, "b2")
        with open_session(mesh) as c:  # a third one joins through the meeting point a
            assert _mesh_exchange(c, b, topics, "b3")
            assert _mesh_exchange(b, c, topics, "c1")
            a.close()  # the meeting point leaves: the peers it introduced keep talking
            assert _mesh_exchange(c, b, topics, "b4")
        # a newcomer binds the free endpoint; b, retrying it, finds the new meeting point
        with open_session(mesh) as newcomer:
            assert _mesh_exchange(newcomer, b, topics, "b5")
            assert _mesh_exchange(b, newcomer, topics, "newcomer")


def test_mesh_processes_racing_for_the_meeting_endpoint_all_join() -> None:
    mesh = BusOptions(unique_namespace(), mesh=f"tcp/127.0.0.1:{free_tcp_port()}")
    opened: list[AbstractContextManager[zenoh.Session]] = []
    sessions: list[zenoh.Session] = []
    errors: list[BaseException] = []
    start = threading.Barrier(4)
    lock = threading.Lock()

    def open_one() -> None:
        start.wait()
        manager = open_session(mesh)
        try:
            session = manager.__enter__()
        except BaseException as err:
            errors.append(err)
            return
        with lock:
            opened.append(manager)
            sessions.append(session)

    threads = [threading.Thread(target=open_one) for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(WAIT_S)
    try:
        assert not errors and len(sessions) == 4
        first, *others = sessions
        for i, other in enumerate(others):
            assert _mesh_exchange(first, other, mesh.topics, f"racer-{i}")
            assert _mesh_exchange(other, first, mesh.topics, f"racer-back-{i}")
    finally:
        for manager in opened:
            manager.__exit__(None, None, None)


def test_rejected_payloads_are_counted_logged_once_per_second_and_never_raise(
    hub: LocalHub, caplog: pytest.LogCaptureFixture
) -> None:
    topics = hub.bus.topics
    received: queue.Queue[Odometry] = queue.Queue()
    counters = BusCounters()
    with (
        caplog.at_level(logging.WARNING, logger="antnav.bus"),
        open_session(hub.bus.client_options()) as sender,
        open_session(hub.bus.client_options()) as listener,
        TypedSubscriber(
            listener, topics.cmd_vel, Odometry, received.put, counters=counters
        ) as subscriber,
        declare_alive(listener, topics, "reject-listener"),
    ):
        wait_for_services(sender, topics, ["reject-listener"], WAIT_S)
        for junk in (b"not json", b'{"tick": -1}', json.dumps({"x": float("nan")}).encode()):
            sender.put(topics.cmd_vel, junk)
        sender.put(topics.cmd_vel, encode(ODOM))  # same session and key: arrives after the junk
        assert received.get(timeout=WAIT_S) == ODOM
    assert (subscriber.rejected, subscriber.received, subscriber.failed) == (3, 1, 0)
    assert counters.rejected[topics.cmd_vel] == 3
    warnings = [r for r in caplog.records if "rejected a payload" in r.getMessage()]
    assert len(warnings) == 1
    assert topics.cmd_vel in warnings[0].getMessage()
    assert "\n" not in warnings[0].getMessage()


def test_a_raising_handler_is_counted_and_the_subscriber_keeps_working(hub: LocalHub) -> None:
    topics = hub.bus.topics
    received: queue.Queue[Odometry] = queue.Queue()

    def handler(msg: Odometry) -> None:
        if msg.tick == 0:
            raise RuntimeError("boom")
        received.put(msg)

    with (
        open_session(hub.bus.client_options()) as sender,
        open_session(hub.bus.client_options()) as listener,
        TypedSubscriber(listener, topics.odom, Odometry, handler) as subscriber,
        declare_alive(listener, topics, "raise-listener"),
    ):
        wait_for_services(sender, topics, ["raise-listener"], WAIT_S)
        publisher = Publisher(sender, topics.odom, Odometry)
        publisher.publish(Odometry(**{**_fields(ODOM), "tick": 0}))
        publisher.publish(ODOM)
        assert received.get(timeout=WAIT_S) == ODOM
    assert (subscriber.received, subscriber.failed) == (2, 1)


def _fields(msg: Odometry) -> dict[str, object]:
    return {name: getattr(msg, name) for name in msg.__struct_fields__}


def test_one_message_encoded_once_goes_out_on_two_keys_as_itself(
    hub: LocalHub, monkeypatch: pytest.MonkeyPatch
) -> None:
    topics = hub.bus.topics
    received: queue.Queue[tuple[str, Odometry]] = queue.Queue()
    keys = (topics.odom, f"{topics.odom}/again")
    with (
        open_session(hub.bus.client_options()) as sender,
        open_session(hub.bus.client_options()) as listener,
        TypedSubscriber(listener, keys[1], Odometry, lambda m: received.put(("again", m))),
        TypedSubscriber(listener, keys[0], Odometry, lambda m: received.put(("odom", m))),
        declare_alive(listener, topics, "twice-listener"),
    ):
        wait_for_services(sender, topics, ["twice-listener"], WAIT_S)
        first, second = (Publisher(sender, key, Odometry) for key in keys)
        payload = encode(ODOM)
        encoded: list[object] = []
        monkeypatch.setattr(publisher_module, "encode", lambda m: encoded.append(m) or b"")
        first.publish(ODOM, payload)
        second.publish(ODOM, payload)
        assert encoded == []  # the payload given is what goes out, not encoded again
        arrived = sorted(received.get(timeout=WAIT_S) for _ in keys)
        assert arrived == [("again", ODOM), ("odom", ODOM)]
        with pytest.raises(TypeError, match="carries Odometry"):
            first.publish(Time(sec=0, nsec=0), payload)  # type: ignore[arg-type]
    assert (first.published, second.published) == (1, 1)


def test_publisher_refuses_wrong_types_and_invalid_messages_without_counting(
    hub: LocalHub,
) -> None:
    with open_session(hub.bus.client_options()) as session:
        publisher = Publisher(session, hub.bus.topics.odom, Odometry)
        with pytest.raises(TypeError, match="carries Odometry"):
            publisher.publish(Time(sec=0, nsec=0))  # type: ignore[arg-type]
        with pytest.raises(MessageError, match="finite"):
            publisher.publish(Odometry(**{**_fields(ODOM), "x": float("nan")}))
        assert publisher.published == 0


def test_open_session_closes_the_session_even_on_error(hub: LocalHub) -> None:
    with pytest.raises(RuntimeError), open_session(hub.bus.client_options()) as session:
        raise RuntimeError("service crashed")
    assert session.is_closed()


def test_a_client_without_a_hub_fails_with_a_clear_error() -> None:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    options = BusOptions(connect=(endpoint,), connect_timeout_s=0.0)
    with (
        pytest.raises(BusError, match=f"cannot open a Zenoh session .*{re.escape(endpoint)}"),
        open_session(options),
    ):
        pass


def test_a_hub_on_a_busy_port_is_a_bus_error() -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        with pytest.raises(BusError, match="in use"), open_local_hub(port=busy.getsockname()[1]):
            pass


def test_a_hub_with_a_config_file_takes_its_settings_but_stays_a_router_on_its_port(
    tmp_path: Path,
) -> None:
    other_port = free_tcp_port()
    users = tmp_path / "users.txt"
    users.write_text("alice:secret\n")
    hub_file = tmp_path / "hub.json5"
    hub_file.write_text(
        f"{{ mode: 'peer', listen: {{ endpoints: ['tcp/127.0.0.1:{other_port}'] }},\n"
        f"  transport: {{ auth: {{ usrpwd: {{ dictionary_file: '{users}' }} }} }} }}"
    )
    alice_file = tmp_path / "alice.json5"
    alice_file.write_text(
        "{ mode: 'client', transport: { auth: { usrpwd: { user: 'alice', password: 'secret' } } } }"
    )
    namespace = unique_namespace()
    with open_local_hub(namespace, config_file=str(hub_file)) as hub:
        assert hub.bus.port != other_port
        alice = BusOptions(namespace, config_file=str(alice_file), connect=(hub.bus.endpoint,))
        with open_session(alice) as client:  # the file's user check applies ...
            assert [str(z) for z in client.info.routers_zid()] == [str(hub.session.info.zid())]
        anonymous = BusOptions(namespace, connect=(hub.bus.endpoint,), connect_timeout_s=0.2)
        with pytest.raises(BusError, match="Unable to connect"), open_session(anonymous):
            pass  # ... and turns away a client without credentials


# --- what listens where -------------------------------------------------------------------


@pytest.mark.skipif(not Path("/proc/self/net/tcp").exists(), reason="needs Linux /proc")
def test_default_sessions_listen_on_127_0_0_1_only_and_open_no_udp(hub: LocalHub) -> None:
    before = inet_sockets()
    with open_session(hub.bus.client_options()):
        client_new = inet_sockets() - before
    with open_session(BusOptions(hub.bus.namespace, connect=(hub.bus.endpoint,), mode="peer")):
        peer_new = inet_sockets() - before
    mesh = BusOptions(hub.bus.namespace, mesh=f"tcp/127.0.0.1:{free_tcp_port()}")
    with open_session(mesh):  # the meeting point
        meeting_new = inet_sockets() - before
        with open_session(mesh):  # a peer joining it
            mesh_new = inet_sockets() - before
    assert not [s for s in client_new if s[2] == LISTEN]
    listening = [s for s in peer_new if s[2] == LISTEN]
    assert len(listening) == 1 and listening[0][0] == "tcp"
    assert len([s for s in meeting_new if s[2] == LISTEN]) == 1
    assert len([s for s in mesh_new if s[2] == LISTEN]) == 2  # meeting point + joiner
    every = client_new | peer_new | meeting_new | mesh_new
    assert all(s[0] == "tcp" and s[1].startswith(LOOPBACK_HEX) for s in every)


# --- liveliness -----------------------------------------------------------------------------


class TokenWatch:
    """Liveliness PUT/DELETE events of one token, with the monotonic time of the DELETE."""

    def __init__(self, session: zenoh.Session, key: str) -> None:
        self.appeared = threading.Event()
        self.gone = threading.Event()
        self.gone_at = 0.0
        self._subscriber = session.liveliness().declare_subscriber(key, self._on, history=True)

    def _on(self, sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            self.appeared.set()
        else:
            self.gone_at = time.monotonic()
            self.gone.set()


def test_token_is_seen_and_its_disappearance_seen_when_the_session_closes(hub: LocalHub) -> None:
    topics = hub.bus.topics
    watch = TokenWatch(hub.session, topics.alive("closer"))
    with (
        open_session(hub.bus.client_options()) as session,
        declare_alive(session, topics, "closer"),
    ):
        assert watch.appeared.wait(WAIT_S)
        assert not watch.gone.is_set()
    assert watch.gone.wait(WAIT_S)


def test_wait_for_services_names_the_missing_ones_on_timeout(hub: LocalHub) -> None:
    topics = hub.bus.topics
    with (
        open_session(hub.bus.client_options()) as session,
        declare_alive(session, topics, "present"),
    ):
        began = time.monotonic()
        with pytest.raises(ServicesNotReadyError) as caught:
            wait_for_services(hub.session, topics, ["present", "absent-1", "absent-2"], 0.3)
        assert time.monotonic() - began < 2.0
    assert caught.value.missing == ["absent-1", "absent-2"]
    assert "present" in caught.value.alive
    assert "absent-1, absent-2" in str(caught.value)


def _start_service(hub: LocalHub, name: str) -> tuple[subprocess.Popen[bytes], TokenWatch]:
    watch = TokenWatch(hub.session, hub.bus.topics.alive(name))
    command = [sys.executable, "-m", "tests.common.alive_service", "--service", name]
    process = subprocess.Popen(
        [*command, *hub.bus.cli_args()],
        cwd=REPO_ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    if not watch.appeared.wait(15.0):
        process.kill()
        _, err = process.communicate()
        pytest.fail(f"service {name} never announced itself: {err.decode()[-2000:]}")
    return process, watch


def _stop(process: subprocess.Popen[bytes]) -> None:
    if process.poll() is None:
        process.kill()
    process.wait(timeout=WAIT_S)


def test_a_killed_service_loses_its_token_within_two_seconds(hub: LocalHub) -> None:
    process, watch = _start_service(hub, "killed")
    try:
        sent_at = time.monotonic()
        process.send_signal(signal.SIGKILL)
        assert watch.gone.wait(2.0)
        loss_s = watch.gone_at - sent_at
        print(f"liveliness loss after SIGKILL: {loss_s * 1000:.1f} ms")
        assert loss_s < 2.0
    finally:
        _stop(process)


def test_a_frozen_service_loses_its_token_after_about_one_lease(hub: LocalHub) -> None:
    process, watch = _start_service(hub, "frozen")
    try:
        sent_at = time.monotonic()
        process.send_signal(signal.SIGSTOP)
        assert watch.gone.wait(2.0 * LEASE_MS / 1000)
        loss_s = watch.gone_at - sent_at
        print(f"liveliness loss after SIGSTOP: {loss_s * 1000:.0f} ms")
        assert 0.5 * LEASE_MS / 1000 < loss_s < 2.0 * LEASE_MS / 1000
    finally:
        _stop(process)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=lambda s: s.name)
def test_sigterm_and_sigint_shut_a_service_down_cleanly(hub: LocalHub, sig: signal.Signals) -> None:
    process, watch = _start_service(hub, f"stopped-{sig.name.lower()}")
    try:
        process.send_signal(sig)
        assert process.wait(timeout=WAIT_S) == 0
        assert watch.gone.wait(WAIT_S)
    finally:
        _stop(process)
