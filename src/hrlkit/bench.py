"""Flat ε-greedy learning on Taxi-v4: hrlkit's drivers against a C loop and the Gymnasium
tutorial loop.

Measured in one run, in interleaved rounds (each round times every loop once, so that all are
sampled over the same stretch of the machine's load): the tutorial loop (``env.step`` in
Python, a NumPy Q table); a reference C loop of the same ε-greedy Q-learning over the same
TabularModel arrays (:data:`C_SOURCE`, built at benchmark time with the system C compiler into a
temporary directory and loaded with ctypes; skipped with one line if there is no compiler);
hrlkit's compiled driver for Q-learning, Peng's Q(λ) and Watkins's Q(λ); SMDP Q-learning over
the primitive actions only (the engine, with a trivial hook set); and hrlkit's Python driver.
Steps per second are per second of the measuring thread's CPU time (``time.thread_time``:
on a machine shared with other jobs, wall time mostly measures the others), the best over the
rounds; compile time (wall) is measured in fresh processes,
once with an empty numba cache and once with it filled. Each learner's greedy policy is scored
by its mean undiscounted return over the start states.
"""

from __future__ import annotations

import ctypes
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from typing import Any

import numpy as np

ENV_ID = "Taxi-v4"
ALPHA, GAMMA, EPSILON, LAMBDA = 0.1, 0.99, 0.1, 0.9
COMPILED_STEPS = 2_000_000
REPEATS = 3

