"""Simulated seconds per wall second of StandUp: raw MuJoCo stepping and the 100 Hz Gymnasium step.

.venv/bin/python benchmarks/standup_speed.py
"""

from __future__ import annotations

import time

import gymnasium as gym
import mujoco
import numpy as np

import hrlkit.envs  # noqa: F401  (registers hrlkit/StandUp-v1)
from hrlkit.envs.standup import StandUp

SIM_SECONDS = 60.0


def raw() -> float:
    env = StandUp()
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    simulated = 0.0
    while simulated < SIM_SECONDS:
        env.reset()
        for _ in range(300):  # 3 s episodes at 100 Hz, torques from the controller's point
            env.data.ctrl[:] = rng.uniform(-1, 1, 2) * env.torque_limits
            mujoco.mj_step(env.model, env.data, nstep=10)
        simulated += 3.0
    return simulated / (time.perf_counter() - t0)


def gym_step(make: bool) -> float:
    env = gym.make("hrlkit/StandUp-v1") if make else StandUp()
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    steps = 0
    while steps * 0.01 < SIM_SECONDS:
        env.reset(seed=steps)
        for _ in range(300):
            steps += 1
            _, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
            if terminated or truncated:
                break
    return steps * 0.01 / (time.perf_counter() - t0)


if __name__ == "__main__":
    print(f"raw mj_step (10 x 1 ms per 10 ms):   {raw():7.1f} simulated s / wall s")
    print(f"StandUp.step at 100 Hz:              {gym_step(False):7.1f} simulated s / wall s")
    print(f"gym.make(...).step (with wrappers):  {gym_step(True):7.1f} simulated s / wall s")
