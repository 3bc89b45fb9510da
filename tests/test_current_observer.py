"""The current observer and the believed current per map cell (world/current_observer.py)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from auvplan.ocean import box_current
from auvplan.sensors import Navigation
from auvplan.world.current_observer import (
    BelievedCurrentField,
    CurrentObserver,
    ObserverError,
    confidence_of,
    through_water_velocity,
)
from auvplan.world.frames import FrameError, MapFrame

TRUE_CURRENT = np.array([0.3, -0.2, 0.02])


def _run(
    seed: int,
    n: int = 400,
    dt: float = 0.5,
    sigma: tuple[float, float, float] = (0.5, 0.5, 0.05),
    model_error: float = 0.0,
    observer: CurrentObserver | None = None,
) -> tuple[CurrentObserver, list[float]]:
    """A vehicle weaving through a constant current, its fixes noisy; the observer is told
    the through-water velocity commanded (with a seeded error of `model_error` m/s)."""
    obs = observer or CurrentObserver(sigma, sigma_model_mps=model_error, current_walk=0.0)
    nav = Navigation(sigma, rng=seed)
    rng = np.random.default_rng(seed + 1000)
    p = np.array([10.0, 10.0, 20.0])
    conf = [obs.update(nav.measure(p, 0.0).position, np.zeros(3), 0.0).confidence]
    for k in range(1, n):
        yaw = 0.4 * math.sin(0.05 * k)
        vw = through_water_velocity(0.5, 0.05, 0.01 * math.cos(0.1 * k), yaw)
        true_vw = vw + model_error * rng.standard_normal(3)
        p = p + (true_vw + TRUE_CURRENT) * dt
        conf.append(obs.update(nav.measure(p, yaw).position, vw, k * dt).confidence)
    return obs, conf


def test_converges_with_the_least_squares_variance() -> None:
    n, dt, sigma = 400, 0.5, np.array([0.5, 0.5, 0.05])
    obs, _ = _run(0, n, dt, tuple(sigma))
    est = obs.estimate
    # q = 0, σ_w = 0, a broad prior: the least-squares slope's variance
    lsq = 12 * sigma**2 / (dt**2 * n * (n**2 - 1))
    assert np.allclose(est.variance, lsq, rtol=1e-3)
    err = np.abs(np.array(est.velocity) - TRUE_CURRENT)
    assert np.all(err <= 4 * np.sqrt(est.variance))
    assert est.samples == n


def test_the_variance_is_calibrated_over_seeds() -> None:
    z = []
    for seed in range(30):
        obs, _ = _run(seed, n=150)
        est = obs.estimate
        z.append((np.array(est.velocity) - TRUE_CURRENT) / np.sqrt(est.variance))
    rms = float(np.sqrt(np.mean(np.square(z))))
    assert 0.7 < rms < 1.3  # the errors are as large as the filter says, no more, no less


def test_confidence_grows_with_samples() -> None:
    _, conf = _run(5, n=100, sigma=(1.0, 1.0, 0.2))
    assert conf[0] < 0.01  # the prior: σ_c0 = 1 m/s against σ_ref = 0.05 m/s
    assert all(b >= a for a, b in itertools.pairwise(conf))
    assert conf[-1] > 0.9


def test_converges_with_model_error_and_a_current_random_walk() -> None:
    obs = CurrentObserver((0.5, 0.5, 0.05), sigma_model_mps=0.03, current_walk=1e-4)
    obs, _ = _run(9, n=600, model_error=0.03, observer=obs)
    est = obs.estimate
    err = np.abs(np.array(est.velocity) - TRUE_CURRENT)
    assert np.all(err <= 4 * np.sqrt(est.variance))
    assert np.all(err < 0.02)


def test_tracks_a_tide() -> None:
    """A current that turns slowly (period 2 h) is followed with q > 0."""
    obs = CurrentObserver(0.2, sigma_model_mps=0.0, current_walk=2e-3)
    nav = Navigation((0.2, 0.2, 0.2), rng=3)
    p, dt = np.zeros(3), 1.0
    errors = []
    for k in range(3600):
        t = k * dt
        c = np.array([0.5 * math.cos(2 * math.pi * t / 7200.0), 0.0, 0.0])
        if k:
            p = p + c * dt
        est = obs.update(nav.measure(p, 0.0).position, np.zeros(3), t)
        errors.append(abs(est.velocity[0] - c[0]))
    assert max(errors[600:]) < 0.05


def test_update_is_the_matrix_kalman_filter() -> None:
    """The per-axis scalar update equals the textbook matrix form (module's equations)."""
    sig_p, sig_w, q, prior = np.array([0.3, 0.5, 0.1]), 0.04, 1e-3, 0.8
    obs = CurrentObserver(sig_p, sigma_model_mps=sig_w, current_walk=q, prior_sigma_mps=prior)
    rng = np.random.default_rng(2)
    z0 = rng.normal(size=3)
    obs.update(z0, np.zeros(3), 0.0)
    x = np.stack([z0, np.zeros(3)], axis=1)  # (3, 2)
    P = np.zeros((3, 2, 2))
    P[:, 0, 0], P[:, 1, 1] = sig_p**2, prior**2
    t, H = 0.0, np.array([[1.0, 0.0]])
    for _ in range(50):
        dt = float(rng.uniform(0.05, 2.0))
        t += dt
        z, vw = rng.normal(size=3) * 3, rng.normal(size=3)
        est = obs.update(z, vw, t)
        F = np.array([[1.0, dt], [0.0, 1.0]])
        Q = np.diag([sig_w**2 * dt**2, q**2 * dt])
        for i in range(3):
            xm = F @ x[i] + np.array([vw[i] * dt, 0.0])
            Pm = F @ P[i] @ F.T + Q
            S = (H @ Pm @ H.T)[0, 0] + sig_p[i] ** 2
            K = (Pm @ H.T)[:, 0] / S
            x[i] = xm + K * (z[i] - xm[0])
            A = np.eye(2) - np.outer(K, H[0])
            P[i] = A @ Pm @ A.T + sig_p[i] ** 2 * np.outer(K, K)
        assert np.allclose(est.velocity, x[:, 1], rtol=1e-10, atol=1e-12)
        assert np.allclose(est.variance, P[:, 1, 1], rtol=1e-10, atol=1e-15)
    assert obs.P is not None and np.allclose(obs.P, P, rtol=1e-10, atol=1e-15)
    assert obs.x is not None and np.allclose(obs.x, x, rtol=1e-10, atol=1e-12)


def test_raw_samples_are_differenced_fixes() -> None:
    obs = CurrentObserver(0.1, sigma_model_mps=0.01)
    obs.update((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
    est = obs.update((2.0, 1.0, 0.0), (0.5, 0.0, 0.0), 2.0)
    assert est.sample == pytest.approx((0.5, 0.5, 0.0))  # (z1 - z0) / Δt - v_w
    assert est.sample_variance == pytest.approx((2 * 0.01 / 4 + 1e-4,) * 3)
    assert est.sample_point == (1.0, 0.5, 0.0)


def test_through_water_velocity() -> None:
    assert through_water_velocity(1.0, 0.0, 0.0, 0.0) == pytest.approx([1.0, 0.0, 0.0])
    assert through_water_velocity(1.0, 0.0, 0.2, math.pi / 2) == pytest.approx([0.0, 1.0, 0.2])
    # facing east, port (the body's +y) is north
    assert through_water_velocity(0.0, 1.0, 0.0, 0.0) == pytest.approx([0.0, 1.0, 0.0])
    assert through_water_velocity(0.0, 1.0, 0.0, math.pi / 2) == pytest.approx([-1.0, 0.0, 0.0])


def test_observer_errors() -> None:
    obs = CurrentObserver()
    obs.update((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0)
    with pytest.raises(ObserverError, match="time must increase"):
        obs.update((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0)
    with pytest.raises(ObserverError, match="three finite"):
        obs.update((0.0, math.nan, 0.0), (0.0, 0.0, 0.0), 2.0)
    with pytest.raises(ObserverError, match="sigma_position_m"):
        CurrentObserver(sigma_position_m=0.0)
    with pytest.raises(ObserverError, match="sigma_model_mps"):
        CurrentObserver(sigma_model_mps=-1.0)
    obs.reset()
    assert obs.estimate.samples == 0 and obs.estimate.velocity == (0.0, 0.0, 0.0)


# ---------------------------------------------------------------- per-cell belief
FRAME = MapFrame(5.0, (30, 30, 10))


def test_cells_fuse_samples_by_inverse_variance() -> None:
    field = BelievedCurrentField(FRAME, age_variance_rate=0.0)
    field.add_sample((11.0, 12.0, 4.0), (0.4, 0.0, 0.0), 0.04, 1.0)
    b = field.add_sample((9.0, 8.0, 3.0), (0.1, 0.2, 0.0), (0.01, 0.01, 0.02), 2.0)
    assert b.cell == (2, 2, 1) and b.samples == 2 and b.last_update_s == 2.0
    w1, w2 = 1 / 0.04, 1 / 0.01
    assert b.mean[0] == pytest.approx((0.4 * w1 + 0.1 * w2) / (w1 + w2))
    assert b.mean[1] == pytest.approx((0.0 * w1 + 0.2 * w2) / (w1 + w2))
    assert b.variance[0] == pytest.approx(1 / (w1 + w2))
    assert b.variance[2] == pytest.approx(1 / (1 / 0.04 + 1 / 0.02))
    assert b.confidence == pytest.approx(confidence_of(b.variance, 0.05))
    assert field.version == 2 and len(field) == 1 and list(field) == [(2, 2, 1)]


def test_cell_beliefs_age() -> None:
    field = BelievedCurrentField(FRAME, age_variance_rate=1e-4)
    field.add_sample_cell((3, 3, 3), (0.2, 0.0, 0.0), 0.0025, 10.0)
    fresh = field.at_cell((3, 3, 3), 10.0)
    old = field.at_cell((3, 3, 3), 110.0)
    assert fresh is not None and old is not None
    assert old.variance[0] == pytest.approx(0.0025 + 1e-4 * 100.0)
    assert fresh.confidence == pytest.approx(0.5)  # σ = σ_ref
    assert old.confidence < fresh.confidence
    # a new sample fuses with the aged variance
    b = field.add_sample_cell((3, 3, 3), (0.0, 0.0, 0.0), 0.0125, 110.0)
    assert b.mean[0] == pytest.approx(0.2 * 0.0125 / (0.0125 + 0.0125))


def test_queries_and_arrays() -> None:
    field = BelievedCurrentField(FRAME)
    assert field.at_cell((0, 0, 0)) is None
    assert field.velocity_at((0.0, 0.0, 0.0)) == ((0.0, 0.0, 0.0), 0.0)
    assert field.at_point((1e4, 0.0, 0.0)) is None
    field.add_sample((50.0, 50.0, 10.0), (0.1, 0.2, 0.3), 0.01, 0.0)
    field.add_sample((0.0, 0.0, 0.0), (-0.1, 0.0, 0.0), 0.01, 0.0)
    mean, conf = field.velocity_at((51.0, 49.0, 11.0))
    assert mean == pytest.approx((0.1, 0.2, 0.3)) and conf == pytest.approx(0.2)
    cells, means, confs, last = field.to_arrays()
    assert cells.tolist() == [[0, 0, 0], [10, 10, 2]]
    assert means[1].tolist() == pytest.approx([0.1, 0.2, 0.3])
    dense_mean, dense_conf = field.dense()
    assert dense_mean.shape == (30, 30, 10, 3) and dense_conf[10, 10, 2] == pytest.approx(0.2)
    assert dense_conf.sum() == pytest.approx(confs.sum()) and last.tolist() == [0.0, 0.0]
    with pytest.raises(FrameError, match="sample point"):
        field.add_sample((-10.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.01, 0.0)
    with pytest.raises(ObserverError, match="off the map"):
        field.add_sample_cell((30, 0, 0), (0.0, 0.0, 0.0), 0.01, 0.0)
    with pytest.raises(ObserverError, match="variance"):
        field.add_sample_cell((1, 0, 0), (0.0, 0.0, 0.0), 0.0, 0.0)


def test_a_transect_maps_a_box_current() -> None:
    """The vehicle crosses a box current (cells x 10..14, +y at 0.3 m/s) eastwards at
    0.5 m/s through the water; the map's cells learn the current inside, none outside."""
    ocean = box_current(
        (10, 0, 0), (14, 29, 9), "+y", cell_size_m=5.0, step_seconds=10.0, speed_mps=0.3
    )
    obs = CurrentObserver(0.05, sigma_model_mps=0.0, current_walk=0.05)
    nav = Navigation((0.05, 0.05, 0.05), rng=11)
    field = BelievedCurrentField(FRAME, age_variance_rate=0.0)
    p, dt, vw = np.array([2.0, 20.0, 20.0]), 1.0, np.array([0.5, 0.0, 0.0])
    obs.update(nav.measure(p, 0.0).position, vw, 0.0)
    for k in range(1, 240):
        p = p + (vw + np.array(ocean.velocity_at(p[0], p[1], p[2]))) * dt
        field.add_estimate(obs.update(nav.measure(p, 0.0).position, vw, k * dt))
    cells, means, confs, _ = field.to_arrays()
    sd = math.sqrt(2 * 0.05**2) / dt  # one sample's σ
    for c, m, conf in zip(cells, means, confs, strict=True):
        n = field.at_cell(tuple(c))
        assert n is not None
        tol = 4 * sd / math.sqrt(n.samples)
        if 11 <= c[0] <= 13:  # deep inside: the full current
            assert m[1] == pytest.approx(0.3, abs=tol), c
        elif c[0] <= 8 or c[0] >= 16:  # far outside: still water
            assert m[1] == pytest.approx(0.0, abs=tol), c
        assert m[0] == pytest.approx(0.0, abs=tol)
        assert conf == pytest.approx(confidence_of(n.variance, 0.05))
    # a cell crossed in full holds 10 samples (5 m at 0.5 m/s, one a second)
    full = field.at_cell((6, 4, 4))
    assert full is not None and full.samples == 10 and full.confidence > 0.8
