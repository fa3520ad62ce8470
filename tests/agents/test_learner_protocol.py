"""evaluate and greedy_policy of the flat, SMDP, intra-option and HAMQ learners: the greedy
policy runs without learning (nothing learned, counted or drawn later changes), it is the
optimal one once learned, it ranges only over the choices that can be taken, and an evaluation
whose policy never ends is cut at max_steps."""

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.wrappers import TimeLimit

from hrlkit import (
    ConfigError,
    EpsilonGreedy,
    HAMQLearning,
    IntraOptionQLearning,
    Option,
    PengQLambda,
    QLearning,
    Schedule,
    SMDPQLearning,
    TabularModel,
    WatkinsQLambda,
)
from hrlkit.core.drivers import LearnResult
from hrlkit.envs.tabular import TableEnv
from tests.agents.test_ham import _every_action

N = 6  # corridor states; the goal is N − 1


class Corridor(TableEnv):
    """States 0..N-1 in a line, starting at 0; action 0 left, 1 right; entering N-1 pays 1 and
    terminates."""

    max_episode_steps = 100

    def __init__(self) -> None:
        self.P = {}
        for s in range(N):
            self.P[s] = {}
            for a, step in ((0, -1), (1, 1)):
                t = min(max(s + step, 0), N - 1)
                self.P[s][a] = [(1.0, t, 1.0 if t == N - 1 else 0.0, t == N - 1)]
        self.initial_state_distrib = np.eye(N)[0]
        self.observation_space = gym.spaces.Discrete(N)
        self.action_space = gym.spaces.Discrete(2)


def _corridor() -> TabularModel:
    return Corridor().model()


def _right() -> Option:
    """Walk right until the goal."""
    return Option(np.ones(N, bool), np.ones(N, np.int64), np.eye(N)[N - 1], "right")


EPS = EpsilonGreedy(Schedule(0.5, "exponential", 0.999, limit=0.05))
LEARNERS: dict[str, Callable[[], Any]] = {
    "q": lambda: QLearning(Schedule(0.5, "inverse", 0.01, per="visit"), 0.9, EPS),
    "peng": lambda: PengQLambda(0.5, 0.9, lambda_=0.8, exploration=EPS),
    "watkins": lambda: WatkinsQLambda(0.5, 0.9, lambda_=0.8, exploration=EPS),
    "smdp": lambda: SMDPQLearning(
        [_right()], Schedule(0.5, "inverse", 0.01, per="visit"), 0.9, EPS
    ),
    "intra": lambda: IntraOptionQLearning([_right()], 0.5, 0.9, EPS),
    "hamq": lambda: HAMQLearning(
        _every_action(), Schedule(0.5, "inverse", 0.01, per="visit"), 0.9, EPS
    ),
}


def _same(a: LearnResult, b: LearnResult) -> bool:
    return (
        a.steps == b.steps
        and np.array_equal(a.returns, b.returns)
        and np.array_equal(a.lengths, b.lengths)
        and np.array_equal(a.terminated, b.terminated)
    )


def _world(kind: str) -> Any:
    return _corridor() if kind == "model" else TimeLimit(Corridor(), Corridor.max_episode_steps)


@pytest.mark.parametrize("kind", ["model", "env"])
@pytest.mark.parametrize("name", list(LEARNERS))
def test_evaluate_changes_nothing_later_learning_sees(name: str, kind: str) -> None:
    """learn → evaluate → learn(reset=False) is learn → learn(reset=False): the same tables,
    visits, clock and draws."""
    with_eval, without = LEARNERS[name](), LEARNERS[name]()
    with_eval.learn(_world(kind), 400, seed=1)
    without.learn(_world(kind), 400, seed=1)
    q = with_eval.Q.copy()
    result = with_eval.evaluate(_world(kind), 4, seed=9, max_steps=30)
    assert result.episodes == 4 and np.array_equal(with_eval.Q, q)
    a = with_eval.learn(_world(kind), 300, seed=2, reset=False)
    b = without.learn(_world(kind), 300, seed=2, reset=False)
    assert _same(a, b) and np.array_equal(with_eval.Q, without.Q)


@pytest.mark.parametrize("name", list(LEARNERS))
def test_the_learned_greedy_policy_walks_straight_to_the_goal(name: str) -> None:
    agent = LEARNERS[name]()
    agent.learn(_corridor(), 5_000, seed=0)
    result = agent.evaluate(_corridor(), 3, seed=0)
    assert result.lengths.tolist() == [N - 1] * 3 and result.terminated.all()
    assert result.returns.tolist() == [1.0] * 3


@pytest.mark.parametrize("name", ["q", "smdp"])
def test_an_evaluation_that_never_ends_is_cut_at_max_steps(name: str) -> None:
    agent = LEARNERS[name]()
    agent.learn(_corridor(), 10, seed=0)
    agent.Q[:, 0] = 5.0  # greedy: walk left forever
    result = agent.evaluate(_corridor(), 2, seed=0, max_steps=7)
    assert result.lengths.tolist() == [7, 7] and not result.terminated.any()
    assert result.steps == 14


def test_the_root_greedy_choice_ranges_over_what_it_may_choose() -> None:
    # options that the behaviour never runs (execute_options=False) are never its greedy
    # choice, even where their value is the highest
    agent = IntraOptionQLearning([_right()], 0.5, 0.9, EPS, execute_options=False)
    agent.learn(_corridor(), 2_000, seed=0)
    agent.Q[:, 2] += 10.0
    assert (agent.greedy_policy() < 2).all()
    assert (agent.evaluate(_corridor(), 2, seed=0).lengths == N - 1).all()
    # options only: where the better option cannot start, the greedy choice is the other
    left = Option(np.arange(N) > 0, np.zeros(N, np.int64), np.eye(N)[0], "left")
    smdp = SMDPQLearning([_right(), left], 0.5, 0.9, EPS, primitives=False)
    smdp.learn(_corridor(), 200, seed=0)
    smdp.Q[:, 3] += 10.0
    assert smdp.greedy_policy()[0] == 2 and (smdp.greedy_policy()[1:] == 3).all()


def test_hamq_greedy_policy_is_per_joint_state() -> None:
    agent = LEARNERS["hamq"]()
    agent.learn(_corridor(), 5_000, seed=0)
    policy = agent.greedy_policy()
    assert policy.shape == (N, agent.compiled.n_choice_points)
    assert (policy[: N - 1, 0] == 1).all()  # the choice "right" at the root's choice point


def test_flat_learners_run_the_episode_budget_on_the_env_too() -> None:
    env = gym.make("FrozenLake-v1")
    result = QLearning().learn(env, episodes=7, seed=0)
    assert result.episodes == 7 and result.steps == int(result.lengths.sum())
    assert QLearning().learn(env, 5, episodes=100, seed=0).steps == 5


def test_a_state_with_no_choice_is_a_one_line_error_on_an_env_too() -> None:
    """On a model the missing choice is found before learning; on an env, when an episode
    meets it."""
    late = Option(np.arange(N) > 0, np.ones(N, np.int64), np.eye(N)[N - 1], "late")
    for world in (_world("model"), _world("env")):
        with pytest.raises(ConfigError, match="no action or option is available") as err:
            SMDPQLearning([late], primitives=False).learn(world, 50, seed=0)
        assert "\n" not in str(err.value)
