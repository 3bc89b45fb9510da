"""The belief tracker's long look-ahead (adapter/belief_search.py), its collision limit,
the filter's forecast and corner turns, and the mission keys that set them, against cases
whose answer is computed here another way."""

from __future__ import annotations

import numpy as np
import pytest

from auvplan.adapter.belief_search import (
    forecast_chance,
    macro_sequences,
    search_chance,
)
from auvplan.adapter.belief_tracking import collision_risk
from auvplan.mission.mission import Mission, load_mission
from auvplan.mission.schema import MissionError, parse_mission
from auvplan.world.grid import N_ACTIONS, SimpleAction, action_effect
from auvplan.world.perception import Camera
from auvplan.world.whale_belief import WhaleBelief, WhaleMotionModel
from whale_helpers import belief_at


def test_the_forecast_moves_the_particles_and_leaves_the_filter_as_it_was() -> None:
    """No turns, no wobble: x_i(t) = p_i + t v_i; the filter's particles, weights and
    generator are untouched (its next prediction is the one it would have made)."""
    belief = WhaleBelief(300, seed=1, motion=WhaleMotionModel(0.0, 0.0, 1.0))
    belief.start((15, 15, 15))
    twin = WhaleBelief(300, seed=1, motion=WhaleMotionModel(0.0, 0.0, 1.0))
    twin.start((15, 15, 15))
    pos, vel, w = belief.pos.copy(), belief.vel.copy(), belief.w.copy()
    got = belief.forecast(5, np.random.default_rng(0))
    assert got.shape == (300, 5, 3)
    want = pos[:, None, :] + np.arange(1, 6)[None, :, None] * vel[:, None, :]
    assert got == pytest.approx(want)
    assert np.array_equal(belief.pos, pos) and np.array_equal(belief.vel, vel)
    assert np.array_equal(belief.w, w)
    belief.predict()
    twin.predict()
    assert np.array_equal(belief.pos, twin.pos)


def test_corner_turns_are_right_angles_at_the_same_speed() -> None:
    """corner_share 1, turn_prob 1, no wobble: every turn bends the course by exactly
    +-90 degrees, to both sides, and keeps the speed."""
    motion = WhaleMotionModel(1.0, 0.0, 1.0, corner_share=1.0)
    belief = WhaleBelief(4000, seed=2, motion=motion)
    belief.start((15, 15, 15))
    before = belief.vel.copy()
    belief.predict()
    angle = np.degrees(
        np.arctan2(belief.vel[:, 1], belief.vel[:, 0]) - np.arctan2(before[:, 1], before[:, 0])
    )
    angle = (angle + 180.0) % 360.0 - 180.0
    assert np.abs(np.abs(angle) - 90.0).max() < 1e-6
    assert 0.4 < float((angle > 0).mean()) < 0.6
    assert np.linalg.norm(belief.vel, axis=1) == pytest.approx(np.linalg.norm(before, axis=1))


def test_macro_sequences_are_turn_move_turn_hold_trips() -> None:
    """Every row: the first action, then turns to a heading, up to `reach` moves along it
    (forward or backward), turns to a facing and hovers; rows are unique; every first
    action and every hold (a, then turn to h and hover) is there."""
    T, reach, heading = 6, 2, 1
    seqs, first = macro_sequences(heading, T, reach)
    assert seqs.shape[1] == T and np.array_equal(first, seqs[:, 0])
    assert len(np.unique(seqs, axis=0)) == len(seqs)
    assert set(first.tolist()) == set(range(N_ACTIONS))
    turns = {int(SimpleAction.TURN_LEFT), int(SimpleAction.TURN_RIGHT)}
    moves = {int(SimpleAction.FORWARD), int(SimpleAction.BACKWARD)}
    for row in seqs.tolist():
        rest = row[1:]
        i = 0
        while i < len(rest) and rest[i] in turns:
            i += 1
        j = i
        while j < len(rest) and rest[j] in moves:
            j += 1
        assert j - i <= reach and len(set(rest[i:j])) <= 1  # one way, at most reach
        k = j
        while k < len(rest) and rest[k] in turns:
            k += 1
        assert all(a == int(SimpleAction.HOVER) for a in rest[k:])
    hover = int(SimpleAction.HOVER)
    rows = {tuple(r) for r in seqs.tolist()}
    for a in range(N_ACTIONS):
        assert (a,) + (hover,) * (T - 1) in rows


