"""Options (Sutton, Precup & Singh 1999): exact option models, subgoal options, intra-option
Q-learning. SMDP Q-learning over options is :class:`hrlkit.SMDPQLearning`.

:class:`IntraOptionQLearning` is imported on first use: it extends SMDPQLearning, whose module
imports :class:`Option` from this package.
"""

from __future__ import annotations

import importlib
from typing import Any

from hrlkit.agents.options.models import (
    OptionModels,
    option_models,
    smdp_value_iteration,
    subgoal_option,
    value_iteration_sweeps,
)
from hrlkit.agents.options.option import Option
from hrlkit.agents.options.rooms import hallway_options

__all__ = [
    "IntraOptionQLearning",
    "Option",
    "OptionModels",
    "hallway_options",
    "option_models",
    "smdp_value_iteration",
    "subgoal_option",
    "value_iteration_sweeps",
]


def __getattr__(name: str) -> Any:
    if name == "IntraOptionQLearning":
        value = importlib.import_module("hrlkit.agents.options.intra").IntraOptionQLearning
        globals()[name] = value
        return value
    raise AttributeError(f"module 'hrlkit.agents.options' has no attribute '{name}'")
