import numpy as np
import pytest

from hrlkit.agents.subgoal.actor_critic import ActorCriticConfig, ContinuousActorCritic
from hrlkit.approx.nrbf import NRBF
from hrlkit.errors import ConfigError

DT, HORIZON = 0.02, 4.0


def point_mass_episode(
    ac: ContinuousActorCritic, rng: np.random.Generator, start: float, learn: bool
) -> float:
    """1-D point mass p̈ = u, |u| ≤ 1, reward rate −p², leaving |p| > 2 ends with −2."""
    x = np.array([start, 0.0])
    ret = 0.0
    if learn:
        ac.begin_episode(rng)
    for _ in range(int(HORIZON / DT)):
        u = ac.act(x, rng) if learn else ac.greedy(x)
        v = x[1] + DT * u[0]
        x_next = np.array([x[0] + DT * v, v])
        out = abs(x_next[0]) > 2.0
        ret += -(x[0] ** 2) * DT - 2.0 * out
        if learn:
            ac.update(x, -(x[0] ** 2), x_next, terminal_value=-2.0 if out else None)
        x = x_next
        if out:
            break
    return ret


def make_agent() -> ContinuousActorCritic:
    def net() -> NRBF:
        return NRBF([-2.0, -2.0], [2.0, 2.0], (9, 9))

    return ContinuousActorCritic(net(), net(), np.array([1.0]), DT)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_learns_the_point_mass(seed: int) -> None:
    rng = np.random.default_rng(seed)
    ac = make_agent()
    before = np.mean([point_mass_episode(ac, rng, s, learn=False) for s in (-1.0, 1.0)])
    for _ in range(100):
        point_mass_episode(ac, rng, rng.uniform(-1.5, 1.5), learn=True)
    after = np.mean([point_mass_episode(ac, rng, s, learn=False) for s in (-1.0, 1.0)])
    assert before == pytest.approx(-4.0)  # u = 0: the mass stays at |p| = 1 for 4 s
    assert after > 0.5 * before  # at least half the cost of the untrained policy


def test_same_seed_same_weights() -> None:
    runs = []
    for _ in range(2):
        rng, ac = np.random.default_rng(7), make_agent()
        for _ in range(3):
            point_mass_episode(ac, rng, 1.0, learn=True)
        runs.append((ac.critic.weights.copy(), ac.actor.weights.copy()))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


def test_td_error_is_doyas_discretisation() -> None:
    ac = make_agent()
    ac.critic.weights[:] = 1.0  # V ≡ 1 (features sum to 1)
    ac.begin_episode(np.random.default_rng(0))
    x = np.zeros(2)
    gamma = 1.0 - DT / ac.config.tau
    assert ac.update(x, 0.5, x) == pytest.approx(0.5 + (gamma - 1.0) / DT)
    ac.critic.weights[:] = 1.0
    assert ac.update(x, 0.0, x, terminal_value=-1.5) == pytest.approx((-1.5 * gamma - 1.0) / DT)


def test_noise_has_the_configured_stationary_std() -> None:
    ac = make_agent()
    rng = np.random.default_rng(0)
    ac.begin_episode(rng)
    samples = []
    for _ in range(20000):
        ac.act(np.zeros(2), rng)
        samples.append(ac.n[0])
    assert np.std(samples) == pytest.approx(ac.config.noise_sigma, rel=0.15)


def test_bad_config_raises() -> None:
    with pytest.raises(ConfigError):
        ActorCriticConfig(tau=0.0)
    net = NRBF([0.0], [1.0], (3,))
    with pytest.raises(ConfigError):
        ContinuousActorCritic(net, NRBF([0.0], [1.0], (3,), n_outputs=2), np.array([1.0]), 0.01)
    with pytest.raises(ConfigError):
        ContinuousActorCritic(net, net, np.array([1.0]), dt=0.5)


def test_each_success_divides_the_applied_noise_and_the_actors_step() -> None:
    def step(successes: int) -> tuple[np.ndarray, np.ndarray]:
        ac = make_agent()
        ac.actor.weights[:] = 0.1
        for _ in range(successes):
            ac.succeeded()
        rng = np.random.default_rng(0)
        ac.begin_episode(rng)
        x = np.array([0.5, 0.0])
        ac.act(x, rng)
        w = ac.actor.weights.copy()
        ac.update(x, -1.0, np.array([0.5, 0.1]))
        return ac.noise.copy(), ac.actor.weights - w

    noise0, dw0 = step(0)
    noise2, dw2 = step(2)
    np.testing.assert_allclose(noise2, noise0 / 3)  # the same OU draw, applied at 1/(1 + 2)
    np.testing.assert_allclose(dw2, dw0 / 3, atol=1e-12)  # dw ∝ δ · n; δ is noise-free
    assert np.abs(dw0).max() > 1e-6
