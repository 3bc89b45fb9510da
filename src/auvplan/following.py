"""The whale-following primitives' trackers (thesis 5.3): waitForTarget and followTarget
(mission/primitives/) ask a tracker for each step; this module holds the thesis tracker.

- thesis (WhaleFollower): the last sightings (WorldModel.whale); the track is lost after
  `track_timeout` steps unseen; the follow policy is the relative whale MDP solved for the
  estimated course, re-solved when the estimate changes, and when the visibility the
  camera measures (camera_range_factor k, turbid water) moves by more than
  VISIBILITY_HYSTERESIS from the k of the policy: the policy is then planned with the
  range k * range and the stand-off band that range covers (adapter/whale.py), and when
  the vehicle's speed factor f changes (a thruster loss: forward moves planned at their
  slowed energy E_f).
- belief (following_belief.BeliefFollower): planned on the world model's particle filter.

Both trackers (registry: trackers.py) stay inside the mission area and never move within
SAFETY_RADIUS of where the whale is predicted (thesis: last sighting and velocity; belief:
the mean's cell). Outside followTarget (the way back to the start) the executive steers
clear of the whale with `evade` (a predicted cell) or, when the world model keeps a
belief, `evade_belief` (its particles a step on).
"""

from __future__ import annotations

import numpy as np

from auvplan.adapter.adapter import MissionAdapter
from auvplan.adapter.whale import VISIBILITY_HYSTERESIS, WhalePolicy
from auvplan.mission.mission import Mission
from auvplan.mission.primitives import Decision, Primitive
from auvplan.mission.schema import WhaleMission
from auvplan.vehicle import VehicleState
from auvplan.world.grid import Cell, SimpleAction, action_effect, chebyshev
from auvplan.world.model import WhaleTrack, WorldModel
from auvplan.world.whale_belief import WhaleBelief
from auvplan.world.whale_course import CourseFilter

SAFETY_RADIUS = 1  # followTarget never moves within this Chebyshev distance of the whale


def nominal_cell(cell: Cell, heading: int, action: int) -> Cell:
    """The cell `action` moves to from `cell` facing `heading`, in still water (a turn or
    hover: `cell` itself)."""
    delta, _ = action_effect(action, heading)
    return (cell[0] + int(delta[0]), cell[1] + int(delta[1]), cell[2] + int(delta[2]))


def evade(vehicle: VehicleState, whale: Cell, preferred: int, inside: object) -> int:
    """`preferred` unless it ends within SAFETY_RADIUS + 1 of the whale; then the move that
    gets farthest from it (the preferred one first among equals)."""

    def after(a: int) -> Cell:
        nxt = nominal_cell(vehicle.cell, vehicle.heading, a)
        return nxt if inside(nxt) else vehicle.cell  # type: ignore[operator]

    if chebyshev(after(preferred), whale) > SAFETY_RADIUS + 1:
        return preferred
    order = [preferred] + [int(a) for a in SimpleAction if a != preferred]
    return max(order, key=lambda a: chebyshev(after(a), whale))


BELIEF_RISK = 0.02  # evade_belief: the chance of ending near the whale one cell of detour is worth


def evade_belief(vehicle: VehicleState, belief: WhaleBelief, preferred: int, inside: object) -> int:
    """The action of least cost, the chance of ending near the whale against the detour
    from where `preferred` ends (the preferred first among equals, then hovering):

        a = argmin_a  r(a) / BELIEF_RISK + |end(a) - end(preferred)|_1,

    r(a) the belief's chance that the whale a step on is within SAFETY_RADIUS of the cell
    end(a) that a ends in (a move out of the world ends where the vehicle is). A cell of
    detour is worth a BELIEF_RISK lower chance: the vehicle steers off a whale the belief
    places next to its path (r near 1), and waits or goes on through a wide belief that puts
    a few per cent near every cell (the whale unseen for long), where steering off every
    few per cent would walk it away from its goal. The belief's particles, not its mean: a
    mean that lags the whale (a corner, a run of misses) must not walk the vehicle into it."""
    order = list(dict.fromkeys([preferred, int(SimpleAction.HOVER), *map(int, SimpleAction)]))
    cells = [nominal_cell(vehicle.cell, vehicle.heading, a) for a in order]
    ends = np.asarray(
        [c if inside(c) else vehicle.cell for c in cells],  # type: ignore[operator]
        dtype=np.int64,
    )
    risk = belief.share_near(ends, SAFETY_RADIUS)
    detour = np.abs(ends - ends[0]).sum(axis=1)
    return order[int(np.argmin(risk / BELIEF_RISK + detour))]


