"""Navigation noise in continuous mode (``vehicle.navigation``): the fixes the executive,
the adapter and the current observer see carry seeded Gaussian noise of the configured σ;
the truth (the simulator's vehicle, the run log's trajectory) stays exact; zero noise is
the exact navigation of before; same seed, same run."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from auvplan.mission.mission import Mission, load_mission
from auvplan.mission.schema import MissionError, parse_mission
from auvplan.sim.continuous import ContinuousStepper, felt_push
from auvplan.sim.runner import run_mission
from auvplan.world.grid import SimpleAction


def with_navigation(name: str, navigation: Any) -> Mission:
    base = load_mission(name)
    data = base.spec.model_dump(mode="json", exclude_none=True)
    data["vehicle"]["navigation"] = navigation
    return Mission(parse_mission(data, name), base.source)


def _plain(log: Any) -> dict[str, Any]:
    """The run log without its wall-clock fields."""
    d = log.to_dict()
    for key in ("adapter_calls", "replans"):
        for r in d.get(key, []):
            r.pop("seconds", None)
    return d


@pytest.mark.parametrize(
    ("navigation", "fragment"),
    [
        ({"position_noise_m": -0.1}, "vehicle.navigation.position_noise_m"),
        ({"depth_noise_m": float("nan")}, "vehicle.navigation.depth_noise_m"),
        ({"heading_noise_deg": 200}, "vehicle.navigation.heading_noise_deg"),
        ({"seed": -1}, "vehicle.navigation.seed"),
        ({"position_sigma": 1.0}, "vehicle.navigation"),
    ],
)
def test_bad_navigation_keys_are_refused_by_name(navigation: Any, fragment: str) -> None:
    with pytest.raises(MissionError, match=fragment.replace(".", r"\.")):
        with_navigation("pipeline-nominal", navigation)


def test_zero_noise_is_the_exact_navigation() -> None:
    """Zero σ, whatever the seed, gives the run of a mission without the key: the fixes are
    the truth itself, bit for bit."""
    plain = run_mission(load_mission("pipeline-current"), dynamics="continuous")
    zero = run_mission(
        with_navigation("pipeline-current", {"position_noise_m": 0.0, "seed": 99}),
        dynamics="continuous",
    )
    assert _plain(zero) == _plain(plain)
    st = ContinuousStepper.for_mission(load_mission("pipeline-nominal"))
    vehicle = load_mission("pipeline-nominal").new_vehicle()
    for k in range(5):
        st.move(vehicle, SimpleAction.FORWARD, k, np.random.default_rng(0))
        nav = st.model.nav()
        assert st.fix is not None
        assert st.fix.position == (nav.x, nav.y, nav.z) and st.fix.yaw == nav.psi
        assert vehicle.cell == st.true_cell


def test_same_seed_same_run_and_another_seed_other_fixes() -> None:
    nav = {"position_noise_m": 0.5, "depth_noise_m": 0.1, "heading_noise_deg": 2.0, "seed": 3}
    a = run_mission(with_navigation("pipeline-obstacle", nav), dynamics="continuous")
    b = run_mission(with_navigation("pipeline-obstacle", nav), dynamics="continuous")
    assert _plain(a) == _plain(b)
    fixes = {}
    for seed in (3, 4):
        st = ContinuousStepper.for_mission(
            with_navigation("pipeline-nominal", {**nav, "seed": seed})
        )
        assert st.fix is not None
        fixes[seed] = st.fix.position
    assert fixes[3] != fixes[4]


def test_fix_noise_has_the_configured_sigma_and_the_truth_stays_exact() -> None:
    """Hovering for 400 steps: the fix errors (fix - truth) have mean 0 and the configured σ
    per axis (within 5 standard errors of the sample mean, 15 % of σ), the heading error σ_ψ;
    the run log's samples are the true states."""
    sx, sz, sh = 0.8, 0.2, 3.0
    mission = with_navigation(
        "pipeline-nominal",
        {"position_noise_m": sx, "depth_noise_m": sz, "heading_noise_deg": sh, "seed": 11},
    )
    st = ContinuousStepper.for_mission(mission)
    vehicle = mission.new_vehicle()
    rng = np.random.default_rng(0)
    err, yaw_err = [], []
    n = 400
    for k in range(n):
        st.move(vehicle, SimpleAction.HOVER, k, rng)
        nav = st.model.nav()
        assert st.fix is not None
        err.append(np.subtract(st.fix.position, (nav.x, nav.y, nav.z)))
        yaw_err.append(math.remainder(st.fix.yaw - nav.psi, 2 * math.pi))
        last = st.samples[-1]
        assert last["x"] == round(nav.x, 4) and last["yaw"] == round(nav.psi, 5)
    e = np.array(err)
    sigma = np.array([sx, sx, sz])
    assert np.all(np.abs(e.mean(axis=0)) < 5 * sigma / math.sqrt(n))
    assert np.all(np.abs(e.std(axis=0) / sigma - 1.0) < 0.15)
    ye = np.degrees(np.array(yaw_err))
    assert abs(ye.mean()) < 5 * sh / math.sqrt(n)
    assert abs(ye.std() / sh - 1.0) < 0.15


def test_a_current_within_the_fixes_noise_is_not_felt() -> None:
    """felt_push: with fixes of σ = 0.5 m the sample over 10 s has σ_c = √2 · 0.05 m/s;
    0.15 m/s (strength 0.3, felt with exact fixes) is within 3 σ_c = 0.21 m/s, 0.3 m/s
    is not."""
    noise = (0.5, 0.5, 0.1)
    assert felt_push((0.15, 0.0, 0.0), 5.0, 10.0) == ((1, 0, 0), pytest.approx(0.3))
    assert felt_push((0.15, 0.0, 0.0), 5.0, 10.0, noise) == (None, 0.0)
    assert felt_push((0.3, 0.0, 0.0), 5.0, 10.0, noise) == ((1, 0, 0), pytest.approx(0.6))
    assert felt_push((0.0, 0.0, 0.15), 5.0, 10.0, noise) == ((0, 0, 1), pytest.approx(0.3))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pipeline_current_completes_with_navigation_noise(seed: int) -> None:
    """The thesis outcome with half a metre of navigation noise (2 degrees in heading):
    the replanner still leaves the counter flow and completes the pipeline."""
    nav = {"position_noise_m": 0.5, "depth_noise_m": 0.1, "heading_noise_deg": 2.0, "seed": seed}
    log = run_mission(with_navigation("pipeline-current", nav), dynamics="continuous")
    assert log.outcome == "completed"
    assert log.replans
