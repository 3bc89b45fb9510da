"""auvplan: adaptive mission planning for autonomous underwater vehicles.

Layers (imports point down only): cli -> sim -> executive -> adapter -> mission / world /
vehicle -> mdp (the domain-free engine).
"""

__version__ = "0.1.0"


def _register_gymnasium_envs() -> None:
    """Register auvplan/PipelineTracking-v0 and auvplan/WhaleTracking-v0 with Gymnasium
    (string entry points: the environment modules load only when an environment is made)."""
    from auvplan.gym import register_envs

    register_envs()


_register_gymnasium_envs()
