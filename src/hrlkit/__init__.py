"""hrlkit: hierarchical reinforcement learning with compiled tabular drivers.

The public API is re-exported here and imported lazily, so that ``hrlkit --help`` stays fast.
Importing hrlkit registers its environments with Gymnasium (``gymnasium.make("hrlkit/...")``);
the entry points are strings, so no env or simulator is imported.
"""

from __future__ import annotations

import importlib
from typing import Any

from hrlkit.envs.registration import register_envs

register_envs()

__version__ = "0.1.0"

_EXPORTS: dict[str, str] = {
    "TabularModel": "hrlkit.core.model",
    "value_iteration": "hrlkit.core.model",
    "policy_value": "hrlkit.core.model",
    "Schedule": "hrlkit.core.schedules",
    "EpsilonGreedy": "hrlkit.core.exploration",
    "Boltzmann": "hrlkit.core.exploration",
    "Greedy": "hrlkit.core.exploration",
    "QLearning": "hrlkit.agents.flat",
    "PengQLambda": "hrlkit.agents.flat",
    "WatkinsQLambda": "hrlkit.agents.flat",
    "SMDPQLearning": "hrlkit.agents.smdp",
    "Option": "hrlkit.agents.options",
    "IntraOptionQLearning": "hrlkit.agents.options.intra",
    "option_models": "hrlkit.agents.options",
    "smdp_value_iteration": "hrlkit.agents.options",
    "subgoal_option": "hrlkit.agents.options",
    "hallway_options": "hrlkit.agents.options",
    "FourRoomsEnv": "hrlkit.envs.four_rooms",
    "ObstacleMazeEnv": "hrlkit.envs.obstacle_maze",
    "ParrMazeEnv": "hrlkit.envs.parr_maze",
    "HAM": "hrlkit.agents.ham",
    "Machine": "hrlkit.agents.ham",
    "Act": "hrlkit.agents.ham",
    "Call": "hrlkit.agents.ham",
    "Choose": "hrlkit.agents.ham",
    "Stop": "hrlkit.agents.ham",
    "HAMQLearning": "hrlkit.agents.ham",
    "induced_smdp": "hrlkit.agents.ham",
    "MAXQQ": "hrlkit.agents.maxq",
    "MAXQ0": "hrlkit.agents.maxq",
    "TaskGraph": "hrlkit.agents.maxq",
    "MaxNode": "hrlkit.agents.maxq",
    "taxi_task_graph": "hrlkit.agents.maxq.taxi",
    "HEXQ": "hrlkit.agents.hexq",
    "Hierarchy": "hrlkit.agents.hexq",
    "DietterichTaxiEnv": "hrlkit.envs.dietterich_taxi",
    "TableEnv": "hrlkit.envs.tabular",
    "LearnResult": "hrlkit.core.drivers",
    "NestedQ": "hrlkit.agents.nql",
    "AnimatWorld": "hrlkit.envs.animat",
    "ConfigError": "hrlkit.errors",
    "HrlkitError": "hrlkit.errors",
    "ModelError": "hrlkit.errors",
    "SpaceError": "hrlkit.errors",
    "CheckpointError": "hrlkit.errors",
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'hrlkit' has no attribute '{name}'")


def __dir__() -> list[str]:
    return sorted(__all__)
