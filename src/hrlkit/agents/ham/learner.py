"""HAMQ-learning (Parr & Russell 1998, §4) as hooks of the shared execution engine.

Each machine instance is an engine controller (id n_actions + instance); a call pushes a frame,
a Stop pops it, so a machine call is a temporally extended action like an option or a MAXQ
subtask. A frame's machine state lives in ``cur[f]``: the hooks run it through Choose states
(decisions) to the next Act (a primitive action for the engine) or Call (a child controller),
and ``terminates`` reports its Stop.

Learning does not follow the frames: Q([s, m], c) is over *choice points*, the joint states
where some machine on the stack chooses, and one choice's transition runs to the next choice
point wherever in the hierarchy that is (Parr & Russell):

    Q([s_c,m_c], c) ← Q([s_c,m_c], c) + α·[r_c + γ^τ·max_{c'} Q([s_t,m_t], c') − Q([s_c,m_c], c)]

with r_c = Σ_{i<τ} γ^i r_{c+i} the discounted reward of the τ primitive steps since the choice
and [s_t, m_t] the next choice point; when the episode terminates (or the root machine stops)
the bracket's bootstrap is 0. A choice reached from another with no step between (τ = 0) backs
up max Q undiscounted. An update pending when the episode is truncated is dropped: there is no
next choice point to bootstrap from, and an update without one would be biased.

So the engine's per-frame ``transition`` (a machine's whole call as one step of its caller) is
not what is learned from; instead the algorithm state holds the pending choice and its r_c and
γ^τ, which ``transition`` accumulates at every primitive step, and the next choice (inside
``choose`` or ``terminates``, wherever the machines run into a Choose state) or the episode's
end completes the update. The engine needed no change for this.

The joint machine state m is a compiled node of :class:`~hrlkit.agents.ham.machine.CompiledHAM`,
which includes the call path, so Q is a table Q[s, e, c] over env states s, choice points e
and their choices c (−∞ past a choice point's last choice).
"""

from __future__ import annotations

from typing import ClassVar

import numba as nb
import numpy as np

from hrlkit.agents.ham.machine import ACT, CHOOSE, HAM, STOP, CompiledHAM
from hrlkit.core import jit_cache  # noqa: F401  (before any cached njit: see its docstring)
from hrlkit.core.checks import check_alpha, check_exploration
from hrlkit.core.drivers import LearnResult
from hrlkit.core.execution import Engine, engine
from hrlkit.core.exploration import EpsilonGreedy, Exploration, select_action
from hrlkit.core.kernels import HOT_LOOP, counter_value, learning_rate
from hrlkit.core.model import TabularModel, check_discount
from hrlkit.core.schedules import Schedule
from hrlkit.core.updates import q_update
from hrlkit.errors import ConfigError

# a frame's machine state: about to enter cur[f] / settled on an Act or Call not yet emitted /
# emitted, waiting for its transition
ENTER, READY, EMITTED = 0, 1, 2

# algo = (Q [S·E, C], valid [E, C], visits [S·E, C], kind, action, succ, callee, choice,
#         targets, instance_start, cur [depth], phase [depth], pending [joint state, choice],
#         acc [r_c, γ^τ], alpha_p, explore_p, scalars [γ], ints [n_actions, E])


@nb.njit(cache=True, inline="always")
def _back_up(Q, visits, alpha_p, pending, acc, stack, bootstrap, j_next):
    """Finish the pending choice's update (bootstrap: γ^τ, or 0 at the episode's end)."""
    if pending[1] >= 0:
        alpha = learning_rate(alpha_p, visits, pending[0], pending[1], stack)
        q_update(Q, pending[0], pending[1], acc[0], bootstrap, j_next, alpha)
        pending[1] = -1


@nb.njit(cache=True, inline="always")
def _settle(algo, x, stack, f, rng):
    """Run frame f's machine to its next Act or Call (True) or Stop (False), choosing and
    learning at every Choose state on the way."""
    (Q, valid, visits, kind, action, succ, callee, choice, targets, instance_start, cur, phase,
     pending, acc, alpha_p, explore_p, scalars, ints) = algo  # fmt: skip
    if phase[f] == READY:
        return True
    if phase[f] == EMITTED:
        cur[f] = succ[cur[f], x]
        phase[f] = ENTER
    E = ints[1]
    while kind[cur[f]] == CHOOSE:
        e = choice[cur[f]]
        j = x * E + e
        _back_up(Q, visits, alpha_p, pending, acc, stack, acc[1], j)
        n = counter_value(int(explore_p[4]), 0, stack.clock[1], stack.clock[0])
        c, _ = select_action(Q[j], valid[e], explore_p, n, rng)
        pending[0] = j
        pending[1] = c
        acc[0] = 0.0
        acc[1] = 1.0
        cur[f] = targets[e, c]
    if kind[cur[f]] == STOP:
        return False
    phase[f] = READY
    return True


@nb.njit(**HOT_LOOP, forceinline=True)
def _choose(algo, node, x, stack, f, rng):
    (Q, valid, visits, kind, action, succ, callee, choice, targets, instance_start, cur, phase,
     pending, acc, alpha_p, explore_p, scalars, ints) = algo  # fmt: skip
    A = ints[0]
    if stack.k[f] == 0:  # the frame has just been pushed (the root: a new episode)
        cur[f] = instance_start[node - A]
        phase[f] = ENTER
        if f == 0:
            pending[1] = -1
    _settle(algo, x, stack, f, rng)  # cannot stop here: every machine takes a step first
    phase[f] = EMITTED
    n = cur[f]
    if kind[n] == ACT:
        return action[n, x]
    return A + callee[n]


