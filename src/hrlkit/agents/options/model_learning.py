"""Learning the models of options from experience: SMDP vs intra-option model learning (Sutton,
Precup & Singh 1999, §6, Fig. 9).

Both estimate the multi-time model of :mod:`~hrlkit.agents.options.models`, R(s, o) and
P(s, o, x), from the same stream of experience, each pair with its own step size α = 1/n (n:
the pair's updates so far, the sample average) or a constant.

- SMDP model learning updates only the option that ran, once, when it ends after k steps in s'
  with discounted reward r = Σ γ^i r_{t+i}:  R(s, o) += α·[r − R(s, o)],
  P(s, o, x) += α·[γ^k·δ(s', x) − P(s, o, x)].
- Intra-option model learning updates, after every primitive step s →a→ s' with reward r, every
  Markov option o consistent with it (s in its initiation set and π_o(s) = a), whether it ran
  or not:  R(s, o) += α·[r + γ·(1 − β_o(s'))·R(s', o) − R(s, o)],
  P(s, o, x) += α·[γ·(1 − β_o(s'))·P(s', o, x) + γ·β_o(s')·δ(s', x) − P(s, o, x)]
  (with r alone and 0 as the targets when the step ends the episode).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hrlkit.agents.options.option import Option
from hrlkit.core.model import TabularModel, check_discount
from hrlkit.errors import ConfigError


@dataclass
class LearnedModels:
    """R [S, O] and P [S, O, S] estimates with their update counts n [S, O]."""

    R: np.ndarray
    P: np.ndarray
    n: np.ndarray


def _sample(cdf: np.ndarray, rng: np.random.Generator) -> int:
    return int(np.searchsorted(cdf, rng.random(), side="right"))


def learn_option_models(
    model: TabularModel,
    options: list[Option],
    gamma: float,
    steps: int,
    rng: np.random.Generator,
    *,
    alpha: float | None = None,
    every: int = 1_000,
) -> tuple[list[int], list[LearnedModels], list[LearnedModels]]:
    """Run a behaviour that picks uniformly among the primitive actions and the options that
    can start (running an option to its end), episodes starting uniformly over the non-goal
    states, for ``steps`` primitive steps; learn both estimates on the same experience.

    ``alpha``: a constant step size, or None for 1/n. Returns the step counts at which
    snapshots were taken (every ``every`` steps) and the SMDP and intra-option snapshots."""
    gamma = check_discount(gamma)
    if steps < 1 or every < 1:
        raise ConfigError(f"steps={steps} and every={every} must be positive")
    if alpha is not None and not 0.0 < alpha <= 1.0:
        raise ConfigError(f"alpha={alpha} must be in (0, 1] or None (1/n)")
    S, A, n_opt = model.n_states, model.n_actions, len(options)
    for option in options:
        option.check(S, A)
    pi = np.array([o.policy for o in options], dtype=np.int64)  # [O, S]
    beta = np.array([o.termination for o in options], dtype=np.float64)  # [O, S]
    init = np.array([o.initiation for o in options], dtype=bool)  # [O, S]
    cum = np.cumsum(model.prob, axis=2)
    starts = np.flatnonzero(model.initial > 0)
    smdp, intra = (
        LearnedModels(np.zeros((S, n_opt)), np.zeros((S, n_opt, S)), np.zeros((S, n_opt), np.int64))
        for _ in range(2)
    )

    def step_size(n: int) -> float:
        return 1.0 / n if alpha is None else alpha

    marks: list[int] = []
    snaps_smdp: list[LearnedModels] = []
    snaps_intra: list[LearnedModels] = []
    t = 0
    s = int(rng.choice(starts))
    while t < steps:
        # one decision of the behaviour: a primitive action or an option that can start in s
        available = np.flatnonzero(init[:, s])
        u = int(rng.integers(A + len(available)))
        option = int(available[u - A]) if u >= A else -1
        s0, ret, disc, done, ended = s, 0.0, 1.0, False, False
        while True:
            a = int(pi[option, s]) if option >= 0 else u
            k = _sample(cum[s, a], rng)
            s2, r = int(model.next_state[s, a, k]), float(model.reward[s, a, k])
            done = bool(model.terminated[s, a, k])
            # intra-option: every option consistent with (s, a)
            for o in np.flatnonzero(init[:, s] & (pi[:, s] == a)):
                intra.n[s, o] += 1
                lr = step_size(intra.n[s, o])
                go = 0.0 if done else gamma * (1.0 - beta[o, s2])
                stop = 0.0 if done else gamma * beta[o, s2]
                intra.R[s, o] += lr * (r + go * intra.R[s2, o] - intra.R[s, o])
                target = go * intra.P[s2, o]
                target[s2] += stop
                intra.P[s, o] += lr * (target - intra.P[s, o])
            ret += disc * r
            disc *= gamma
            t += 1
            s = s2
            if t % every == 0:
                marks.append(t)
                snaps_smdp.append(_copy(smdp))
                snaps_intra.append(_copy(intra))
            ended = done or option < 0 or bool(rng.random() < beta[option, s])
            if ended or t >= steps:
                break
        if option >= 0 and ended:
            # the option ended (its termination, or the episode's end): an SMDP model update
            smdp.n[s0, option] += 1
            lr = step_size(smdp.n[s0, option])
            smdp.R[s0, option] += lr * (ret - smdp.R[s0, option])
            target = np.zeros(S)
            if not done:
                target[s] = disc
            smdp.P[s0, option] += lr * (target - smdp.P[s0, option])
        if done:
            s = int(rng.choice(starts))
    return marks, snaps_smdp, snaps_intra


def _copy(m: LearnedModels) -> LearnedModels:
    return LearnedModels(m.R.copy(), m.P.copy(), m.n.copy())


def model_errors(
    learned: LearnedModels, R: np.ndarray, P: np.ndarray, mask: np.ndarray
) -> tuple[float, float]:
    """(mean |R̂ − R|, mean Σ_x |P̂ − P|) over the (state, option) pairs of ``mask`` [S, O];
    R [S, O] and P [S, O, S] are the exact models."""
    r_err = np.abs(learned.R - R)[mask]
    p_err = np.abs(learned.P - P).sum(axis=2)[mask]
    return float(r_err.mean()), float(p_err.mean())
