"""SMDP Q-learning over primitive actions and fixed Markov options, on the shared engine."""

from __future__ import annotations

from typing import ClassVar

import numba as nb
import numpy as np

from hrlkit.agents.options.option import Option
from hrlkit.core import jit_cache  # noqa: F401  (before any cached njit: see its docstring)
from hrlkit.core.checks import check_alpha, check_exploration
from hrlkit.core.drivers import LearnResult
from hrlkit.core.execution import Engine, engine
from hrlkit.core.exploration import EpsilonGreedy, Exploration, select_action
from hrlkit.core.kernels import HOT_LOOP, counter_value, learning_rate
from hrlkit.core.model import TabularModel, check_discount, reachable_states
from hrlkit.core.schedules import Schedule
from hrlkit.core.updates import intra_option_q_update, q_update
from hrlkit.errors import ConfigError


# algo = (Q, policy [O, S], beta [O, S], available [S, U], visits [S, U], alpha, explore,
#         scalars[gamma]); Q is −∞ where an action cannot be initiated, ``available`` is what
# the root may choose (the same, unless a subclass learns about options it does not run)
@nb.njit(**HOT_LOOP, forceinline=True)
def _choose(algo, node, x, stack, f, rng):
    Q, policy, beta, available, visits, alpha_p, explore_p, scalars = algo
    n_actions = Q.shape[1] - policy.shape[0]
    if node == Q.shape[1]:  # the root chooses among primitives and available options
        n = counter_value(int(explore_p[4]), 0, stack.clock[1], stack.clock[0])
        u, _ = select_action(Q[x], available[x], explore_p, n, rng)
        return u
    return policy[node - n_actions, x]


@nb.njit(**HOT_LOOP, forceinline=True)
def _terminates(algo, node, x, stack, f, rng):
    Q, policy, beta, available, visits, alpha_p, explore_p, scalars = algo
    if node == Q.shape[1]:
        return False
    return rng.random() < beta[node - (Q.shape[1] - policy.shape[0]), x]


@nb.njit(**HOT_LOOP, forceinline=True)
def _transition(algo, stack, f, child, r, discount, k, x_w, terminated, truncated):
    Q, policy, beta, available, visits, alpha_p, explore_p, scalars = algo
    if stack.node[f] == Q.shape[1]:
        x = stack.x_choice[f]
        n_actions = Q.shape[1] - policy.shape[0]
        if truncated and child >= n_actions:
            # the episode was cut while the option ran: it would have carried on from x_w, so
            # bootstrap from U(x_w, o) = (1 − β)·Q(x_w, o) + β·max Q(x_w, ·) (SPS99 §6); not
            # from where it cannot continue (it may continue, but never start, there)
            b = beta[child - n_actions, x_w]
            if b == 1.0 or Q[x_w, child] > -np.inf:
                alpha = learning_rate(alpha_p, visits, x, child, stack)
                intra_option_q_update(Q, x, child, r, scalars[0] ** k, b, x_w, alpha)
            return r
        alpha = learning_rate(alpha_p, visits, x, child, stack)
        # SMDP Q-learning: r = Σ γ^i r_i over the k steps, bootstrap discount γ^k
        q_update(Q, x, child, r, 0.0 if terminated else scalars[0] ** k, x_w, alpha)
    return r


@nb.njit(**HOT_LOOP, forceinline=True)
def _on_step(algo, stack, depth, x, a, r, x_next, terminated, rng):
    return None


