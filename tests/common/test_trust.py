"""Who may send what: token holders, source info, and the tick window of commands."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager

import pytest
import zenoh

from common.bus import (
    FOREIGN,
    IMPLAUSIBLE,
    BusCounters,
    LocalHub,
    Publisher,
    TokenHolders,
    TypedSubscriber,
    UnusableMessageError,
    declare_alive,
    open_local_hub,
    open_session,
    sender_of,
    unique_namespace,
)
from common.messages import NavigationStatus, Time, VelocityCommand, decode, encode
from services.simulator.mailbox import Mailbox

WAIT_S = 10.0


@contextmanager
def hub_and_two_clients() -> Iterator[tuple[LocalHub, zenoh.Session, zenoh.Session]]:
    with ExitStack() as stack:
        hub = stack.enter_context(open_local_hub(namespace=unique_namespace("antnav-trust")))
        first = stack.enter_context(open_session(hub.bus.client_options()))
        second = stack.enter_context(open_session(hub.bus.client_options()))
        yield hub, first, second


def _command(tick: int) -> VelocityCommand:
    return VelocityCommand(stamp=Time.from_seconds(0.1 * tick), tick=tick, v_mps=0.5, w_rps=0.0)


def _status(tick: int) -> NavigationStatus:
    return NavigationStatus(
        stamp=Time.from_seconds(0.1 * tick), tick=tick, status="following", reason="",
        replans=0, distance_to_goal_m=1.0,
    )  # fmt: skip


def _wait(predicate: object, what: str) -> None:
    deadline = time.monotonic() + WAIT_S
    while not predicate():  # type: ignore[operator]
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.01)


def test_a_subscriber_with_senders_takes_only_the_token_holders_messages() -> None:
    with hub_and_two_clients() as (hub, planner, stranger):
        topics = hub.bus.topics
        counters = BusCounters()
        got: list[VelocityCommand] = []
        holders = TokenHolders(hub.session, topics, "local_planner")
        subscriber = TypedSubscriber(
            hub.session, topics.cmd_vel, VelocityCommand, got.append,
            counters=counters, senders=holders,
        )  # fmt: skip
        with declare_alive(planner, topics, "local_planner") as presence:
            assert holders.wait(WAIT_S) and presence.zid in holders.zids
            ours = Publisher(planner, topics.cmd_vel, VelocityCommand)
            theirs = Publisher(stranger, topics.cmd_vel, VelocityCommand)
            ours.publish(_command(1))
            theirs.publish(_command(2))  # source info, but not the holder's
            stranger.put(topics.cmd_vel, encode(_command(3)))  # no source info at all
            _wait(lambda: got and counters.refusals(FOREIGN) == 2, "one taken, two refused")
            assert [m.tick for m in got] == [1]
        _wait(lambda: not holders.zids, "the token gone")
        ours.publish(_command(4))  # the token's gone: its former holder is a stranger now
        _wait(lambda: counters.refusals(FOREIGN) == 3, "the third refusal")
        assert [m.tick for m in got] == [1]
        assert counters.as_status_counters()[f"foreign:{topics.cmd_vel}"] == 3
        subscriber.undeclare()
        holders.undeclare()


def test_every_publish_carries_its_publishers_id_and_a_sequence_number() -> None:
    with hub_and_two_clients() as (hub, publisher_session, _):
        topics = hub.bus.topics
        samples: list[zenoh.Sample] = []
        arrived = threading.Event()

        def on_sample(sample: zenoh.Sample) -> None:
            samples.append(sample)
            if len(samples) == 3:
                arrived.set()

        subscriber = hub.session.declare_subscriber(topics.cmd_vel, on_sample)
        time.sleep(0.2)
        publisher = Publisher(publisher_session, topics.cmd_vel, VelocityCommand)
        for tick in range(3):
            publisher.publish(_command(tick))
        assert arrived.wait(WAIT_S)
        assert {sender_of(s) for s in samples} == {str(publisher_session.info.zid())}
        assert [s.source_info.source_sn for s in samples if s.source_info] == [0, 1, 2]
        assert all(s.congestion_control == zenoh.CongestionControl.DROP for s in samples)
        assert all(s.priority == zenoh.Priority.REAL_TIME for s in samples)
        subscriber.undeclare()


def test_the_simulator_refuses_an_answer_to_a_tick_it_has_not_published() -> None:
    mailbox = Mailbox()
    mailbox.current_tick = 40
    mailbox.on_command(_command(40))
    with pytest.raises(UnusableMessageError) as refused:
        mailbox.on_command(_command(10**12))
    assert refused.value.reason == IMPLAUSIBLE
    status = NavigationStatus(
        stamp=Time.from_seconds(0.0), tick=41, status="reached", reason="", replans=0,
        distance_to_goal_m=0.0,
    )  # fmt: skip
    with pytest.raises(UnusableMessageError):
        mailbox.on_status(status)
    assert mailbox.latest_command is not None and mailbox.latest_command.tick == 40
    assert mailbox.final_status is None


def test_a_message_that_overtook_its_senders_token_is_delivered_when_the_token_comes() -> None:
    """Under load a token and the first message after it can arrive in either order: the
    message waits up to ``SENDER_GRACE_S`` for the token instead of being refused."""
    with hub_and_two_clients() as (hub, planner, _):
        topics = hub.bus.topics
        counters = BusCounters()
        got: list[VelocityCommand] = []
        holders = TokenHolders(hub.session, topics, "local_planner")
        subscriber = TypedSubscriber(
            hub.session, topics.cmd_vel, VelocityCommand, got.append,
            counters=counters, senders=holders,
        )  # fmt: skip
        Publisher(planner, topics.cmd_vel, VelocityCommand).publish(_command(7))
        time.sleep(0.2)  # arrived, sender unknown: waiting
        assert not got and counters.refusals(FOREIGN) == 0
        with declare_alive(planner, topics, "local_planner"):
            _wait(lambda: got, "the parked command")
        assert [m.tick for m in got] == [7] and counters.refusals(FOREIGN) == 0
        subscriber.undeclare()
        holders.undeclare()


def test_an_observers_holders_take_a_last_message_that_came_after_the_token_went() -> None:
    """A service's last status can arrive after its token's removal (control traffic
    overtakes it): with ``departed_grace_s`` it is still the holder's, without it a
    stranger's, and after the grace it is a stranger's too."""
    with hub_and_two_clients() as (hub, simulator, _):
        topics = hub.bus.topics
        graced_got: list[NavigationStatus] = []
        plain_counters = BusCounters()
        graced = TokenHolders(hub.session, topics, "simulator", departed_grace_s=0.5)
        plain = TokenHolders(hub.session, topics, "simulator")
        subscribers = [
            TypedSubscriber(hub.session, topics.nav_status, NavigationStatus,
                            graced_got.append, senders=graced),
            TypedSubscriber(hub.session, topics.nav_status, NavigationStatus, lambda _: None,
                            counters=plain_counters, senders=plain),
        ]  # fmt: skip
        publisher = Publisher(simulator, topics.nav_status, NavigationStatus)
        with declare_alive(simulator, topics, "simulator"):
            _wait(lambda: graced.zids and plain.zids, "the token")
        _wait(lambda: not graced.zids and not plain.zids, "the token to go")
        publisher.publish(_status(1))
        _wait(lambda: graced_got, "the late status through the grace")
        _wait(lambda: plain_counters.refusals(FOREIGN) == 1, "the plain holders' refusal")
        time.sleep(0.6)  # the grace is over
        publisher.publish(_status(2))
        time.sleep(0.3)
        assert [m.tick for m in graced_got] == [1]
        for subscriber in subscribers:
            subscriber.undeclare()
        graced.undeclare()
        plain.undeclare()


def test_a_polled_subscriber_keeps_the_newest_until_polled_and_checks_them_as_ever() -> None:
    """``polled=N``: nothing is handed over until :meth:`TypedSubscriber.poll`, on the
    caller's thread; a full ring keeps its newest; the sender check still refuses."""
    with hub_and_two_clients() as (hub, planner, stranger):
        topics = hub.bus.topics
        counters = BusCounters()
        got: list[tuple[int, str]] = []
        holders = TokenHolders(hub.session, topics, "local_planner")
        subscriber = TypedSubscriber(
            hub.session, topics.cmd_vel, VelocityCommand,
            lambda m: got.append((m.tick, threading.current_thread().name)),
            counters=counters, senders=holders, polled=3,
        )  # fmt: skip
        with declare_alive(planner, topics, "local_planner"):
            assert holders.wait(WAIT_S)
            seen: list[int] = []  # the same session's callback sees what reaches the ring
            watcher = hub.session.declare_subscriber(
                topics.cmd_vel,
                lambda s: seen.append(decode(s.payload.to_bytes(), VelocityCommand).tick),
            )
            ours = Publisher(planner, topics.cmd_vel, VelocityCommand)
            theirs = Publisher(stranger, topics.cmd_vel, VelocityCommand)
            for tick in range(1, 6):
                ours.publish(_command(tick))
            _wait(lambda: 5 in seen, "our five")
            theirs.publish(_command(9))
            _wait(lambda: 9 in seen, "the stranger's")
            assert got == []  # nothing before a poll
            assert subscriber.poll() == 3  # the newest three: 4, 5 and the stranger's 9
            assert [tick for tick, _ in got] == [4, 5]
            _wait(lambda: counters.refusals(FOREIGN) == 1, "the stranger's refused (its grace)")
            watcher.undeclare()
            assert {thread for _, thread in got} == {threading.current_thread().name}
            assert subscriber.poll() == 0
        subscriber.undeclare()
        holders.undeclare()


def test_a_flood_cannot_keep_a_poll_from_returning() -> None:
    """A stranger putting as fast as it can: each poll takes at most the ring's size and
    returns, so the control step that polls goes on."""
    with hub_and_two_clients() as (hub, _planner, stranger):
        topics = hub.bus.topics
        holders = TokenHolders(hub.session, topics, "local_planner")
        subscriber = TypedSubscriber(
            hub.session, topics.cmd_vel, VelocityCommand, lambda _m: None,
            senders=holders, polled=3,
        )  # fmt: skip
        stop = threading.Event()
        payload = encode(_command(1))

        def flood() -> None:
            while not stop.is_set():
                stranger.put(topics.cmd_vel, payload)

        flooder = threading.Thread(target=flood, daemon=True)
        flooder.start()
        try:
            taken = []
            deadline = time.monotonic() + WAIT_S
            while sum(taken) == 0:
                assert time.monotonic() < deadline, "the flood never reached the ring"
                taken.append(subscriber.poll())
                time.sleep(0.01)
            taken += [subscriber.poll() for _ in range(20)]
            assert max(taken) <= 3
        finally:
            stop.set()
            flooder.join(WAIT_S)
        subscriber.undeclare()
        holders.undeclare()
