"""The whale belief (a particle filter), planning on it (QMDP, POMCP), and the belief tracker
against cases whose answer is known."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from auvplan.adapter.belief_tracking import (
    course_index,
    course_models,
    detection_chance,
    hold_confidence,
    qmdp_action,
)
from auvplan.following import evade_belief
from auvplan.mdp.pomcp import pomcp
from auvplan.mission.mission import Mission, load_mission
from auvplan.mission.schema import parse_mission
from auvplan.sim.runner import run_mission
from auvplan.vehicle import VehicleState
from auvplan.world.grid import SimpleAction
from auvplan.world.perception import Camera
from auvplan.world.whale_belief import WhaleBelief, WhaleMotionModel
from whale_helpers import belief_at

EVERYWHERE = Camera(range_cells=100.0, fov_deg=360.0, detection_prob=1.0)


def test_perfect_detection_converges_to_the_true_state() -> None:
    """A whale swimming straight at 0.5 cells a step, seen every step: the belief's mean
    and velocity converge to the truth and its spread shrinks below a cell."""
    belief = WhaleBelief(2000, seed=1, motion=WhaleMotionModel(0.0, 0.05, 1.0))
    truth = np.array([5.0, 10.0, 5.0])
    v = np.array([0.5, 0.0, 0.0])
    for step in range(40):
        if step:
            belief.predict()
        cell = tuple(int(c) for c in np.floor(truth))
        belief.update(EVERYWHERE, (0, 0, 0), 0, cell)  # type: ignore[arg-type]
        truth = truth + v
    truth = truth - v
    assert np.abs(belief.mean - np.floor(truth)).max() < 1.0
    assert np.abs(belief.mean_velocity - v).max() < 0.15
    assert belief.spread < 1.0


def test_with_no_detections_the_spread_grows_as_the_motion_model_says() -> None:
    """With no turns and no noise, particles keep their first velocity: course uniform,
    speed U(0, 1), start uniform in the cell. So spread_k^2 = 3/12 + k^2 E[s^2] =
    1/4 + k^2 / 3."""
    belief = WhaleBelief(40_000, seed=2, motion=WhaleMotionModel(0.0, 0.0, 1.0))
    belief.start((15, 15, 15))
    for k in range(1, 9):
        belief.predict()
        assert belief.spread == pytest.approx(np.sqrt(0.25 + k * k / 3.0), rel=0.03)


def test_a_non_detection_in_view_lowers_the_weight_of_particles_in_view() -> None:
    """The likelihood of a miss is 1 - P_d for a particle in view, 1 out of it."""
    camera = Camera(range_cells=50.0, fov_deg=180.0, detection_prob=0.6)
    belief = WhaleBelief(1000, seed=3)
    belief.start((10, 10, 10))
    belief.pos[:, 0] = np.where(np.arange(1000) < 500, 14.0, 6.0)  # half east, half west
    belief.update(camera, (10, 10, 10), 1, None)  # heading E: the east half is in view
    east, west = belief.w[:500], belief.w[500:]
    assert east == pytest.approx(np.full(500, east[0]))
    assert east[0] / west[0] == pytest.approx(0.4)
    assert belief.w.sum() == pytest.approx(1.0)


def test_a_turn_bends_the_course_by_at_most_turn_deg_and_keeps_the_speed() -> None:
    """turn_prob 1, no wobble: every particle turns each step by an angle in
    [-turn_deg, turn_deg], at the same speed."""
    belief = WhaleBelief(5000, seed=9, motion=WhaleMotionModel(1.0, 0.0, 1.0, turn_deg=45.0))
    belief.start((15, 15, 15))
    before = belief.vel.copy()
    belief.predict()
    angle = np.degrees(
        np.arctan2(belief.vel[:, 1], belief.vel[:, 0]) - np.arctan2(before[:, 1], before[:, 0])
    )
    angle = (angle + 180.0) % 360.0 - 180.0
    assert np.abs(angle).max() <= 45.0 + 1e-9
    assert np.abs(angle).max() > 40.0  # the whole range is drawn
    assert np.linalg.norm(belief.vel, axis=1) == pytest.approx(np.linalg.norm(before, axis=1))


def test_the_first_sighting_is_weighed_by_the_looks_that_saw_nothing() -> None:
    """A camera that never misses (P_d = 1, range 5) looked east from (10, 10, 10) for three
    steps and saw nothing; then it sees the whale at (15, 10, 10), on the edge of its range.
    A particle's weight is prod_k (1 - [round(p - k v) in view]): a whale swimming east
    would have been in view a step before, so the courses that keep weight are those whose
    past lay beyond the range: from the east, or fast across. Without the looks, every
    course is kept."""
    camera = Camera(range_cells=5.0, fov_deg=180.0, detection_prob=1.0)
    belief = WhaleBelief(4000, seed=10, motion=WhaleMotionModel(0.0, 0.0, 1.0, memory=3))
    for _ in range(3):
        belief.update(camera, (10, 10, 10), 1, None)
    assert not belief.started and len(belief.looks) == 3
    belief.update(camera, (10, 10, 10), 1, (15, 10, 10))
    assert belief.started and not belief.looks
    fresh = WhaleBelief(4000, seed=10, motion=WhaleMotionModel(0.0, 0.0, 1.0, memory=3))
    fresh.update(camera, (10, 10, 10), 1, (15, 10, 10))

    def past_in_view(b: WhaleBelief, k: int) -> float:
        past = np.rint(b.pos - k * b.vel).astype(np.int64)
        return float(camera.in_view_many((10, 10, 10), 1, past).mean())

    for k in (1, 2, 3):  # the pasts in view are gone, but for the resampling's jitter
        assert past_in_view(belief, k) < 0.2 < 0.4 < past_in_view(fresh, k)
    assert belief.mean_velocity[0] < -0.2  # from the east, on average
    assert abs(fresh.mean_velocity[0]) < 0.05


def test_particles_stay_in_the_world() -> None:
    belief = WhaleBelief(500, seed=4, bounds=(10, 10, 10))
    belief.start((9, 9, 9))
    for _ in range(30):
        belief.predict()
    assert belief.pos.min() >= 0.0 and belief.pos.max() <= 9.0


def test_a_particle_at_the_edge_turns_along_it_the_way_its_course_leaned() -> None:
    """World of 10 cells (edges at 0 and 9), no turns, no wobble: particles at y = 8.8
    swimming north-west (-0.3, 0.5) cross the edge y = 9, are put back on it and swim west
    along it at their speed (0.583); north-east ones swim east; head-on ones (0, 0.5) turn
    to either side, about half each."""
    still = WhaleMotionModel(0.0, 0.0, 1.0)

    def after_a_step(vx: float) -> WhaleBelief:
        belief = WhaleBelief(2000, seed=5, motion=still, bounds=(10, 10, 10))
        belief.start((5, 8, 5))
        belief.pos[:] = (5.0, 8.8, 5.0)
        belief.vel[:] = (vx, 0.5, 0.0)
        belief.predict()
        return belief

    speed = np.hypot(0.3, 0.5)
    for vx, side in ((-0.3, -1.0), (0.3, 1.0)):
        b = after_a_step(vx)
        assert np.allclose(b.pos[:, 1], 9.0) and np.allclose(b.pos[:, 0], 5.0 + vx)
        assert np.allclose(b.vel, (side * speed, 0.0, 0.0))
    head_on = after_a_step(0.0)
    assert np.allclose(np.abs(head_on.vel[:, 0]), 0.5) and np.allclose(head_on.vel[:, 1], 0.0)
    assert 0.4 < float(np.mean(head_on.vel[:, 0] > 0)) < 0.6


def test_the_filter_is_deterministic_for_a_seed() -> None:
    def run(seed: int) -> np.ndarray:
        b = WhaleBelief(300, seed=seed)
        b.start((5, 5, 5))
        for _ in range(10):
            b.predict()
            b.update(EVERYWHERE, (0, 0, 0), 0, None)
        return b.pos

    assert np.array_equal(run(7), run(7)) and not np.array_equal(run(7), run(8))


def test_qmdp_on_a_sure_belief_is_the_mdp_policy() -> None:
    """With every particle on one state, QMDP without the information bonus takes the
    relative whale MDP's greedy action for that state."""
    mission = load_mission("whale-p50-belief")
    models = course_models(mission, mission.spec.adapter, 0, 0)
    belief = belief_at(50, 5, (12.0, 10.0, 10.0), (0.5, 0.0, 0.0))
    camera = mission.camera
    assert camera is not None
    b = int(course_index(belief.vel[:1])[0])
    for vehicle, heading in [((8, 10, 10), 1), ((12, 14, 9), 2), ((15, 10, 10), 3)]:
        s = models.states(vehicle, heading, belief.pos[:1])[0]
        want = int(np.argmax(models.Q[b, s]))
        assert qmdp_action(models, belief, vehicle, heading, camera, 0.0) == want


