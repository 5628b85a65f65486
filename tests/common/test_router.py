"""`python -m common.router`: a standalone router that relays between its clients."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from common.bus import BusOptions, free_tcp_port, make_config, open_session
from common.router import build_parser, router_options

REPO = Path(__file__).resolve().parents[2]
WAIT_S = 10.0


def test_the_router_listens_on_loopback_by_default_and_multicast_scouting_is_off() -> None:
    options = router_options(build_parser().parse_args([]))
    config = make_config(options)
    assert options.mode == "router"
    assert '"tcp/127.0.0.1:7447"' in config.get_json("listen/endpoints")
    assert config.get_json("scouting/multicast/enabled") == "false"


def test_a_bad_endpoint_is_a_usage_error() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "common.router", "--listen", "nowhere"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=WAIT_S,
    )
    assert done.returncode == 2
    assert done.stderr.startswith("router: error: endpoint 'nowhere'")


def test_two_clients_exchange_messages_through_the_router_process(tmp_path: Path) -> None:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    log_path = tmp_path / "router.log"
    with open(log_path, "wb") as log:
        router = subprocess.Popen(
            [sys.executable, "-m", "common.router", "--listen", endpoint],
            cwd=REPO,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
    try:
        # Clients that came and went before the router logs "routing as" (its link
        # listener is declared then) would not be in its log: wait for the line.
        deadline = time.monotonic() + WAIT_S
        while "routing as" not in log_path.read_text():
            assert router.poll() is None and time.monotonic() < deadline, log_path.read_text()
            time.sleep(0.05)
        client = BusOptions("antnav-router-test", connect=(endpoint,), connect_timeout_s=WAIT_S)
        with open_session(client) as sender, open_session(client) as receiver:
            got: list[bytes] = []
            subscriber = receiver.declare_subscriber(
                "antnav-router-test/**", lambda sample: got.append(sample.payload.to_bytes())
            )
            deadline = time.monotonic() + WAIT_S
            while not got and time.monotonic() < deadline:
                sender.put("antnav-router-test/hello", b"hello")
                time.sleep(0.05)
            subscriber.undeclare()
        assert got and got[0] == b"hello", log_path.read_text()
    finally:
        router.send_signal(signal.SIGTERM)
        code = router.wait(timeout=WAIT_S)
    text = log_path.read_text()
    assert code == 0, text
    assert text.count("client ") >= 4, text  # two joined, two left
    assert "joined from tcp/127.0.0.1:" in text


@pytest.mark.parametrize("argv", [["--mode", "peer"], ["--namespace", "x"]])
def test_the_router_takes_no_service_options(argv: list[str]) -> None:
    with pytest.raises(SystemExit):
        build_parser().parse_args(argv)
