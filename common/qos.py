"""Quality of service per key: no subscriber, however slow, may hold back control.

Every antnav key belongs to one of three traffic classes (:data:`TOPIC_CLASSES`):

============  =========================================  ==========  ================  =======
class         keys                                       congestion  priority          express
============  =========================================  ==========  ================  =======
control       odom, cmd_vel, sensed, clock, nav_status,  drop        real_time         no
              goal, goal/cancel, plan queries (their           (plan: interactive_high)
              replies follow)
state         map, map/updates, global_path, outcome     drop        data_high         no
telemetry     status, local_plan, ground_truth, and      drop        data_low          no
              every key outside the layout (viz, ...)
============  =========================================  ==========  ================  =======

Why *drop* everywhere, control included: Zenoh's congestion control is a
property of the message, not of the receiver.  A ``block`` message that a
slow subscriber's link cannot take holds the hub's routing of that message —
and with it the publisher's link and every other receiver — until the link
drains or, after ``wait_before_close`` (5 s), the hub closes that transport
(``Unable to push non droppable network message … Closing transport!``).  So
one recorder paused by a debugger, or a viewer taking 20 ms per sample,
stalled the lockstep loop (issue 9).  With ``drop`` a message that a full link
cannot take within :data:`WAIT_BEFORE_DROP_US` is dropped *for that link
only*; the healthy links get it at once.  rmw_zenoh makes the same choice for
every ROS 2 topic that is not KEEP_ALL.

What a drop costs, by class, and who makes up for it:

- control: a drop happens only on a congested link, so on the control path it
  means the receiver itself is behind.  The lockstep simulator publishes a
  tick again when it has had no answer for a while (``--resend-after-s``) and
  the local planner answers a repeated tick with the answer it gave (no second
  step); in realtime the next tick supersedes a lost one and the base's 0.5 s
  command timeout brakes the robot.  ``real_time`` priority puts control ahead
  of every other queue on a shared link.  It is batched, not ``express``: with
  ``express`` each message took a batch of its own and a tick's burst of four
  overran the link's two-batch queue within the wait.  Plan queries are
  ``express`` (:data:`QUERY_QOS`; a query is one message, its reply another).
- state: the map is latched (a queryable answers the newest map, and services
  ask for it on start); a global path is a query's reply; an outcome is also
  kept by its publisher until it stops.
- telemetry: best effort by design — a recorder or viewer may lag or miss.
  The recorder counts what it missed per key from the publishers' sequence
  numbers (every :class:`common.bus.Publisher` stamps ``source_info``).

The hub (``open_local_hub``, ``python -m common.router``) also rewrites every
put and delete it routes to ``drop`` (:func:`hub_qos_overrides`), so a foreign
publisher that asks for ``block`` cannot stall it either.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import zenoh


class TrafficClass(enum.Enum):
    """What a key carries, and so how it may be delayed or dropped."""

    CONTROL = "control"
    STATE = "state"
    TELEMETRY = "telemetry"


@dataclass(frozen=True)
class Qos:
    """The Zenoh publication options of one traffic class."""

    congestion_control: zenoh.CongestionControl
    priority: zenoh.Priority
    express: bool


CLASS_QOS: dict[TrafficClass, Qos] = {
    TrafficClass.CONTROL: Qos(zenoh.CongestionControl.DROP, zenoh.Priority.REAL_TIME, False),
    TrafficClass.STATE: Qos(zenoh.CongestionControl.DROP, zenoh.Priority.DATA_HIGH, False),
    TrafficClass.TELEMETRY: Qos(zenoh.CongestionControl.DROP, zenoh.Priority.DATA_LOW, False),
}
"""Per class: congestion control, priority, express (the table above).  Reliability is
Zenoh's default (reliable) throughout: on TCP links it changes nothing."""

QUERY_QOS = Qos(zenoh.CongestionControl.DROP, zenoh.Priority.INTERACTIVE_HIGH, True)
"""Plan and map queries (their replies take the query's QoS)."""

TOPIC_CLASSES: dict[str, TrafficClass] = {
    "odom": TrafficClass.CONTROL,
    "cmd_vel": TrafficClass.CONTROL,
    "sensed": TrafficClass.CONTROL,
    "clock": TrafficClass.CONTROL,
    "nav_status": TrafficClass.CONTROL,
    "goal": TrafficClass.CONTROL,
    "goal_cancel": TrafficClass.CONTROL,
    "plan": TrafficClass.CONTROL,
    "map": TrafficClass.STATE,
    "map_updates": TrafficClass.STATE,
    "global_path": TrafficClass.STATE,
    "outcome": TrafficClass.STATE,
    "status": TrafficClass.TELEMETRY,
    "local_plan": TrafficClass.TELEMETRY,
    "ground_truth": TrafficClass.TELEMETRY,
}
"""Topic name (:data:`common.topics.TOPIC_TYPES`) → its traffic class."""

WAIT_BEFORE_DROP_US = 200
"""How long a droppable message waits for room on a full link before it is dropped
(Zenoh's default 1000 µs).  The wait holds the routing of that message for every
receiver, so it is short: a link that has had no free batch for 0.2 ms is behind,
not busy."""


def class_of(topic: str | None) -> TrafficClass:
    """The traffic class of a topic name; telemetry for anything outside the layout."""
    if topic is None:
        return TrafficClass.TELEMETRY
    return TOPIC_CLASSES.get(topic, TrafficClass.TELEMETRY)


def qos_of(topic: str | None) -> Qos:
    """The publication options of a topic name (:func:`class_of`)."""
    return CLASS_QOS[class_of(topic)]


def transport_overrides() -> dict[str, object]:
    """Zenoh config entries every antnav session sets: the short wait before a drop."""
    return {
        "transport/link/tx/queue/congestion_control/drop/wait_before_drop": WAIT_BEFORE_DROP_US,
    }


def hub_qos_overrides() -> list[dict[str, object]]:
    """The hub's ``qos/network`` rules: every routed put/delete becomes droppable.

    A foreign publisher asking for ``block`` would otherwise let one slow link
    hold the hub (see the module docstring); priorities are left as published.
    """
    return [
        {
            "id": "antnav_never_block",
            "messages": ["put", "delete"],
            "flows": ["ingress"],
            "overwrite": {"congestion_control": "drop"},
        }
    ]


__all__ = [
    "CLASS_QOS",
    "QUERY_QOS",
    "TOPIC_CLASSES",
    "WAIT_BEFORE_DROP_US",
    "Qos",
    "TrafficClass",
    "class_of",
    "hub_qos_overrides",
    "qos_of",
    "transport_overrides",
]
