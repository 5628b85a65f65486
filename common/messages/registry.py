"""Every top-level message type, and each one's schema name and version."""

from __future__ import annotations

import msgspec

from common.messages.map_messages import MapMsg, MapUpdate
from common.messages.navigation import (
    GoalCancel,
    LocalPlan,
    NavigationGoal,
    NavigationStatus,
    VelocityCommand,
)
from common.messages.planning import GlobalPath, PlanError, PlanRequest, PlanResultMsg
from common.messages.sensing import Odometry, SensedObstaclesMsg
from common.messages.service_status import ServiceStatus
from common.messages.simulation import ClockTick, GroundTruth, MissionOutcome

MESSAGE_TYPES: tuple[type[msgspec.Struct], ...] = (
    MapMsg,
    MapUpdate,
    PlanRequest,
    PlanResultMsg,
    PlanError,
    GlobalPath,
    Odometry,
    SensedObstaclesMsg,
    VelocityCommand,
    LocalPlan,
    NavigationStatus,
    NavigationGoal,
    GoalCancel,
    ClockTick,
    ServiceStatus,
    GroundTruth,
    MissionOutcome,
)
"""Every top-level message type (the ones with ``SCHEMA`` and ``VERSION``)."""


def schema_of(cls: type[msgspec.Struct]) -> str:
    """The ``SCHEMA`` name of a message type, e.g. ``antnav.Odometry``.

    :class:`AttributeError` for a struct that is no top-level message (it has none).
    """
    schema = getattr(cls, "SCHEMA", None)
    if not isinstance(schema, str):
        raise AttributeError(f"{cls.__name__} is not an antnav message type: it has no SCHEMA")
    return schema


def version_of(cls: type[msgspec.Struct]) -> int:
    """The ``VERSION`` of a message type (:class:`AttributeError` if it has none)."""
    version = getattr(cls, "VERSION", None)
    if not isinstance(version, int):
        raise AttributeError(f"{cls.__name__} is not an antnav message type: it has no VERSION")
    return version


_BY_SCHEMA: dict[str, type[msgspec.Struct]] = {schema_of(cls): cls for cls in MESSAGE_TYPES}


def type_for_schema(schema: str) -> type[msgspec.Struct] | None:
    """The message type whose ``SCHEMA`` is ``schema`` (e.g. from a Zenoh encoding), if any."""
    return _BY_SCHEMA.get(schema)
