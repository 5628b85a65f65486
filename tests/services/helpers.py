"""Shared pieces of the service tests: run a service as a real process, collect messages."""

from __future__ import annotations

import signal
import subprocess
import sys
import tempfile
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from pathlib import Path
from typing import Generic, TypeVar

import msgspec
import zenoh

from common.bus import LocalHub, TypedSubscriber
from common.topics import Topics

REPO = Path(__file__).resolve().parents[2]
STOP_TIMEOUT_S = 5.0

M = TypeVar("M", bound=msgspec.Struct)


@dataclass
class ServiceProcess:
    """A running service and the file its stderr goes to."""

    process: subprocess.Popen[bytes]
    stderr_path: Path
    final_stderr: str | None = None
    """What it wrote to stderr, once it has exited."""
    killed: bool = False
    """The test killed it (:meth:`kill`): its exit status is not checked."""

    def kill(self) -> None:
        """SIGKILL, as a crash would."""
        self.killed = True
        self.process.send_signal(signal.SIGKILL)

    def stderr(self) -> str:
        if self.final_stderr is not None:
            return self.final_stderr
        return self.stderr_path.read_text(encoding="utf-8", errors="replace")

    def alive(self) -> bool:
        return self.process.poll() is None


@contextmanager
def run_service(module: str, args: Sequence[str], hub: LocalHub) -> Iterator[ServiceProcess]:
    """``python -m <module> <args> <bus args>``; on exit SIGTERM and check it exits 0."""
    with tempfile.NamedTemporaryFile(
        prefix=f"{module}-", suffix=".stderr", delete=False
    ) as stderr_file:
        stderr_path = Path(stderr_file.name)
    with open(stderr_path, "wb") as stderr:
        process = subprocess.Popen(
            [sys.executable, "-m", module, *hub.bus.cli_args(), *args],  # args win (--robot)
            cwd=REPO,
            stdout=subprocess.DEVNULL,
            stderr=stderr,
        )
    service = ServiceProcess(process, stderr_path)
    failed = True
    try:
        yield service
        failed = False
    finally:
        if not failed and "--until-done" in args:
            # it ends by itself once every outcome is out: a SIGTERM while it exits
            # can meet the default handler again (exit -15)
            with suppress(subprocess.TimeoutExpired):
                process.wait(timeout=STOP_TIMEOUT_S)
        if process.poll() is None:
            process.send_signal(signal.SIGTERM)
        try:
            code = process.wait(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
            code = None
        text = service.final_stderr = service.stderr()
        stderr_path.unlink(missing_ok=True)
        if not failed and not service.killed:
            assert code == 0, f"{module} exited with {code}:\n{text}"


@dataclass
class Collector(Generic[M]):
    """Every message of one type received on one key, with a condition to wait on."""

    messages: list[M] = field(default_factory=list)
    changed: threading.Condition = field(default_factory=threading.Condition)

    def add(self, msg: M) -> None:
        with self.changed:
            self.messages.append(msg)
            self.changed.notify_all()

    def wait_for(self, predicate: Callable[[list[M]], bool], timeout_s: float) -> list[M]:
        """The messages once ``predicate`` holds for them; AssertionError after the timeout."""
        with self.changed:
            ok = self.changed.wait_for(lambda: predicate(self.messages), timeout=timeout_s)
            seen = list(self.messages)
        assert ok, f"timed out after {timeout_s} s; received {seen!r}"[:2000]
        return seen

    def latest(self) -> M | None:
        with self.changed:
            return self.messages[-1] if self.messages else None


@contextmanager
def collect(session: zenoh.Session, key: str, cls: type[M]) -> Iterator[Collector[M]]:
    """A :class:`Collector` subscribed to ``key`` for the duration of the block."""
    collector: Collector[M] = Collector()
    subscriber = TypedSubscriber(session, key, cls, collector.add)
    try:
        yield collector
    finally:
        subscriber.undeclare()


def is_alive(session: zenoh.Session, topics: Topics, service: str) -> bool:
    """Whether the service's liveliness token exists right now."""
    replies = session.liveliness().get(topics.alive(service), timeout=2.0)
    return any(reply.ok is not None for reply in replies)