def test_detection_chance_over_one_step_is_the_weight_in_view_times_p_d() -> None:
    """P_1(detect | a) = P_d * the weight of the particles, moved one step, in view from
    the pose a leads to: computed here particle by particle with Camera.in_view."""
    from auvplan.world.grid import N_ACTIONS, action_effect

    camera = Camera(range_cells=4.0, fov_deg=120.0, detection_prob=0.5)
    belief = WhaleBelief(300, seed=11)
    belief.start((10, 10, 10))
    for _ in range(3):
        belief.predict()
    vehicle, heading = (8, 10, 10), 1
    got = detection_chance(belief, vehicle, heading, camera, horizon=1)
    for a in range(N_ACTIONS):
        delta, h = action_effect(a, heading)
        cell = (int(vehicle[0] + delta[0]), int(vehicle[1] + delta[1]), int(vehicle[2] + delta[2]))
        ahead = np.rint(belief.pos + belief.vel).astype(int)
        want = 0.5 * sum(
            w for w, p in zip(belief.w, ahead, strict=True) if camera.in_view(cell, int(h), p)
        )
        assert got[a] == pytest.approx(want)


def test_detection_chance_over_two_steps_is_the_best_continuation() -> None:
    """P_2(detect | a) = max_a2 [1 - sum_i w_i (1 - P_d v1_i)(1 - P_d v2_i)], brute force."""
    from auvplan.world.grid import N_ACTIONS, action_effect

    camera = Camera(range_cells=3.0, fov_deg=90.0, detection_prob=0.4)
    belief = WhaleBelief(200, seed=12)
    belief.start((10, 10, 10))
    belief.predict()
    vehicle, heading = (9, 8, 10), 0
    got = detection_chance(belief, vehicle, heading, camera, horizon=2)
    for a in range(N_ACTIONS):
        d1, h1 = action_effect(a, heading)
        c1 = np.asarray(vehicle) + d1
        v1 = camera.sees(np.rint(belief.pos + belief.vel).astype(int) - c1, int(h1))
        best = 0.0
        for a2 in range(N_ACTIONS):
            d2, h2 = action_effect(a2, int(h1))
            v2 = camera.sees(np.rint(belief.pos + 2 * belief.vel).astype(int) - (c1 + d2), int(h2))
            best = max(best, 1.0 - float(belief.w @ ((1 - 0.4 * v1) * (1 - 0.4 * v2))))
        assert got[a] == pytest.approx(best)
    assert (got >= detection_chance(belief, vehicle, heading, camera, horizon=1) - 1e-12).all()


