"""benchmarks/whale_bounds.py: the placed trackers that bound what the whale belief allows."""

from __future__ import annotations

import numpy as np
import pytest
from benchmarks.whale_bounds import (
    BACK,
    main,
    place_look,
    place_mean,
    place_truth,
    placed_run,
)

from auvplan.mission.mission import load_mission
from auvplan.world.grid import HEADING_VECTORS
from whale_helpers import belief_at


def test_truth_placement_trails_the_whale_on_its_course_with_it_in_view() -> None:
    """whale-p25-belief's whale swims +x along y = 12 from (2, 12, 10): at step 20 it is at
    (12, 12, 10), so the vehicle goes BACK cells west of it, facing east, and sees it."""
    mission = load_mission("whale-p25-belief")
    assert mission.whale is not None and mission.camera is not None
    whale = mission.whale.position(20)
    cell, heading = place_truth(mission, belief_at(200, 3, whale, (0, 0, 0)), 20, ((0, 0, 0), 0))
    assert tuple(HEADING_VECTORS[heading]) == (1, 0, 0)
    assert cell == (whale[0] - BACK, whale[1], whale[2])
    assert mission.camera.in_view(cell, heading, whale)


def test_mean_placement_trails_the_belief_mean_a_step_on() -> None:
    mission = load_mission("whale-p25-belief")
    belief = belief_at(200, 3, (10, 20, 10), (0.0, -1.0, 0.0))  # swimming south
    cell, heading = place_mean(mission, belief, 0, ((0, 0, 0), 0))
    assert tuple(HEADING_VECTORS[heading]) == (0, -1, 0)
    assert cell == (10, 19 + BACK, 10)  # behind the mean a step on, (10, 19, 10)


def test_look_placement_sees_all_of_a_tight_belief() -> None:
    mission = load_mission("whale-p25-belief")
    assert mission.camera is not None
    belief = belief_at(200, 3, (14, 14, 10), (0.5, 0.0, 0.0))
    cell, heading = place_look(mission, belief, 0, ((0, 0, 0), 0))
    nxt = np.rint(belief.pos + belief.vel).astype(np.int64)
    assert float(belief.w @ mission.camera.in_view_many(cell, heading, nxt)) == 1.0


def test_a_tracker_that_knows_the_whale_never_loses_it_at_full_perception() -> None:
    """P_d = 1 and the vehicle always BACK cells behind the whale: every look detects it,
    the spread never passes the limit, and the whole follow_steps are followed."""
    outcome = placed_run(load_mission("whale-p100-belief"), 0, "truth")
    assert not outcome.lost and outcome.followed == 120


def test_placed_runs_are_deterministic_for_a_seed() -> None:
    mission = load_mission("whale-p25-belief")
    assert placed_run(mission, 7, "look") == placed_run(mission, 7, "look")


def test_bad_options_are_refused_with_what_is_wrong(capsys: pytest.CaptureFixture[str]) -> None:
    for argv, said in (
        (["--levels", "0.25"], "'0.25': give per cent levels among 100,75,50,25"),
        (["--levels", "30"], "'30': give per cent levels"),
        (["--seeds", "0"], "--seeds: '0': give an integer >= 1"),
        (["--first", "-1"], "--first: '-1': give an integer >= 0"),
    ):
        with pytest.raises(SystemExit) as stop:
            main(argv)
        assert stop.value.code == 2
        assert said in capsys.readouterr().err
