"""The whale belief (a particle filter), planning on it (QMDP, POMCP), and the belief tracker
against cases whose answer is known."""

from __future__ import annotations

import numpy as np
import pytest

from auvplan.adapter.belief_tracking import course_index, course_models, qmdp_action
from auvplan.mdp.pomcp import pomcp
from auvplan.mission.mission import load_mission
from auvplan.sim.runner import run_mission
from auvplan.world.perception import Camera
from auvplan.world.whale_belief import WhaleBelief, WhaleMotionModel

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


def test_particles_stay_in_the_world() -> None:
    belief = WhaleBelief(500, seed=4, bounds=(10, 10, 10))
    belief.start((9, 9, 9))
    for _ in range(30):
        belief.predict()
    assert belief.pos.min() >= 0.0 and belief.pos.max() <= 9.0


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
    belief = WhaleBelief(50, seed=5)
    belief.start((10, 10, 10))
    belief.pos[:] = (12.0, 10.0, 10.0)
    belief.vel[:] = (0.5, 0.0, 0.0)
    camera = mission.camera
    assert camera is not None
    b = int(course_index(belief.vel[:1])[0])
    for vehicle, heading in [((8, 10, 10), 1), ((12, 14, 9), 2), ((15, 10, 10), 3)]:
        s = models.states(vehicle, heading, belief.pos[:1])[0]
        want = int(np.argmax(models.Q[b, s]))
        assert qmdp_action(models, belief, vehicle, heading, camera, 0.0) == want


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
    first = pomcp(tiger, [0, 1] * 50, 3, lambda s: 0, rng, gamma=0.95, simulations=4000,
                  depth=6)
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
    assert log.whale["belief"] and log.whale["belief"][0]["step"] == log.whale[
        "first_perceived_step"
    ]
    assert any("particles" in b for b in log.whale["belief"])
    area = load_mission(f"whale-p{level}-belief").spec.mission.area  # type: ignore[union-attr]
    for r in log.step_records:
        if r.primitive.startswith("followTarget"):
            assert all(area.lo[i] <= r.cell[i] <= area.hi[i] for i in range(3))


def test_the_belief_tracker_keeps_the_whale_longer_than_the_thesis_tracker_at_25() -> None:
    """Over the same seeds, the belief tracker follows the 25 % whale for more steps."""
    seeds = range(6)
    thesis = [run_mission(load_mission("whale-p25"), seed=s).whale["tracking_steps"]  # type: ignore[index]
              for s in seeds]
    belief = [run_mission(load_mission("whale-p25-belief"), seed=s).whale["tracking_steps"]  # type: ignore[index]
              for s in seeds]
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
            truth = np.clip(np.asarray(inner.offset, dtype=float), -W, W) / W  # type: ignore[attr-defined]
            seen_offsets.append(np.abs(obs[7:10] - truth).max() * W)
    assert seen_offsets and max(seen_offsets) < 1.0  # within a cell of the truth when seen
