"""auvplan: adaptive mission planning for autonomous underwater vehicles.

Layers (imports point down only): cli -> sim -> executive -> adapter -> mission / world /
vehicle -> mdp (the domain-free engine).

Importing auvplan imports nothing else: the Gymnasium environments register on
``import auvplan.gym`` (or through the ``gymnasium.envs`` entry point), so the engine
(``import auvplan.mdp``) never loads Gymnasium.
"""

__version__ = "0.1.0"
