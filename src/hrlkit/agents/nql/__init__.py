"""Nested Q-learning with emergent behaviours (Digney 1998)."""

from hrlkit.agents.nql.agent import NestedQ, NQLResult, Trial

__all__ = ["NQLResult", "NestedQ", "Trial"]
