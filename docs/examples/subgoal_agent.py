"""The engine guide's algorithm (subgoal_q.py) as an hrlkit learner: the agent protocol.

``SubgoalQ`` has what every hrlkit learner has (``hrlkit.core.protocol``): ``learn`` with a
step or episode budget, a keyword-only seed and ``reset``; ``greedy_policy``; ``evaluate``.
docs/agents.md walks through it; tests/test_docs.py checks it.
"""

from dataclasses import replace

import gymnasium as gym
import numpy as np
from subgoal_q import SUBGOAL_Q

from hrlkit.core.drivers import LearnResult
from hrlkit.core.model import TabularModel
from hrlkit.core.protocol import check_evaluate, check_learn
from hrlkit.errors import ConfigError


class SubgoalQ:
    """SMDP Q-learning over controllers that each learn to reach one subgoal state."""

    def __init__(self, goals, *, alpha=0.2, gamma=0.95, epsilon=0.1):
        # store and validate the hyperparameters, nothing heavier
        self.goals = np.asarray(goals, dtype=np.int64)
        if self.goals.ndim != 1 or self.goals.size == 0:
            raise ConfigError("goals must be a non-empty list of states")
        if not 0 < alpha <= 1:
            raise ConfigError(f"alpha={alpha!r} must be in (0, 1]")
        for name, value in (("gamma", gamma), ("epsilon", epsilon)):
            if not 0 <= value <= 1:
                raise ConfigError(f"{name}={value!r} must be in [0, 1]")
        self.alpha, self.gamma, self.epsilon = float(alpha), float(gamma), float(epsilon)
        self.Q_root = self.Q_sub = None
        self._clock = np.zeros(2, dtype=np.int64)  # [steps, episodes], kept by reset=False

    def learn(self, world, steps=None, *, episodes=None, seed, reset=True) -> LearnResult:
        (n_states, n_actions), n_steps, n_episodes, rng = check_learn(
            "SubgoalQ", world, steps, episodes, seed
        )
        if self.goals.max() >= n_states:
            raise ConfigError(f"goal state {self.goals.max()} is not a state of this world")
        if reset or self.Q_root is None:
            self.Q_root = np.zeros((n_states, self.goals.size))
            self.Q_sub = np.zeros((self.goals.size, n_states, n_actions))
            self._clock[:] = 0
        params = (self.alpha, self.gamma, self.epsilon)
        return self._run(world, self.Q_root, self.Q_sub, params, n_steps, n_episodes, rng,
                         self._clock)  # fmt: skip

    def greedy_policy(self) -> np.ndarray:
        """The root's greedy controller (0 .. K-1) in every state."""
        self._check_learned()
        return self.Q_root.argmax(axis=1)

    def evaluate(self, world, episodes, *, seed, max_steps=10_000) -> LearnResult:
        """``episodes`` greedy episodes (ε = 0), each cut after ``max_steps``; learns nothing."""
        self._check_learned()
        _, n_episodes, rng = check_evaluate("SubgoalQ", world, episodes, seed, max_steps)
        if isinstance(world, TabularModel):
            world = replace(world, max_episode_steps=min(world.max_episode_steps or max_steps,
                                                         max_steps))  # fmt: skip
        else:
            world = gym.wrappers.TimeLimit(world, max_steps)
        # α = ε = 0 on copies of the tables: the greedy policy, and nothing learned
        params = (0.0, self.gamma, 0.0)
        return self._run(world, self.Q_root.copy(), self.Q_sub.copy(), params,
                         n_episodes * max_steps, n_episodes, rng, None)  # fmt: skip

    def _check_learned(self):
        if self.Q_root is None:
            raise ConfigError("SubgoalQ has learned nothing yet: call learn() first")

    def _run(self, world, Q_root, Q_sub, params, steps, episodes, rng, clock):
        algo = (Q_root, Q_sub, self.goals, params)
        root = Q_sub.shape[2] + self.goals.size  # ids: primitives, the K controllers, the root
        return SUBGOAL_Q.learn(world, algo, root, self.gamma, steps, 3, rng, episodes, clock)
