"""Flat learners against value iteration, determinism, both drivers, bad input."""

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hrlkit
from hrlkit import (
    ConfigError,
    EpsilonGreedy,
    PengQLambda,
    QLearning,
    Schedule,
    SpaceError,
    TabularModel,
    WatkinsQLambda,
    value_iteration,
)


def random_mdp(seed: int, n_states: int = 4, n_actions: int = 2) -> TabularModel:
    """A random MDP whose every transition terminates with probability ≥ 0.2."""
    rng = np.random.default_rng(seed)
    P = {}
    for s in range(n_states):
        P[s] = {}
        for a in range(n_actions):
            nxt = rng.choice(n_states, size=2, replace=False)
            p = rng.dirichlet([1.0, 1.0])
            P[s][a] = [
                (float(p[i]), int(nxt[i]), float(rng.normal()), bool(rng.random() < 0.3))
                for i in range(2)
            ]
        P[s][0].append((0.0, 0, 0.0, True))
    for s in range(n_states):  # ensure termination
        p0, s0, r0, _ = P[s][0][0]
        P[s][0][0] = (p0, s0, r0, True)
    return TabularModel.from_transitions(P, np.full(n_states, 1.0 / n_states), max_episode_steps=50)


ALPHA = Schedule(1.0, "inverse", 0.2, per="visit")
STEP_ALPHA = Schedule(0.1, "inverse", 1e-4, per="step")


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000))
def test_q_learning_converges_to_value_iteration(seed):
    model = random_mdp(seed)
    q_star = value_iteration(model, 0.9)
    agent = QLearning(alpha=ALPHA, gamma=0.9, exploration=EpsilonGreedy(1.0))
    agent.learn(model, steps=1_500_000, seed=seed)
    np.testing.assert_allclose(agent.Q, q_star, atol=0.1)


@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000))
def test_watkins_converges_to_value_iteration(seed):
    model = random_mdp(seed)
    q_star = value_iteration(model, 0.9)
    agent = WatkinsQLambda(alpha=STEP_ALPHA, gamma=0.9, lambda_=0.7, exploration=EpsilonGreedy(0.5))
    agent.learn(model, steps=1_500_000, seed=seed)
    np.testing.assert_allclose(agent.Q, q_star, atol=0.15)


@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000))
def test_peng_converges_near_value_iteration_under_mild_exploration(seed):
    """Peng's Q(λ) learns a mix of greedy and behaviour values: close to Q* when ε is small."""
    model = random_mdp(seed)
    q_star = value_iteration(model, 0.9)
    agent = PengQLambda(alpha=STEP_ALPHA, gamma=0.9, lambda_=0.5, exploration=EpsilonGreedy(0.05))
    agent.learn(model, steps=1_500_000, seed=seed)
    np.testing.assert_allclose(agent.Q.max(axis=1), q_star.max(axis=1), rtol=0.1, atol=0.35)


def test_peng_and_watkins_learn_different_tables():
    model = random_mdp(1)
    kw = dict(alpha=0.1, gamma=0.9, lambda_=0.9, exploration=EpsilonGreedy(0.5))
    p, w = PengQLambda(**kw), WatkinsQLambda(**kw)
    p.learn(model, steps=20_000, seed=0)
    w.learn(model, steps=20_000, seed=0)
    assert np.abs(p.Q - w.Q).max() > 1e-3


@pytest.mark.parametrize("cls", [QLearning, PengQLambda, WatkinsQLambda])
def test_same_seed_same_q(cls):
    model = TabularModel.from_gymnasium("FrozenLake-v1")
    a, b = cls(), cls()
    a.learn(model, steps=20_000, seed=7)
    b.learn(model, steps=20_000, seed=7)
    assert np.array_equal(a.Q, b.Q)
    c = cls()
    c.learn(model, steps=20_000, seed=8)
    assert not np.array_equal(a.Q, c.Q)


@pytest.mark.parametrize("cls", [QLearning, PengQLambda])
def test_python_driver_is_reproducible(cls):
    a, b = cls(), cls()
    a.learn(gym.make("FrozenLake-v1"), steps=3_000, seed=3)
    b.learn(gym.make("FrozenLake-v1"), steps=3_000, seed=3)
    assert np.array_equal(a.Q, b.Q)


def test_same_q_across_processes():
    code = (
        "import hrlkit, hashlib;"
        "m = hrlkit.TabularModel.from_gymnasium('Taxi-v4');"
        "a = hrlkit.PengQLambda(lambda_=0.8); a.learn(m, steps=50_000, seed=11);"
        "print(hashlib.sha256(a.Q.tobytes()).hexdigest())"
    )
    digests = {
        subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True
        ).stdout
        for _ in range(2)
    }
    a = hrlkit.PengQLambda(lambda_=0.8)
    a.learn(TabularModel.from_gymnasium("Taxi-v4"), steps=50_000, seed=11)
    import hashlib

    assert digests == {hashlib.sha256(a.Q.tobytes()).hexdigest() + "\n"}


