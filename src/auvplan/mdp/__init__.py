"""auvplan.mdp: a domain-free engine for finite Markov decision processes.

Nothing in this package knows of vehicles, missions or grids. It holds the model
(:class:`TabularMDP`), the planners that solve a known model (thesis section 3.1.3) and the
learners that sample it (section 3.1.4).
"""

from auvplan.mdp.model import MDPError, TabularMDP

__all__ = ["MDPError", "TabularMDP"]

from auvplan.mdp.goal_directed import (
    GoalDirectedResult,
    lao_star,
    lrtdp,
    topological_value_iteration,
)
from auvplan.mdp.learners import LearningResult, TDResult, dyna_q, q_learning, sarsa, td0
from auvplan.mdp.planners import (
    PlanningResult,
    finite_horizon,
    policy_evaluation,
    policy_iteration,
    prioritized_sweeping,
    proper_policy,
    relative_value_iteration,
    value_iteration,
)
from auvplan.mdp.schedules import (
    Constant,
    Exponential,
    Linear,
    Schedule,
    VisitCount,
    as_schedule,
)

__all__ += [
    "GoalDirectedResult",
    "PlanningResult",
    "finite_horizon",
    "lao_star",
    "lrtdp",
    "policy_evaluation",
    "policy_iteration",
    "prioritized_sweeping",
    "proper_policy",
    "relative_value_iteration",
    "topological_value_iteration",
    "value_iteration",
]

__all__ += [
    "Constant",
    "Exponential",
    "LearningResult",
    "Linear",
    "Schedule",
    "TDResult",
    "VisitCount",
    "as_schedule",
    "dyna_q",
    "q_learning",
    "sarsa",
    "td0",
]
