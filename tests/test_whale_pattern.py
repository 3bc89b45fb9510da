"""The thesis's whale pattern (figs 5.4 and 5.5) over seeds 0-9, in both dynamics: 100 %
and 75 % perception behave alike, 50 % perceives the whale later, 25 % loses it and returns
to the start; no run hits the whale or leaves the area while following."""

from __future__ import annotations

import numpy as np
import pytest

from auvplan.mission.mission import load_mission
from auvplan.sim.runner import run_mission

Stats = dict[int, dict[str, float]]


def _whale_stats(level: int, seeds: range, dynamics: str) -> dict[str, float]:
    mission = load_mission(f"whale-p{level}")
    logs = [run_mission(mission, seed=s, dynamics=dynamics) for s in seeds]
    area = mission.spec.mission.area  # type: ignore[union-attr]
    for log in logs:
        assert log.whale is not None
        assert not any(r.whale_cell == r.cell for r in log.step_records), "hit the whale"
        follow = [r.cell for r in log.step_records if r.primitive.startswith("followTarget")]
        assert all(all(area.lo[i] <= c[i] <= area.hi[i] for i in range(3)) for c in follow)
    first = [lg.whale["first_perceived_step"] for lg in logs if lg.whale]
    return {
        "returned": float(np.mean([lg.whale["returned_to_start"] for lg in logs if lg.whale])),
        "first": float(np.mean([f for f in first if f is not None])),
        "tracking": float(np.mean([lg.whale["tracking_steps"] for lg in logs if lg.whale])),
        "completed": float(np.mean([lg.outcome == "completed" for lg in logs])),
    }


@pytest.fixture(scope="module", params=["grid", "continuous"])
def whale_stats(request: pytest.FixtureRequest) -> Stats:
    return {level: _whale_stats(level, range(10), request.param) for level in (100, 75, 50, 25)}


def test_whale_100_and_75_behave_alike(whale_stats: Stats) -> None:
    a, b = whale_stats[100], whale_stats[75]
    assert a["completed"] == 1.0 and b["completed"] >= 0.9
    assert abs(a["first"] - b["first"]) <= 1.5
    assert a["returned"] == 0.0 and b["returned"] <= 0.1


def test_whale_50_is_perceived_later(whale_stats: Stats) -> None:
    s100, s50 = whale_stats[100], whale_stats[50]
    assert s50["first"] > s100["first"]
    assert s50["completed"] >= 0.5


def test_whale_25_loses_the_whale_and_returns(whale_stats: Stats) -> None:
    s25 = whale_stats[25]
    assert s25["returned"] > 0.5
    assert s25["tracking"] < whale_stats[50]["tracking"]
    assert s25["first"] > whale_stats[50]["first"]