def test_hold_confidence_is_the_chance_of_a_detection_at_every_step_holding_station() -> None:
    """sum_i w_i prod_t P_d [p_i + t v_i in view from the pose held]: half the weight on a
    particle that stays in view for two steps, half on one that leaves it after one."""
    camera = Camera(range_cells=5.0, fov_deg=180.0, detection_prob=0.5)
    # the second is at 15, then 16
    belief = belief_at(2, 14, [(10.0, 13.0, 10.0), (10.0, 14.0, 10.0)], [(0, 0, 0), (0, 1.0, 0)])
    belief.w[:] = 0.5
    assert hold_confidence(belief, (10, 10, 10), 0, camera, 1) == pytest.approx(0.5 * 0.5 * 2)
    assert hold_confidence(belief, (10, 10, 10), 0, camera, 2) == pytest.approx(0.5 * 0.25)
    assert hold_confidence(belief, (10, 10, 10), 2, camera, 1) == 0.0  # facing away


def test_energy_slack_takes_the_cheapest_action_near_the_best() -> None:
    """slack 0: QMDP's argmax; otherwise the action of least energy among those within
    slack * hold_confidence of the best value: hover under a huge slack, the cheapest of
    the near-best under a small one, and the argmax when holding station would lose the
    whale (confidence 0)."""
    mission = load_mission("whale-p50-belief")
    models = course_models(mission, mission.spec.adapter, 0, 0)
    camera = mission.camera
    assert camera is not None
    belief = belief_at(50, 13, (10.0, 13.0, 10.0), (0.0, 0.5, 0.0))
    vehicle, heading = (10, 8, 10), 0  # 5 cells behind the whale, facing it
    energy = mission.energy.step_energy(np.arange(7), heading)
    b = int(course_index(belief.vel[:1])[0])
    q = models.Q[b, models.states(vehicle, heading, belief.pos[:1])[0]]
    best = int(np.argmax(q))
    assert best != 6  # the MDP closes in
    assert qmdp_action(models, belief, vehicle, heading, camera) == best
    assert qmdp_action(models, belief, vehicle, heading, camera, energy=energy) == best
    conf = hold_confidence(belief, vehicle, heading, camera, 1)
    assert conf == pytest.approx(camera.detection_prob)  # in view at 13.5 and 14
    assert qmdp_action(models, belief, vehicle, heading, camera, energy=energy, slack=1e6) == 6
    gap = float(np.sort(q)[-1] - np.sort(q)[-2])
    slack = 0.5 * gap / conf + 1e-9
    near = np.flatnonzero(q >= q.max() - slack * conf)
    want = int(near[np.argmin(energy[near])])
    assert qmdp_action(models, belief, vehicle, heading, camera, energy=energy, slack=slack) == want
    # facing away, holding station sees nothing: no slack, whatever its size
    away = qmdp_action(models, belief, vehicle, 2, camera)
    assert qmdp_action(models, belief, vehicle, 2, camera, energy=energy, slack=1e6) == away


