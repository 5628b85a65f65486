"""The navigator's configuration sections: goal, progress, path tracking and its behaviours.

Everything :class:`services.local_planner.navigator.Navigator` decides around the
DWA: when the goal is reached, when to replan or give up (Nav2's progress
checker, adapted), how a path is tracked, and the named behaviours beyond the
paper, each with an ``enabled`` switch (speed caps, rotate in place, recovery,
footprint fitting, the traditional DWA's look-ahead).
"""

from typing import Annotated

from msgspec import Meta

from services.local_planner.config.dwa_sections import NonNegative, Positive, Section, doc


class ProgressConfig(Section, frozen=True):
    """When to ask for a new global plan, and when to give up (Nav2's progress checker)."""

    distance_m: Annotated[
        float, Positive, doc("Nav2's SimpleProgressChecker default: 0.5 m of progress ...")
    ] = 0.5
    window_s: Annotated[float, Positive, doc("... within 10 s, else replan.")] = 10.0
    blocked_patience_s: Annotated[
        float,
        NonNegative,
        doc("Braking with nothing admissible this long (20 periods) triggers a replan."),
    ] = 2.0
    max_replans: Annotated[
        int, Meta(ge=0), doc("Past this many replans the navigator gives up as stuck.")
    ] = 20
    max_stalls: Annotated[
        int,
        Meta(ge=1),
        doc(
            """No progress this many times within distance_m of the first stall: stuck
            (each stall already cost a replan and a recovery)."""
        ),
    ] = 4


class TrackingConfig(Section, frozen=True):
    """Which node of a path the robot is heading for."""

    acceptance_radius_cells: Annotated[
        float, Positive, doc("A node is reached within this many cells (half a cell).")
    ] = 0.5
    nearest_search_nodes: Annotated[
        int,
        Meta(ge=1),
        doc("A dense cell path's nearest node advances at most this many nodes a period."),
    ] = 8


class LookaheadConfig(Section, frozen=True):
    """Addition, traditional DWA: aim a little ahead along the unpruned cell path."""

    enabled: Annotated[
        bool,
        doc(
            """Addition: at speed the traditional DWA's turning radius v/w_max (4.3 m at
            1.5 m/s) is far larger than the node spacing, so aiming at the very next node
            misses nodes and circles back; a carrot ahead along the path, the farthest
            node up to it seen with room (never through an obstacle corner), keeps it on
            the path.  Off: node by node, as the paper's baseline."""
        ),
    ] = True
    distance_m: Annotated[float, Positive, doc("How far ahead along the path.")] = 2.0


class SensingSpeedCapConfig(Section, frozen=True):
    """Addition: no faster than the robot can stop within what its sensor sees."""

    enabled: Annotated[
        bool,
        doc(
            """Addition: braking from v takes v²/(2a) metres while an obstacle first seen at
            the edge of the detection disc closes in; at the paper's 1.5 m/s and 0.5 m/s²
            the stop takes 2.25 m of the 2.5 m radius, so an obstacle that appears ahead
            and turns toward the robot cannot be avoided."""
        ),
    ] = True
    assumed_obstacle_speed_mps: Annotated[
        float,
        NonNegative,
        doc("The fastest a moving obstacle is assumed to close in (the paper's: 0.4 m/s)."),
    ] = 0.5


class PassageMarginConfig(Section, frozen=True):
    """Addition: the safety margin gives way in one-cell passages, and the speed follows."""

    enabled: Annotated[
        bool,
        doc(
            """Addition: with small cells or a large footprint the margin alone closes every
            one-cell passage (0.5 m cells, a 0.15 m robot: 0.25 m = 0.25 m), so it shrinks
            to half the slack (cell/2 − radius)/2, and the speed drops to what poses
            checked every rollout step still cover.  For the paper's 1 m cells and point
            robot nothing changes."""
        ),
    ] = True
    min_margin_m: Annotated[float, Positive, doc("The margin never shrinks below this.")] = 0.01
    assumed_obstacle_speed_mps: Annotated[
        float, NonNegative, doc("See sensing_speed_cap.assumed_obstacle_speed_mps.")
    ] = 0.5
    min_speed_mps: Annotated[float, Positive, doc("The speed cap never drops below this.")] = 0.1
    from_route: Annotated[
        bool,
        doc(
            """Addition, improved DWA with the room path: the margin gives way only where the
            route needs it.  When the room path of a plan keeps radius + the full margin in
            every cell, that plan keeps the full margin and no passage speed cap; a robot
            wider than a cell (0.25 m cells, a 0.2 m radius) would otherwise cross the
            whole map at the 0.1 m/s floor for one-cell passages it cannot use anyway."""
        ),
    ] = True


