"""Safety invariants over random valid worlds, and the failure classes they once exposed.

Every random mission of tests/random_worlds.py runs to its end and its log, alone, must keep
the invariants listed there (docs/reliability.md). CI runs a few hundred; the long run is
`python tests/random_worlds.py --missions 1000`.
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from typing import Any

import pytest

import random_worlds as rw
from auvplan.control.surfacing import way_up
from auvplan.mission.mission import Mission, load_mission
from auvplan.mission.schema import parse_mission
from auvplan.sim.log import RunLog
from auvplan.sim.runner import run_mission
from auvplan.world.grid import Grid
from auvplan.world.model import BelievedCurrent, WorldModel

N_MISSIONS = 240
HANG_LIMIT_S = 120  # a watchdog against hangs, not a speed target


@pytest.fixture
def watchdog() -> Iterator[None]:
    def hung(*_: Any) -> None:
        raise TimeoutError(f"the mission ran past {HANG_LIMIT_S} s: a hang")

    old = signal.signal(signal.SIGALRM, hung)
    signal.alarm(HANG_LIMIT_S)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


@pytest.mark.parametrize("seed", range(N_MISSIONS))
def test_random_mission_keeps_the_safety_invariants(seed: int, watchdog: None) -> None:
    log = rw.run_random(seed)
    assert rw.violations(log.to_dict()) == []
    assert log.outcome in ("completed", "aborted", "failed") and log.reason


@pytest.mark.parametrize("seed", [0, 1, 12, 16, 20, 22, 23, 25])  # whale missions
def test_random_whale_missions_on_the_belief_keep_the_safety_invariants(
    seed: int, watchdog: None
) -> None:
    log = rw.run_random(seed, "belief")
    assert log.whale is not None and log.whale["tracker"] == "belief"
    assert rw.violations(log.to_dict()) == []
    assert all(r.cell != r.whale_cell for r in log.step_records)


@pytest.mark.parametrize("seed", range(0, N_MISSIONS, 12))
def test_same_seed_same_log(seed: int, watchdog: None) -> None:
    assert rw.comparable(rw.run_random(seed)) == rw.comparable(rw.run_random(seed))


def test_a_deviation_on_the_last_step_does_not_end_the_final_surface(watchdog: None) -> None:
    """Random world 564 (of the long run): a current pushes the vehicle off its step as
    max_steps is reached. The deviation belonged to the plan given up; the vehicle must still
    surface in the allowance after max_steps (it once ended underwater: "the emergency
    surface did not reach the surface")."""
    log = rw.run_random(564)
    assert log.steps > log.max_steps, "the final surface ran past max_steps"
    assert rw.violations(log.to_dict()) == []
    assert log.outcome == "failed" and "max_steps (121) reached" in log.reason, log.reason


def test_the_checker_sees_a_broken_log() -> None:
    """The invariants can fail: a log edited to teleport, to dive into an obstacle or to
    end underwater with battery left breaks them."""
    data = rw.run_random(3).to_dict()
    assert rw.violations(data) == []
    rec = data["step_records"][len(data["step_records"]) // 2]
    rec["cell"] = [rec["cell"][0], rec["cell"][1], (rec["cell"][2] + 3) % data["scene"]["size"][2]]
    assert any("expected" in v or "pushed" in v for v in rw.violations(data))
    data = rw.run_random(3).to_dict()
    data["step_records"][-1]["cell"] = [1, 1, 2]
    data["step_records"][-1]["battery_wh"] = 50.0
    assert any("ended underwater" in v for v in rw.violations(data))
    data = rw.run_random(3).to_dict()
    data["scene"]["obstacle_boxes"].append(
        {"lo": [0, 0, 0], "hi": [40, 40, 40], "except": [], "step": None}
    )
    assert any("blocked cell" in v for v in rw.violations(data))


# ---------------------------------------------------------------------- the failure classes
def _mission(base: str, **changes: Any) -> Mission:
    data = load_mission(base).spec.model_dump(mode="json", exclude_none=False)
    for dotted, value in changes.items():
        node = data
        *path, last = dotted.split("__")
        for key in path:
            node = node[key]
        node[last] = value
    return Mission(parse_mission(data, base), base)


def _end(log: RunLog) -> tuple[int, int, int]:
    return log.trajectory[-1]


def test_a_current_during_the_final_surface_does_not_crash_the_adapter() -> None:
    """Class 1: a replan asked for after the last leg (a current pushes the vehicle while it
    surfaces from the pipeline's end) used to raise IndexError."""
    current = {"lo": [6, 20, 0], "hi": [10, 24, 26], "direction": "+x", "strength": 0.7,
               "name": "surface flow"}
    log = run_mission(_mission("pipeline-nominal", currents=[current]))
    assert log.outcome == "completed", log.reason
    assert _end(log)[2] == 0 and rw.violations(log.to_dict()) == []


def test_an_obstacle_over_the_pipeline_end_is_climbed_around() -> None:
    """Class 1 and 3: the sonar finds an obstacle over the pipeline's end while the vehicle
    surfaces; it climbs around it instead of replanning the finished inspection."""
    end = load_mission("pipeline-nominal").spec.mission.pipeline[-1]  # type: ignore[union-attr]
    x, y, z = end
    roof = {"lo": [x - 2, y - 2, z - 6], "hi": [x + 2, y + 2, z - 4]}
    log = run_mission(_mission("pipeline-nominal", world__obstacles=[roof]))
    assert log.outcome == "completed", log.reason
    assert _end(log)[2] == 0 and rw.violations(log.to_dict()) == []


def test_an_emergency_surface_under_a_known_obstacle_ends() -> None:
    """Class 2: the first step of the emergency surface into a known blocked cell used to
    loop for ever in the action selector, with and without the replanner. Now the way up
    goes round the charted slab over the point where the sensors fail, (20, 13, 27)."""
    slab = {"lo": [17, 10, 20], "hi": [23, 16, 26]}
    for replan in (True, False):
        log = run_mission(_mission("pipeline-sensor-loss", world__obstacles=[slab]), replan=replan)
        assert log.outcome in ("aborted", "failed")
        assert log.emergency_step() is not None
        assert _end(log)[2] == 0, log.reason
        assert rw.violations(log.to_dict()) == []


def test_an_emergency_surface_leaves_a_current_that_holds_it_down() -> None:
    """Class 3: a current that pushes down over the vehicle used to leave it underwater; the
    closed-loop surface feels it and leaves it sideways."""
    down = {"lo": [16, 9, 0], "hi": [24, 17, 29], "direction": "down", "strength": 1.0,
            "name": "down flow"}
    log = run_mission(
        _mission("pipeline-sensor-loss", currents=[down], vehicle__battery_wh=3000.0)
    )
    assert _end(log)[2] == 0, log.reason
    assert rw.violations(log.to_dict()) == []


def test_an_enclosed_vehicle_says_why_it_is_underwater() -> None:
    """Class 3: when no way up exists, the reason says exactly that. A cage appears round
    the vehicle where its sensors fail, (20, 12, 27)."""
    data = load_mission("pipeline-sensor-loss").spec.model_dump(mode="json")
    cage = {"lo": [19, 11, 26], "hi": [21, 13, 28]}
    trigger = data["events"][0]["on_enter"]
    data["events"].append({"kind": "obstacle_appears", "obstacle": cage, "on_enter": trigger})
    log = run_mission(Mission(parse_mission(data, "enclosed"), "enclosed"))
    assert _end(log) == (20, 12, 27)
    assert "no way to the surface from [20, 12, 27]" in log.reason, log.reason
    assert log.outcome == "aborted" and not log.surfaced
    assert rw.violations(log.to_dict()) == []


def test_max_steps_during_the_final_surface_is_said() -> None:
    """Class 8: a run stopped by max_steps says so, also during the final surface; the
    vehicle still surfaces, within the documented allowance."""
    full = run_mission(load_mission("pipeline-nominal"))
    surfacing = [r.step for r in full.step_records if r.primitive.startswith("surface")]
    cut = surfacing[2]
    log = run_mission(_mission("pipeline-nominal", max_steps=cut))
    assert "max_steps" in log.reason and "final surface" in log.reason, log.reason
    assert _end(log)[2] == 0 and log.surfaced
    early = run_mission(_mission("pipeline-nominal", max_steps=30))
    assert early.outcome == "failed" and "max_steps (30)" in early.reason
    assert _end(early)[2] == 0 and rw.violations(early.to_dict()) == []


# ---------------------------------------------------------------------- the way up
def _model(size: tuple[int, int, int] = (9, 9, 9)) -> WorldModel:
    return WorldModel(Grid(*size))


def test_way_up_is_straight_in_open_water() -> None:
    assert way_up(_model(), (4, 4, 5)) == [(4, 4, k) for k in (4, 3, 2, 1, 0)]
    assert way_up(_model(), (4, 4, 0)) == []


def test_way_up_goes_round_a_roof_by_the_shortest_way() -> None:
    model = _model()
    model.add_blocked({(x, y, 3) for x in range(9) for y in range(9) if (x, y) != (7, 4)})
    way = way_up(model, (4, 4, 6))
    assert way is not None and way[-1][2] == 0
    assert (7, 4, 3) in way
    assert len(way) == 2 + 3 + 4  # 2 up, 3 across, 4 up through the gap
    assert all(c not in model.blocked for c in way)


def test_way_up_is_none_when_enclosed() -> None:
    model = _model()
    model.add_blocked({(x, y, z) for x in range(3, 6) for y in range(3, 6) for z in range(3, 6)}
                      - {(4, 4, 4)})
    assert way_up(model, (4, 4, 4)) is None


def test_way_up_leaves_a_strong_current_sideways() -> None:
    model = _model()
    cur = BelievedCurrent((0, 0, 1), cells={(x, y, z) for x in range(2, 7) for y in range(9)
                                            for z in range(9)})
    cur.record((4, 4, 5), True)
    model.currents.append(cur)
    way = way_up(model, (4, 4, 5))
    assert way is not None and way[-1][2] == 0
    assert way[0][2] == 5  # the first move is sideways, out of the flow
