"""Fingerprints of MAXQ-Q learning on Dietterich's Taxi: is a speed change bit-identical?

Runs each taxi-maxq MAXQ system (and MAXQ-0) for a fixed seed on the deterministic and fickle
taxi and prints one SHA-256 per run over C, C̃, V and the per-episode returns and lengths.
Compare the output before and after a change: ``python benchmarks/maxq_fingerprint.py > a.txt``.
"""

from __future__ import annotations

import hashlib
import sys

import numpy as np

from hrlkit.agents.maxq import MAXQ0
from hrlkit.agents.maxq.taxi import taxi_task_graph
from hrlkit.envs.dietterich_taxi import DietterichTaxiEnv
from hrlkit.experiments.taxi_maxq import TaxiMaxqConfig, make_agent


def fingerprint(agent, model, steps: int, seed: int) -> str:
    result = agent.learn(model, steps, seed=seed)
    h = hashlib.sha256()
    for a in (agent.C, agent.C_tilde, agent.V, result.returns, result.lengths, result.terminated):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def main(steps: int = 200_000) -> None:
    config = TaxiMaxqConfig()
    for fickle in (False, True):
        model = DietterichTaxiEnv(fickle=fickle).model()
        for seed in (0, 1):
            for system in ("maxq_abstraction", "maxq_no_abstraction", "maxq_greedy"):
                digest = fingerprint(make_agent(config, system), model, steps, seed)
                print(f"fickle={fickle} seed={seed} {system:<22}{digest}")
            agent = MAXQ0(taxi_task_graph(), alpha=0.25, init=0.123)
            digest = fingerprint(agent, model, steps, seed)
            print(f"fickle={fickle} seed={seed} {'maxq0':<22}{digest}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 200_000)
