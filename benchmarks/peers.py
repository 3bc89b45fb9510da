"""The peers auvplan is measured against, each a faithful plain implementation.

* :func:`numpy_value_iteration`: the plain numpy loop ``V = (R + g * V[next]).max(axis)``
  on a deterministic model's arrays, in the (S, A) or the (A, S) layout, iterated to the
  stopping rule of :func:`auvplan.mdp.value_iteration` (||V_{n+1} - V_n|| < eps (1-g)/g).
* :func:`pymdptoolbox_value_iteration`: ``mdptoolbox.mdp.ValueIteration`` on
  ``mdp.to_sparse()`` (optional package).
* :func:`python_q_learning`: tabular Q-learning in pure Python (lists, the ``random``
  module, no numpy in the loop), the same algorithm as :func:`auvplan.mdp.q_learning`
  (epsilon-greedy with random tie-breaking, constant alpha, episodes from a uniformly
  drawn non-terminal state, truncated after ``max_episode_steps``).
* :func:`mushroom_q_learning`: mushroom-rl's ``QLearning`` on its ``FiniteMDP``, run in a
  separate interpreter (mushroom-rl pins old numpy/scipy/torch versions, so it lives in
  its own virtual environment; see benchmarks/README.md).
"""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvplan.mdp import TabularMDP

# --------------------------------------------------------------------------- planning peers


def numpy_value_iteration(
    nxt: NDArray[np.intp],
    R: NDArray[np.float64],
    gamma: float,
    epsilon: float,
    layout: str,
    V0: NDArray[np.float64] | None = None,
    max_iter: int = 100_000,
) -> tuple[NDArray[np.float64], int]:
    """The plain numpy loop. ``layout`` "SA": ``nxt``, ``R`` are (S, A) and the max runs
    over axis 1; "AS": they are (A, S), max over axis 0. Returns (V, sweeps)."""
    axis = 1 if layout == "SA" else 0
    S = nxt.shape[0] if layout == "SA" else nxt.shape[1]
    V = np.zeros(S) if V0 is None else V0.copy()
    threshold = epsilon * (1.0 - gamma) / gamma
    it = 0
    while it < max_iter:
        it += 1
        V_new = (R + gamma * V[nxt]).max(axis)
        delta = np.abs(V_new - V).max()
        V = V_new
        if delta < threshold:
            break
    return V, it


def pymdptoolbox_available() -> str | None:
    """None when mdptoolbox imports, else the reason it does not."""
    try:
        import mdptoolbox.mdp  # noqa: F401
    except Exception as exc:  # pragma: no cover - depends on the environment
        return f"{type(exc).__name__}: {exc}"
    return None


def pymdptoolbox_value_iteration(
    mdp: TabularMDP, epsilon: float, max_iter: int = 10_000_000
) -> tuple[NDArray[np.float64], NDArray[np.intp], int, float, float]:
    """mdptoolbox.mdp.ValueIteration on ``mdp.to_sparse()`` and ``mdp.reward``.

    Its stopping rule for gamma < 1 is span(V_{n+1} - V_n) < epsilon (1 - g) / g. When the
    model has a terminal state (whose value stays 0, so 0 lies between the smallest and the
    largest change) the span is at least the sup-norm, so the same epsilon gives a V at
    least as accurate as auvplan's. For gamma < 1 its constructor replaces ``max_iter`` by a
    bound it computes (Puterman, thm. 6.6.6, with a Python loop over states that slices a
    sparse column per state and action: most of its time on large models); ``max_iter`` is
    set again after construction so that only the stopping rule ends the run.

    Returns (V, policy, iterations, total seconds, seconds of ``run()`` alone).
    """
    import mdptoolbox.mdp

    P = mdp.to_sparse()
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        vi = mdptoolbox.mdp.ValueIteration(P, mdp.reward, mdp.gamma, epsilon=epsilon,
                                           max_iter=max_iter)
        vi.max_iter = max_iter
        t1 = time.perf_counter()
        vi.run()
    t2 = time.perf_counter()
    return (np.asarray(vi.V, dtype=np.float64), np.asarray(vi.policy, dtype=np.intp),
            int(vi.iter), t2 - t0, t2 - t1)


# --------------------------------------------------------------------------- learning peers


@dataclass
class PythonLearningResult:
    Q: list[list[float]]
    steps: int
    seconds: float
    visits: list[int]

    def q_array(self) -> NDArray[np.float64]:
        return np.array(self.Q, dtype=np.float64)


