"""Interrupting options (Sutton, Precup & Singh 1999, §5, Theorem 2), valued exactly.

Given option values Q_O (e.g. Q*_O from planning over the option models), the SMDP policy
runs the greedy option to its end; the interrupted policy checks, at every step, whether the
running option o is still worth as much as the best choice, Q_O(s, o) ≥ V_O(s) = max_u Q_O(s, u),
and otherwise switches to the best one. SPS99's Theorem 2: the interrupted policy is at least as
good as the SMDP policy everywhere, V_interrupted ≥ V_O.

Both are Markov over (s, u), the state and the running choice (a primitive action is a choice
that ends after one step), so both are valued by one linear system over S·U unknowns:

    W(s, u) = r̄(s, a_u(s)) + γ·Σ_{s'} p(s' | s, a_u(s))·[ (1 − β_u(s'))·W(s', u)·keep(s', u)
              + (β_u(s') + (1 − β_u(s'))·(1 − keep(s', u)))·W(s', g(s')) ]

with g(s') the greedy choice at s' (lowest index among ties) and keep(s', u) = 1 for the SMDP
policy, and Q_O(s', u) ≥ V_O(s') − tol for the interrupted one; V(s) = W(s, g(s)).
"""

from __future__ import annotations

import numpy as np

from hrlkit.agents.options.option import Option
from hrlkit.core.model import TabularModel, check_discount
from hrlkit.errors import ConfigError


def switching_values(
    model: TabularModel,
    options: list[Option],
    Q: np.ndarray,
    gamma: float,
    *,
    interrupt: bool,
    primitives: bool = True,
    tol: float = 1e-9,
) -> np.ndarray:
    """V [S] of following the greedy choices of ``Q`` [S, U] (columns: the primitive actions if
    ``primitives``, then ``options``, −∞ where a choice cannot start), with or without
    interruption (module docstring)."""
    gamma = check_discount(gamma)
    S, A = model.n_states, model.n_actions
    n_prim = A if primitives else 0
    U = n_prim + len(options)
    Q = np.asarray(Q, dtype=np.float64)
    if Q.shape != (S, U):
        raise ConfigError(f"Q has shape {Q.shape}; it needs ({S}, {U}): primitives, then options")
    action = np.zeros((U, S), np.int64)
    beta = np.ones((U, S))
    for u in range(n_prim):
        action[u] = u
    for i, option in enumerate(options):
        option.check(S, A)
        action[n_prim + i] = option.policy
        beta[n_prim + i] = option.termination
    V = Q.max(axis=1)
    greedy = np.argmax(Q, axis=1)
    keep = np.ones((S, U), dtype=bool)
    if interrupt:
        keep = V[:, None] - tol <= Q
    M = np.eye(S * U)
    b = np.zeros(S * U)
    for s in range(S):
        for u in range(U):
            if not np.isfinite(Q[s, u]):
                continue
            j = s * U + u
            a = action[u, s]
            for k in range(model.n_outcomes[s, a]):
                p, s2 = model.prob[s, a, k], int(model.next_state[s, a, k])
                b[j] += p * model.reward[s, a, k]
                if model.terminated[s, a, k] or p == 0.0:
                    continue
                go_on = (1.0 - beta[u, s2]) * (keep[s2, u] and np.isfinite(Q[s2, u]))
                M[j, s2 * U + u] -= gamma * p * go_on
                M[j, s2 * U + greedy[s2]] -= gamma * p * (1.0 - go_on)
    W = np.linalg.solve(M, b)
    return W[np.arange(S) * U + greedy]