@pytest.mark.parametrize("env_id", ["FrozenLake-v1", "CliffWalking-v1", "Taxi-v4"])
def test_both_drivers_agree_in_distribution(env_id):
    """Over seeds, the compiled driver on the model and the Python driver on the env give the
    same episode statistics and the same learned values, within sampling error."""
    model = TabularModel.from_gymnasium(env_id)
    steps = 4_000
    compiled, python = [], []
    for seed in range(6):
        a = QLearning(alpha=0.2, gamma=0.95, exploration=EpsilonGreedy(0.2))
        r1 = a.learn(model, steps=steps, seed=seed)
        q1 = a.Q.copy()
        r2 = a.learn(gym.make(env_id), steps=steps, seed=100 + seed)
        compiled.append((r1.episodes, q1.mean()))
        python.append((r2.episodes, a.Q.mean()))
    c, p = np.array(compiled), np.array(python)
    spread = np.sqrt(c.var(axis=0) / 6 + p.var(axis=0) / 6) + 1e-9
    assert np.all(np.abs(c.mean(axis=0) - p.mean(axis=0)) < 4 * spread + 0.05 * np.abs(c.mean(0)))


def test_taxi_compiled_learns_near_optimal_policy():
    model = TabularModel.from_gymnasium("Taxi-v4")
    agent = QLearning(alpha=0.1, gamma=0.99, exploration=EpsilonGreedy(0.1))
    agent.learn(model, steps=500_000, seed=0)
    q_star = value_iteration(model, 0.99)
    starts = model.initial > 0
    chosen = q_star[np.arange(model.n_states), agent.greedy_policy()]
    assert np.mean(np.isclose(chosen, q_star.max(axis=1))[starts]) > 0.95


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: QLearning(gamma=1.5), "gamma"),
        (lambda: QLearning(alpha=0.0), "alpha"),
        (lambda: QLearning(alpha=-0.1), "alpha"),
        (lambda: PengQLambda(lambda_=2.0), "lambda_"),
        (lambda: WatkinsQLambda(traces="dutch"), "traces"),
        (lambda: QLearning(exploration="greedy"), "exploration"),
        (lambda: QLearning(q_init=float("inf")), "q_init"),
        (lambda: PengQLambda(alpha=Schedule(1.0, "inverse", 1.0, per="visit")), "per-visit"),
    ],
)
def test_bad_hyperparameters(make, match):
    with pytest.raises(ConfigError, match=match):
        make()


def test_non_discrete_env_is_rejected():
    with pytest.raises(SpaceError, match="Discrete"):
        QLearning().learn(gym.make("CartPole-v1"), steps=10, seed=0)


def test_nan_reward_from_env_is_rejected():
    class NaNReward(gym.Wrapper):
        def step(self, action):
            obs, _, term, trunc, info = self.env.step(action)
            return obs, float("nan"), term, trunc, info

    with pytest.raises(hrlkit.ModelError, match="finite"):
        QLearning().learn(NaNReward(gym.make("FrozenLake-v1")), steps=10, seed=0)


def _two_armed() -> TabularModel:
    """One state; action 0 ends the episode paying 0 or 2 (1/2 each), action 1 pays 0."""
    P = {0: {0: [(0.5, 0, 0.0, True), (0.5, 0, 2.0, True)], 1: [(1.0, 0, 0.0, True)]}}
    return TabularModel.from_transitions(P, [1.0])


def test_learning_in_chunks_continues_the_schedules():
    # ε falls from 1 to 0 over the first 200 steps; α = 1/n per pair makes Q a sample mean
    agent = QLearning(
        alpha=Schedule(1.0, "inverse", 1.0, per="visit"),
        exploration=EpsilonGreedy(Schedule(1.0, "linear", -1 / 200, limit=0.0)),
    )
    model = _two_armed()
    first = agent.learn(model, steps=200, seed=0)
    second = agent.learn(model, steps=200, seed=1, reset=False)
    # the second chunk starts where ε reached 0: every choice is greedy, the better arm
    n0 = agent._visits[0, 0]
    assert agent.Q[0, 0] > agent.Q[0, 1] == 0.0 and agent._visits[0, 1] == 400 - n0 < 200
    assert agent._clock.tolist() == [400, 400]
    # Q(0, 0) is the mean of every arm-0 reward of both chunks (arm 1 pays 0): visits carry on
    total = first.returns.sum() + second.returns.sum()
    assert agent.Q[0, 0] == pytest.approx(total / n0, rel=1e-12)


def test_python_driver_in_chunks_keeps_counting():
    env = gym.make("FrozenLake-v1")
    agent = QLearning(exploration=EpsilonGreedy(Schedule(1.0, "linear", -1e-3, limit=0.05)))
    a = agent.learn(env, steps=300, seed=0)
    b = agent.learn(env, steps=300, seed=1, reset=False)
    assert agent._clock.tolist() == [600, a.episodes + b.episodes]
    assert agent._visits.sum() == 600
    agent.learn(env, steps=10, seed=2)  # reset: the counters start again
    assert agent._clock[0] == 10
