"""core.rng.uniform is NumPy's own stream; the specialised copies of the drivers and of the
engine give the results of the general ones, draw for draw."""

import numba as nb
import numpy as np
import pytest

from hrlkit import EpsilonGreedy, QLearning, SMDPQLearning, TabularModel
from hrlkit.core import drivers
from hrlkit.core.drivers import LearnerSpec, flat_driver
from hrlkit.core.rng import PCG64_INLINE, uniform
from hrlkit.core.updates import Traces


@nb.njit(cache=True)
def _draws(rng, n):
    out = np.empty(n)
    for i in range(n):
        out[i] = uniform(rng)
    return out


def test_pcg64_draws_are_inlined_here():
    # NumPy's wheels for x86-64 and arm64 have native 128-bit integers
    assert PCG64_INLINE


@pytest.mark.parametrize("bits", [np.random.PCG64, np.random.PCG64DXSM, np.random.MT19937,
                                  np.random.Philox, np.random.SFC64])  # fmt: skip
def test_uniform_is_numpys_stream_and_mixes_with_it(bits):
    a, b = np.random.Generator(bits(7)), np.random.Generator(bits(7))
    np.testing.assert_array_equal(_draws(a, 1000), b.random(1000))
    assert a.random() == b.random()  # the state advanced in place, as NumPy's draw does
    np.testing.assert_array_equal(_draws(a, 3), b.random(3))
    assert uniform(a) == b.random()  # from Python it is rng.random()


def _taxi_spec(algorithm=drivers.Q_LEARNING):
    agent = QLearning(0.1, 0.99, EpsilonGreedy(0.1))
    spec = agent._spec()
    return LearnerSpec(algorithm, spec.alpha, spec.exploration, 0.99, 0.99 * 0.9, False, 1e-10)


@pytest.mark.parametrize("algorithm", [drivers.Q_LEARNING, drivers.WATKINS])
def test_every_flat_copy_gives_the_general_result(algorithm):
    model = TabularModel.from_gymnasium("Taxi-v4")  # one outcome everywhere
    arrays = model.arrays()
    spec = _taxi_spec(algorithm)
    results = []
    for key in [(False, False, False, False), (True, True, True, True)]:
        Q = np.zeros((model.n_states, model.n_actions))
        out = (np.zeros(20_000), np.zeros(20_000, np.int64), np.zeros(20_000, np.bool_))
        n = flat_driver(algorithm, 1, *key)(
            *arrays, model.max_episode_steps, Q, np.zeros(Q.shape, np.int64),
            np.zeros(2, np.int64), Traces.empty(*Q.shape), np.zeros(6),
            spec.alpha, spec.exploration, spec.gamma, spec.gamma_lambda, False, 1e-10, 20_000,
            20_000, np.random.default_rng(3), *out,
        )  # fmt: skip
        results.append((Q, out[0][:n]))
    np.testing.assert_array_equal(results[0][0], results[1][0])
    np.testing.assert_array_equal(results[0][1], results[1][1])
    assert np.abs(results[0][0]).sum() > 0


def test_the_engines_deterministic_copy_gives_the_general_result():
    model = TabularModel.from_gymnasium("Taxi-v4")
    engine = SMDPQLearning._engine
    args = (model.arrays(),) + (None,) * 8 + (np.random.default_rng(0),)
    assert engine._pick(args) is engine._dispatchers[True, True]
    tables = []
    for copy in (engine._dispatchers[False, False], engine._dispatchers[True, True]):
        agent = SMDPQLearning([], 0.1, 0.99, EpsilonGreedy(0.1))
        agent.learn(model, 10, seed=0)
        engine._pick = lambda args, copy=copy: copy  # this instance only
        try:
            agent.learn(model, 20_000, seed=5)
        finally:
            del engine._pick
        tables.append(agent.Q.copy())
    np.testing.assert_array_equal(tables[0], tables[1])
