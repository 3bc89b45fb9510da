"""The record the mission adapter keeps of each replan."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class ReplanRecord:
    """One call of the mission adapter: why, when, how long, how big, and what it gave."""

    cause: str
    step: int
    seconds: float
    n_states: int
    algorithm: str
    plan_length: int
    feasible: bool
    iterations: int = 0
    budget_ran_out: bool = False
    """The adapter.time_budget_s ran out: the plan (if any) is the best found by then."""
    region: str = ""
    """How the planning region was made smaller to fit adapter.memory_limit_mb ("": not)."""
    kind: str = "replan"
    """"initial": the call that made the mission's first plan (or first policy); "replan":
    every call after it. The executive's task sets it (tasks/)."""
