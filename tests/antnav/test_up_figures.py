"""What `antnav up` measures of a fleet's cost: process CPU from /proc, a window of it."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest

from antnav.up_figures import CpuWindow, process_cpu_s

pytestmark = pytest.mark.skipif(not os.path.exists("/proc/self/stat"), reason="no /proc")


def test_process_cpu_is_this_process_user_plus_system_time() -> None:
    began = time.process_time()
    while time.process_time() - began < 0.2:
        pass
    own = process_cpu_s(os.getpid())
    times = os.times()
    assert own is not None
    assert own == pytest.approx(times.user + times.system, abs=0.05)


def test_a_process_that_is_gone_has_no_cpu() -> None:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    assert process_cpu_s(child.pid) is None


def test_the_window_is_the_share_of_one_core_between_start_and_stop() -> None:
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    idle = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        pids = {"busy": busy.pid, "idle": idle.pid, "never": None}
        window = CpuWindow()
        time.sleep(0.5)  # both started up
        window.start(pids)
        time.sleep(1.0)
        window.stop(pids)
    finally:
        busy.kill()
        idle.kill()
        busy.wait()
        idle.wait()
    assert set(window.percent) == {"busy", "idle"}
    assert window.percent["idle"] < 5.0
    assert 20.0 < window.percent["busy"] <= 101.0  # a busy loop, on a shared machine


def test_a_second_stop_adds_only_what_the_first_could_not_read() -> None:
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        window = CpuWindow()
        window.start({"busy": busy.pid})
        time.sleep(0.3)
        window.stop({"busy": None})  # not readable yet: left for the next stop
        assert window.percent == {}
        window.stop({"busy": busy.pid})
        first = window.percent["busy"]
        time.sleep(0.3)
        window.stop({"busy": busy.pid})
        assert window.percent["busy"] == first
    finally:
        busy.kill()
        busy.wait()
