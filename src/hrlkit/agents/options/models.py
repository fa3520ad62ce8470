"""Options as exact models: the multi-time model of each option and planning over them.

Ground truth for learning with options (Sutton, Precup & Singh 1999, §3): an option o started
in s has the reward model R(s, o) = E[r_{t+1} + γ·r_{t+2} + … + γ^{k−1}·r_{t+k}] and the
discounted state-prediction model P(s, o, s') = Σ_k γ^k·Pr(o ends in s' after k steps). Both
follow from one linear system over the option's Markov chain. The optimal option values then
satisfy Q*_O(s, o) = R(s, o) + Σ_{s'} P(s, o, s')·max_{o' ∈ O(s')} Q*_O(s', o').
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from hrlkit.agents.options.option import Option
from hrlkit.core.model import TabularModel, check_discount, solve_exact
from hrlkit.errors import ConfigError, HrlkitWarning, ModelError


@dataclass(frozen=True)
class OptionModels:
    """The multi-time models of a set of actions, in SMDPQLearning's column order.

    ``R[s, u]`` and ``P[s, u, s']`` as in the module docstring (P's rows sum to at most γ; what
    is missing is the probability of ending the episode, discounted); ``initiation[s, u]``: may
    u start in s. Columns are the primitive actions (when included), then the options.
    """

    R: np.ndarray
    P: np.ndarray
    initiation: np.ndarray


def _chain(model: TabularModel) -> tuple[np.ndarray, np.ndarray]:
    """(r̄[s, a], C[s, a, s']): expected reward, and probability of reaching s' without the
    episode ending."""
    S, A = model.n_states, model.n_actions
    C = np.zeros((S, A, S))
    cont = model.prob * ~model.terminated
    for s in range(S):
        for a in range(A):
            np.add.at(C[s, a], model.next_state[s, a], cont[s, a])
    return model.expected_reward(), C


def option_models(
    model: TabularModel, options: list[Option], gamma: float, primitives: bool = True
) -> OptionModels:
    """R and P of every primitive action (if ``primitives``) and option, solved exactly.

    For an option with policy π and termination β, with C_π[s, s'] the probability that π's
    action in s leads to s' without ending the episode and r̄_π[s] its expected reward:
    R = r̄_π + γ·C_π·diag(1 − β)·R,  P = γ·C_π·diag(β) + γ·C_π·diag(1 − β)·P
    (the option always takes its first step; β applies on arrival). A primitive action is the
    option that ends after one step: R = r̄(s, a), P = γ·C[s, a, ·].
    """
    gamma = check_discount(gamma)
    S, A = model.n_states, model.n_actions
    for option in options:
        option.check(S, A)
    r_bar, C = _chain(model)
    n_prim = A if primitives else 0
    U = n_prim + len(options)
    R = np.zeros((S, U))
    P = np.zeros((S, U, S))
    initiation = np.zeros((S, U), dtype=bool)
    if primitives:
        R[:, :A] = r_bar
        P[:, :A] = gamma * C
        initiation[:, :A] = True
    rows = np.arange(S)
    for i, option in enumerate(options):
        pi = np.asarray(option.policy, dtype=np.int64)
        beta = np.asarray(option.termination, dtype=np.float64)
        C_pi = C[rows, pi]  # [S, S]
        system = np.eye(S) - gamma * C_pi * (1.0 - beta)[None, :]
        try:
            what = f"the model of option '{option.name}'"
            R[:, n_prim + i] = solve_exact(system, r_bar[rows, pi], what)
            P[:, n_prim + i] = solve_exact(system, gamma * C_pi * beta[None, :], what)
        except ModelError:
            raise ModelError(
                f"option '{option.name}' can run forever without discounting (γ = 1 and a "
                "loop where β = 0); give it a termination it reaches, or use γ < 1"
            ) from None
        initiation[:, n_prim + i] = np.asarray(option.initiation, dtype=bool)
    return OptionModels(R, P, initiation)


def smdp_value_iteration(
    models: OptionModels, *, tol: float = 1e-12, max_iterations: int = 100_000
) -> np.ndarray:
    """Q*_O[s, u] over the actions of ``models`` (SMDP Bellman optimality, SPS99 §3):
    Q(s, u) ← R(s, u) + Σ_{s'} P(s, u, s')·max_{u' ∈ O(s')} Q(s', u'), −∞ where u cannot start.

    Iterates until the largest change is below ``tol``; a contraction when γ < 1.
    """
    R, P, initiation = models.R, models.P, models.initiation
    if not initiation.any(axis=1).all():
        s = int(np.argmin(initiation.any(axis=1)))
        raise ConfigError(f"no action or option can start in state {s}; planning needs one")
    Q = np.where(initiation, 0.0, -np.inf)
    for _ in range(max_iterations):
        V = Q.max(axis=1)
        Q_new = np.where(initiation, R + P @ V, -np.inf)
        delta = np.max(np.abs(Q_new[initiation] - Q[initiation]))
        Q = Q_new
        if delta < tol:
            return Q
    raise ModelError(f"SMDP value iteration did not converge in {max_iterations} iterations")


def value_iteration_sweeps(models: OptionModels, iterations: int) -> np.ndarray:
    """V_k [iterations + 1, S] of synchronous SMDP value iteration from V_0 = 0 (SPS99 §4,
    Figs. 4–5): V_k(s) = max_{u ∈ O(s)} [R(s, u) + Σ_{s'} P(s, u, s')·V_{k−1}(s')]."""
    if iterations < 0:
        raise ConfigError(f"iterations={iterations} must be >= 0")
    R, P, initiation = models.R, models.P, models.initiation
    if not initiation.any(axis=1).all():
        s = int(np.argmin(initiation.any(axis=1)))
        raise ConfigError(f"no action or option can start in state {s}; planning needs one")
    V = np.zeros((iterations + 1, R.shape[0]))
    for k in range(1, iterations + 1):
        V[k] = np.where(initiation, R + P @ V[k - 1], -np.inf).max(axis=1)
    return V


def subgoal_option(
    model: TabularModel,
    domain: np.ndarray,
    target: int,
    gamma: float,
    name: str = "option",
    *,
    tol: float = 1e-12,
) -> Option:
    """The option that drives to ``target`` from the states of ``domain``, by value iteration of
    its own subgoal MDP: +1 on reaching the target, 0 on leaving the domain, discount γ.

    The task's rewards and terminations play no part, so one option serves every goal. The
    option may start anywhere in the domain (except the target) and stops (β = 1) at the target
    and everywhere outside the domain. Ties between equally good actions go to the lowest
    action number, so the policy is deterministic.
    """
    gamma = check_discount(gamma)
    domain = np.asarray(domain, dtype=bool)
    S = model.n_states
    if domain.shape != (S,) or not 0 <= target < S:
        raise ConfigError(f"domain needs shape ({S},) and target a state in 0..{S - 1}")
    inside = domain.copy()
    inside[target] = False
    if not inside.any():
        raise ConfigError(f"option '{name}': its domain holds no state besides the target")
    p, s_next = model.prob, model.next_state
    reach = _reaching(model, inside, target)
    if not reach.any():
        raise ConfigError(
            f"option '{name}': target state {target} cannot be reached from any state of its "
            "domain without leaving it; give a domain connected to the target"
        )
    if not reach[inside].all():
        stranded = np.flatnonzero(inside & ~reach)
        warnings.warn(
            f"option '{name}': {stranded.size} state(s) of its domain cannot reach target "
            f"{target} without leaving it (e.g. state {stranded[0]}); the option may start "
            "there but never arrives: drop them from the domain",
            HrlkitWarning,
            stacklevel=2,
        )
    V = np.zeros(S)
    for _ in range(100_000):
        W = np.where(inside, gamma * V, 0.0)
        W[target] = 1.0
        Q = np.sum(p * W[s_next], axis=2)
        V_new = np.where(inside, Q.max(axis=1), 0.0)
        if np.max(np.abs(V_new - V)) < tol:
            break
        V = V_new
    policy = np.argmax(Q.max(axis=1, keepdims=True) - 1e-12 <= Q, axis=1).astype(np.int64)
    policy[~inside] = 0  # never executed there: the option stops on arrival
    return Option(inside, policy, np.where(inside, 0.0, 1.0), name)


def _reaching(model: TabularModel, inside: np.ndarray, target: int) -> np.ndarray:
    """The states of ``inside`` from which some sequence of actions reaches ``target`` with
    positive probability without leaving ``inside`` (terminations play no part, as in the
    subgoal MDP)."""
    from scipy.sparse import csr_array
    from scipy.sparse.csgraph import breadth_first_order

    S = model.n_states
    live = model.prob > 0
    s, _, _ = np.nonzero(live)
    t = model.next_state[live]
    keep = inside[s] & ((t == target) | inside[t])
    graph = csr_array((np.ones(int(keep.sum())), (t[keep], s[keep])), shape=(S, S))  # reversed
    found = breadth_first_order(graph, target, directed=True, return_predecessors=False)
    reach = np.zeros(S, dtype=bool)
    reach[found] = True
    return reach & inside