def test_pomcp_listens_before_opening_a_door_in_the_tiger_problem() -> None:
    """Kaelbling, Littman & Cassandra's tiger: listen (-1, hears the tiger's side right with
    p = 0.85), open the door without the tiger (+10) or with it (-100). From the uniform
    belief, listening is optimal; after two agreeing hearings of 'left', open right."""

    def tiger(s: int, a: int, rng: np.random.Generator) -> tuple[int, object, float, bool]:
        if a == 0:  # listen
            heard = s if rng.random() < 0.85 else 1 - s
            return s, heard, -1.0, False
        door = a - 1
        return s, None, (-100.0 if door == s else 10.0), True

    rng = np.random.default_rng(0)
    first = pomcp(tiger, [0, 1] * 50, 3, lambda s: 0, rng, gamma=0.95, simulations=4000, depth=6)
    assert first.action == 0
    # after two hearings of 'left' (0): P(tiger left) = 0.85^2 / (0.85^2 + 0.15^2) = 0.97
    left_heavy = [0] * 97 + [1] * 3
    later = pomcp(tiger, left_heavy, 3, lambda s: 0, rng, gamma=0.95, simulations=4000, depth=6)
    assert later.action == 2  # open the right door


@pytest.mark.parametrize("level", [100, 50, 25])
def test_belief_scenarios_follow_the_whale_safely(level: int) -> None:
    log = run_mission(load_mission(f"whale-p{level}-belief"))
    assert log.whale is not None and log.whale["tracker"] == "belief"
    assert log.outcome == "completed", log.reason
    assert "hit the whale" not in log.reason
    assert (
        log.whale["belief"] and log.whale["belief"][0]["step"] == log.whale["first_perceived_step"]
    )
    assert any("particles" in b for b in log.whale["belief"])
    area = load_mission(f"whale-p{level}-belief").spec.mission.area  # type: ignore[union-attr]
    for r in log.step_records:
        if r.primitive.startswith("followTarget"):
            assert all(area.lo[i] <= r.cell[i] <= area.hi[i] for i in range(3))


