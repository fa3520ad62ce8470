"""A new hierarchical algorithm on hrlkit's engine: Q-learning over learned subgoal controllers.

The root learns, by SMDP Q-learning, which controller to call; controller k learns, by
Q-learning with a pseudo-reward of −1 per step, to reach its subgoal cell ``goal[k]`` (it
terminates there). docs/engine.md walks through it; tests/test_docs.py runs it.
"""

import numba as nb
import numpy as np

from hrlkit.core.execution import engine
from hrlkit.core.kernels import HOT_LOOP
from hrlkit.core.updates import row_max


@nb.njit(inline="always")
def greedy(q, rng, epsilon):  # ε-greedy over a row (first best on ties), allocating nothing
    if rng.random() < epsilon:
        return int(rng.random() * q.shape[0])
    best = 0
    for u in range(1, q.shape[0]):
        if q[u] > q[best]:
            best = u
    return best


# algo = (Q_root [S, K], Q_sub [K, S, A], goal [K], (α, γ, ε)); ids: primitives 0..A-1,
# controller k is A + k, the root A + K
@nb.njit(**HOT_LOOP, forceinline=True)
def choose(algo, node, x, stack, f, rng):
    Q_root, Q_sub, goal, (alpha, gamma, epsilon) = algo
    A, K = Q_sub.shape[2], Q_sub.shape[0]
    if node == A + K:
        return A + greedy(Q_root[x], rng, epsilon)
    return greedy(Q_sub[node - A, x], rng, epsilon)


@nb.njit(**HOT_LOOP, forceinline=True)
def terminates(algo, node, x, stack, f, rng):
    Q_root, Q_sub, goal, _ = algo
    A, K = Q_sub.shape[2], Q_sub.shape[0]
    return node < A + K and x == goal[node - A]  # the root ends only with the episode


@nb.njit(**HOT_LOOP, forceinline=True)
def transition(algo, stack, f, child, r, discount, k, x_w, terminated, truncated):
    Q_root, Q_sub, goal, (alpha, gamma, epsilon) = algo
    A, K = Q_sub.shape[2], Q_sub.shape[0]
    x = stack.x_choice[f]
    if stack.node[f] == A + K:  # SMDP Q-learning: r = Σ γ^i r_i, bootstrap γ^k
        target = r + (0.0 if terminated else discount * row_max(Q_root, x_w))
        Q_root[x, child - A] += alpha * (target - Q_root[x, child - A])
    else:  # the controller's own task: −1 per step until its subgoal
        c = stack.node[f] - A
        done = terminated or x_w == goal[c]
        target = -1.0 + (0.0 if done else gamma * row_max(Q_sub[c], x_w))
        Q_sub[c, x, child] += alpha * (target - Q_sub[c, x, child])
    return r  # what the frame credits itself with: the env's reward


@nb.njit(**HOT_LOOP, forceinline=True)
def on_step(algo, stack, depth, x, a, r, x_next, terminated, rng):
    return None


SUBGOAL_Q = engine("docs_subgoal_q", choose, terminates, transition, on_step)


def learn(model, goals, steps, seed, alpha=0.2, gamma=0.95, epsilon=0.1):
    """Learn on a TabularModel for ``steps`` primitive steps; returns (Q_root, Q_sub, result)."""
    goals = np.asarray(goals, dtype=np.int64)
    Q_root = np.zeros((model.n_states, len(goals)))
    Q_sub = np.zeros((len(goals), model.n_states, model.n_actions))
    algo = (Q_root, Q_sub, goals, (alpha, gamma, epsilon))
    root = model.n_actions + len(goals)
    rng = np.random.default_rng(seed)
    result = SUBGOAL_Q.learn(model, algo, root, gamma, steps, depth=3, rng=rng)
    return Q_root, Q_sub, result