class RotateInPlaceConfig(Section, frozen=True):
    """Addition: far off the target, brake while turning toward it, then turn in place."""

    enabled: Annotated[
        bool,
        doc(
            """Addition, both variants: at speed the turning radius v/w_max (4.3 m at
            1.5 m/s) is larger than the cells the robot must turn in, so turning on the move
            toward a target far off its heading ends against an obstacle or in circles.
            The DWA then samples only the slowest speed of its window (v = 0, w ≠ 0 is a
            unicycle motion)."""
        ),
    ] = True
    threshold_deg: Annotated[
        float, Positive, doc("Beyond this angle to the target the robot rotates in place.")
    ] = 60.0


class RecoveryConfig(Section, frozen=True):
    """Addition: after a no-progress replan, turn away from the nearest obstacle and back off."""

    enabled: Annotated[
        bool,
        doc(
            """Addition (Nav2's recovery behaviours, adapted): a robot that made no progress
            is usually wedged against an obstacle corner, where every forward arc grazes it,
            and a new plan from the same pose is the same plan.  So it first turns in place
            to face away from the nearest obstacle (the clearance field's gradient) and
            backs off along that heading; a moving obstacle near cuts it short."""
        ),
    ] = True
    aligned_deg: Annotated[
        float, Positive, doc("The turn ends within this angle of the escape heading.")
    ] = 10.0
    distance_m: Annotated[float, Positive, doc("The back-off's length after the turn.")] = 0.5
    speed_mps: Annotated[float, Positive, doc("The back-off's top speed.")] = 0.3


class FootprintFittingConfig(Section, frozen=True):
    """Addition, improved DWA: pruned segments a robot of radius r cannot follow are refined."""

    enabled: Annotated[
        bool,
        doc(
            """Addition: redundant-node deletion (section 4.2.1) tests segments for a point;
            a segment passing closer than the robot's radius to a blocked cell is replaced
            by the global path between its ends, pruned greedily with the same test."""
        ),
    ] = True
    room_path: Annotated[
        bool,
        doc(
            """Addition: where the global path runs through cells whose centre is within
            radius + margin of a blocked cell (a wall-hugging path on cells smaller than
            the robot), the refinement follows instead the shortest path through cells
            with that room, within a band around the global path; without it the robot is
            sent to nodes it cannot reach (0.25 m cells, a 0.2 m robot: stuck just past a
            0.75 m door)."""
        ),
    ] = True


class SubgoalRoomConfig(Section, frozen=True):
    """Addition, improved DWA: a sub-goal is left only once the next one is in sight with room."""

    enabled: Annotated[
        bool,
        doc(
            """Addition, for a robot with a footprint: the tracker reaches a sub-goal within
            its acceptance radius (half a cell); a 0.3 m robot that turns toward the next
            sub-goal from there, at a right-angle corner of a one-cell corridor, aims across
            the inner corner and wedges its footprint against it.  So a sub-goal within the
            acceptance radius counts as reached only once the segment from the robot to the
            next one keeps the robot's radius clear (unless even the segment from the
            sub-goal itself does not); a sub-goal passed along its segment is left as
            before.  Not for the point robot: there it only delays the turn (paper 30×30:
            94 → 153 s), as the robot circles a sub-goal by an obstacle corner."""
        ),
    ] = True


