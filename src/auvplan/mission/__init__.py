"""Missions: the mission file schema, primitives, plans and bundled scenarios."""
