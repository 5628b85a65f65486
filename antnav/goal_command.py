"""`antnav goal --x X --y Y [--wait]`: send a running deployment a goal, like Nav2's
NavigateToPose.

Joins the bus (``--connect ENDPOINT``, ``--namespace``, ``--robot``: the bus options
every service takes), waits for the robot's local planner (its liveliness token),
publishes an ``antnav.NavigationGoal`` on ``{ns}/{robot}/goal`` and repeats it once a
second until the local planner's ``NavigationStatus`` names the goal (a goal with the
same id changes nothing, so a repeat is safe).  ``--wait`` then follows the statuses
until the goal ends: exit 0 when reached, 3 when it failed, was preempted or canceled
(the reason printed; ``reason_code`` in ``--json``).  Without ``--wait`` it exits 0 once
the goal is accepted.

``--cancel`` cancels the current goal (``--goal-id`` to name one) on
``{ns}/{robot}/goal/cancel`` and waits for the ``canceled`` status.

A fleet (``antnav up --scenario FLEET.toml --keep-running`` or ``--no-goal``): ``--robot
NAME`` addresses one robot of it (its keys ``{ns}/NAME/goal``, its local planner
``local_planner.NAME``); that robot starts from where it stands while the others go on,
or stand until a goal comes for them.

Exit status: 0 reached (or accepted, or canceled); 2 bad arguments or no bus; 3 the
goal failed, or no local planner answered within ``--timeout-s``.
"""

from __future__ import annotations

import argparse
import math
import secrets
import sys
import threading
import time
from collections.abc import Callable
from functools import partial
from typing import TYPE_CHECKING

import msgspec

from antnav.errors import EXIT_BAD_INPUT, EXIT_NO_RESULT, EXIT_OK, CliError
from common.arguments import positive_float

if TYPE_CHECKING:
    import zenoh

    from common.bus import Publisher
    from common.messages import GoalCancel, NavigationGoal, NavigationStatus
    from common.topics import Topics

FINAL_STATES = frozenset({"reached", "stuck", "canceled"})
RESEND_S = 1.0
"""A goal not acknowledged yet is published again this often."""
DEFAULT_TIMEOUT_S = 30.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from common.bus import add_bus_arguments

    parser.description = (
        "Send a running deployment's robot a goal (metres, map frame), like Nav2's "
        "NavigateToPose, or --cancel its current goal."
    )
    parser.epilog = (
        "A fleet (antnav up --scenario FLEET.toml --keep-running or --no-goal): --robot NAME "
        "addresses one robot of it, e.g. antnav goal --connect tcp/127.0.0.1:7460 --robot r2 "
        "--x 3.5 --y 2.5 --wait; that robot drives from where it stands while the others go "
        "on (or stand until a goal comes for them)."
    )

    parser.add_argument("--x", type=float, help="goal x in metres, map frame")
    parser.add_argument("--y", type=float, help="goal y in metres, map frame")
    parser.add_argument(
        "--theta", type=float, help="heading to turn to at the goal, radians (default: any)"
    )
    parser.add_argument(
        "--tolerance-m", type=positive_float, help="how close counts as reached (m)"
    )
    parser.add_argument(
        "--time-limit-s", type=positive_float, help="simulated seconds before the goal fails"
    )
    parser.add_argument("--goal-id", help="the goal's id (default: a new one)")
    parser.add_argument("--cancel", action="store_true", help="cancel the current goal")
    parser.add_argument(
        "--wait", action="store_true", help="wait until the goal ends: exit 0 reached, 3 failed"
    )
    parser.add_argument(
        "--timeout-s",
        type=positive_float,
        default=DEFAULT_TIMEOUT_S,
        help="how long to wait for the local planner and its acknowledgement (default %(default)s)",
    )
    parser.add_argument("--json", action="store_true", help="print the final status as JSON")
    add_bus_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from common.bus import BusError, open_session, options_from_args

    if not args.cancel and (args.x is None or args.y is None):
        raise CliError("bad_argument", "antnav goal: give --x and --y (or --cancel)")
    for name in ("x", "y", "theta"):
        value = getattr(args, name)
        if value is not None and not math.isfinite(value):
            raise CliError("bad_argument", f"antnav goal: --{name} {value}: must be finite")
    goal_id = args.goal_id or f"goal-{secrets.token_hex(4)}"
    options = options_from_args(args)
    try:
        with open_session(options) as session:
            return _run(args, options.topics, session, goal_id)
    except BusError as err:
        raise CliError("no_bus", f"antnav goal: {err}", EXIT_BAD_INPUT) from None


class _Statuses:
    """The local planner's statuses about one goal (or, for a cancel, any goal)."""

    def __init__(self, goal_id: str | None) -> None:
        self.goal_id = goal_id
        self.changed = threading.Condition()
        self.first: NavigationStatus | None = None
        self.latest: NavigationStatus | None = None
        self.final: NavigationStatus | None = None

    def on_status(self, msg: NavigationStatus) -> None:
        if self.goal_id is not None and msg.goal_id != self.goal_id:
            return
        with self.changed:
            self.first = self.first or msg
            self.latest = msg
            if msg.status in FINAL_STATES and self.final is None:
                self.final = msg
            self.changed.notify_all()


