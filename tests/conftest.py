"""Shared seeded generators of random MDPs for the engine's tests.

Import the plain functions (``from conftest import random_mdp``) where a module-level
hypothesis strategy needs them, or use the ``mdp_factory`` fixture.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from auvplan.mdp import TabularMDP
from auvplan.mission.mission import Mission
from auvplan.mission.schema import parse_mission
from auvplan.sim.log import RunLog
from auvplan.sim.runner import run_mission

# The machines are shared and noisy: property tests judge outcomes, never time (no
# deadline, no "too slow" health check); the rest of each test's settings is its own.
settings.register_profile(
    "shared-machine", deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile("shared-machine")


def random_mdp(
    seed: int,
    n_states: int,
    n_actions: int,
    n_successors: int | None = None,
    gamma: float = 0.9,
    n_terminal: int = 0,
) -> TabularMDP:
    """A random MDP. ``n_successors=None`` gives dense rows (every state a successor of
    every pair, K = S); otherwise K distinct random successors per (s, a). Rewards are
    uniform in [-1, 1]; the first ``n_terminal`` states are terminal."""
    rng = np.random.default_rng(seed)
    S, A = n_states, n_actions
    K = S if n_successors is None else min(n_successors, S)
    if n_successors is None:
        ns = np.broadcast_to(np.arange(S, dtype=np.int32), (S, A, S)).copy()
    else:
        # K distinct successors per pair: the K smallest of S random keys
        keys = rng.random((S, A, S)) if S <= 512 else None
        if keys is not None:
            ns = np.argsort(keys, axis=2)[:, :, :K].astype(np.int32)
        else:
            ns = rng.integers(0, S, size=(S, A, K), dtype=np.int32)
    w = rng.random((S, A, K)) ** 2 + 1e-3
    prob = w / w.sum(axis=2, keepdims=True)
    reward = rng.uniform(-1.0, 1.0, size=(S, A))
    terminal = None
    if n_terminal:
        terminal = np.zeros(S, dtype=bool)
        terminal[:n_terminal] = True
    return TabularMDP(ns, prob, reward, gamma, terminal)


def dense_arrays(mdp: TabularMDP) -> tuple[np.ndarray, np.ndarray]:
    """P as a dense (A, S, S) array and R (S, A), for numpy cross-checks on small models."""
    return np.stack([m.toarray() for m in mdp.to_sparse()]), mdp.reward


@pytest.fixture(scope="session")
def mdp_factory() -> Callable[..., TabularMDP]:
    return random_mdp


# --------------------------------------------------------------------- small mission runs
# Shared by the report tests (figures, summaries, the HTML page).
TINY_PIPELINE: dict[str, Any] = {
    "name": "tiny-pipeline",
    "seed": 3,
    "max_steps": 200,
    "world": {"size": [10, 10, 10], "start": [1, 1, 0]},
    "mission": {"type": "pipeline_tracking", "pipeline": [[2, 2, 8], [7, 2, 8], [7, 7, 8]]},
    "currents": [{"lo": [4, 1, 7], "hi": [5, 3, 9], "direction": "-x", "strength": 0.5}],
}

TINY_WHALE: dict[str, Any] = {
    "name": "tiny-whale",
    "seed": 1,
    "max_steps": 60,
    "world": {"size": [10, 10, 10], "start": [5, 2, 5], "start_heading": "N"},
    "mission": {
        "type": "whale_tracking",
        "whale": {"path": [[1, 5, 5], [8, 5, 5]], "speed": 0.5},
        "area": {"lo": [0, 0, 2], "hi": [9, 9, 8]},
        "min_tracking_steps": 5,
        "wait_timeout": 30,
    },
}


def tiny_run(data: dict[str, Any], seed: int | None = None) -> RunLog:
    return run_mission(Mission(parse_mission(data, "test"), "test"), seed=seed)


@pytest.fixture(scope="module")
def pipeline_log() -> RunLog:
    return tiny_run(TINY_PIPELINE)


@pytest.fixture(scope="module")
def whale_log() -> RunLog:
    return tiny_run(TINY_WHALE)


@pytest.fixture(scope="session")
def continuous_log() -> RunLog:
    """pipeline-current flown by the continuous vehicle (metres; 8 replans, a camera)."""
    from auvplan.mission.mission import load_mission

    return run_mission(load_mission("pipeline-current"), dynamics="continuous")
