"""What a local planner publishes for a tick: its command, its chosen trajectory, its status.

The trajectory (on the robot's key and, in a realtime fleet, on its map tile's, encoded
once) and the status leave as soon as the step ends, so the other robots predict from
the newest plan; in realtime the command waits for its phase of the period
(:mod:`.command_release`) and the latency compensation is told when it will leave.
"""

from __future__ import annotations

import zenoh

from common.bus import BusCounters, Publisher
from common.messages import LocalPlan, NavigationStatus, VelocityCommand, encode
from common.topics import Topics
from services.local_planner.command_release import CommandRelease, TickClock
from services.local_planner.latency import LatencyCompensation
from services.local_planner.peer_links import PeerLinks
from services.local_planner.reporting import TickOutputs


class TickAnswers:
    """The robot's three publishers, the command release and the tick clock."""

    def __init__(
        self,
        session: zenoh.Session,
        topics: Topics,
        counters: BusCounters,
        latency: LatencyCompensation,
        peer_links: PeerLinks,
        release: CommandRelease | None,
        command_phase: float,
    ) -> None:
        """``release``: the process's (hosted robots share one); None: one of its own."""
        self.cmd_pub = Publisher(session, topics.cmd_vel, VelocityCommand, counters=counters)
        self.plan_pub = Publisher(session, topics.local_plan, LocalPlan, counters=counters)
        self.nav_pub = Publisher(session, topics.nav_status, NavigationStatus, counters=counters)
        self.latency = latency
        self.peer_links = peer_links
        self.tick_clock = TickClock(latency.control_period_s)
        self.command_phase = command_phase
        self._owns_release = release is None
        self.release = release or CommandRelease()
        self.commands_held = 0
        """Realtime commands that waited for their phase."""
        self.commands_after_phase = 0
        """Realtime commands whose step ended after their phase (sent at once)."""

    def arrived(self, tick: int, arrived_s: float) -> None:
        """Tick ``tick``'s odometry arrived (the Zenoh callback's thread)."""
        self.tick_clock.observe(tick, arrived_s)

    def publish(self, outputs: TickOutputs, realtime: bool) -> None:
        """The tick's command (in realtime at its phase), trajectory and status."""
        if outputs.command is not None:
            self._send_command(outputs.command, realtime)
        self.publish_plan_and_status(outputs)

    def _send_command(self, command: VelocityCommand, realtime: bool) -> None:
        due_s = None
        if realtime and self.command_phase > 0.0:
            due_s = self.tick_clock.due_s(command.tick, self.command_phase)
        if due_s is None:
            self.cmd_pub.publish(command)
            self.latency.sent(command.tick, command.v_mps, command.w_rps)
            return
        payload = encode(command)  # validated here: a bad command fails the robot's step
        sent_s = self.release.submit(
            due_s, lambda: self.cmd_pub.publish(command, payload), owner=self
        )
        if sent_s > due_s:
            self.commands_after_phase += 1
        else:
            self.commands_held += 1
        self.latency.sent(command.tick, command.v_mps, command.w_rps, at_s=sent_s)

    def publish_plan_and_status(self, outputs: TickOutputs) -> None:
        if outputs.local_plan is not None:
            payload = encode(outputs.local_plan)
            self.plan_pub.publish(outputs.local_plan, payload)
            self.peer_links.announce(outputs.local_plan, payload)
        if outputs.status is not None:
            self.nav_pub.publish(outputs.status)

    def publish_again(self, outputs: TickOutputs) -> None:
        """A tick already answered came again: the same answer again, at once."""
        assert outputs.command is not None
        self.cmd_pub.publish(outputs.command)
        self.publish_plan_and_status(outputs)

    def status_counters(self) -> dict[str, int]:
        return {
            "commands_held": self.commands_held,
            "commands_after_phase": self.commands_after_phase,
        }

    def close(self) -> None:
        """Send this robot's waiting commands, then undeclare the publishers."""
        if self._owns_release:
            self.release.close()
        else:
            self.release.send_waiting(self)
        for publisher in (self.cmd_pub, self.plan_pub, self.nav_pub):
            publisher.undeclare()


__all__ = ["TickAnswers"]
