"""Deterministic replay: a recording fed to a fresh local planner core (no network).

:func:`replay_commands` feeds a recording (MCAP, :func:`common.recording.iter_recorded`)
into a fresh :class:`LocalPlannerCore` in recorded order and returns the velocity
commands it makes; for a lockstep run they equal the recorded ones message for
message (``antnav replay --check FILE`` says so, or where they part).  Goals
(``NavigationGoal``) are fed as the live service takes them: the core gets the goal,
then the newest odometry again.  Plan replies are query replies, which no recorder
sees, so the replay answers the core's plan requests from the recording instead:

* the global planner publishes one ``GlobalPath`` per successful plan on
  ``{ns}/{robot}/global_path`` with the ``request_id`` of the request it answers
  (the protocol; :class:`antnav.mission.InProcessGlobalPlanner` does the same);
* the local planner names the plan it follows in every ``NavigationStatus``
  (``plan_request_id``), and its request ids are deterministic
  (``{robot}:m{mission}:p{n}``, see :mod:`services.local_planner.core`); a
  mission the replay starts takes the number of the next mission the
  recording names, so a recording may begin with any mission of a
  long-running local planner.

A request the core makes was *adopted* in the recorded run exactly when some
recorded status names it; the replay then answers with the recorded GlobalPath
of that id.  A request not adopted failed: with a ``no_path`` error when the
recorded status of that tick is ``stuck`` (the core then ends the mission as
the live one did), otherwise with no answer (the core retries, as it did).
So a late reply (one that came after the local planner's timeout) or a second
GlobalPath publisher cannot make the replay adopt a plan the run did not.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import msgspec

from common.messages import (
    GlobalPath,
    GoalCancel,
    MapMsg,
    MessageError,
    NavigationGoal,
    NavigationStatus,
    Odometry,
    PlanError,
    PlanRequest,
    SensedObstaclesMsg,
    VelocityCommand,
    decode,
)
from common.recording import RecordingError, iter_recorded
from common.topics import Topics
from services.local_planner.core import (
    LocalPlannerCore,
    LocalPlannerSettings,
    PlanReply,
    parse_request_id,
)

MAX_FIRST_PLAN_ATTEMPTS = 10_000
"""A replay gives up on a first plan after this many unanswered attempts."""


# --- replay ------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Recorded:
    key: str
    msg: msgspec.Struct


def _decoded(records: Iterable[tuple[str, bytes]], topics: Topics) -> Iterator[_Recorded]:
    wanted: dict[str, type[msgspec.Struct]] = {
        topics.map: MapMsg,
        topics.sensed: SensedObstaclesMsg,
        topics.odom: Odometry,
        topics.global_path: GlobalPath,
        topics.nav_status: NavigationStatus,
        topics.cmd_vel: VelocityCommand,
        topics.goal: NavigationGoal,
        topics.goal_cancel: GoalCancel,
    }
    for key, payload in records:
        cls = wanted.get(key)
        if cls is None:
            continue
        try:
            yield _Recorded(key, decode(payload, cls))
        except MessageError:
            continue  # what the live service would have rejected too


def _metadata_topics(path: str | os.PathLike[str]) -> Topics | None:
    from common.recording import inspect_recording

    meta = inspect_recording(path).metadata.get("antnav", {})
    if "namespace" in meta:
        return Topics(meta["namespace"], meta.get("robot", "robot"))
    return None


def replay_commands(
    recording: str | os.PathLike[str] | Iterable[tuple[str, bytes]],
    settings: LocalPlannerSettings,
    *,
    topics: Topics | None = None,
) -> list[VelocityCommand]:
    """The commands a fresh local planner core makes from a recording's messages.

    ``recording`` is an MCAP file or ``(key, payload)`` pairs in recorded
    order; ``topics`` defaults to the namespace and robot in the file's
    ``antnav`` metadata (the recorder writes them).  ``settings`` are the local
    planner's (goal, robot, variant, seed: ``LocalPlannerSettings.from_scenario``).
    """
    if isinstance(recording, str | os.PathLike):
        topics = topics or _metadata_topics(recording)
        if topics is None:
            raise RecordingError(f"{recording}: no antnav metadata; pass topics=")
        records: list[tuple[str, bytes]] = [(m.key, m.payload) for m in iter_recorded(recording)]
    else:
        if topics is None:
            raise ValueError("pass topics= with an iterable of recorded messages")
        records = list(recording)
    stream = list(_decoded(records, topics))
    if any(isinstance(item.msg, NavigationGoal) for item in stream):
        settings = dataclasses.replace(settings, goal=None)  # goals came on the bus

    global_paths: dict[str, GlobalPath] = {}
    adopted: set[str] = set()
    last_request: dict[int, int] = {}
    next_mission: list[int | None] = [None] * len(stream)
    upcoming: int | None = None
    for position in range(len(stream) - 1, -1, -1):  # backwards: the next mission seen
        msg = stream[position].msg
        request_id = ""
        if isinstance(msg, GlobalPath):
            request_id = msg.request_id
        elif isinstance(msg, NavigationStatus):
            request_id = msg.plan_request_id
        parsed = parse_request_id(request_id)
        if parsed is not None:
            upcoming = parsed[0]
            last_request[parsed[0]] = max(last_request.get(parsed[0], 0), parsed[1])
            if isinstance(msg, GlobalPath):
                global_paths[request_id] = msg  # backwards: the first one wins
            else:
                adopted.add(request_id)
        next_mission[position] = upcoming
    core = LocalPlannerCore(settings)

    def status_of_tick(position: int, tick: int) -> NavigationStatus | None:
        for later in stream[position + 1 :]:
            if isinstance(later.msg, NavigationStatus) and later.msg.tick == tick:
                return later.msg
            if isinstance(later.msg, Odometry):
                return None
        return None

    def answer(request: PlanRequest, position: int, tick: int) -> PlanReply:
        if request.request_id in adopted:
            path = global_paths.get(request.request_id)
            if path is None:
                raise RecordingError(
                    f"plan {request.request_id} was adopted but its GlobalPath is not recorded"
                )
            return path
        status = status_of_tick(position, tick)
        if status is not None and status.status == "stuck":
            return PlanError(request_id=request.request_id, code="no_path", message="recorded")
        return None

    commands: list[VelocityCommand] = []

    def handle_odometry(msg: Odometry, position: int) -> None:
        core.next_mission = next_mission[position]  # used if this starts a mission
        request = core.on_odometry(msg).plan_request
        attempts = 0
        while request is not None:
            core.on_plan(answer(request, position, msg.tick))
            request = core.retry_first_plan()
            parsed = parse_request_id(request.request_id) if request else None
            attempts += 1
            if parsed is not None and (
                parsed[1] > last_request.get(parsed[0], -1) or attempts >= MAX_FIRST_PLAN_ATTEMPTS
            ):
                break  # the recorded run got no further with this odometry either
        outputs = core.outputs()
        if outputs.command is not None:
            commands.append(outputs.command)

    for position, item in enumerate(stream):
        msg = item.msg
        if isinstance(msg, MapMsg):
            core.on_map(msg)
        elif isinstance(msg, SensedObstaclesMsg):
            core.on_sensed(msg)
        elif isinstance(msg, NavigationGoal):
            core.on_goal(msg)
            latest = core.latest_odometry
            if core.has_goal and core.phase == "idle" and latest is not None:
                handle_odometry(latest, position)  # the service starts it at once
        elif isinstance(msg, GoalCancel):
            core.on_cancel(msg)
        elif isinstance(msg, Odometry):
            if not core.has_sensed(msg.tick):  # the live service waits for it briefly
                for later in stream[position + 1 :]:
                    if isinstance(later.msg, Odometry):
                        break
                    if isinstance(later.msg, SensedObstaclesMsg) and later.msg.tick == msg.tick:
                        core.on_sensed(later.msg)
                        break
            handle_odometry(msg, position)
    return commands


def recorded_commands(
    recording: str | os.PathLike[str], topics: Topics | None = None
) -> list[VelocityCommand]:
    """The VelocityCommands a recording holds, in recorded order."""
    topics = topics or _metadata_topics(recording)
    if topics is None:
        raise RecordingError(f"{recording}: no antnav metadata; pass topics=")
    return [
        decode(m.payload, VelocityCommand)
        for m in iter_recorded(recording, topics=[topics.cmd_vel])
    ]


__all__ = [
    "recorded_commands",
    "replay_commands",
]
