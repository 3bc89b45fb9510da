"""POMCP: Monte-Carlo tree search over histories for POMDPs (Silver & Veness 2010).

Domain-free: the problem is a generative model G(s, a, rng) -> (s', o, r, done) over any
hashable observations, a root belief given as particles (states), and a rollout policy.

Each simulation draws a state s from the root particles and descends the tree of
histories h = (a_1, o_1, a_2, o_2, ...): at a history node it takes the action of largest
UCB1 value

    Q(h, a) + c * sqrt(log N(h) / N(h, a))        (untried actions first),

steps G, and descends to the child (a, o). Past the tree's edge it adds one node and
estimates the rest by a rollout of `rollout(s)` actions to `depth`. The discounted return
R = r_1 + gamma * r_2 + ... is backed up along the path:
N(h, a) += 1, Q(h, a) += (R_t - Q(h, a)) / N(h, a), with R_t the return from that node.
After `simulations` simulations (or `time_limit_s`) the action of largest Q at the root is
returned. With a seeded Generator, the search is deterministic.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from auvplan.errors import AuvplanError

Generative = Callable[[Any, int, np.random.Generator], tuple[Any, Hashable, float, bool]]


@dataclass
class _Node:
    n: int = 0
    n_a: list[int] = field(default_factory=list)
    q_a: list[float] = field(default_factory=list)
    children: dict[tuple[int, Hashable], _Node] = field(default_factory=dict)


@dataclass(frozen=True)
class POMCPResult:
    action: int
    q: list[float]
    visits: list[int]
    simulations: int
    seconds: float


def pomcp(
    generative: Generative,
    particles: Sequence[Any],
    n_actions: int,
    rollout: Callable[[Any], int],
    rng: np.random.Generator,
    gamma: float = 0.95,
    simulations: int = 200,
    depth: int = 10,
    c: float = 2.0,
    time_limit_s: float | None = None,
) -> POMCPResult:
    """The POMCP action from the root belief `particles` (see module docstring)."""
    if not particles:
        raise AuvplanError("pomcp needs at least one root particle")
    if n_actions < 1 or simulations < 1 or depth < 1 or not 0.0 < gamma <= 1.0:
        raise AuvplanError(
            f"pomcp: n_actions, simulations and depth must be >= 1 and gamma in (0, 1], got "
            f"{n_actions}, {simulations}, {depth}, {gamma}"
        )
    t0 = time.perf_counter()
    root = _new(n_actions)
    done = 0
    while done < simulations:
        if time_limit_s is not None and done and time.perf_counter() - t0 > time_limit_s:
            break
        s = particles[int(rng.integers(len(particles)))]
        _simulate(root, s, depth, generative, rollout, rng, gamma, c, n_actions)
        done += 1
    best = int(np.argmax([q if n else -math.inf for q, n in zip(root.q_a, root.n_a, strict=True)]))
    return POMCPResult(best, list(root.q_a), list(root.n_a), done, time.perf_counter() - t0)


def _new(n_actions: int) -> _Node:
    return _Node(0, [0] * n_actions, [0.0] * n_actions)


def _ucb(node: _Node, c: float) -> int:
    for a, n in enumerate(node.n_a):
        if n == 0:
            return a
    log_n = math.log(node.n)
    scores = [q + c * math.sqrt(log_n / n) for q, n in zip(node.q_a, node.n_a, strict=True)]
    return int(np.argmax(scores))


def _simulate(
    node: _Node,
    s: Any,
    depth: int,
    generative: Generative,
    rollout: Callable[[Any], int],
    rng: np.random.Generator,
    gamma: float,
    c: float,
    n_actions: int,
) -> float:
    if depth == 0:
        return 0.0
    a = _ucb(node, c)
    s2, o, r, terminal = generative(s, a, rng)
    key = (a, o)
    if terminal:
        ret = r
    elif key in node.children:
        ret = r + gamma * _simulate(
            node.children[key], s2, depth - 1, generative, rollout, rng, gamma, c, n_actions
        )
    else:
        node.children[key] = _new(n_actions)
        ret = r + gamma * _rollout(s2, depth - 1, generative, rollout, rng, gamma)
    node.n += 1
    node.n_a[a] += 1
    node.q_a[a] += (ret - node.q_a[a]) / node.n_a[a]
    return ret


def _rollout(
    s: Any,
    depth: int,
    generative: Generative,
    rollout: Callable[[Any], int],
    rng: np.random.Generator,
    gamma: float,
) -> float:
    total, discount = 0.0, 1.0
    for _ in range(depth):
        s, _, r, terminal = generative(s, rollout(s), rng)
        total += discount * r
        discount *= gamma
        if terminal:
            break
    return total