#: The reference loop: one-step ε-greedy Q-learning, as hrlkit's compiled driver runs it (start
#: states drawn from the initial distribution; ε-greedy with uniformly random ties; an outcome
#: drawn by binary search of the cumulative probabilities; no bootstrap at termination,
#: bootstrap at the step limit). ``q_learning`` is the plain C loop: an inlined xorshift128+
#: generator kept in registers, no draw where an (x, u) has one outcome. ``q_learning_pcg64``
#: is the same loop under hrlkit's contract: NumPy's PCG64 stream (its 128-bit state passed in
#: and out) and a draw for every outcome, so that its Q is bit-identical to hrlkit's QLearning
#: for the same Generator. Built with ``cc -O2``.
C_SOURCE = r"""
#include <stdint.h>

typedef struct {
    uint64_t xs[2];
#ifdef __SIZEOF_INT128__
    unsigned __int128 state, inc;
#endif
} rng_t;

#define INLINE static inline __attribute__((always_inline))

INLINE double uniform(rng_t *g, const int pcg64) {
#ifdef __SIZEOF_INT128__
    if (pcg64) {
        const unsigned __int128 mult =
            ((unsigned __int128)2549297995355413924u << 64) | 4865540595714422341u;
        g->state = g->state * mult + g->inc;
        uint64_t x = (uint64_t)(g->state >> 64) ^ (uint64_t)g->state;
        unsigned rot = (unsigned)(g->state >> 122);
        x = (x >> rot) | (x << ((64 - rot) & 63));
        return (double)(x >> 11) * 0x1.0p-53;
    }
#endif
    uint64_t a = g->xs[0];
    const uint64_t b = g->xs[1];
    g->xs[0] = b;
    a ^= a << 23;
    g->xs[1] = a ^ b ^ (a >> 18) ^ (b >> 5);
    return (double)((g->xs[1] + b) >> 11) * 0x1.0p-53;
}

INLINE int64_t sample(const double *cdf, int64_t n, rng_t *g, const int pcg64) {
    double u = uniform(g, pcg64);
    int64_t lo = 0, hi = n - 1;
    while (lo < hi) {
        int64_t mid = (lo + hi) >> 1;
        if (u < cdf[mid]) hi = mid; else lo = mid + 1;
    }
    return lo;
}

INLINE int64_t act(const double *q, int64_t n_actions, double epsilon, rng_t *g,
                   const int pcg64) {
    if (uniform(g, pcg64) < epsilon) return (int64_t)(uniform(g, pcg64) * (double)n_actions);
    double best = q[0];
    int64_t choice = 0, count = 1;
    for (int64_t i = 1; i < n_actions; i++) {
        if (q[i] > best) { best = q[i]; choice = i; count = 1; }
        else if (q[i] == best && uniform(g, pcg64) * (double)++count < 1.0) choice = i;
    }
    return choice;
}

INLINE int64_t run(const int64_t *next_state, const double *cum, const double *reward,
                   const uint8_t *terminated, const int64_t *n_outcomes, const double *init_cdf,
                   int64_t n_states, int64_t n_actions, int64_t n_max, int64_t max_episode_steps,
                   double *Q, double alpha, double gamma, double epsilon, int64_t steps,
                   double *out_return, rng_t *g, const int pcg64) {
    int64_t t = 0, episode = 0;
    while (t < steps) {
        int64_t x = sample(init_cdf, n_states, g, pcg64), length = 0;
        double total = 0.0;
        int64_t u = act(Q + x * n_actions, n_actions, epsilon, g, pcg64);
        for (;;) {
            int64_t xu = x * n_actions + u, n = n_outcomes[xu];
            int64_t k = xu * n_max + (n > 1 || pcg64 ? sample(cum + xu * n_max, n, g, pcg64) : 0);
            int64_t x_next = next_state[k];
            double r = reward[k], bootstrap = 0.0;
            int ended = terminated[k];
            t++;
            length++;
            total += r;
            if (!ended) {
                const double *q = Q + x_next * n_actions;
                double best = q[0];
                for (int64_t i = 1; i < n_actions; i++) if (q[i] > best) best = q[i];
                bootstrap = gamma * best;
            }
            Q[xu] += alpha * (r + bootstrap - Q[xu]);
            if (ended || t >= steps || (max_episode_steps > 0 && length >= max_episode_steps))
                break;
            u = act(Q + x_next * n_actions, n_actions, epsilon, g, pcg64);
            x = x_next;
        }
        out_return[episode++] = total;
    }
    return episode;
}

int64_t q_learning(const int64_t *next_state, const double *cum, const double *reward,
                   const uint8_t *terminated, const int64_t *n_outcomes, const double *init_cdf,
                   int64_t n_states, int64_t n_actions, int64_t n_max, int64_t max_episode_steps,
                   double *Q, double alpha, double gamma, double epsilon, int64_t steps,
                   double *out_return, uint64_t *seed) {
    rng_t g;
    g.xs[0] = seed[0] ^ 0x9E3779B97F4A7C15u;
    g.xs[1] = (seed[0] + 1) * 0xBF58476D1CE4E5B9u;
    for (int i = 0; i < 20; i++) uniform(&g, 0);
    return run(next_state, cum, reward, terminated, n_outcomes, init_cdf, n_states, n_actions,
               n_max, max_episode_steps, Q, alpha, gamma, epsilon, steps, out_return, &g, 0);
}

#ifdef __SIZEOF_INT128__
int64_t q_learning_pcg64(const int64_t *next_state, const double *cum, const double *reward,
                         const uint8_t *terminated, const int64_t *n_outcomes,
                         const double *init_cdf, int64_t n_states, int64_t n_actions,
                         int64_t n_max, int64_t max_episode_steps, double *Q, double alpha,
                         double gamma, double epsilon, int64_t steps, double *out_return,
                         uint64_t *pcg) {  /* [state lo, state hi, inc lo, inc hi], updated */
    rng_t g;
    g.state = ((unsigned __int128)pcg[1] << 64) | pcg[0];
    g.inc = ((unsigned __int128)pcg[3] << 64) | pcg[2];
    int64_t n = run(next_state, cum, reward, terminated, n_outcomes, init_cdf, n_states,
                    n_actions, n_max, max_episode_steps, Q, alpha, gamma, epsilon, steps,
                    out_return, &g, 1);
    pcg[0] = (uint64_t)g.state;
    pcg[1] = (uint64_t)(g.state >> 64);
    return n;
}
#endif
"""

C_XORSHIFT = "C loop (cc -O2, xorshift128+)"
C_PCG64 = "C loop, hrlkit's contract (PCG64, every draw)"


