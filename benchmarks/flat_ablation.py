"""Where the flat driver's time goes: each specialisation of :func:`hrlkit.core.drivers.flat_driver`
switched on in turn, against the benchmark's two C loops, on Taxi-v4 (ε-greedy Q-learning,
the benchmark's parameters).

Rows: the C loop (xorshift128+ in registers, no draw where an (x, u) has one outcome); the C
loop under hrlkit's contract (NumPy's PCG64 stream, a draw for every outcome: bit-identical to
hrlkit); then hrlkit's copies: general (schedules evaluated every step, outcomes searched,
draws checked for the generator at each call), + constant α and ε read once, + the
deterministic model's outcome draw without search, + PCG64 draws without the check (the copy
``QLearning`` runs). Every copy gives the same Q. Steps per second of the measuring thread's
CPU time, best of ``rounds`` interleaved rounds. Run: ``python benchmarks/flat_ablation.py``.
"""

from __future__ import annotations

import sys
import tempfile
import time

import numpy as np

from hrlkit import EpsilonGreedy, QLearning, TabularModel
from hrlkit.bench import ALPHA, EPSILON, GAMMA, CLoop
from hrlkit.core.drivers import Q_LEARNING, flat_driver
from hrlkit.core.exploration import EPSILON_GREEDY
from hrlkit.core.updates import Traces

COPIES = {
    "hrlkit, general copy": (False, False, False, False),
    "+ constant α, ε": (True, True, False, False),
    "+ one-outcome draws": (True, True, True, False),
    "+ unchecked PCG64 (QLearning's copy)": (True, True, True, True),
}


def main(steps: int = 2_000_000, rounds: int = 5) -> None:
    model = TabularModel.from_gymnasium("Taxi-v4")
    arrays = model.arrays()
    spec = QLearning(ALPHA, GAMMA, EpsilonGreedy(EPSILON))._spec()
    S, A = model.n_states, model.n_actions

    def hrlkit_run(key: tuple[bool, ...], seed: int, n: int = steps) -> tuple[float, np.ndarray]:
        driver = flat_driver(Q_LEARNING, EPSILON_GREEDY, *key)
        Q = np.zeros((S, A))
        out = (np.zeros(n), np.zeros(n, np.int64), np.zeros(n, np.bool_))
        args = (*arrays, model.max_episode_steps, Q, np.zeros((S, A), np.int64),
                np.zeros(2, np.int64), Traces.empty(S, A), np.zeros(A), spec.alpha,
                spec.exploration, GAMMA, 0.0, False, 0.0, n, n, np.random.default_rng(seed),
                *out)  # fmt: skip
        start = time.thread_time()
        driver(*args)
        return n / (time.thread_time() - start), Q

    with tempfile.TemporaryDirectory() as build:
        c_loop = CLoop(build)
        runs = {"C loop (xorshift128+)": lambda seed: c_loop.learn(model, steps, seed)[0]}
        if c_loop.has_pcg64:
            runs["C loop, hrlkit's contract"] = lambda seed: c_loop.learn(
                model, steps, seed, pcg64=True
            )[0]
        tables = []
        for name, key in COPIES.items():
            tables.append(hrlkit_run(key, 0, 20_000)[1])  # compile; the same Q from each copy
            runs[name] = lambda seed, key=key: hrlkit_run(key, seed)[0]
        assert all(np.array_equal(tables[0], t) for t in tables)
        best = dict.fromkeys(runs, 0.0)
        for seed in range(rounds):
            for name, run in runs.items():
                best[name] = max(best[name], run(seed))
    c = best["C loop (xorshift128+)"]
    for name, rate in best.items():
        print(f"{name:<40}{rate:>14,.0f} steps/s   × C {rate / c:.2f}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 2_000_000)
