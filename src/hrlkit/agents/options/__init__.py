"""Options (Sutton, Precup & Singh 1999): the option ⟨I, π, β⟩, exact option models, subgoal
options. SMDP Q-learning over options is :class:`hrlkit.SMDPQLearning`.

Intra-option Q-learning is :class:`hrlkit.IntraOptionQLearning` (module
:mod:`hrlkit.agents.options.intra`), not imported here: it extends SMDPQLearning, whose module
imports :class:`Option` from this package.
"""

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
    "Option",
    "OptionModels",
    "hallway_options",
    "option_models",
    "smdp_value_iteration",
    "subgoal_option",
    "value_iteration_sweeps",
]