class RestingObstaclesConfig(Section, frozen=True):
    """Addition: a replan routes around moving obstacles that stand still (a parked robot)."""

    enabled: Annotated[
        bool,
        doc(
            """Addition: the global planner sees only cells, so a replan after no progress
            sends the robot through a moving obstacle at rest (another robot parked at its
            goal) again and again. With this on, a replan also blocks, for that plan only,
            the cells that obstacles slower than max_speed_mps cover now."""
        ),
    ] = True
    max_speed_mps: Annotated[
        float, NonNegative, doc("An obstacle at most this fast counts as at rest.")
    ] = 0.05


class CooperationConfig(Section, frozen=True):
    """Addition (fleets): predict the other robots from the trajectories they announce."""

    enabled: Annotated[
        bool,
        doc(
            """Addition: every robot publishes its chosen local trajectory (LocalPlan);
            with this on, a robot's DWA predicts another robot along its latest announced
            trajectory while it is fresh (also beyond the sensor's range), and from
            constant velocity otherwise; off, the others are anonymous moving discs."""
        ),
    ] = True
    fresh_s: Annotated[
        float,
        Positive,
        doc("An announced trajectory older than this (simulated s) is not used."),
    ] = 0.5
    priority_margin_m: Annotated[
        float,
        NonNegative,
        doc(
            """Right of way: a robot keeps this much more distance from a robot of higher
            priority (earlier in the fleet's file) than the clearance critic asks."""
        ),
    ] = 0.1
    match_slack_m: Annotated[
        float,
        NonNegative,
        doc(
            """A sensed disc within this (plus the robot's radius) of where a robot's
            announcement puts it now is that robot (predicted from its announcement)."""
        ),
    ] = 0.3
    brake_legs: Annotated[
        int,
        Meta(ge=1),
        doc("Straight legs of the 'it brakes now' prediction of a robot before it stands."),
    ] = 4
    near_m: Annotated[
        float,
        Positive,
        doc(
            """A recovery (turn and back off) goes on beside robots that stand; one
            announcing motion from within this ends it (the DWA decides then).  A robot
            without progress drives round an obstacle at rest within this (detour)."""
        ),
    ] = 3.0
    yield_s: Annotated[
        float,
        NonNegative,
        doc(
            """The deadlock rule: a robot without progress that has a robot of higher
            priority within near_m gives way: for this long it drives back to where it was
            yield_distance_m ago (away from that robot), then follows its path again; the
            higher one does not yield.  0: no yielding, and no detour round a robot at
            rest (behaviours.detour: its legs get progress.window_s each)."""
        ),
    ] = 4.0
    yield_distance_m: Annotated[
        float, Positive, doc("How far back along its own track a yielding robot drives.")
    ] = 1.0


class NavigatorConfig(Section, frozen=True):
    """The decision loop around the DWA and its behaviours."""

    goal_tolerance_m: Annotated[
        float,
        Positive,
        doc(
            """The goal is reached within this of the goal point, by default its cell
            centre (under a third of 1 m)."""
        ),
    ] = 0.3
    goal_heading_tolerance_deg: Annotated[
        float,
        Positive,
        doc(
            """With a goal heading, the robot turns in place at the goal until it is within
            this angle of it (then reached)."""
        ),
    ] = 5.0
    progress: ProgressConfig = ProgressConfig()
    tracking: TrackingConfig = TrackingConfig()
    lookahead: LookaheadConfig = LookaheadConfig()
    sensing_speed_cap: SensingSpeedCapConfig = SensingSpeedCapConfig()
    passage_margin: PassageMarginConfig = PassageMarginConfig()
    rotate_in_place: RotateInPlaceConfig = RotateInPlaceConfig()
    recovery: RecoveryConfig = RecoveryConfig()
    footprint_fitting: FootprintFittingConfig = FootprintFittingConfig()
    subgoal_room: SubgoalRoomConfig = SubgoalRoomConfig()
    resting_obstacles: RestingObstaclesConfig = RestingObstaclesConfig()
    cooperation: CooperationConfig = CooperationConfig()
