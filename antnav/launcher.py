"""Start, watch, restart and stop the service processes of one antnav deployment.

Used by ``antnav up`` and by the integration tests.  Each service is a real
process (``python -m services.<name>``) that joins the bus through the
launcher's in-process hub; the launcher waits on liveliness tokens (no
sleeps), and its children are tied to it: on Linux each gets SIGTERM when the
launcher dies (``PR_SET_PDEATHSIG``), so no orphan survives a crash either.

A crashed service started again (:meth:`Deployment.restart`,
:meth:`Deployment.restart_crashed`) gets the same arguments plus its
:data:`RESTART_ARGS`: a restarted recorder keeps the crashed one's file (it
records to ``FILE.<n>.mcap`` instead).  Every other service recovers from the
bus (see docs/reliability-faults.md): the local planner plans again from the
robot's pose, a restarted simulator starts the scenario again.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

SERVICE_ORDER: tuple[str, ...] = (
    "recorder",
    "map_server",
    "global_planner",
    "local_planner",
    "simulator",
)
"""Start order (any order works: every service waits for what it needs)."""
OPTIONAL_SERVICES: tuple[str, ...] = ("ros2_bridge", "viz")
"""Started only when asked for (``antnav up --ros2``, ``--foxglove``)."""
_START_ORDER = SERVICE_ORDER + OPTIONAL_SERVICES

STOP_TIMEOUT_S = 5.0
"""SIGTERM, then SIGKILL after this long."""
STOP_TIMEOUTS_S: dict[str, float] = {"recorder": 60.0}
"""Longer for the recorder: on SIGTERM it writes out what it has queued and finishes the
file (fractions of a second when idle; a busy machine may need many seconds, and a
SIGKILL then would cost the file's summary)."""

RESTART_ARGS: dict[str, tuple[str, ...]] = {"recorder": ("--no-overwrite",)}
"""Arguments a service gets on a restart, after its own (and the bus's)."""


PROCESS_MODULES: dict[str, str] = {"local_planners": "local_planner"}
"""Processes named otherwise than their package: ``local_planners.N`` hosts several robots'
local planners (``--robots``)."""


def _module(service: str) -> str:
    """The package a service runs: ``local_planner.r1`` (a fleet robot's) and
    ``local_planners.1`` (several robots') run ``services.local_planner``."""
    prefix = service.split(".", 1)[0]
    module = PROCESS_MODULES.get(prefix, prefix)
    if module not in _START_ORDER:
        raise ValueError(f"unknown service {service!r}")
    return module


def _die_with_parent() -> None:
    """In the child, before exec: ask the kernel for SIGTERM when the launcher dies."""
    with contextlib.suppress(Exception):
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        pr_set_pdeathsig = 1
        libc.prctl(pr_set_pdeathsig, signal.SIGTERM)


@dataclass
class ServiceProcess:
    """One running (or crashed) service and how to start it again."""

    name: str
    argv: list[str]
    log_path: Path
    process: subprocess.Popen[bytes] | None = None
    restarts: int = 0
    restart_args: tuple[str, ...] = ()
    """Added to ``argv`` once the service has been restarted (``restarts`` > 0)."""

    def start(self) -> None:
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        log = self.log_path.open("ab")
        argv = [*self.argv, *self.restart_args] if self.restarts else self.argv
        try:
            self.process = subprocess.Popen(
                argv,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None,
            )
        finally:
            log.close()

    @property
    def pid(self) -> int | None:
        return None if self.process is None else self.process.pid

    def running(self) -> bool:
        return self.process is not None and self.process.poll() is None

    def exit_code(self) -> int | None:
        return None if self.process is None else self.process.poll()

    def log_tail(self, lines: int = 5) -> str:
        try:
            text = self.log_path.read_text(errors="replace").strip().splitlines()
        except OSError:
            return ""
        return " | ".join(text[-lines:])

    def stop(self, timeout_s: float = STOP_TIMEOUT_S) -> int | None:
        """SIGTERM, wait, SIGKILL if needed; returns the exit code."""
        if self.process is None:
            return None
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=timeout_s)
        return self.process.returncode


@dataclass
class Deployment:
    """The set of service processes of one run."""

    services: dict[str, ServiceProcess] = field(default_factory=dict)

    @classmethod
    def build(
        cls,
        bus_args: Sequence[str],
        service_args: Mapping[str, Sequence[str]],
        log_dir: Path,
        python: str = sys.executable,
    ) -> Deployment:
        # Services in SERVICE_ORDER; a fleet's local planners (local_planner.r1, ...) run
        # services.local_planner.  A service's own arguments come after the bus's, so its
        # --robot (a fleet robot's) wins.
        ordered = sorted(service_args, key=lambda name: _START_ORDER.index(_module(name)))
        services = {
            name: ServiceProcess(
                name,
                [python, "-m", f"services.{_module(name)}", *bus_args, *service_args[name]],
                log_dir / f"{name}.log",
                restart_args=RESTART_ARGS.get(_module(name), ()),
            )
            for name in ordered
        }
        return cls(services)

    def start_all(self) -> None:
        for service in self.services.values():
            if service.process is None:  # not started yet (see start_first)
                service.start()

    def start_first(self, name: str) -> bool:
        """Start ``name`` alone (if deployed), before :meth:`start_all` starts the rest."""
        service = self.services.get(name)
        if service is not None:
            service.start()
        return service is not None

    def crashed(self) -> list[ServiceProcess]:
        """Services that exited although nobody asked them to."""
        return [s for s in self.services.values() if s.process and s.exit_code() is not None]

    def restart(self, name: str) -> ServiceProcess:
        """Start ``name`` again (after it exited), with its restart arguments."""
        service = self.services[name]
        if service.running():
            raise RuntimeError(f"{name} is still running")
        service.restarts += 1
        service.start()
        return service

    def restart_crashed(self, on_restart: Callable[[ServiceProcess], None] | None = None) -> int:
        """Start again every crashed service except one that finished cleanly (exit 0)."""
        count = 0
        for service in self.crashed():
            if service.exit_code() == 0:
                continue
            if on_restart:
                on_restart(service)
            self.restart(service.name)
            count += 1
        return count

    def stop_all(self, order: Sequence[str] | None = None) -> dict[str, int | None]:
        """Stop in reverse start order (the recorder last, so it records everything)."""
        names = list(order or reversed(list(self.services)))  # built in start order
        if "recorder" in names:
            names.remove("recorder")
            names.append("recorder")
        return {
            name: self.services[name].stop(STOP_TIMEOUTS_S.get(name, STOP_TIMEOUT_S))
            for name in names
        }

    def wait_exit(self, name: str, timeout_s: float) -> int | None:
        service = self.services[name]
        if service.process is None:
            return None
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            code = service.process.poll()
            if code is not None:
                return code
            time.sleep(0.05)
        return None

    def pids(self) -> dict[str, int | None]:
        return {name: s.pid for name, s in self.services.items()}


def default_log_dir(root: Path | None = None) -> Path:
    base = root or Path("out") / "up"
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return base / f"{stamp}-{os.getpid()}"
