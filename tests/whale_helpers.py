"""Shared set-up of the whale-belief tests."""

from __future__ import annotations

from typing import Any

import numpy as np

from auvplan.world.whale_belief import WhaleBelief


def belief_at(n: int, seed: int, pos: Any, vel: Any) -> WhaleBelief:
    """A started belief of `n` particles, all weighted alike, at positions `pos` with
    velocities `vel` (one row for every particle, or one row a particle)."""
    belief = WhaleBelief(n, seed=seed)
    first = np.rint(np.asarray(pos, dtype=float).reshape(-1, 3)[0]).astype(int)
    belief.start((int(first[0]), int(first[1]), int(first[2])))
    belief.pos[:] = pos
    belief.vel[:] = vel
    return belief
