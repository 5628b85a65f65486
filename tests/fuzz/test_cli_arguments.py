"""Bad arguments and bad files at every `antnav` command: exit 2 and one line, never a traceback.

Exit statuses (``antnav.errors``): 0 done, 2 bad input (file, field or value named
on one ``antnav: error: ...`` line), 3 no result (``plan``: no path;
``navigate``: goal not reached).  Two layers:

- in process, hypothesis draws argument lists for ``plan``, ``navigate``,
  ``inspect``, ``replay`` and ``experiment`` from a vocabulary of bad values
  and bad files (missing, a folder, a FIFO, corrupt, non-UTF-8, 10 000 ×
  10 000) and runs :func:`antnav.cli.main` on them;
- a handful of the same as real subprocesses, checking what a user sees.

No drawn command can start a long run or open a bus session: ``navigate`` and
``experiment`` always get at least one bad argument, ``replay`` only bad files.
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from antnav.cli import main
from common.arguments import MAX_SEED
from common.data import paper_map_path
from sim import scenario as scenario_module

REPO = Path(__file__).resolve().parents[2]
MAP = str(paper_map_path("20x20"))
RECORDING = REPO / "recordings" / "sample-small.mcap"
FUZZ = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
FAST_S = 120.0
"""A hang guard, not a speed limit: a bad-input command fails within this (start-up
included, on a busy machine)."""
PARALLEL = 4
"""Subprocesses run at once."""


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """Bad files of every kind, and a few good ones, by name."""
    root = tmp_path_factory.mktemp("cli-files")

    def write(name: str, data: bytes) -> str:
        (root / name).write_bytes(data)
        return str(root / name)

    made = {
        "missing": str(root / "missing.txt"),
        "folder": str(root),
        "empty": write("empty.txt", b""),
        "binary": write("binary.map", bytes(range(256))),
        "ragged": write("ragged.txt", b"....\n...\n"),
        "bad-movingai": write("bad.map", b"type octile\nheight 2\nwidth x\nmap\n..\n..\n"),
        "bad-yaml": write("bad.yaml", b"image: [\n"),
        "walled": write("walled.txt", b"..#..\n..#..\n..#..\n"),
        "non-utf8-toml": write("bad.toml", b'\xffname = "x"\n'),
        "bad-toml": write("broken.toml", b"name = = 1\n"),
        "nan-toml": write(
            "nan.toml", (scenario_module.SCENARIO_DIR / "u-trap.toml").read_bytes() + b"x = nan\n"
        ),
        "bad-mcap": write("bad.mcap", b"\x89MCAP0\r\n" + bytes(100)),
        "text-mcap": write("text.mcap", b"not a recording\n"),
        "bad-scen": write("bad.scen", b"version 1\n0\tmap\t1\t1\n"),
    }
    huge = root / "huge.txt"  # 10 000 × 10 000 cells, as a sparse file
    with open(huge, "wb") as out:
        out.write(b"." * 10_000 + b"\n")
        out.truncate(10_001 * 10_000)
    made["huge"] = str(huge)
    os.mkfifo(root / "fifo")
    made["fifo"] = str(root / "fifo")
    return made


def run_main(argv: list[str]) -> tuple[int, str, str]:
    """``antnav argv`` in process: exit status, stdout, stderr."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(argv)
    return status, out.getvalue(), err.getvalue()


def check_result(status: int, stdout: str, stderr: str) -> None:
    assert status in (0, 2, 3), (status, stderr)
    assert "Traceback" not in stdout + stderr
    lines = stderr.splitlines()
    if status == 2:
        assert lines, "exit 2 with nothing on stderr"
    for line in lines:
        assert line.startswith("antnav: error: ") and len(line) > len("antnav: error: "), line


# --- drawn argument lists ---------------------------------------------------------------------

