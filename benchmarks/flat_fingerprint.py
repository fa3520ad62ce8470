"""Fingerprints of the flat learners: is a speed change bit-identical?

Runs QLearning, PengQLambda and WatkinsQLambda under constant and scheduled α and exploration
(ε-greedy, Boltzmann, greedy), on a deterministic model (Taxi-v4) and stochastic ones
(slippery FrozenLake, the fickle Dietterich taxi), for fixed seeds and including a continued
run (``reset=False``) and the Python driver, and prints one SHA-256 per run over Q and the
per-episode returns, lengths and terminations. Compare the output before and after a change:
``python benchmarks/flat_fingerprint.py > a.txt``.
"""

from __future__ import annotations

import hashlib
import sys

import gymnasium as gym
import numpy as np

from hrlkit import (
    Boltzmann,
    EpsilonGreedy,
    Greedy,
    PengQLambda,
    QLearning,
    Schedule,
    TabularModel,
    WatkinsQLambda,
)
from hrlkit.envs.dietterich_taxi import DietterichTaxiEnv


def _digest(agent, results) -> str:
    h = hashlib.sha256(np.ascontiguousarray(agent.Q).tobytes())
    for result in results:
        for a in (result.returns, result.lengths, result.terminated):
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def configurations():
    """(name, agent factory) pairs: every exploration kind, constant and moving schedules."""
    eps_linear = Schedule(1.0, "linear", -1e-5, limit=0.05)
    eps_episode = Schedule(0.5, "exponential", 0.99, limit=0.01, per="episode")
    alpha_visit = Schedule(0.5, "inverse", 0.01, per="visit")
    alpha_step = Schedule(0.5, "exponential", 0.99999, limit=0.05)
    lam = {"lambda_": 0.9}
    return [
        ("q const", lambda: QLearning(0.1, 0.99, EpsilonGreedy(0.1))),
        ("q eps-linear", lambda: QLearning(0.1, 0.99, EpsilonGreedy(eps_linear))),
        ("q eps-episode", lambda: QLearning(0.1, 0.99, EpsilonGreedy(eps_episode))),
        ("q alpha-visit", lambda: QLearning(alpha_visit, 0.95, EpsilonGreedy(0.2))),
        ("q alpha-step", lambda: QLearning(alpha_step, 0.99, EpsilonGreedy(0.1))),
        ("q boltzmann", lambda: QLearning(0.2, 0.99, Boltzmann(2.0))),
        ("q boltz-cool", lambda: QLearning(0.2, 0.99, Boltzmann.cooling(per="step"))),
        ("q greedy-opt", lambda: QLearning(0.3, 0.9, Greedy(), q_init=5.0)),
        ("q eps=0", lambda: QLearning(0.1, 0.99, EpsilonGreedy(0.0))),
        ("q eps=1", lambda: QLearning(0.1, 0.99, EpsilonGreedy(1.0))),
        ("peng const", lambda: PengQLambda(0.1, 0.99, exploration=EpsilonGreedy(0.1), **lam)),
        (
            "peng repl-sched",
            lambda: PengQLambda(
                alpha_step, 0.99, 0.8, EpsilonGreedy(eps_linear), traces="replacing"
            ),
        ),
        ("peng boltz", lambda: PengQLambda(0.1, 0.99, 0.7, Boltzmann(1.0))),
        ("watkins const", lambda: WatkinsQLambda(0.1, 0.99, exploration=EpsilonGreedy(0.1), **lam)),
        (
            "watkins repl-sched",
            lambda: WatkinsQLambda(
                alpha_step, 0.99, 0.8, EpsilonGreedy(eps_episode), traces="replacing"
            ),
        ),
        ("watkins boltz", lambda: WatkinsQLambda(0.1, 0.99, 0.7, Boltzmann(1.0))),
        ("watkins greedy", lambda: WatkinsQLambda(0.1, 0.99, 0.9, Greedy(), q_init=1.0)),
    ]


def main(steps: int = 100_000) -> None:
    models = {
        "taxi": TabularModel.from_gymnasium("Taxi-v4"),
        "frozenlake": TabularModel.from_gymnasium("FrozenLake-v1"),
        "fickle": DietterichTaxiEnv(fickle=True).model(),
    }
    for model_name, model in models.items():
        for name, make in configurations():
            for seed in (0, 1):
                agent = make()
                results = [agent.learn(model, steps, seed=seed)]
                # a continued run: schedules go on from the counters of the first
                results.append(agent.learn(model, steps // 3, seed=seed + 10, reset=False))
                print(f"{model_name:<11}{name:<20}seed={seed} {_digest(agent, results)}")
    for name, make in configurations()[::4]:
        agent = make()
        result = agent.learn(gym.make("Taxi-v4"), steps // 20, seed=3)
        print(f"{'python':<11}{name:<20}seed=3 {_digest(agent, [result])}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 100_000)
