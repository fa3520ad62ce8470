"""The state of a MAXQ learner as the arrays its compiled hooks share, read by name.

Composite node i is controller id ``n_actions + m`` on the engine's call stack (m its row in
every per-node array); ids below ``n_actions`` are the primitive actions. ``cell``, ``vcell``
and ``terminal`` are state-major: what one state needs is adjacent in memory.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

# indices into MAXQState.ints (int64)
N_ACTIONS, ROOT, SEPARATE_C_TILDE, ALL_STATES, POLLING, N_INTS = range(6)
# indices into MAXQState.state (int64): the episode the trajectory belongs to, the position of
# the next step in it, the step of the root's last choice, and the node and state whose child
# values qbuf/valid hold (node -1: none)
EPISODE, POSITION, ROOT_CHOSE_AT, CACHED_NODE, CACHED_STATE, N_STATE = range(6)


class MAXQState(NamedTuple):
    """Arrays of one MAXQ-Q / MAXQ-0 learner (M composite nodes, S states, K = most children)."""

    C: np.ndarray  # float64 [cells]: completion values C(i, s, a)
    Ct: np.ndarray  # float64 [cells]: C̃(i, s, a) (the same array as C without pseudo-rewards)
    V: np.ndarray  # float64 [vcells]: primitive values V(a, s)
    cell: np.ndarray  # int64 [M, S, K]: slot of C(i, s, child j) or -1 (abstracted away)
    vcell: np.ndarray  # int64 [S, A]: slot of V(a, s)
    children: np.ndarray  # int64 [M, K]: child ids
    n_children: np.ndarray  # int64 [M]
    terminal: np.ndarray  # bool [S, M]: node i has ended in s
    pseudo: np.ndarray  # float64 [M, S]: pseudo-reward R̃_i(s) where i ends
    order: np.ndarray  # int64 [M, ·]: each node's composite descendants bottom-up, -1 padded
    explore: np.ndarray  # float64 [M, 6]: each node's Exploration.as_array()
    alpha_p: np.ndarray  # float64 [5]: the learning rate's Schedule.as_array()
    L_p: np.ndarray  # float64 [5]: the polling interval's Schedule.as_array()
    ints: np.ndarray  # int64 [N_INTS]
    gamma: float
    state: np.ndarray  # int64 [N_STATE]
    traj: np.ndarray  # int64 [longest episode + 1]: the episode's states, for all-states updating
    start_pos: np.ndarray  # int64 [M + 1]: per frame, its child's first trajectory position
    slot: np.ndarray  # int64 [M + 1]: per frame, the index j of its child
    vbuf: np.ndarray  # float64 [M]: V(d, s) of composite nodes d
    qbuf: np.ndarray  # float64 [K]: V(a_j, s) + C̃(i, s, a_j)
    valid: np.ndarray  # bool [K]: child j can be chosen (not ended)
    work: np.ndarray  # float64 [K]: scratch of Boltzmann selection
    beta: np.ndarray  # float64 [M, 3]: per node, the cache of schedule_value_cached
    decisions: np.ndarray  # int64 [M]: per node, the choices made (its per="visit" counter)
