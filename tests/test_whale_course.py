"""The whale adapter's filtered course (world/whale_course.py) and its course library
(adapter/whale.py): few replans for a whale between speed levels, one solve per canonical
course, and quarter-turn symmetry checked against direct solves."""

from __future__ import annotations

import numpy as np
import pytest

from auvplan.adapter.adapter import MissionAdapter
from auvplan.adapter.whale import WhaleRewardSpec, build_whale_mdp, canonical_course
from auvplan.mdp import value_iteration
from auvplan.mission.mission import Mission, load_mission
from auvplan.mission.schema import parse_mission
from auvplan.sim.runner import run_mission
from auvplan.world.grid import N_HEADINGS
from auvplan.world.model import WhaleTrack
from auvplan.world.whale_course import Course, CourseFilter


def _sightings(speed: float, steps: int, turn_at: int | None = None) -> list[tuple[int, int]]:
    """Cells of a whale moving east at `speed` cells per step (then north from `turn_at`),
    as the simulator moves it: one whole cell whenever the travelled distance crosses it."""
    cells, x, y, dist = [], 2, 12, 0.0
    for t in range(steps):
        dist += speed
        while dist >= 1.0:
            dist -= 1.0
            if turn_at is not None and t >= turn_at:
                y += 1
            else:
                x += 1
        cells.append((x, y))
    return cells


def _courses(speed: float, steps: int, turn_at: int | None = None) -> list[Course]:
    track = WhaleTrack([])
    f = CourseFilter()
    out = []
    for t, (x, y) in enumerate(_sightings(speed, steps, turn_at)):
        track.add((x, y, 10), t)
        c = f.update(track.velocity, t)
        if c is not None:
            out.append(c)
    return out


def test_a_whale_between_speed_levels_does_not_flip_the_plan() -> None:
    """At 0.7 cells a step the raw estimate jumps between 2/3 and 1; the planned course
    settles on east at 0.75 and stays there."""
    courses = _courses(0.7, 100)
    assert courses[-1] == Course((1, 0, 0), 0.75)
    assert len(courses) <= 4  # the first sighting, then settling; no flips afterwards
    late = _courses(0.7, 100)[-1]
    assert late.speed == 0.75


def test_a_turn_changes_the_direction_and_keeps_the_speed() -> None:
    courses = _courses(0.7, 60, turn_at=30)
    assert courses[-1] == Course((0, 1, 0), 0.75)
    turn = [c for c in courses if c.direction == (0, 1, 0)]
    assert turn and turn[0].speed == 0.75  # the chord's dip does not outlast the turn


def test_a_repeated_sighting_changes_nothing() -> None:
    f = CourseFilter()
    assert f.update((1.0, 0.0, 0.0), 3) == Course((1, 0, 0), 1.0)
    assert f.update((0.0, 1.0, 0.0), 3) is None  # same sighting step: not new
    assert f.course == Course((1, 0, 0), 1.0)


def test_a_stopped_whale_is_planned_as_still() -> None:
    f = CourseFilter()
    f.update((1.0, 0.0, 0.0), 0)
    for t in range(1, 12):
        f.update((0.0, 0.0, 0.0), t)
    assert f.course is not None and f.course.direction == (0, 0, 0)


@pytest.mark.parametrize("direction", [(1, 0, 0), (0, -1, 0), (-1, 0, 0)])
def test_a_turned_course_has_its_direct_solves_values(direction: tuple[int, int, int]) -> None:
    """pi_d(r, h) = pi_N(R^-k r, h - k): the library's north solution read at the turned-back
    state has the value a direct solve for `direction` gives that state."""
    mission = load_mission("whale-p100")
    m = mission.spec.mission
    adapter = MissionAdapter(mission, seed=0)
    policy, _ = adapter.whale_policy(Course(direction, 0.5), "test", 0)
    assert canonical_course(direction)[1] == policy.quarter_turns
    assert mission.camera is not None
    spec = WhaleRewardSpec.of(m)  # type: ignore[arg-type]
    direct = build_whale_mdp(m.window, direction, 0.5, mission.camera, spec, mission.energy, 0.95)  # type: ignore[union-attr]
    ref = value_iteration(direct.mdp, epsilon=1e-6)
    assert policy.values is not None
    rng = np.random.default_rng(0)
    W = m.window  # type: ignore[union-attr]
    for _ in range(300):
        rel = tuple(int(v) for v in rng.integers(-W, W + 1, 3))
        h = int(rng.integers(N_HEADINGS))
        mine = float(policy.values[policy.state(rel, h)])  # type: ignore[arg-type]
        assert mine == pytest.approx(float(ref.V[direct.encode(rel, h)]), abs=2e-3)  # type: ignore[arg-type]


def test_the_library_is_solved_once_and_reused() -> None:
    mission = load_mission("whale-p100")
    adapter = MissionAdapter(mission, seed=0)
    _, first = adapter.whale_policy(Course((0, 0, 0), 0.0), "whale perceived", 0)
    assert first.iterations > 0
    for d in [(1, 0, 0), (0, 1, 0), (-1, 0, 0), (0, -1, 0)]:
        for s in (0.25, 0.5, 0.75, 1.0):
            _, rec = adapter.whale_policy(Course(d, s), "course changed", 1)
            assert rec.iterations == 0  # a quarter turn of a library course: no solve
    _, dive = adapter.whale_policy(Course((0, 0, 1), 0.5), "whale dives", 2)
    assert dive.iterations > 0  # outside the library: solved


def test_a_whale_at_0_7_cells_a_step_gives_few_replans() -> None:
    """The issue's rule: at most 10 replans per 100 steps of following a whale at 0.7."""
    base = load_mission("whale-p100").spec.model_dump(mode="json")
    base["mission"]["whale"]["speed"] = 0.7
    mission = Mission(parse_mission(base, "whale-0.7"), "whale-0.7")
    for seed in range(3):
        log = run_mission(mission, seed=seed)
        follow = [r for r in log.replans if "course estimate changed" in r.cause]
        steps = log.whale["tracking_steps"]
        assert steps >= 100
        assert len(follow) <= 10 * steps / 100