def _brute_chance(
    forecast: np.ndarray,
    weights: np.ndarray,
    vehicle: tuple[int, int, int],
    heading: int,
    camera: Camera,
    reach: int,
    area: tuple[tuple[int, int, int], tuple[int, int, int]],
) -> np.ndarray:
    """P_T(detect | a), sequence by sequence and particle by particle with Camera.in_view."""
    T = forecast.shape[1]
    seqs, first = macro_sequences(heading, T, reach)
    best = np.zeros(N_ACTIONS)
    whale = np.rint(forecast).astype(int)
    for seq, a in zip(seqs.tolist(), first.tolist(), strict=True):
        cell, h = np.asarray(vehicle), heading
        miss = np.ones(len(weights))
        for t, act in enumerate(seq):
            delta, h2 = action_effect(act, h)
            nxt = cell + delta
            if np.all(nxt >= area[0]) and np.all(nxt <= area[1]):
                cell = nxt
            h = int(h2)
            for i in range(len(weights)):
                if camera.in_view(tuple(int(c) for c in cell), h, tuple(whale[i, t])):
                    miss[i] *= 1.0 - camera.detection_prob
        best[a] = max(best[a], 1.0 - float(weights @ miss))
    return best


def test_the_search_chance_is_the_best_trip_after_each_first_action() -> None:
    """forecast_chance equals the brute force over the same trips, and is at least the
    chance of taking a and then holding station."""
    camera = Camera(range_cells=4.0, fov_deg=120.0, detection_prob=0.4)
    belief = WhaleBelief(40, seed=3, motion=WhaleMotionModel(0.1, 0.02, 1.0))
    belief.start((10, 12, 5))
    for _ in range(3):
        belief.predict()
    forecast = belief.forecast(5, np.random.default_rng(4))
    area = ((0, 0, 0), (19, 19, 9))
    vehicle, heading = (9, 8, 5), 0
    got = forecast_chance(forecast, belief.w, vehicle, heading, camera, 2, area)
    want = _brute_chance(forecast, belief.w, vehicle, heading, camera, 2, area)
    assert got == pytest.approx(want)
    assert got.max() > 0.0
    hold = _brute_chance(forecast, belief.w, vehicle, heading, camera, 0, area)
    assert (got >= hold - 1e-12).all()


def test_search_chance_draws_its_forecast_from_the_belief() -> None:
    """With fewer particles than it draws, search_chance is forecast_chance of the
    belief's forecast with the same generator; with more, of a forecast of the drawn ones;
    deterministic for a seed."""
    camera = Camera(range_cells=6.0, fov_deg=180.0, detection_prob=0.25)
    belief = WhaleBelief(60, seed=5)
    belief.start((12, 12, 10))
    got = search_chance(belief, np.random.default_rng(6), 8, 3, (12, 8, 10), 0, camera)
    want = forecast_chance(
        belief.forecast(8, np.random.default_rng(6)), belief.w, (12, 8, 10), 0, camera, 3
    )
    assert got == pytest.approx(want)
    again = search_chance(belief, np.random.default_rng(6), 8, 3, (12, 8, 10), 0, camera)
    assert np.array_equal(got, again)
    rng = np.random.default_rng(7)
    drawn = search_chance(belief, rng, 8, 3, (12, 8, 10), 0, camera, particles=20)
    rng = np.random.default_rng(7)
    u = (rng.random() + np.arange(20)) / 20
    idx = np.minimum(np.searchsorted(np.cumsum(belief.w), u), 59)
    fc = belief.forecast(8, rng, idx)
    want = forecast_chance(fc, np.full(20, 0.05), (12, 8, 10), 0, camera, 3)
    assert drawn == pytest.approx(want)


def test_the_prefix_tree_holds_every_sequence() -> None:
    """Walking a leaf's parents back gives its sequence, action by action."""
    from auvplan.adapter.belief_search import sequence_tree

    seqs, first = macro_sequences(2, 6, 3)
    parent, action, depth, leaf, first2 = sequence_tree(2, 6, 3)
    assert np.array_equal(first, first2) and (depth[leaf] == 5).all()
    assert len(parent) < seqs.size  # prefixes are shared
    for s in range(0, len(seqs), 37):
        node, back = int(leaf[s]), []
        while node >= 0:
            back.append(int(action[node]))
            node = int(parent[node])
        assert back[::-1] == seqs[s].tolist()


def test_collision_risk_is_the_weight_near_the_cell_each_action_moves_to() -> None:
    pos = [(10.0, 12.0, 10.0), (10.0, 20.0, 10.0), (8.0, 10.0, 10.0)]
    belief = belief_at(3, 7, pos, [(0, 0, 0), (0, -1.0, 0), (0.5, 0, 0)])  # 3rd: at 8.5 -> 8
    belief.w[:] = [0.5, 0.3, 0.2]
    risk = collision_risk(belief, (10, 10, 10), 0, 1)  # facing north (+y)
    assert risk[int(SimpleAction.FORWARD)] == pytest.approx(0.5)  # (10, 11): next to the 1st
    assert risk[int(SimpleAction.BACKWARD)] == pytest.approx(0.0)  # (10, 9)
    assert risk[int(SimpleAction.HOVER)] == pytest.approx(0.0)
    left = collision_risk(belief, (10, 10, 10), 1, 1)  # facing east: backward goes west
    assert left[int(SimpleAction.BACKWARD)] == pytest.approx(0.2)  # (9, 10) next to (8, 10)


