"""auvplan: adaptive mission planning for autonomous underwater vehicles.

Layers (imports point down only): cli -> sim -> executive -> adapter -> mission / world /
vehicle -> mdp (the domain-free engine).
"""

__version__ = "0.1.0"