def python_q_learning(
    mdp: TabularMDP,
    n_steps: int,
    alpha: float = 0.1,
    epsilon: float = 0.1,
    seed: int = 0,
    max_episode_steps: int = 1000,
    count_visits: bool = False,
) -> PythonLearningResult:
    """Tabular Q-learning in pure Python on a deterministic model (K = 1).

    Q(s, a) += alpha (r + gamma max_a' Q(s', a') - Q(s, a)), the max dropped at a terminal
    s'. The loop touches only Python lists and ``random.Random``; the model is converted to
    lists before the clock starts. With ``count_visits`` (off when timing), ``visits[s]``
    counts the updates of state s.
    """
    if mdp.n_successors != 1:
        raise ValueError("python_q_learning is written for deterministic (K = 1) models")
    S, A = mdp.n_states, mdp.n_actions
    ns: list[list[int]] = mdp.next_state[:, :, 0].tolist()
    rw: list[list[float]] = mdp.reward.tolist()
    term: list[bool] = mdp.terminal_mask.tolist()
    starts: list[int] = np.flatnonzero(~mdp.terminal_mask).tolist()
    gamma = mdp.gamma
    Q = [[0.0] * A for _ in range(S)]
    visits = [0] * S
    rng = random.Random(seed)
    rand = rng.random
    randrange = rng.randrange
    actions = range(A)
    n_starts = len(starts)
    if count_visits:  # the same loop with one more statement, kept apart from the timed one
        return _python_q_learning_counting(ns, rw, term, starts, S, A, gamma, n_steps, alpha,
                                           epsilon, seed, max_episode_steps)

    t0 = time.perf_counter()
    s = starts[randrange(n_starts)]
    ep_len = 0
    for _ in range(n_steps):
        q = Q[s]
        if rand() < epsilon:
            a = randrange(A)
        else:
            m = max(q)
            if q.count(m) == 1:
                a = q.index(m)
            else:
                a = rng.choice([b for b in actions if q[b] == m])
        s2 = ns[s][a]
        r = rw[s][a]
        done = term[s2]
        target = r if done else r + gamma * max(Q[s2])
        q[a] += alpha * (target - q[a])
        ep_len += 1
        if done or ep_len >= max_episode_steps:
            s = starts[randrange(n_starts)]
            ep_len = 0
        else:
            s = s2
    seconds = time.perf_counter() - t0
    return PythonLearningResult(Q, n_steps, seconds, visits)


def _python_q_learning_counting(
    ns: list[list[int]], rw: list[list[float]], term: list[bool], starts: list[int], S: int,
    A: int, gamma: float, n_steps: int, alpha: float, epsilon: float, seed: int,
    max_episode_steps: int,
) -> PythonLearningResult:
    Q = [[0.0] * A for _ in range(S)]
    visits = [0] * S
    rng = random.Random(seed)
    t0 = time.perf_counter()
    s = starts[rng.randrange(len(starts))]
    ep_len = 0
    for _ in range(n_steps):
        q = Q[s]
        if rng.random() < epsilon:
            a = rng.randrange(A)
        else:
            m = max(q)
            a = q.index(m) if q.count(m) == 1 else rng.choice(
                [b for b in range(A) if q[b] == m])
        s2 = ns[s][a]
        r = rw[s][a]
        done = term[s2]
        target = r if done else r + gamma * max(Q[s2])
        q[a] += alpha * (target - q[a])
        visits[s] += 1
        ep_len += 1
        if done or ep_len >= max_episode_steps:
            s = starts[rng.randrange(len(starts))]
            ep_len = 0
        else:
            s = s2
    return PythonLearningResult(Q, n_steps, time.perf_counter() - t0, visits)


