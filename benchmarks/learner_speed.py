"""Primitive steps per second of every compiled learner, for two source trees side by side.

``python benchmarks/learner_speed.py BEFORE_SRC AFTER_SRC [rounds]`` runs each learner in a
fresh process per tree (``PYTHONPATH=<tree>``), alternating the trees round by round so that
both are sampled over the same stretch of the machine's load, and prints the best rate of each
and their ratio (steps per second of the measuring thread's CPU time: the machine may be
shared). Compilation (or loading Numba's cache) happens before the timing. Learners:
flat Q-learning, Peng's and Watkins's Q(λ) and MAXQ's flat Q (taxi-maxq's cooling Boltzmann)
on Taxi; SMDP Q over primitives only and with one option; MAXQ-Q with and without
abstraction; HAMQ on the obstacle maze; HEXQ on Taxi; NestedQ on the animat world.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

PROBE = r"""
import inspect, json, sys, time
import numpy as np
import hrlkit
from hrlkit import EpsilonGreedy, Option, SMDPQLearning, TabularModel

name, steps = sys.argv[1], int(sys.argv[2])
taxi = lambda: TabularModel.from_gymnasium("Taxi-v4")
eps = EpsilonGreedy(0.1)
if name in ("QLearning", "PengQLambda", "WatkinsQLambda"):
    kw = {} if name == "QLearning" else {"lambda_": 0.9}
    make, model = lambda: getattr(hrlkit, name)(0.1, 0.99, exploration=eps, **kw), taxi()
elif name in ("flat_q", "maxq_abstraction", "maxq_no_abstraction"):
    from hrlkit.envs.dietterich_taxi import DietterichTaxiEnv
    from hrlkit.experiments.taxi_maxq import TaxiMaxqConfig, make_agent
    make, model = lambda: make_agent(TaxiMaxqConfig(), name), DietterichTaxiEnv().model()
elif name == "smdp_primitives":
    make, model = lambda: SMDPQLearning([], 0.1, 0.99, eps), taxi()
elif name == "smdp_option":
    model = taxi()
    n = model.n_states
    south = Option(np.ones(n, bool), np.zeros(n, np.int64), np.full(n, 0.2), "south")
    make = lambda: SMDPQLearning([south], 0.1, 0.99, eps)
elif name == "hamq":
    from hrlkit.agents.ham import HAMQLearning
    from hrlkit.agents.ham.maze import maze_ham
    from hrlkit.envs.obstacle_maze import ObstacleMazeEnv
    model = ObstacleMazeEnv(move_probability=0.8).model()
    make = lambda: HAMQLearning(maze_ham(), 0.1, 0.999, eps)
elif name == "hexq":
    from hrlkit.agents.hexq import discover
    from hrlkit.agents.hexq.taxi import taxi_variables
    from hrlkit.envs.dietterich_taxi import DietterichTaxiEnv
    from hrlkit.experiments.taxi_hexq import TaxiHexqConfig, make_hexq
    model = DietterichTaxiEnv().model()
    h = discover(model, taxi_variables, steps=TaxiHexqConfig().discovery_steps, seed=0)
    make = lambda: make_hexq(TaxiHexqConfig(), h)
if name.startswith("nql_"):
    from hrlkit.experiments.animat import AnimatConfig, _agent, _env
    cfg, system = AnimatConfig(), name[4:]
    if "trials" in inspect.signature(hrlkit.NestedQ.learn).parameters:  # a tree from before
        # the agent protocol (issue 12): learn(env, trials, rng), the steps on the agent
        _agent(cfg, system).learn(_env(cfg), 1, np.random.default_rng(1))
        agent = _agent(cfg, system)
        start = time.thread_time()
        agent.learn(_env(cfg), steps, np.random.default_rng(0))
        rate = agent.steps / (time.thread_time() - start)
    else:
        _agent(cfg, system).learn(_env(cfg), episodes=1, seed=1)
        agent = _agent(cfg, system)
        start = time.thread_time()
        result = agent.learn(_env(cfg), episodes=steps, seed=0)
        rate = result.steps / (time.thread_time() - start)
else:
    make().learn(model, 1000, seed=1)
    agent = make()
    start = time.thread_time()
    result = agent.learn(model, steps, seed=0)
    rate = result.steps / (time.thread_time() - start)
print(json.dumps(rate))
"""

LEARNERS = {
    "QLearning": 2_000_000,
    "PengQLambda": 1_000_000,
    "WatkinsQLambda": 1_000_000,
    "flat_q": 1_000_000,
    "smdp_primitives": 2_000_000,
    "smdp_option": 2_000_000,
    "maxq_abstraction": 1_000_000,
    "maxq_no_abstraction": 1_000_000,
    "hamq": 1_000_000,
    "hexq": 1_000_000,
    "nql_hierarchical": 350,
    "nql_hierarchical_improved": 350,
}


def rate(src: str, name: str, steps: int) -> float:
    env = {**os.environ, "PYTHONPATH": src}
    out = subprocess.run([sys.executable, "-c", PROBE, name, str(steps)], env=env,
                         capture_output=True, text=True, check=True)  # fmt: skip
    return float(json.loads(out.stdout.strip().splitlines()[-1]))


def main(before: str, after: str, rounds: int = 3) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    for name, steps in LEARNERS.items():
        best = {"before": 0.0, "after": 0.0}
        for _ in range(rounds):
            for label, src in (("before", before), ("after", after)):
                best[label] = max(best[label], rate(src, name, steps))
        out[name] = best
        print(f"{name:<28}{best['before']:>14,.0f}{best['after']:>14,.0f} steps/s   "
              f"after/before {best['after'] / best['before']:.2f}", flush=True)  # fmt: skip
    return out


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]) if len(sys.argv) > 3 else 3)
