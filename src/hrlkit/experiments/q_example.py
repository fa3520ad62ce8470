"""Schlötzer §4.3.2: one-step Q-learning on the five-state example MDP."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from pydantic import Field

from hrlkit.agents.flat import QLearning
from hrlkit.core.exploration import EpsilonGreedy
from hrlkit.core.model import value_iteration
from hrlkit.envs.q_example import STATES, QExampleEnv, arrows
from hrlkit.experiments.base import (
    Experiment,
    ExperimentConfig,
    Task,
    TaskResult,
    scalar_sink,
)


class QExampleConfig(ExperimentConfig):
    """The report's setting: α = 0.1, γ = 0.9, Q initialised to 0."""

    seeds: int = Field(1, ge=1, description="number of independent seeds")
    alpha: float = Field(0.1, gt=0, le=1, description="learning rate α (dimensionless)")
    gamma: float = Field(0.9, ge=0, le=1, description="discount factor γ (per step)")
    epsilon: float = Field(0.5, ge=0, le=1, description="ε of ε-greedy exploration (probability)")
    steps: int = Field(5_000, ge=1, description="primitive steps of learning per seed")


def _key(state: str, action: str) -> str:
    return f"{state},{action}"


class QExample(Experiment):
    name = "q-example"
    title = "One-step Q-learning on the example MDP A..E (Schlötzer §4.3.2)"
    Config = QExampleConfig

    def tasks(self, config: ExperimentConfig) -> list[Task]:
        return [Task("q_learning", "default", i) for i in range(config.seeds)]

    def run_task(
        self, config: Any, task: Task, rng: np.random.Generator, checkpoint: Any = None
    ) -> TaskResult:
        agent = QLearning(
            alpha=config.alpha, gamma=config.gamma, exploration=EpsilonGreedy(config.epsilon)
        )
        result = agent.learn(QExampleEnv().model(), steps=config.steps, seed=rng)
        q = {_key(s, u): float(agent.Q[STATES.index(s), STATES.index(u[2:])]) for s, u in arrows()}
        metrics = {
            "episode": np.arange(result.episodes),
            "return": result.returns,
            "length": result.lengths,
        }
        scalars = scalar_sink(checkpoint)
        if scalars is not None:  # one compiled learning call: its episodes once it returns
            scalars.columns({"step_end": np.cumsum(result.lengths), **metrics}, "env steps",
                            "step_end")  # fmt: skip
        return TaskResult(
            metrics=metrics,
            data={"q_values": q},
            timing={"seconds": result.seconds, "steps": float(result.steps)},
        )

    def summarize(self, config: Any, results: Mapping[str, TaskResult]) -> dict[str, Any]:
        model = QExampleEnv().model()
        q_star = value_iteration(model, config.gamma)
        keys = [_key(s, u) for s, u in arrows()]
        per_seed: dict[str, list[float]] = {k: [] for k in keys}
        for result in results.values():  # one pass; each task read once
            for k in keys:
                per_seed[k].append(result.data["q_values"][k])
        learned = {k: float(np.mean(per_seed[k])) for k in keys}
        optimal = {
            _key(s, u): float(q_star[STATES.index(s), STATES.index(u[2:])]) for s, u in arrows()
        }
        return {
            "q_values": learned,
            "q_star": optimal,
            "max_abs_error": max(abs(learned[k] - optimal[k]) for k in keys),
            "report": {"A,u_B": 90.0, "A,u_C": 81.0, "B,u_E": 100.0, "C,u_D": 90.0, "D,u_E": 100.0},
        }

    def console(self, summary: dict[str, Any]) -> str:
        lines = [
            "Learned Q (mean over seeds) against value iteration and the report:",
            f"  {'pair':<8}{'learned':>10}{'Q*':>10}{'report':>10}",
        ]
        for key, value in summary["q_values"].items():
            lines.append(
                f"  {key:<8}{value:>10.3f}{summary['q_star'][key]:>10.3f}"
                f"{summary['report'][key]:>10.1f}"
            )
        lines.append(f"  largest error: {summary['max_abs_error']:.2e}")
        return "\n".join(lines)


EXPERIMENT = QExample()
