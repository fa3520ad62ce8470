"""Fingerprints of the learners on the shared engine: is a speed change bit-identical?

Runs SMDP Q-learning (over primitives only, and with an option), intra-option Q-learning,
HAMQ, HEXQ and NestedQ for fixed seeds, on deterministic and stochastic models, and prints one
SHA-256 per run over the learner's arrays and its per-episode results. MAXQ has its own script
(``benchmarks/maxq_fingerprint.py``). Compare the output before and after a change:
``python benchmarks/engine_fingerprint.py > a.txt``.
"""

from __future__ import annotations

import hashlib
import sys

import numpy as np

from hrlkit import (
    Boltzmann,
    EpsilonGreedy,
    IntraOptionQLearning,
    Option,
    Schedule,
    SMDPQLearning,
    TabularModel,
)
from hrlkit.agents.ham import HAMQLearning
from hrlkit.agents.ham.maze import maze_ham
from hrlkit.agents.hexq import discover
from hrlkit.agents.hexq.taxi import taxi_variables
from hrlkit.envs.dietterich_taxi import DietterichTaxiEnv
from hrlkit.envs.obstacle_maze import ObstacleMazeEnv
from hrlkit.experiments.animat import AnimatConfig, _agent, _env
from hrlkit.experiments.taxi_hexq import TaxiHexqConfig, make_hexq


def _digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def _result_arrays(result) -> tuple:
    return result.returns, result.lengths, result.terminated


def smdp_runs(steps: int) -> None:
    models = {
        "taxi": TabularModel.from_gymnasium("Taxi-v4"),
        "frozenlake": TabularModel.from_gymnasium("FrozenLake-v1"),
    }
    for model_name, model in models.items():
        n = model.n_states
        south = Option(np.ones(n, bool), np.zeros(n, np.int64), np.full(n, 0.2), "south")
        configs = {
            "smdp prims": lambda: SMDPQLearning([], 0.1, 0.99, EpsilonGreedy(0.1)),
            "smdp prims sched": lambda: SMDPQLearning(
                [],
                Schedule(0.5, "inverse", 0.01, per="visit"),
                0.95,
                EpsilonGreedy(Schedule(1.0, "linear", -1e-5, limit=0.05)),
            ),
            "smdp prims boltz": lambda: SMDPQLearning([], 0.2, 0.99, Boltzmann(2.0)),
            "smdp option": lambda s=south: SMDPQLearning([s], 0.1, 0.99, EpsilonGreedy(0.1)),
            "intra option": lambda s=south: IntraOptionQLearning([s], 0.1, 0.99),
        }
        for name, make in configs.items():
            for seed in (0, 1):
                agent = make()
                results = [agent.learn(model, steps, seed=seed)]
                results.append(agent.learn(model, steps // 3, seed=seed + 10, reset=False))
                arrays = [agent.Q, agent.visits] + [a for r in results for a in _result_arrays(r)]
                print(f"{model_name:<11}{name:<20}seed={seed} {_digest(*arrays)}")


def ham_runs(steps: int) -> None:
    for p in (1.0, 0.8):
        model = ObstacleMazeEnv(move_probability=p).model()
        for crossings in (True, False):
            for seed in (0, 1):
                agent = HAMQLearning(maze_ham(at_crossings=crossings),
                                     Schedule(0.5, "inverse", 0.01, per="visit"), 0.999,
                                     EpsilonGreedy(0.1))  # fmt: skip
                result = agent.learn(model, steps, seed=seed)
                arrays = [agent.Q, *_result_arrays(result)]
                print(f"maze p={p:<5}hamq crossings={crossings!s:<6}seed={seed} "
                      f"{_digest(*arrays)}")  # fmt: skip


def hexq_runs(steps: int) -> None:
    config = TaxiHexqConfig()
    for fickle in (False, True):
        model = DietterichTaxiEnv(fickle=fickle).model()
        hierarchy = discover(model, taxi_variables, steps=config.discovery_steps, seed=0)
        for seed in (0, 1):
            agent = make_hexq(config, hierarchy)
            result = agent.learn(model, steps, seed=seed)
            arrays = [agent.E, *agent.tables, *_result_arrays(result)]
            print(f"taxi fickle={fickle!s:<6}hexq{'':<10}seed={seed} {_digest(*arrays)}")


def nql_runs(trials: int) -> None:
    config = AnimatConfig()
    for system in ("hierarchical", "hierarchical_improved", "flat"):
        for seed in (0, 1):
            agent = _agent(config, system)
            result = agent.learn(_env(config), episodes=trials, seed=np.random.default_rng(seed))
            history = result.trials
            summary = np.array([(t.behaviour, t.start, t.steps, t.reached) for t in history],
                               dtype=np.int64)  # fmt: skip
            arrays = [*agent.state, summary]
            print(f"animat {system:<25}seed={seed} {_digest(*arrays)}")


def main(steps: int = 100_000) -> None:
    smdp_runs(steps)
    ham_runs(steps)
    hexq_runs(steps)
    nql_runs(max(steps // 500, 20))


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 100_000)