@nb.njit(**HOT_LOOP, forceinline=True)
def _terminates(algo, node, x, stack, f, rng):
    (Q, valid, visits, kind, action, succ, callee, choice, targets, instance_start, cur, phase,
     pending, acc, alpha_p, explore_p, scalars, ints) = algo  # fmt: skip
    if _settle(algo, x, stack, f, rng):
        return False
    if f == 0:  # the root machine stops: the episode ends, nothing follows the last choice
        _back_up(Q, visits, alpha_p, pending, acc, stack, 0.0, 0)
    return True


@nb.njit(**HOT_LOOP, forceinline=True)
def _transition(algo, stack, f, child, r, discount, k, x_w, terminated, truncated):
    (Q, valid, visits, kind, action, succ, callee, choice, targets, instance_start, cur, phase,
     pending, acc, alpha_p, explore_p, scalars, ints) = algo  # fmt: skip
    if child < ints[0]:  # one primitive step: r_c += γ^τ·r, τ += 1
        acc[0] += acc[1] * r
        acc[1] *= scalars[0]
        if terminated:
            _back_up(Q, visits, alpha_p, pending, acc, stack, 0.0, 0)
        elif truncated:
            pending[1] = -1
    return r


@nb.njit(**HOT_LOOP, forceinline=True)
def _on_step(algo, stack, depth, x, a, r, x_next, terminated, rng):
    return None


class HAMQLearning:
    """HAMQ-learning (Parr & Russell 1998): Q-learning over the choice points of a HAM.

    Q[s, e, c] is the value of taking choice c at choice point e in env state s (the joint
    state [s, m] with m = ``compiled.choice_nodes[e]``), updated by the module's rule when the
    next choice point is reached. It converges to the Q* of the SMDP the HAM induces
    (:func:`~hrlkit.agents.ham.induced_smdp`): the best policy the HAM allows. A per-visit α
    counts the updates of each (s, e, c).
    """

    _engine: ClassVar[Engine] = engine("hamq", _choose, _terminates, _transition, _on_step)

    def __init__(
        self,
        ham: HAM,
        alpha: float | Schedule = 0.1,
        gamma: float = 0.99,
        exploration: Exploration | None = None,
        q_init: float = 0.0,
    ) -> None:
        if not isinstance(ham, HAM):
            raise ConfigError(
                f"ham={ham!r} is not a HAM; build one with hrlkit.HAM(machines, root)"
            )
        self.ham = ham
        self.alpha = alpha
        self.gamma = gamma
        self.exploration = EpsilonGreedy(0.1) if exploration is None else exploration
        self.q_init = q_init
        self.compiled: CompiledHAM | None = None
        self.Q: np.ndarray | None = None  # [S, E, C]
        self.visits: np.ndarray | None = None
        self._clock = np.zeros(2, dtype=np.int64)  # [steps, episodes], kept by reset=False
        check_alpha(alpha)
        check_discount(gamma)
        check_exploration(self.exploration)

    def learn(
        self,
        model: TabularModel,
        steps: int,
        seed: int | np.random.Generator = 0,
        reset: bool = True,
        episodes: int | None = None,
    ) -> LearnResult:
        """Learn for ``steps`` primitive steps (or until ``episodes`` episodes have ended) on
        ``model``. With ``reset=False`` learning continues from the current ``Q``, and the
        schedules from the steps, episodes and visits counted so far."""
        if not isinstance(model, TabularModel):
            raise ConfigError(
                "HAMQLearning runs on a TabularModel; build one with TabularModel.from_gymnasium"
            )
        if not isinstance(steps, int | np.integer) or steps < 1:
            raise ConfigError(f"steps={steps!r} must be a positive integer")
        if episodes is not None and (not isinstance(episodes, int | np.integer) or episodes < 1):
            raise ConfigError(f"episodes={episodes!r} must be a positive integer or None")
        S, A = model.n_states, model.n_actions
        h = self.compiled
        if reset or h is None or h.action.shape[1] != S or h.action.max() >= A:
            self.compiled = self.ham.compile(S, A)  # evaluates the HAM's functions over 0..S-1
        h = self.compiled
        E, C = h.n_choice_points, h.max_choices
        if E == 0:
            raise ConfigError("the HAM has no Choose state, so there is nothing to learn")
        valid = np.arange(C)[None, :] < h.n_choices[:, None]
        if reset or self.Q is None or self.Q.shape != (S, E, C):
            self.Q = np.where(np.broadcast_to(valid, (S, E, C)), float(self.q_init), -np.inf)
            self.visits = np.zeros((S, E, C), dtype=np.int64)
            self._clock = np.zeros(2, dtype=np.int64)
        depth = h.depth
        algo = (
            self.Q.reshape(S * E, C),
            valid,
            self.visits.reshape(S * E, C),
            h.kind,
            h.action,
            h.succ,
            h.callee,
            h.choice,
            h.targets,
            h.instance_start,
            np.zeros(depth, np.int64),
            np.zeros(depth, np.int64),
            np.array([0, -1], np.int64),
            np.array([0.0, 1.0]),
            check_alpha(self.alpha).as_array(),
            self.exploration.as_array(),
            np.array([float(self.gamma)]),
            np.array([A, E], np.int64),
        )
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        return self._engine.learn(model, algo, A, float(self.gamma), steps, depth, rng, episodes,
                                  self._clock)  # fmt: skip

    def greedy_choices(self) -> np.ndarray:
        """argmax_c Q[s, e, c], shape [S, E] (ties to the lowest choice)."""
        if self.Q is None:
            raise ConfigError("HAMQLearning has not learned yet; call learn() first")
        return np.argmax(self.Q, axis=2)