def _follow_until_second_sighting(hold: bool) -> list[Any]:
    """followTarget's steps of whale-p50-belief, seed 48, from the first sighting up to the
    second (the camera misses the whale for eight looks after the first)."""
    mission = load_mission("whale-p50-belief")
    data = mission.spec.model_dump(mode="json")
    data["mission"]["belief"]["hold_until_course"] = hold
    log = run_mission(Mission(parse_mission(data, "whale-p50-belief"), "hold"), seed=48)
    follow = [r for r in log.step_records if r.primitive.startswith("followTarget")]
    seen = [i for i, r in enumerate(follow) if r.whale_perceived]
    assert len(seen) >= 2 or not hold
    return follow[: seen[1]] if len(seen) >= 2 else follow


def test_with_one_sighting_the_vehicle_holds_the_pose_it_saw_the_whale_from() -> None:
    """hold_until_course: until the second sighting every followTarget step is a hover, at
    the cell and heading of the first; without it the vehicle plans on the belief and moves
    (seed 48 at 50 %: it turns after the belief's weight and loses the whale)."""
    held = _follow_until_second_sighting(True)
    assert len(held) >= 3
    assert {r.action for r in held} == {"hover"}
    assert {(r.cell, r.heading) for r in held} == {(held[0].cell, held[0].heading)}
    planned = _follow_until_second_sighting(False)
    assert any(r.action != "hover" for r in planned)


def test_evade_belief_backs_away_from_where_the_particles_will_be() -> None:
    """Particles at (9, 12, 10) swimming +x at 0.5 a step: moving from (10, 13, 10) south
    into (10, 12, 10) ends next to the whale a step on (chance 1, cost 1 / 0.02 = 50), so
    evade_belief takes the action of least cost: backward, to (10, 14, 10), two cells off
    the whale's row (chance 0, a detour of 2; staying put is next to the whale too); far
    from the whale the preferred action stands."""
    belief = belief_at(100, 0, (9.0, 12.0, 10.0), (0.5, 0.0, 0.0))
    south = 2
    near = VehicleState(cell=(10, 13, 10), heading=south, battery_wh=100.0, capacity_wh=100.0)
    assert evade_belief(near, belief, int(SimpleAction.FORWARD), lambda c: True) == int(
        SimpleAction.BACKWARD
    )
    far = VehicleState(cell=(20, 20, 10), heading=south, battery_wh=100.0, capacity_wh=100.0)
    assert evade_belief(far, belief, int(SimpleAction.FORWARD), lambda c: True) == int(
        SimpleAction.FORWARD
    )


def test_evade_belief_goes_on_through_a_few_per_cent_and_waits_for_more() -> None:
    """A wide belief: k of 100 particles still at (10, 11, 10), where moving south from
    (10, 13, 10) would end next to them (cost k / 2), the rest 15 cells off. Waiting where
    the vehicle is, two cells from them, costs 1 (a cell of detour, no chance): with k = 1
    the vehicle goes on; with k = 3 it waits, where steering off every chance above 2 %
    would have backed it away."""

    def choice(k: int) -> int:
        pos = np.array([(10.0, 11.0, 10.0)] * k + [(25.0, 11.0, 10.0)] * (100 - k))
        belief = belief_at(100, 0, pos, (0.0, 0.0, 0.0))
        south = 2
        at = VehicleState(cell=(10, 13, 10), heading=south, battery_wh=100.0, capacity_wh=100.0)
        return evade_belief(at, belief, int(SimpleAction.FORWARD), lambda c: True)

    assert choice(1) == int(SimpleAction.FORWARD)
    assert choice(3) == int(SimpleAction.HOVER)


def test_the_way_back_does_not_run_into_the_whale() -> None:
    """whale-p50-belief, seed 28: on the way back to the start the belief's mean lagged
    the whale by 1.5 cells and the vehicle, steering clear of the mean only, was swum into
    (step 167); steering clear of the particles, it gets back."""
    log = run_mission(load_mission("whale-p50-belief"), seed=28)
    assert "hit the whale" not in log.reason
    assert all(r.cell != r.whale_cell for r in log.step_records)


