"""Flat tabular learners: one-step Q-learning, Peng's Q(λ) and Watkins's Q(λ).

Each is a small class that stores its hyperparameters and its learned table ``Q``; ``learn``
runs the compiled driver on a :class:`~hrlkit.TabularModel` or the Python driver on any
Gymnasium env with Discrete spaces.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar

import numpy as np

from hrlkit.core.checks import check_alpha, check_exploration
from hrlkit.core.drivers import (
    PENG,
    Q_LEARNING,
    WATKINS,
    LearnerSpec,
    LearnResult,
    learn_compiled,
    learn_python,
)
from hrlkit.core.exploration import EpsilonGreedy, Exploration, Greedy
from hrlkit.core.model import TabularModel, check_discount
from hrlkit.core.protocol import check_evaluate, check_learn, check_same_world
from hrlkit.core.schedules import Schedule
from hrlkit.errors import ConfigError

TRACE_KINDS = ("accumulating", "replacing")


class TabularLearner:
    """Shared machinery of the flat learners: hyperparameters, the Q table, the two drivers."""

    algorithm: ClassVar[int]

    def __init__(
        self,
        alpha: float | Schedule = 0.1,
        gamma: float = 0.99,
        exploration: Exploration | None = None,
        q_init: float = 0.0,
    ) -> None:
        self.alpha = alpha
        self.gamma = gamma
        self.exploration = EpsilonGreedy(0.1) if exploration is None else exploration
        self.q_init = q_init
        self.Q: np.ndarray | None = None
        self._visits = np.zeros((0, 0), dtype=np.int64)  # schedule counters, kept by reset=False
        self._clock = np.zeros(2, dtype=np.int64)  # [steps, episodes]
        self._spec()  # validate now, so that bad input fails at construction

    def _trace_parameters(self) -> tuple[float, bool, float]:
        return 0.0, False, 0.0

    def _spec(self) -> LearnerSpec:
        gamma = check_discount(self.gamma)
        if not math.isfinite(self.q_init):
            raise ConfigError(f"q_init={self.q_init} is not finite; give a finite initial value")
        gamma_lambda, replacing, cutoff = self._trace_parameters()
        return LearnerSpec(
            self.algorithm,
            check_alpha(self.alpha).as_array(),
            check_exploration(self.exploration).as_array(),
            gamma,
            gamma * gamma_lambda,
            replacing,
            cutoff,
        )

    def learn(
        self,
        world: Any,
        steps: int | None = None,
        *,
        episodes: int | None = None,
        seed: int | np.random.Generator,
        reset: bool = True,
    ) -> LearnResult:
        """Learn until ``steps`` primitive steps are spent or ``episodes`` episodes have ended
        (:mod:`hrlkit.core.protocol`); all randomness from ``seed``.

        ``world`` is a TabularModel (compiled driver) or a Gymnasium env with Discrete spaces
        (Python driver). With ``reset=False`` learning continues from the current ``Q``, and the
        schedules from the steps, episodes and visits counted so far.
        """
        shape, n_steps, n_episodes, rng = check_learn(
            type(self).__name__, world, steps, episodes, seed
        )
        spec = self._spec()
        if not reset and self.Q is not None:
            check_same_world(type(self).__name__, self.Q.shape, shape)
        if reset or self.Q is None:
            self.Q = np.full(shape, float(self.q_init))
            self._visits = np.zeros(shape, dtype=np.int64)
            self._clock = np.zeros(2, dtype=np.int64)
        driver = learn_compiled if isinstance(world, TabularModel) else learn_python
        return driver(spec, world, self.Q, self._visits, self._clock, n_steps, rng, n_episodes)

    def greedy_policy(self) -> np.ndarray:
        """argmax_u Q(x, u) for every state (first maximum)."""
        return np.argmax(self._learned_q(), axis=1)

    def evaluate(
        self,
        world: Any,
        episodes: int,
        *,
        seed: int | np.random.Generator,
        max_steps: int = 10_000,
    ) -> LearnResult:
        """Run ``episodes`` episodes of the greedy policy (ties broken at random) on ``world``
        without learning, each cut after ``max_steps`` steps; Q, the visits and the clock are
        left as they are."""
        shape, n_episodes, rng = check_evaluate(
            type(self).__name__, world, episodes, seed, max_steps
        )
        Q = self._learned_q()
        if Q.shape != shape:
            raise ConfigError(
                f"{type(self).__name__} learned on {Q.shape[0]} states and {Q.shape[1]} "
                f"actions; this world has {shape[0]} and {shape[1]}"
            )
        spec = dataclasses.replace(self._spec(), exploration=Greedy().as_array())
        driver = learn_compiled if isinstance(world, TabularModel) else learn_python
        return driver(spec, world, Q, self._visits, self._clock, n_episodes * max_steps, rng,
                      n_episodes, learn=False, max_steps=max_steps)  # fmt: skip

    def _learned_q(self) -> np.ndarray:
        if self.Q is None:
            raise ConfigError(f"{type(self).__name__} has not learned yet; call learn() first")
        return self.Q

    def __repr__(self) -> str:
        fields = ", ".join(
            f"{k}={v!r}" for k, v in vars(self).items() if k != "Q" and not k.startswith("_")
        )
        return f"{type(self).__name__}({fields})"


class QLearning(TabularLearner):
    """One-step Q-learning (Watkins 1989; Schlötzer Eq. 4.7).

    Q(x, u) ← Q(x, u) + α·[r + γ·max_u' Q(x', u') − Q(x, u)]

    Args:
        alpha: learning rate in (0, 1], a number or a :class:`~hrlkit.Schedule`
            (``per="visit"`` counts updates of each pair).
        gamma: discount factor in [0, 1].
        exploration: :class:`~hrlkit.EpsilonGreedy` (default ε = 0.1), :class:`~hrlkit.Boltzmann`
            or :class:`~hrlkit.Greedy`.
        q_init: initial value of every Q(x, u).
    """

    algorithm = Q_LEARNING


class _QLambda(TabularLearner):
    def __init__(
        self,
        alpha: float | Schedule = 0.1,
        gamma: float = 0.99,
        lambda_: float = 0.9,
        exploration: Exploration | None = None,
        q_init: float = 0.0,
        traces: str = "accumulating",
        trace_cutoff: float = 1e-10,
    ) -> None:
        self.lambda_ = lambda_
        self.traces = traces
        self.trace_cutoff = trace_cutoff
        super().__init__(alpha, gamma, exploration, q_init)

    def _trace_parameters(self) -> tuple[float, bool, float]:
        if not math.isfinite(self.lambda_) or not 0.0 <= self.lambda_ <= 1.0:
            raise ConfigError(
                f"lambda_={self.lambda_} is outside [0, 1]; choose a trace decay between 0 and 1"
            )
        if self.traces not in TRACE_KINDS:
            raise ConfigError(
                f"traces='{self.traces}' is unknown; use 'accumulating' or 'replacing'"
            )
        if isinstance(self.alpha, Schedule) and self.alpha.per == "visit":
            raise ConfigError(
                "per-visit learning rates are not supported with eligibility traces "
                "(every traced pair would need its own rate); use per='step' or "
                "per='episode'"
            )
        if not 0.0 <= self.trace_cutoff < 1.0:
            raise ConfigError(
                f"trace_cutoff={self.trace_cutoff} must be in [0, 1); 0 keeps every trace"
            )
        return self.lambda_, self.traces == "replacing", self.trace_cutoff


class PengQLambda(_QLambda):
    """Peng's Q(λ) (Peng & Williams 1996), as in Schlötzer's appendix.

    δ'_t = r_t + γ·V(x_{t+1}) − Q(x_t, u_t),   δ_t = r_t + γ·V(x_{t+1}) − V(x_t)
    e ← γλ·e;  Q ← Q + α·e·δ_t (all pairs);  Q(x_t, u_t) ← Q(x_t, u_t) + α·δ'_t;
    e(x_t, u_t) ← e(x_t, u_t) + 1

    Traces are not cut on exploratory actions, so it learns a mix of the greedy and the
    behaviour policy's values when λ > 0. With λ = 0 it is one-step Q-learning.

    Args:
        lambda_: trace decay λ in [0, 1].
        traces: ``"accumulating"`` (e ← e + 1, the appendix) or ``"replacing"`` (e ← 1).
        trace_cutoff: traces below this are dropped (keeps each step O(active pairs)); 0 keeps
            all of them.
        Other arguments as for :class:`QLearning`.
    """

    algorithm = PENG


class WatkinsQLambda(_QLambda):
    """Watkins's Q(λ) (Watkins 1989): traces are cut after an exploratory action.

    δ = r + γ·max_u' Q(x', u') − Q(x, u);  e(x, u) ← e(x, u) + 1;  Q ← Q + α·δ·e;
    e ← γλ·e if the next action is greedy, else e ← 0.

    Arguments as for :class:`PengQLambda`.
    """

    algorithm = WATKINS