class CLoop:
    """:data:`C_SOURCE` compiled into a temporary directory and loaded with ctypes."""

    def __init__(self, directory: str) -> None:
        compiler = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
        if compiler is None:
            raise FileNotFoundError("no C compiler (cc or gcc on PATH, or $CC)")
        source = os.path.join(directory, "q_learning.c")
        library = os.path.join(directory, "q_learning.so")
        with open(source, "w") as f:
            f.write(C_SOURCE)
        subprocess.run([compiler, "-O2", "-shared", "-fPIC", "-o", library, source],
                       check=True, capture_output=True)  # fmt: skip
        self.compiler = compiler
        lib = ctypes.CDLL(library)
        p, i, d = ctypes.c_void_p, ctypes.c_int64, ctypes.c_double
        self._runs = {}
        for name in ("q_learning", "q_learning_pcg64"):
            if hasattr(lib, name):
                run = getattr(lib, name)
                run.restype = i
                run.argtypes = [p] * 6 + [i] * 4 + [p, d, d, d, i, p, p]
                self._runs[name] = run

    @property
    def has_pcg64(self) -> bool:
        return "q_learning_pcg64" in self._runs

    def learn(self, model: Any, steps: int, seed: int, pcg64: bool = False
              ) -> tuple[float, np.ndarray, np.ndarray]:  # fmt: skip
        """ε-greedy Q-learning for ``steps`` steps; returns (steps/s, Q, episode returns).

        With ``pcg64`` the draws are those of ``np.random.default_rng(seed)``."""
        next_state, cum, reward, terminated, n_outcomes, init_cdf = model.arrays()
        terminated = terminated.astype(np.uint8)
        q = np.zeros((model.n_states, model.n_actions))
        out_return = np.zeros(steps)
        if pcg64:
            state = np.random.default_rng(seed).bit_generator.state["state"]
            mask = (1 << 64) - 1
            words = [state["state"] & mask, state["state"] >> 64, state["inc"] & mask,
                     state["inc"] >> 64]  # fmt: skip
            rng_state = np.array(words, dtype=np.uint64)
        else:
            rng_state = np.array([seed], dtype=np.uint64)
        run = self._runs["q_learning_pcg64" if pcg64 else "q_learning"]
        start = time.thread_time()
        n = run(next_state.ctypes.data, cum.ctypes.data, reward.ctypes.data,
                terminated.ctypes.data, n_outcomes.ctypes.data, init_cdf.ctypes.data,
                model.n_states, model.n_actions, next_state.shape[2],
                model.max_episode_steps or 0, q.ctypes.data, ALPHA, GAMMA, EPSILON, steps,
                out_return.ctypes.data, rng_state.ctypes.data)  # fmt: skip
        return steps / (time.thread_time() - start), q, out_return[:n]


_COMPILE_PROBE = """
import json, time, hrlkit
m = hrlkit.TabularModel.from_gymnasium("Taxi-v4")
out = {}
for cls in (hrlkit.QLearning, hrlkit.PengQLambda, hrlkit.WatkinsQLambda):
    kw = {} if cls is hrlkit.QLearning else {"lambda_": 0.9}
    agent = cls(alpha=0.1, gamma=0.99, exploration=hrlkit.EpsilonGreedy(0.1), **kw)
    start = time.perf_counter()
    agent.learn(m, steps=1000, seed=0)
    out[cls.__name__] = time.perf_counter() - start
print(json.dumps(out))
"""


def greedy_return(model: Any, Q: np.ndarray) -> float:
    """Mean undiscounted return of argmax_u Q(x, u) from the start distribution.

    Follows the most likely outcome of each step (Taxi is deterministic) until termination or
    the model's step limit, from every start state with positive probability.
    """
    policy = np.argmax(Q, axis=1)
    limit = model.max_episode_steps or 10_000
    total = 0.0
    for x0 in np.flatnonzero(model.initial > 0):
        x, ret = int(x0), 0.0
        for _ in range(limit):
            u = policy[x]
            k = int(np.argmax(model.prob[x, u]))
            ret += float(model.reward[x, u, k])
            if model.terminated[x, u, k]:
                break
            x = int(model.next_state[x, u, k])
        total += model.initial[x0] * ret
    return total


def tutorial_loop(steps: int, seed: int = 0) -> tuple[float, np.ndarray]:
    """The Gymnasium tutorial's Q-learning loop; returns (steps/s, Q)."""
    import gymnasium as gym

    env = gym.make(ENV_ID)
    env.action_space.seed(seed)
    rng = np.random.default_rng(seed)
    q = np.zeros((env.observation_space.n, env.action_space.n))
    obs, _ = env.reset(seed=seed)
    start = time.thread_time()
    for _ in range(steps):
        explore = rng.random() < EPSILON
        action = env.action_space.sample() if explore else int(np.argmax(q[obs]))
        next_obs, reward, terminated, truncated, _ = env.step(action)
        future = (not terminated) * np.max(q[next_obs])
        q[obs, action] += ALPHA * (reward + GAMMA * future - q[obs, action])
        obs = next_obs
        if terminated or truncated:
            obs, _ = env.reset()
    return steps / (time.thread_time() - start), q


def _learners() -> list[tuple[str, Any]]:
    import hrlkit

    explore = hrlkit.EpsilonGreedy(EPSILON)
    return [
        ("QLearning", hrlkit.QLearning(alpha=ALPHA, gamma=GAMMA, exploration=explore)),
        (
            "PengQLambda",
            hrlkit.PengQLambda(alpha=ALPHA, gamma=GAMMA, lambda_=LAMBDA, exploration=explore),
        ),
        (
            "WatkinsQLambda",
            hrlkit.WatkinsQLambda(alpha=ALPHA, gamma=GAMMA, lambda_=LAMBDA, exploration=explore),
        ),
    ]