def test_the_belief_tracker_keeps_the_whale_longer_than_the_thesis_tracker_at_25() -> None:
    """Over the same seeds, the belief tracker follows the 25 % whale for more steps."""
    seeds = range(6)
    thesis = [
        run_mission(load_mission("whale-p25"), seed=s).whale["tracking_steps"]  # type: ignore[index]
        for s in seeds
    ]
    belief = [
        run_mission(load_mission("whale-p25-belief"), seed=s).whale["tracking_steps"]  # type: ignore[index]
        for s in seeds
    ]
    assert np.mean(belief) > np.mean(thesis) + 10


def test_the_thesis_tracker_is_unchanged_by_the_belief() -> None:
    """tracker: thesis keeps the thesis's tracker: no belief, and its log as before."""
    log = run_mission(load_mission("whale-p25"))
    assert log.whale is not None and log.whale["tracker"] == "thesis"
    assert log.whale["belief"] == [] and log.whale["track_lost_step"] is not None


def test_the_whale_env_exposes_the_belief() -> None:
    """observation='belief': the offset to the belief's mean and its spread, from the
    camera's detections and non-detections only."""
    import gymnasium as gym

    import auvplan.gym  # noqa: F401  (registers the environments)

    env = gym.make("auvplan/WhaleTracking-v0", mission="whale-p100", observation="belief")
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs) and obs[10] == 1.0  # nothing known yet
    inner = env.unwrapped
    seen_offsets = []
    for _ in range(60):
        obs, *_ = env.step(6)  # hover at the start, looking north
        assert env.observation_space.contains(obs)
        if inner.whale_seen:  # type: ignore[attr-defined]
            W = inner.window  # type: ignore[attr-defined]
            offset = np.asarray(inner.offset, dtype=np.float64)  # type: ignore[attr-defined]
            truth = np.clip(offset, -W, W) / W
            seen_offsets.append(np.abs(obs[7:10] - truth).max() * W)
    assert seen_offsets and max(seen_offsets) < 1.0  # within a cell of the truth when seen


def test_tracker_statistics_count_what_the_logs_say() -> None:
    """The demo's side-by-side figures, on two hand-made logs: one lost, one not; one with
    a followTarget step outside the area; energy per step followed pooled over both."""
    from auvplan.demo import tracker_statistics, tracker_table

    def step(primitive: str, cell: tuple[int, int, int], wh: float) -> dict[str, object]:
        return {"primitive": primitive, "cell": cell, "energy_wh": wh}

    area = ((0, 0, 0), (9, 9, 9))
    logs: list[dict[str, Any]] = [
        {
            "tracker": "belief",
            "reason": "followed the whale for 3 steps",
            "scene": {"area": area},
            "track_lost_step": None,
            "tracking_steps": 3,
            "planning_s": [0.001, 0.002, 0.003],
            "step_records": [
                step("waitForTarget()", (5, 5, 5), 9.0),
                step("followTarget()", (5, 5, 5), 1.0),
                step("followTarget()", (5, 6, 5), 2.0),
                step("followTarget()", (5, 7, 5), 3.0),
            ],
        },
        {
            "tracker": "belief",
            "reason": "the vehicle hit the whale",
            "scene": {"area": area},
            "track_lost_step": 40,
            "tracking_steps": 1,
            "planning_s": [0.004],
            "step_records": [step("followTarget()", (10, 5, 5), 4.0)],
        },
    ]
    s = tracker_statistics("x", logs)
    assert s["runs"] == 2 and s["tracker"] == "belief"
    assert s["lost_rate"] == 0.5 and s["mean_tracking_steps"] == 2.0
    assert s["collisions"] == 1 and s["left_area"] == 1
    assert s["energy_per_step_followed_wh"] == pytest.approx((1 + 2 + 3 + 4) / 4)
    assert s["planning_ms_median"] == pytest.approx(2.5)
    assert s["planning_ms_p95"] == pytest.approx(float(np.percentile([1, 2, 3, 4], 95)))
    assert "| x | belief | 2 | 50 % |" in tracker_table([s])
