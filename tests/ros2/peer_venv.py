"""A venv of its own holding zenoh-ros2-sdk, an independent rmw_zenoh implementation.

The SDK (``zenoh-ros2-sdk`` on PyPI, alpha) installs generic top-level packages
(``messages``, ``scripts``), so it never goes into antnav's venv: :func:`ensure_peer_venv`
builds a separate one, once, under a directory named after the SDK's version and the
zenoh / rosbags versions it is pinned to (those of the interpreter running the tests, so
both sides speak the same Zenoh protocol).  Two pytest workers building at once take
turns on a file lock; a half-built venv (a build that died) has no ``built.json`` and is
built again.

As shipped, the SDK git-clones message definitions from GitHub the first time a type is
used (and adds a ``safe.directory`` entry to ``~/.gitconfig`` when it does).  Nothing
here can do that: the venv gets the ``.msg`` files of the types the tests use, written
from rosbags' Jazzy type store, and the peer hands their directory to
``zenoh_ros2_sdk.message_registry.get_registry`` before it creates any endpoint;
:func:`peer_environment` also points git's global config and the SDK's clone cache at
the venv, so a type that is missing fails instead of touching the network or ``~``.

When the venv cannot be built here (no package index, no such release for this Python),
:class:`PeerVenvError` says why; the tests skip with that reason.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

SDK_PACKAGE = "zenoh-ros2-sdk"
SDK_VERSION = "0.1.8"
PINNED = ("eclipse-zenoh", "rosbags")
"""Installed in the peer venv at the versions this interpreter has."""
PEER_TYPES = (
    "geometry_msgs/msg/Twist",
    "geometry_msgs/msg/PoseStamped",
    "nav_msgs/msg/Odometry",
    "nav_msgs/msg/Path",
    "nav_msgs/msg/OccupancyGrid",
    "sensor_msgs/msg/LaserScan",
)
"""The types the peer speaks; their dependencies' .msg files are written too."""
INSTALL_TIMEOUT_S = 900.0
MARKER = "built.json"
_SEPARATOR = "=" * 80


class PeerVenvError(RuntimeError):
    """The peer venv cannot be built on this machine; the text says why."""


@dataclass(frozen=True)
class PeerVenv:
    """A built peer venv."""

    root: Path
    python: Path
    messages_dir: Path
    """Holds ``<pkg>/msg/<Type>.msg`` for :data:`PEER_TYPES` and their dependencies."""
    build_s: float
    """How long building it took (when it was built, perhaps by an earlier run)."""
    built_now: bool
    """Built by this call (False: found built)."""


def venv_key() -> str:
    """The venv's directory name: the SDK's version, Python's and the pinned packages'."""
    pins = "-".join(f"{name}{metadata.version(name)}" for name in PINNED)
    python = f"py{sys.version_info.major}{sys.version_info.minor}"
    return f"{SDK_PACKAGE}-{SDK_VERSION}-{python}-{pins}"


def requirements() -> list[str]:
    return [f"{SDK_PACKAGE}=={SDK_VERSION}", *(f"{n}=={metadata.version(n)}" for n in PINNED)]


@contextmanager
def _locked(path: Path) -> Iterator[None]:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+b") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes, or the holder dies
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def msg_definitions(typenames: tuple[str, ...] = PEER_TYPES) -> dict[str, str]:
    """``{"pkg/msg/Type": its .msg text}`` for ``typenames`` and everything they use.

    rosbags' ``generate_msgdef`` gives a type's full definition as ROS 2's tools write it
    into bags: the type's own fields, then each dependency after a line of 80 ``=`` and
    ``MSG: pkg/Type``.
    """
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    definitions: dict[str, str] = {}
    for typename in typenames:
        text, _ = store.generate_msgdef(typename, ros_version=2)
        sections = text.split(_SEPARATOR)
        definitions[typename] = sections[0].strip() + "\n"
        for section in sections[1:]:
            head, _, body = section.strip().partition("\n")
            if not head.startswith("MSG: "):
                raise ValueError(f"{typename}: unexpected section {head!r} in rosbags' msgdef")
            package, name = head.removeprefix("MSG: ").strip().split("/")
            definitions[f"{package}/msg/{name}"] = body.strip() + "\n"
    return definitions


def write_messages(directory: Path) -> None:
    for typename, text in msg_definitions().items():
        package, kind, name = typename.split("/")
        path = directory / package / kind / f"{name}.msg"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")


def _run(command: list[str], what: str) -> None:
    try:
        result = subprocess.run(
            command,
            capture_output=True,
            text=True,
            timeout=INSTALL_TIMEOUT_S,
            env={**os.environ, "PIP_NO_INPUT": "1", "PIP_DISABLE_PIP_VERSION_CHECK": "1"},
        )
    except (OSError, subprocess.TimeoutExpired) as err:
        raise PeerVenvError(f"{what}: {err}") from None
    if result.returncode != 0:
        tail = "\n".join((result.stdout + result.stderr).strip().splitlines()[-15:])
        raise PeerVenvError(f"{what} failed (exit {result.returncode}):\n{tail}")


def _build(root: Path) -> None:
    shutil.rmtree(root, ignore_errors=True)
    _run([sys.executable, "-m", "venv", str(root)], f"python -m venv {root}")
    python = root / "bin" / "python"
    _run(
        [str(python), "-m", "pip", "install", "--quiet", *requirements()],
        f"pip install {' '.join(requirements())}",
    )
    check = f"import zenoh_ros2_sdk; assert zenoh_ros2_sdk.__version__ == {SDK_VERSION!r}"
    _run([str(python), "-c", check], "importing zenoh_ros2_sdk in the peer venv")
    write_messages(root / "msg")


def ensure_peer_venv(base: Path) -> PeerVenv:
    """The peer venv under ``base``, built first if it is not there (see the module doc)."""
    key = venv_key()
    root = base / key
    with _locked(base / f"{key}.lock"):
        marker = root / MARKER
        built_now = not marker.exists()
        if built_now:
            started = time.monotonic()
            _build(root)
            facts = {
                "build_s": round(time.monotonic() - started, 2),
                "requirements": requirements(),
            }
            partial = root / f"{MARKER}.partial"
            partial.write_text(json.dumps(facts), encoding="utf-8")
            os.replace(partial, marker)  # the venv counts as built only once this is there
        facts = json.loads(marker.read_text(encoding="utf-8"))
    return PeerVenv(
        root=root,
        python=root / "bin" / "python",
        messages_dir=root / "msg",
        build_s=float(facts["build_s"]),
        built_now=built_now,
    )


def peer_environment(venv: PeerVenv) -> dict[str, str]:
    """The environment the peer runs in: no git config of the user's, no clone cache in ~."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("ZENOH_", "PYTHON"))}
    env.update(
        GIT_CONFIG_GLOBAL=str(venv.root / "gitconfig"),  # `git config --global` writes here
        GIT_CONFIG_NOSYSTEM="1",
        GIT_TERMINAL_PROMPT="0",
        GIT_ALLOW_PROTOCOL="file",  # a clone of an https:// URL is refused at once
        ZENOH_ROS2_SDK_CACHE=str(venv.root / "sdk-cache"),
        PYTHONUNBUFFERED="1",
        RUST_LOG="error",
    )
    env.pop("VIRTUAL_ENV", None)
    return env


__all__ = [
    "PEER_TYPES",
    "SDK_VERSION",
    "PeerVenv",
    "PeerVenvError",
    "ensure_peer_venv",
    "msg_definitions",
    "peer_environment",
]