def _run(args: argparse.Namespace, topics: Topics, session: zenoh.Session, goal_id: str) -> int:
    from common.bus import Publisher, TokenHolders, TypedSubscriber
    from common.messages import GoalCancel, NavigationGoal, NavigationStatus, Time
    from common.topics import local_planner_service

    planner_service = local_planner_service(topics.robot)
    planners = TokenHolders(session, topics, planner_service)
    if not planners.wait(args.timeout_s):
        raise CliError(
            "no_local_planner",
            f"antnav goal: no local planner on {topics.alive(planner_service)} "
            f"within {args.timeout_s:g} s",
            EXIT_NO_RESULT,
        )
    wanted = None if args.cancel and not args.goal_id else goal_id
    statuses = _Statuses(wanted)
    subscriber = TypedSubscriber(
        session,
        topics.nav_status,
        NavigationStatus,
        statuses.on_status,
        senders=planners,
    )
    try:
        publisher: Publisher[GoalCancel] | Publisher[NavigationGoal]
        if args.cancel:
            cancel = GoalCancel(stamp=Time.now(), goal_id=args.goal_id or "")
            cancels = Publisher(session, topics.goal_cancel, GoalCancel)
            publisher, send = cancels, partial(cancels.publish, cancel)
        else:
            goal = NavigationGoal(
                stamp=Time.now(),
                goal_id=goal_id,
                x=args.x,
                y=args.y,
                theta_rad=args.theta,
                tolerance_m=args.tolerance_m,
                time_limit_s=args.time_limit_s,
            )
            goals = Publisher(session, topics.goal, NavigationGoal)
            publisher, send = goals, partial(goals.publish, goal)
        try:
            return _send_and_follow(args, send, statuses, goal_id, lambda: bool(planners.zids))
        finally:
            publisher.undeclare()
    finally:
        subscriber.undeclare()
        planners.undeclare()


def _send_and_follow(
    args: argparse.Namespace,
    send: Callable[[], None],
    statuses: _Statuses,
    goal_id: str,
    planner_alive: Callable[[], bool],
) -> int:
    """``send`` (publish the goal or the cancel) until acknowledged, then wait for what the
    command waits for — unless the local planner goes away first (nobody would end it)."""
    began = time.monotonic()
    deadline = began + args.timeout_s
    sent_at = -math.inf

    def finished() -> NavigationStatus | None:
        if args.cancel:  # canceled, or idle: there is nothing (left) to cancel
            if statuses.final is not None and statuses.final.status == "canceled":
                return statuses.final  # even if the next tick's "idle" came before we woke
            latest = statuses.latest
            return latest if latest is not None and latest.status in ("canceled", "idle") else None
        return statuses.final if args.wait else statuses.first

    with statuses.changed:
        statuses.first = statuses.latest = statuses.final = None  # only what follows the send
        while (done := finished()) is None:
            now = time.monotonic()
            if statuses.first is None:
                if now >= deadline:
                    what = "cancel" if args.cancel else f"goal {goal_id}"
                    raise CliError(
                        "not_acknowledged",
                        f"antnav goal: the local planner did not acknowledge the {what} "
                        f"within {args.timeout_s:g} s",
                        EXIT_NO_RESULT,
                    )
                if now - sent_at >= RESEND_S:
                    send()
                    sent_at = now
            elif not planner_alive():
                raise CliError(
                    "local_planner_gone",
                    f"antnav goal: the local planner went away before goal {goal_id} ended",
                    EXIT_NO_RESULT,
                )
            statuses.changed.wait(timeout=0.1)
    return _report(args, done, goal_id, time.monotonic() - began)


def _report(args: argparse.Namespace, status: NavigationStatus, goal_id: str, wall_s: float) -> int:
    result = {
        "goal_id": status.goal_id or goal_id,
        "status": status.status,
        "reason_code": status.reason_code,
        "reason": status.reason,
        "distance_to_goal_m": status.distance_to_goal_m,
        "replans": status.replans,
        "wall_s": wall_s,
    }
    ended = status.status in FINAL_STATES
    ok = status.status == "reached" or not ended or args.cancel
    if args.json:
        sys.stdout.write(msgspec.json.encode(result).decode() + "\n")
    elif args.cancel and status.status == "idle":
        print("no goal to cancel")
    elif not ended:
        print(f"goal {result['goal_id']}: accepted ({status.status})")
    else:
        why = f" ({status.reason_code}: {status.reason})" if status.reason else ""
        print(
            f"goal {result['goal_id']}: {status.status}{why}, "
            f"{status.distance_to_goal_m:.2f} m from the goal, {wall_s:.1f} s"
        )
    return EXIT_OK if ok else EXIT_NO_RESULT


__all__ = ["add_arguments", "run"]