def compile_times() -> dict[str, dict[str, float]]:
    """Seconds of the first ``learn`` call in a fresh process: empty cache, then cached."""
    out: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory() as cache_dir:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir}
        for label in ("cold", "cached"):
            result = subprocess.run(
                [sys.executable, "-c", _COMPILE_PROBE],
                env=env,
                capture_output=True,
                text=True,
                check=True,
            )
            for name, seconds in json.loads(result.stdout.strip().splitlines()[-1]).items():
                out.setdefault(name, {})[label] = seconds
    return out


_NQL_PROBE = """
import json, sys, numpy as np
from hrlkit.experiments.animat import AnimatConfig, _agent, _env
cfg = AnimatConfig()
_agent(cfg, sys.argv[1]).learn(_env(cfg), episodes=1, seed=1)  # compile or load first
result = _agent(cfg, sys.argv[1]).learn(_env(cfg), episodes=int(sys.argv[2]), seed=0)
print(json.dumps({"steps": result.steps, "seconds": result.seconds}))
"""


def nql_speed(trials: int = 350, python_trials: int = 40) -> list[dict[str, Any]]:
    """Primitive steps per second of NestedQ on the animat world (the paper's schedule): the
    compiled engine against the same agent run as plain Python (``NUMBA_DISABLE_JIT=1``, in a
    subprocess), over the first ``python_trials`` trials for the latter."""
    rows = []
    for system in ("hierarchical", "hierarchical_improved"):
        speeds = {}
        for label, n, env in (
            ("compiled", trials, {}),
            ("python", python_trials, {"NUMBA_DISABLE_JIT": "1"}),
        ):
            out = subprocess.run(
                [sys.executable, "-c", _NQL_PROBE, system, str(n)],
                check=True,
                capture_output=True,
                text=True,
                env={**os.environ, **env},
            )
            result = json.loads(out.stdout)
            speeds[label] = result["steps"] / result["seconds"]
        rows.append({"system": system, **speeds, "ratio": speeds["compiled"] / speeds["python"]})
    return rows


def _smdp_primitives() -> Any:
    import hrlkit

    return hrlkit.SMDPQLearning([], alpha=ALPHA, gamma=GAMMA,
                                exploration=hrlkit.EpsilonGreedy(EPSILON))  # fmt: skip