BAD_FILES = ("missing", "folder", "empty", "binary", "fifo", "huge")
CELLS = st.sampled_from(
    ["0,0", "19,19", "-1,0", "99,99", "0,11", "a,b", "1,2,3", "nan,0", "1e3,0", "", "0,,0",
     "99999999999999999999,0", " 3 , 4 "]
)  # fmt: skip
COUNTS = st.sampled_from(["0", "-1", "abc", "2", "1e9", "100000", "99999999999999", "3.5"])


def _option(draw: st.DrawFn, name: str, values: st.SearchStrategy[str]) -> list[str]:
    return [name, draw(values)] if draw(st.booleans()) else []


@st.composite
def plan_args(draw: st.DrawFn, files: dict[str, str]) -> list[str]:
    map_file = draw(
        st.sampled_from(
            [MAP, MAP, files["walled"], *(files[k] for k in (*BAD_FILES, "ragged", "bad-yaml"))]
        )
    )
    args = ["plan", "--map", map_file]
    args += _option(draw, "--start", CELLS) + _option(draw, "--goal", CELLS)
    args += _option(draw, "--algorithm", st.sampled_from(["astar", "aco", "bogus"]))
    args += _option(draw, "--iterations", COUNTS) + _option(draw, "--ants", COUNTS)
    args += _option(draw, "--seed", st.sampled_from(["x", "-1", "3", "1e3"]))
    args += _option(draw, "--queries", st.sampled_from([files["bad-scen"], files["folder"]]))
    args += _option(draw, "--plot", st.sampled_from(["/no/such/folder/p.png", "p.unknown"]))
    if draw(st.booleans()):
        args.append("--json")
    return args


@st.composite
def navigate_args(draw: st.DrawFn, files: dict[str, str]) -> list[str]:
    bad_scenarios = ["nope", *(files[k] for k in ("non-utf8-toml", "bad-toml", "nan-toml"))]
    bad_scenarios += [files[k] for k in ("missing", "folder", "fifo", "empty")]
    scenario = draw(st.sampled_from([*bad_scenarios, "u-trap"]))
    args = ["navigate", "--scenario", scenario]
    bad_options = [
        ["--planner", "bogus"],
        ["--seed", draw(st.sampled_from(["-1", "x", str(MAX_SEED + 1), "1e3"]))],
        ["--plot", draw(st.sampled_from(["p.txt", "/no/such/folder/p.png"]))],
        ["--animate", "a.png"],
    ]
    chosen = draw(st.lists(st.sampled_from(bad_options), max_size=2))
    if scenario == "u-trap" and not chosen:
        chosen = [bad_options[0]]  # never a whole run
    for option in chosen:
        args += option
    if draw(st.booleans()):
        args.append("--json")
    return args


@st.composite
def recording_args(draw: st.DrawFn, files: dict[str, str]) -> list[str]:
    command = draw(st.sampled_from(["inspect", "replay"]))
    names = ("bad-mcap", "text-mcap", "missing", "folder", "fifo", "empty", "binary")
    args = [command, draw(st.sampled_from([files[k] for k in names]))]
    if command == "replay":
        args += _option(draw, "--speed", st.sampled_from(["0", "-1", "nan", "inf", "x", "2"]))
        args += _option(draw, "--topics", st.sampled_from(["a/b", "*"]))
    elif draw(st.booleans()):
        args.append("--json")
    return args


@st.composite
def experiment_args(draw: st.DrawFn, files: dict[str, str]) -> list[str]:
    args = ["experiment", "global", "--seeds", draw(st.sampled_from(["0", "-1", "x", "1.5"]))]
    args += _option(draw, "--maps", st.sampled_from(["20x20", "40x40"]))
    args += _option(draw, "--out", st.sampled_from([files["empty"], "/proc/no/such"]))
    return draw(st.sampled_from([args, ["experiment"], ["experiment", "bogus"]]))


