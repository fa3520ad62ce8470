"""Speed of the stand-up learners: simulated seconds per wall second and trials per minute.

The flat actor-critic (servo condition) and the hierarchical learner (the experiment's default
condition: ΔX = 1, servo) each learn for ``trials`` trials (default 40) from seed 0 on one
process.

.venv/bin/python benchmarks/standup_learners.py [trials]
"""

from __future__ import annotations

import sys
import time

import numpy as np

from hrlkit.agents.subgoal.actor_critic import ActorCriticConfig
from hrlkit.agents.subgoal.flat import FlatActorCritic
from hrlkit.agents.subgoal.lower import LowerLevel
from hrlkit.agents.subgoal.servo import Servo
from hrlkit.agents.subgoal.upper import HierarchicalConfig, HierarchicalStandUp
from hrlkit.envs.standup import StandUp


def flat(trials: int) -> tuple[float, float]:
    env, rng = StandUp(), np.random.default_rng(0)
    learner = FlatActorCritic(config=ActorCriticConfig(noise_sigma=0.1), servo=Servo(kd=0.07))
    agent = learner.build(env)
    t0 = time.perf_counter()
    simulated = sum(learner.trial(env, agent, rng, 300).duration for _ in range(trials))
    return simulated, time.perf_counter() - t0


def hierarchical(trials: int) -> tuple[float, float]:
    env, rng = StandUp(), np.random.default_rng(0)
    lower = LowerLevel(config=ActorCriticConfig(noise_sigma=0.1), servo=Servo(kd=0.07))
    hier = HierarchicalStandUp(HierarchicalConfig(), lower)
    t0 = time.perf_counter()
    simulated = sum(hier.trial(env, rng).duration for _ in range(trials))
    return simulated, time.perf_counter() - t0


if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 40
    flat(2), hierarchical(2)  # compile / warm up
    for name, fn in (("flat, servo", flat), ("hierarchical dX=1, servo", hierarchical)):
        simulated, wall = fn(n)
        print(
            f"{name:28s} {simulated / wall:6.1f} simulated s / wall s, "
            f"{60 * n / wall:6.0f} trials / min ({n} trials, {simulated:.0f} simulated s)"
        )