# mushroom-rl runs in another interpreter: this script is sent to it on stdin.
_MUSHROOM_SCRIPT = r"""
import json, sys, time
import numpy as np
from mushroom_rl.algorithms.value import QLearning
from mushroom_rl.core import Core
from mushroom_rl.environments import FiniteMDP
from mushroom_rl.policy import EpsGreedy
try:
    from mushroom_rl.rl_utils.parameters import Parameter
except ImportError:  # mushroom-rl < 2
    from mushroom_rl.utils.parameters import Parameter

cfg = json.loads(sys.argv[1])
data = np.load(cfg["npz"])
ns, rw, term, mu = data["next_state"], data["reward"], data["terminal"], data["mu"]
S, A = ns.shape
np.random.seed(cfg["seed"])
p = np.zeros((S, A, S))
r = np.zeros((S, A, S))
rows, acts = np.meshgrid(np.arange(S), np.arange(A), indexing="ij")
p[rows, acts, ns] = 1.0
r[rows, acts, ns] = rw
p[term] = 0.0  # mushroom-rl's FiniteMDP marks a state absorbing when its row is all zero
env = FiniteMDP(p, r, mu=mu, gamma=cfg["gamma"], horizon=cfg["horizon"])
policy = EpsGreedy(epsilon=Parameter(value=cfg["epsilon"]))
agent = QLearning(env.info, policy, learning_rate=Parameter(value=cfg["alpha"]))
core = Core(agent, env)
core.learn(n_steps=min(1000, cfg["n_steps"]), n_steps_per_fit=1, quiet=True)  # warm-up
agent.Q.table[:] = 0.0
t0 = time.perf_counter()
core.learn(n_steps=cfg["n_steps"], n_steps_per_fit=1, quiet=True)
seconds = time.perf_counter() - t0
np.save(cfg["q_out"], agent.Q.table)
import mushroom_rl
print(json.dumps({"seconds": seconds, "steps": cfg["n_steps"],
                  "version": mushroom_rl.__version__}))
"""


@dataclass
class MushroomResult:
    ok: bool
    reason: str = ""
    steps: int = 0
    seconds: float = float("nan")
    Q: NDArray[np.float64] | None = None
    version: str = ""


def mushroom_python(explicit: str | None = None) -> str | None:
    """The interpreter to run mushroom-rl in: ``explicit``, else ``$AUVPLAN_MUSHROOM_PYTHON``,
    else this one if it imports mushroom_rl; None when there is none."""
    for cand in (explicit, os.environ.get("AUVPLAN_MUSHROOM_PYTHON")):
        if cand:
            return cand
    try:
        import mushroom_rl  # noqa: F401
    except Exception:
        return None
    return sys.executable


def mushroom_q_learning(
    mdp: TabularMDP,
    n_steps: int,
    alpha: float = 0.1,
    epsilon: float = 0.1,
    seed: int = 0,
    max_episode_steps: int = 1000,
    python: str | None = None,
    timeout: float = 600.0,
) -> MushroomResult:
    """mushroom-rl's tabular QLearning on a dense FiniteMDP of a deterministic model.

    FiniteMDP needs dense (S, A, S) transition and reward arrays (2 x 8 S^2 A bytes), so it
    only runs on small grids. The time covers ``core.learn`` alone (after a warm-up run).
    """
    exe = mushroom_python(python)
    if exe is None:
        return MushroomResult(False, "mushroom-rl is not installed (see benchmarks/README.md)")
    S, A = mdp.n_states, mdp.n_actions
    dense_bytes = 2 * 8 * S * S * A
    if dense_bytes > 4 * 2**30:
        return MushroomResult(
            False, f"FiniteMDP needs dense S x A x S arrays: {dense_bytes / 2**30:.0f} GiB"
        )
    with tempfile.TemporaryDirectory() as tmp:
        npz = Path(tmp) / "model.npz"
        q_out = Path(tmp) / "q.npy"
        starts = (~mdp.terminal_mask).astype(np.float64)
        np.savez(npz, next_state=mdp.next_state[:, :, 0], reward=mdp.reward,
                 terminal=mdp.terminal_mask, mu=starts / starts.sum())
        cfg = {"npz": str(npz), "q_out": str(q_out), "n_steps": int(n_steps), "alpha": alpha,
               "epsilon": epsilon, "seed": seed, "gamma": mdp.gamma,
               "horizon": max_episode_steps}
        try:
            proc = subprocess.run([exe, "-c", _MUSHROOM_SCRIPT, json.dumps(cfg)],
                                  capture_output=True, text=True, timeout=timeout,
                                  check=False)
        except (OSError, subprocess.TimeoutExpired) as exc:
            return MushroomResult(False, f"{type(exc).__name__}: {exc}")
        if proc.returncode != 0:
            last = (proc.stderr.strip().splitlines() or ["no output"])[-1]
            return MushroomResult(False, f"mushroom-rl failed: {last[:200]}")
        out: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
        return MushroomResult(True, "", int(out["steps"]), float(out["seconds"]),
                              np.load(q_out), str(out["version"]))