@st.composite
def any_args(draw: st.DrawFn, files: dict[str, str]) -> list[str]:
    args = draw(
        st.one_of(
            plan_args(files), navigate_args(files), recording_args(files), experiment_args(files)
        )
    )
    if draw(st.integers(0, 9)) == 0:  # an unknown option or a stray value somewhere
        args.insert(draw(st.integers(1, len(args))), draw(st.sampled_from(["--bogus", "x"])))
    return args


@FUZZ
@given(data=st.data())
def test_drawn_bad_arguments_exit_2_or_3_with_one_error_line_each(
    files: dict[str, str], data: st.DataObject
) -> None:
    argv = data.draw(any_args(files), label="argv")
    began = time.perf_counter()
    status, stdout, stderr = run_main(argv)
    assert time.perf_counter() - began < FAST_S, argv
    check_result(status, stdout, stderr)
    if argv[0] in ("navigate", "experiment") or argv[0] in ("inspect", "replay"):
        assert status == 2, (argv, stderr)


def test_the_cli_seed_limit_is_the_scenario_seed_limit() -> None:
    assert MAX_SEED == scenario_module.MAX_SEED


# --- as a user sees it ------------------------------------------------------------------------


def _cases(files: dict[str, str]) -> list[tuple[list[str], int, str]]:
    """``(argv, exit status, text the error line must contain)``."""
    return [
        (["plan", "--map", files["folder"], "--start", "0,0", "--goal", "1,1"], 2,
         "Is a directory"),
        (["plan", "--map", files["huge"], "--start", "0,0", "--goal", "1,1"], 2,
         "maps hold at most 4000000 cells"),
        (["plan", "--map", files["ragged"], "--start", "0,0", "--goal", "1,1"], 2,
         f"{files['ragged']}:2: row has 3 cells"),
        (["plan", "--map", MAP, "--start", "0,0", "--goal", "99,99"], 2, "off the map"),
        (["plan", "--map", MAP, "--start", "nan,0", "--goal", "1,1"], 2, "ROW,COL"),
        (["plan", "--map", MAP, "--start", "0,0", "--goal", "19,19", "--iterations", "100000",
          "--ants", "100000"], 2, "exceeds the limit"),
        (["plan", "--map", files["walled"], "--start", "0,0", "--goal", "0,4", "--algorithm",
          "astar"], 3, "no path"),
        (["navigate", "--scenario", files["non-utf8-toml"]], 2, "not a UTF-8 text file"),
        (["navigate", "--scenario", files["nan-toml"]], 2, "x = nan: must be a finite number"),
        (["navigate", "--scenario", "nope"], 2, "no such scenario file or shipped scenario"),
        (["navigate", "--scenario", "u-trap", "--seed", str(MAX_SEED + 1)], 2, "--seed"),
        (["inspect", files["fifo"]], 2, "not a regular file"),
        (["replay", files["bad-mcap"], "--fast"], 2, files["bad-mcap"]),
        (["experiment", "global", "--seeds", "0"], 2, "--seeds must be at least 1"),
    ]  # fmt: skip


def test_each_bad_input_is_one_line_on_stderr_and_exit_2_or_3_as_a_process(
    files: dict[str, str],
) -> None:
    cases = _cases(files)
    for batch in range(0, len(cases), PARALLEL):  # a few at once: each mostly imports
        chunk = cases[batch : batch + PARALLEL]
        processes = [
            subprocess.Popen(
                [sys.executable, "-m", "antnav.cli", *argv],
                cwd=REPO,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
            for argv, _, _ in chunk
        ]
        for process, (argv, status, fragment) in zip(processes, chunk, strict=True):
            stdout, stderr = process.communicate(timeout=60)
            assert process.returncode == status, (argv, stderr)
            assert "Traceback" not in stdout + stderr, (argv, stderr)
            lines = stderr.splitlines()
            assert len(lines) == 1 and lines[0].startswith("antnav: error: "), (argv, stderr)
            assert fragment in lines[0], (argv, lines[0])