class SMDPQLearning:
    """Q-learning over temporally extended actions (Bradtke & Duff 1995; Sutton et al. 1999).

    After an action u (primitive, or an option that ran k steps from x to x'):
    Q(x, u) ← Q(x, u) + α·[r + γ^k·max_{u' ∈ U(x')} Q(x', u') − Q(x, u)],  r = Σ_{i<k} γ^i r_{t+i}

    Q has one column per primitive action (if ``primitives``) and per option; an option's column
    is −∞ where it cannot be initiated, so it is neither chosen nor bootstrapped from there.
    A per-visit learning rate counts the updates of each (x, u).
    """

    _engine: ClassVar[Engine] = engine("smdp", _choose, _terminates, _transition, _on_step)

    def __init__(
        self,
        options: list[Option],
        alpha: float | Schedule = 0.1,
        gamma: float = 0.99,
        exploration: Exploration | None = None,
        q_init: float = 0.0,
        primitives: bool = True,
    ) -> None:
        self.options = list(options)
        for option in self.options:
            if not isinstance(option, Option):
                raise ConfigError(
                    f"{type(self).__name__} takes a list of hrlkit.Option; got {option!r}"
                )
        self.alpha = alpha
        self.gamma = gamma
        self.exploration = EpsilonGreedy(0.1) if exploration is None else exploration
        self.q_init = q_init
        self.primitives = primitives
        self.Q: np.ndarray | None = None
        self.visits: np.ndarray | None = None  # updates of each (x, u), for per-visit α
        self._clock = np.zeros(2, dtype=np.int64)  # [steps, episodes], kept by reset=False
        check_alpha(alpha)
        check_discount(gamma)
        check_exploration(self.exploration)
        if not self.options and not primitives:
            raise ConfigError(f"{type(self).__name__} needs options, primitive actions, or both")

    def _check_options(self, n_states: int, n_actions: int) -> None:
        for option in self.options:
            option.check(n_states, n_actions)

    def _choice_set(self, initiation: np.ndarray) -> np.ndarray:
        """What the root may choose in each state: every action that can be initiated."""
        return initiation

    def learn(
        self,
        model: TabularModel,
        steps: int,
        seed: int | np.random.Generator = 0,
        reset: bool = True,
        episodes: int | None = None,
    ) -> LearnResult:
        """Learn for ``steps`` primitive steps (or until ``episodes`` episodes have ended) on
        ``model`` with the compiled engine. With ``reset=False`` learning continues from the
        current ``Q``, and the schedules from the steps, episodes and visits counted so far."""
        name = type(self).__name__
        if not isinstance(model, TabularModel):
            raise ConfigError(
                f"{name} runs on a TabularModel; build one with TabularModel.from_gymnasium(...)"
            )
        if not isinstance(steps, int | np.integer) or steps < 1:
            raise ConfigError(f"steps={steps!r} must be a positive integer")
        if episodes is not None and (not isinstance(episodes, int | np.integer) or episodes < 1):
            raise ConfigError(f"episodes={episodes!r} must be a positive integer or None")
        S, A, n_opt = model.n_states, model.n_actions, len(self.options)
        self._check_options(S, A)
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        policy = np.array([o.policy for o in self.options], dtype=np.int64).reshape(n_opt, S)
        beta = np.array([o.termination for o in self.options], dtype=np.float64).reshape(n_opt, S)
        initiation = np.zeros((S, A + n_opt), dtype=np.bool_)
        initiation[:, :A] = self.primitives
        for i, option in enumerate(self.options):
            initiation[:, A + i] = np.asarray(option.initiation, dtype=bool)
        available = self._choice_set(initiation)
        # a choice is needed only where an episode can be (not in terminal or unreachable states)
        missing = ~available.any(axis=1) & reachable_states(model)
        if missing.any():
            x = int(np.argmax(missing))
            raise ConfigError(
                f"no action or option is available in state {x}, where an episode can be; "
                "add primitives or an option that can start there"
            )
        if reset or self.Q is None or self.Q.shape != initiation.shape:
            self.Q = np.where(initiation, float(self.q_init), -np.inf)
            self.visits = np.zeros(initiation.shape, dtype=np.int64)
            self._clock = np.zeros(2, dtype=np.int64)
        algo = (
            self.Q,
            policy,
            beta,
            available,
            self.visits,
            check_alpha(self.alpha).as_array(),
            self.exploration.as_array(),
            np.array([float(self.gamma)]),
        )
        return self._engine.learn(
            model, algo, A + n_opt, float(self.gamma), steps, 4, rng, episodes, self._clock
        )
