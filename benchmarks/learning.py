"""Learning suites: updates per second of q_learning, sarsa and dyna_q on the 30^3 grid
against a pure-Python Q-learning loop, and on a 10^3 grid against mushroom-rl; agreement
of every learned greedy policy with the optimal (value-iteration) one."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvplan.mdp import TabularMDP, dyna_q, policy_evaluation, q_learning, sarsa, value_iteration
from benchmarks.common import Config, Row, median
from benchmarks.grids import grid
from benchmarks.peers import mushroom_python, mushroom_q_learning, python_q_learning

ALPHA = 0.1
EPSILON = 0.1
PLANNING_STEPS = 10


def policy_quality(mdp: TabularMDP, Q: NDArray[np.float64], Q_star: NDArray[np.float64]) -> Row:
    """How good the greedy policy of a learned Q is, on the non-terminal states:

    * ``optimal action %``: states where its action is optimal (Q* within 1e-6 relative of
      the best; ties count as optimal),
    * ``tried states %``: states where every action has been updated (Q != 0),
    * ``mean V* - V^pi``: the average loss of following it (exact policy evaluation).
    """
    nt = ~mdp.terminal_mask
    pi = np.argmax(Q, axis=1)
    best = Q_star.max(axis=1)
    ok = Q_star[np.arange(mdp.n_states), pi] >= best - 1e-6 * (1.0 + np.abs(best))
    loss = best - policy_evaluation(mdp, pi)
    return {
        "optimal action %": round(100.0 * float(ok[nt].mean()), 2),
        "tried states %": round(100.0 * float(((Q != 0).all(axis=1) & nt).sum() / nt.sum()), 2),
        "mean V* - V^pi": float(f"{loss[nt].mean():.3g}"),
    }


def agreement(mdp: TabularMDP, Q1: NDArray[np.float64], Q2: NDArray[np.float64],
              Q_star: NDArray[np.float64]) -> float:
    """% of non-terminal states where two greedy policies pick the same action, or two
    actions that are both optimal (ties between equally good actions are not a
    disagreement)."""
    nt = ~mdp.terminal_mask
    idx = np.arange(mdp.n_states)
    best = Q_star.max(axis=1)
    tol = 1e-6 * (1.0 + np.abs(best))
    p1, p2 = np.argmax(Q1, axis=1), np.argmax(Q2, axis=1)
    same = (p1 == p2) | ((Q_star[idx, p1] >= best - tol) & (Q_star[idx, p2] >= best - tol))
    return round(100.0 * float(same[nt].mean()), 2)


def run_learn(cfg: Config) -> list[Row]:
    """Updates/s on the 30^3 grid (median of repeats, as steps / LearningResult.seconds);
    policy agreement after a long run."""
    mdp = grid(30)
    Q_star = value_iteration(mdp, epsilon=1e-10).Q
    assert Q_star is not None
    n = 5_000_000 if cfg.quick else 20_000_000
    n_py = 300_000 if cfg.quick else 2_000_000
    reps = 3 if cfg.quick else 7
    kw: dict[str, Any] = {"alpha": ALPHA, "epsilon": EPSILON}
    learners: dict[str, Callable[[int, int], Any]] = {
        "auvplan q_learning": lambda steps, seed: q_learning(mdp, n_steps=steps, seed=seed, **kw),
        "auvplan sarsa": lambda steps, seed: sarsa(mdp, n_steps=steps, seed=seed, **kw),
        "auvplan dyna_q, planning_steps=0": lambda steps, seed: dyna_q(
            mdp, n_steps=steps, seed=seed, planning_steps=0, **kw),
        f"auvplan dyna_q, planning_steps={PLANNING_STEPS}": lambda steps, seed: dyna_q(
            mdp, n_steps=steps // (PLANNING_STEPS + 1), seed=seed,
            planning_steps=PLANNING_STEPS, **kw),
    }
    for f in learners.values():
        f(1000, 0)  # compile or load from the cache
    py_rates = []
    rates: dict[str, list[float]] = {k: [] for k in learners}
    real: dict[str, list[float]] = {k: [] for k in learners}
    for rep in range(reps):  # one of each per round
        for k, f in learners.items():
            r = f(n, rep)
            rates[k].append((r.steps + r.planning_updates) / r.seconds)
            real[k].append(r.steps / r.seconds)
        p = python_q_learning(mdp, n_py, ALPHA, EPSILON, seed=rep)
        py_rates.append(p.steps / p.seconds)
    py = median(py_rates)
    rows: list[Row] = []
    for k in learners:
        rows.append({
            "implementation": k,
            "steps per run": int(n if "=10" not in k else n // (PLANNING_STEPS + 1)),
            "M updates/s (median)": round(median(rates[k]) / 1e6, 2),
            "M updates/s (best)": round(max(rates[k]) / 1e6, 2),
            "M real steps/s": round(median(real[k]) / 1e6, 2),
            "x pure Python": round(median(rates[k]) / py, 1),
        })
    rows.append({
        "implementation": "pure-Python Q-learning (lists, random)",
        "steps per run": n_py,
        "M updates/s (median)": round(py / 1e6, 3),
        "M updates/s (best)": round(max(py_rates) / 1e6, 3),
        "M real steps/s": round(py / 1e6, 3),
        "x pure Python": 1.0,
    })
    # learned policies after a long run
    n_long = 20_000_000 if cfg.quick else 100_000_000
    for k in ("auvplan q_learning", "auvplan sarsa"):
        r = learners[k](n_long, 123)
        rows.append({"implementation": f"{k}: policy after {n_long:.0e} steps",
                     **policy_quality(mdp, r.Q, Q_star)})
    return rows


def run_learn_small(cfg: Config) -> list[Row]:
    """The 10^3 grid: auvplan, pure Python and mushroom-rl Q-learning with the same
    parameters and step budget; throughput and the learned policies."""
    mdp = grid(10)
    Q_star = value_iteration(mdp, epsilon=1e-10).Q
    assert Q_star is not None
    n = 30_000 if cfg.quick else 300_000
    seed = 7
    rows: list[Row] = []
    q_learning(mdp, n_steps=1000, seed=0)
    r = q_learning(mdp, n_steps=n, alpha=ALPHA, epsilon=EPSILON, seed=seed)
    rates = []
    for s in range(5):
        rs = q_learning(mdp, n_steps=n, alpha=ALPHA, epsilon=EPSILON, seed=s)
        rates.append(rs.steps / rs.seconds)
    rows.append({"implementation": "auvplan q_learning", "steps": n,
                 "updates/s": round(median(rates)), "agrees with auvplan %": 100.0,
                 **policy_quality(mdp, r.Q, Q_star)})
    p = python_q_learning(mdp, n, ALPHA, EPSILON, seed=seed)
    rows.append({"implementation": "pure-Python Q-learning", "steps": n,
                 "updates/s": round(p.steps / p.seconds),
                 "agrees with auvplan %": agreement(mdp, r.Q, p.q_array(), Q_star),
                 **policy_quality(mdp, p.q_array(), Q_star)})
    m = mushroom_q_learning(mdp, n, ALPHA, EPSILON, seed=seed,
                            python=mushroom_python(cfg.mushroom_python))
    if m.ok and m.Q is not None:
        rows.append({"implementation": f"mushroom-rl {m.version} QLearning (FiniteMDP)",
                     "steps": n, "updates/s": round(m.steps / m.seconds),
                     "agrees with auvplan %": agreement(mdp, r.Q, m.Q, Q_star),
                     **policy_quality(mdp, m.Q, Q_star)})
    else:
        rows.append({"implementation": "mushroom-rl QLearning", "steps": n,
                     "updates/s": None, "note": f"could not run: {m.reason}"})
    big = grid(30)
    mb = mushroom_q_learning(big, 10, python=mushroom_python(cfg.mushroom_python))
    rows.append({"implementation": "mushroom-rl on the 30^3 grid", "steps": None,
                 "updates/s": None,
                 "note": "could not run: " + (mb.reason or "ran (unexpected)")})
    return rows