class WhaleFollower:
    """The whale primitives: waitForTarget holds station until the camera perceives the
    whale; followTarget follows it with the adapter's relative policy, inside the mission
    area and never next to the whale's predicted cell, until the track is lost (no sighting
    for `track_timeout` steps) or the whale has been followed for `follow_steps` steps."""

    def __init__(self, mission: Mission, adapter: MissionAdapter, record: object) -> None:
        self.mission = mission
        self.adapter = adapter
        self.record = record
        self.course = CourseFilter()
        self.policy: WhalePolicy | None = None
        self.policy_range_factor = 1.0  # the visibility k the policy was planned with
        self.policy_speed_factor = 1.0  # the speed factor f the policy was planned with
        self.first_perceived_step: int | None = None
        self.tracking_steps = 0
        self.lost_step: int | None = None
        self.failure: str | None = None

    def wait(self, prim: Primitive, model: WorldModel, taken: int) -> Decision | None:
        """waitForTarget: hover until the whale is perceived (None: it is); fail after the
        primitive's `steps` (else the mission's wait_timeout)."""
        if model.whale is not None:
            return None
        m = self.mission.spec.mission
        assert isinstance(m, WhaleMission)
        limit = int(prim.params.get("steps") or m.wait_timeout)
        if taken > limit:
            self.failure = f"the whale did not come into the camera's view in {taken - 1} steps"
            return Decision(None, prim.describe())
        return Decision(int(SimpleAction.HOVER), prim.describe())

    def follow(
        self, prim: Primitive, vehicle: VehicleState, model: WorldModel, step: int
    ) -> Decision | None:
        """followTarget: one step of the relative policy (None: the track is lost, after
        `track_timeout` steps unseen, or `follow_steps` are done)."""
        m = self.mission.spec.mission
        assert isinstance(m, WhaleMission)
        track = model.whale
        if track is None or step - track.step > m.track_timeout:
            self.lost_step = step
            model.lose_whale()
            return None
        if self.tracking_steps >= m.follow_steps:
            return None
        self._ensure_policy(track, step, vehicle.camera_range_factor, vehicle.speed_factor)
        return Decision(self._follow_action(vehicle, track.predict(step)), prim.describe())

    def _ensure_policy(
        self, track: WhaleTrack, step: int, range_factor: float = 1.0, speed_factor: float = 1.0
    ) -> None:
        """Ask the adapter for a follow policy when the filtered course changes beyond its
        hysteresis (world/whale_course.py), not at every jump of the raw estimate, when
        the visibility `range_factor` moved by more than VISIBILITY_HYSTERESIS from the
        policy's, or when the speed factor is not the policy's (one request when several
        happen: the course cause first)."""
        course = self.course.update(track.velocity, track.step)
        k_moved = abs(range_factor - self.policy_range_factor) > VISIBILITY_HYSTERESIS
        f_moved = abs(speed_factor - self.policy_speed_factor) > 1e-9
        if course is None and not k_moved and not f_moved and self.policy is not None:
            return
        assert self.course.course is not None
        k = range_factor if (k_moved or self.policy is None) else self.policy_range_factor
        if self.policy is None:
            cause = "whale perceived: follow policy"
        elif course is not None:
            cause = f"whale course estimate changed to {self.course.course.describe()}"
        else:
            cause = ""
        if k_moved:
            cause = (cause + "; " if cause else "") + self._visibility_cause(k)
        if f_moved and self.policy is not None:
            cause = (cause + "; " if cause else "") + (
                f"the thrusters left give {speed_factor:.0%} of the cruise speed: "
                "follow policy with the reduced speed"
            )
        self.policy, record = self.adapter.whale_policy(
            self.course.course, cause, step, k, speed_factor
        )
        self.policy_range_factor = k
        self.policy_speed_factor = speed_factor
        self.record(record)  # type: ignore[operator]

    def _visibility_cause(self, k: float) -> str:
        camera = self.mission.camera
        r = (camera.range_cells if camera is not None else 0.0) * k
        m = self.mission.spec.mission
        assert isinstance(m, WhaleMission)
        from auvplan.mission.events.visibility_changes import standoff_in_range

        lo, hi = standoff_in_range(m.standoff, r)
        return (
            f"visibility changed to {k:.2f}x: camera range {r:.2f} cells, "
            f"follow policy with stand-off band [{lo}, {hi}]"
        )

    def _follow_action(self, vehicle: VehicleState, whale: Cell) -> int:
        assert self.policy is not None
        rel = (vehicle.cell[0] - whale[0], vehicle.cell[1] - whale[1], vehicle.cell[2] - whale[2])
        return self._guard(vehicle, self.policy.action(rel, vehicle.heading), whale)

    def _guard(self, vehicle: VehicleState, a: int, whale: Cell) -> int:
        """One step of following: `a`, or hover when `a` would leave the mission area or
        come within SAFETY_RADIUS of the whale's predicted cell `whale`."""
        nxt = nominal_cell(vehicle.cell, vehicle.heading, a)
        area = self.mission.spec.mission.area  # type: ignore[union-attr]
        inside = all(area.lo[i] <= nxt[i] <= area.hi[i] for i in range(3))
        self.tracking_steps += 1
        if not inside or chebyshev(nxt, whale) <= SAFETY_RADIUS:
            return int(SimpleAction.HOVER)
        return a