def main(steps: int | None = None) -> dict:
    """Run the benchmark; ``steps`` is the compiled loops' budget (the Python loops get 1/10).

    Returns {"rows": [...], "tutorial_steps_per_s": float, "c_steps_per_s": float | None,
    "optimal_return": float, "nql": [...]}; each row has name, steps, steps_per_s (best over
    the rounds), ratio (to the tutorial loop), ratio_c (to the C loop) with its range over the
    rounds ratio_c_rounds, greedy_return and, for the flat compiled learners, compile_cold_s
    and compile_cached_s.
    """
    import gymnasium as gym

    import hrlkit

    compiled_steps = COMPILED_STEPS if steps is None else int(steps)
    python_steps = max(compiled_steps // 10, 1000)
    model = hrlkit.TabularModel.from_gymnasium(ENV_ID)
    q_star = hrlkit.value_iteration(model, GAMMA)
    compile_s = compile_times()

    with tempfile.TemporaryDirectory() as build:
        try:
            c_loop: CLoop | None = CLoop(build)
        except (OSError, subprocess.CalledProcessError) as error:
            print(f"C reference loop skipped: {error}")
            c_loop = None
        # name -> (steps, run(seed) -> (steps/s, Q))
        runs: dict[str, tuple[int, Any]] = {
            "Gymnasium tutorial loop": (python_steps, lambda seed: tutorial_loop(python_steps,
                                                                                 seed)),
        }  # fmt: skip
        if c_loop is not None:
            runs[C_XORSHIFT] = (
                compiled_steps,
                lambda seed: c_loop.learn(model, compiled_steps, seed)[:2],
            )
            if c_loop.has_pcg64:
                runs[C_PCG64] = (
                    compiled_steps,
                    lambda seed: c_loop.learn(model, compiled_steps, seed, pcg64=True)[:2],
                )
        learners = [*_learners(), ("SMDPQLearning, primitives only", _smdp_primitives())]
        for name, agent in learners:
            agent.learn(model, steps=1000, seed=0)  # compiled (or loaded) outside the timing

            def run(seed: int, agent: Any = agent) -> tuple[float, np.ndarray]:
                start = time.thread_time()
                agent.learn(model, steps=compiled_steps, seed=seed)
                return compiled_steps / (time.thread_time() - start), agent.Q

            label = name if name.startswith("SMDP") else f"{name} (compiled)"
            runs[f"hrlkit {label}"] = (compiled_steps, run)
        rates: dict[str, list[float]] = {name: [] for name in runs}
        q_tables: dict[str, np.ndarray] = {}
        for seed in range(REPEATS):
            for name, (_, run) in runs.items():
                rate, q = run(seed)
                rates[name].append(rate)
                q_tables[name] = np.array(q, copy=True)

    tutorial = rates["Gymnasium tutorial loop"]
    c_rates = rates.get(C_XORSHIFT)
    rows: list[dict[str, Any]] = []
    for name, (n, _) in runs.items():
        row: dict[str, Any] = {
            "name": name,
            "steps": n,
            "steps_per_s": max(rates[name]),
            "ratio": max(rates[name]) / max(tutorial),
            "greedy_return": greedy_return(model, np.where(np.isfinite(q_tables[name]),
                                                           q_tables[name], -np.inf)),
        }  # fmt: skip
        if c_rates is not None:
            row["ratio_c"] = max(rates[name]) / max(c_rates)
            per_round = [r / c for r, c in zip(rates[name], c_rates, strict=True)]
            row["ratio_c_rounds"] = (min(per_round), max(per_round))
        key = name.removeprefix("hrlkit ").removesuffix(" (compiled)")
        if key in compile_s:
            row["compile_cold_s"] = compile_s[key]["cold"]
            row["compile_cached_s"] = compile_s[key]["cached"]
        rows.append(row)

    name, agent = _learners()[0]
    start = time.thread_time()
    agent.learn(gym.make(ENV_ID), steps=python_steps, seed=0)
    speed = python_steps / (time.thread_time() - start)
    row = {
        "name": f"hrlkit {name} (Python driver)",
        "steps": python_steps,
        "steps_per_s": speed,
        "ratio": speed / max(tutorial),
        "greedy_return": greedy_return(model, agent.Q),
    }
    if c_rates is not None:
        row["ratio_c"] = speed / max(c_rates)
    rows.append(row)
    report = {
        "rows": rows,
        "tutorial_steps_per_s": max(tutorial),
        "c_steps_per_s": None if c_rates is None else max(c_rates),
        "optimal_return": greedy_return(model, q_star),
        "nql": nql_speed(),
    }
    _print_table(report)
    return report


def _print_table(report: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"Flat ε-greedy learning on {ENV_ID} (steps per CPU second, best of "
                        f"{REPEATS} interleaved rounds)")  # fmt: skip
    columns = ("learner", "steps", "steps/s", "× C", "× C per round", "× tutorial",
               "greedy return", "compile s")  # fmt: skip
    for column in columns:
        table.add_column(column, justify="left" if column == "learner" else "right")
    for row in report["rows"]:
        compile_cell = (
            f"{row['compile_cold_s']:.2f} cold / {row['compile_cached_s']:.2f} cached"
            if "compile_cold_s" in row
            else ""
        )
        rounds = row.get("ratio_c_rounds")
        table.add_row(
            row["name"],
            f"{row['steps']:,}",
            f"{row['steps_per_s']:.3g}",
            f"{row['ratio_c']:.2f}" if "ratio_c" in row else "",
            f"{rounds[0]:.2f}–{rounds[1]:.2f}" if rounds else "",
            f"{row['ratio']:.1f}",
            f"{row['greedy_return']:.2f}",
            compile_cell,
        )
    Console(width=160).print(table)
    print(f"optimal greedy return (value iteration): {report['optimal_return']:.2f}")
    print(
        "C loop: the same algorithm over the same arrays, built now with the system C "
        "compiler; compile s: first learn() in a fresh process, empty / filled numba cache"
    )
    nql = Table(title="NestedQ on the animat world, primitive steps/s")
    for column in ("system", "compiled", "plain Python", "×"):
        nql.add_column(column, justify="left" if column == "system" else "right")
    for row in report["nql"]:
        nql.add_row(row["system"], f"{row['compiled']:.3g}", f"{row['python']:.3g}",
                    f"{row['ratio']:.1f}")  # fmt: skip
    Console(width=160).print(nql)


if __name__ == "__main__":
    main()
