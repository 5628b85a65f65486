"""`antnav up --secure`: a fresh secure profile for the run (:mod:`common.security`)."""

from __future__ import annotations

import argparse
import contextlib
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

from antnav.up_fleet import PLANNER_GROUP

if TYPE_CHECKING:
    from common.security import SecureProfile


def secure_profile(
    args: argparse.Namespace,
    stack: contextlib.ExitStack,
    processes: dict[str, list[str]] | None = None,
    replicas: list[str] | None = None,
) -> SecureProfile | None:
    """With ``--secure``: a fresh profile in a private folder removed after the run.

    The hub (the launcher's own session, which the ACL does not filter) enforces it;
    each service joins with its own user's config.  ``processes`` are a fleet's local
    planner processes (:func:`antnav.up_fleet.planner_processes`): each joins as
    ``local_planner.{name}``, or, hosting several robots, as its own user with their
    rights (:func:`common.security.service_rights`); each of ``replicas`` (global planner
    replicas) joins as ``global_planner.NAME``.
    """
    if not args.secure:
        return None
    from common.security import write_secure_profile

    robots = [robot for hosted in (processes or {}).values() for robot in hosted]
    groups = {name: hosted for name, hosted in (processes or {}).items()
              if name.startswith(f"{PLANNER_GROUP}.")}  # fmt: skip
    folder = stack.enter_context(tempfile.TemporaryDirectory(prefix="antnav-secure-"))
    return write_secure_profile(
        Path(folder) / "profile",
        namespace=args.namespace,
        robots=robots,
        planner_groups=groups,
        planner_replicas=replicas or (),
    )


__all__ = ["secure_profile"]