def _with_belief(**settings: object) -> Mission:
    m = load_mission("whale-p25-belief")
    data = m.spec.model_dump(mode="json", by_alias=True, exclude_none=True)
    data["mission"]["belief"].update(settings)
    return Mission(parse_mission(data, "test"), "test")


def test_the_motion_keys_reach_the_filter() -> None:
    m = _with_belief(turn_deg=45.0, memory=3, corner_share=0.25, turn_prob=0.02)
    motion = m.new_whale_belief(0).motion
    assert (motion.turn_deg, motion.memory, motion.corner_share, motion.turn_prob) == (
        45.0,
        3,
        0.25,
        0.02,
    )


@pytest.mark.parametrize(
    "key, value",
    [
        ("search_horizon", 0),
        ("search_horizon", 31),
        ("search_reach", -1),
        ("search_bonus", float("nan")),
        ("collision_risk", 1.5),
        ("corner_share", -0.1),
        ("turn_deg", 181.0),
        ("memory", 201),
    ],
)
def test_bad_belief_keys_are_refused_by_name(key: str, value: object) -> None:
    with pytest.raises(MissionError, match=key):
        _with_belief(**{key: value})


def test_the_predicted_whale_is_the_beliefs_mean_cell_when_there_is_a_belief() -> None:
    """What the executive steers clear of on the way back: the belief's mean cell for a
    belief mission (it goes on filtering), the sightings' prediction without one."""
    thesis = load_mission("whale-p25").new_world_model()
    assert thesis.predicted_whale(5) is None
    thesis.see_whale((10, 10, 10), 0)
    thesis.see_whale((11, 10, 10), 2)
    assert thesis.predicted_whale(6) == thesis.whale.predict(6) == (13, 10, 10)  # type: ignore[union-attr]
    belief = load_mission("whale-p25-belief").new_world_model()
    belief.see_whale((10, 10, 10), 0)
    assert belief.whale_belief is not None and not belief.whale_belief.started
    assert belief.predicted_whale(6) == (10, 10, 10)  # not started: the sightings
    belief.whale_belief.start((20, 5, 10))
    assert belief.predicted_whale(6) == belief.whale_belief.cell() == (20, 5, 10)


def test_qmdp_adds_the_search_term_and_keeps_to_the_allowed_actions() -> None:
    from auvplan.adapter.belief_tracking import course_index, course_models, qmdp_action

    mission = load_mission("whale-p50-belief")
    models = course_models(mission, mission.spec.adapter, 0, 0)
    camera = mission.camera
    assert camera is not None
    belief = belief_at(20, 8, (10.0, 14.0, 10.0), (0.0, 0.5, 0.0))
    vehicle, heading = (10, 8, 10), 0
    q = models.Q[
        int(course_index(belief.vel[:1])[0]), models.states(vehicle, heading, belief.pos[:1])[0]
    ]
    order = np.argsort(-q)
    assert qmdp_action(models, belief, vehicle, heading, camera, 0.0) == order[0]
    push = np.zeros(N_ACTIONS)
    push[order[-1]] = q.max() - q.min() + 1.0
    assert qmdp_action(models, belief, vehicle, heading, camera, 0.0, search=push) == order[-1]
    allowed = np.ones(N_ACTIONS, dtype=bool)
    allowed[order[0]] = False
    got = qmdp_action(models, belief, vehicle, heading, camera, 0.0, allowed=allowed)
    assert got == order[1]
    none = np.zeros(N_ACTIONS, dtype=bool)  # nothing allowed: no constraint
    assert qmdp_action(models, belief, vehicle, heading, camera, 0.0, allowed=none) == order[0]


def test_a_mission_with_the_search_follows_the_whale_safely() -> None:
    """The search with the settings docs/scenarios.md measured first: the whale is followed to
    follow_steps, inside the area, without a collision, and the vehicle flies otherwise
    than with the search off (the search changed decisions)."""
    from auvplan.sim.runner import run_mission

    on = _with_belief(search_bonus=1000.0, corner_share=0.5, collision_risk=0.05)
    log = run_mission(on)
    assert log.outcome == "completed", log.reason
    assert log.whale is not None and log.whale["tracking_steps"] == 120
    area = on.spec.mission.area  # type: ignore[union-attr]
    for r in log.step_records:
        assert r.whale_cell != r.cell
        if r.primitive.startswith("followTarget"):
            assert all(area.lo[i] <= r.cell[i] <= area.hi[i] for i in range(3))
    off = run_mission(_with_belief(search_bonus=0.0))
    assert [r.cell for r in log.step_records] != [r.cell for r in off.step_records]
