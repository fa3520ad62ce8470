"""The state of a HEXQ learner as the arrays its compiled hooks share, read by name.

Tables (sub-MDPs) t, controllers m and the per-level arrays are those of
:class:`~hrlkit.agents.hexq.learner.Tables`, which this state holds field for field.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

# indices into HEXQState.ints (int64)
N_ACTIONS, LEARNING, ALL_EXITS, N_INTS = range(4)
# indices into HEXQState.scratch (float64): the reward of the latest primitive step (an exit
# step's r_exit), and the steps taken in states the discovery walk never left
LAST_REWARD, UNKNOWN_STEPS, N_SCRATCH = range(3)


class HEXQState(NamedTuple):
    """Arrays of one HEXQ learner (T tables, M controllers, d levels, S states)."""

    E: np.ndarray  # float64 [cells]: exit values E(t, s_e, a) (H1-H3)
    cell: np.ndarray  # int64 [T, S_max, K]
    t_level: np.ndarray  # int64 [T]
    t_region: np.ndarray  # int64 [T]
    t_exit_state: np.ndarray  # int64 [T]
    t_exit_child: np.ndarray  # int64 [T]
    c_table: np.ndarray  # int64 [M]
    c_exit_action: np.ndarray  # int64 [M]
    acts: np.ndarray  # int64 [d, S_max, K]
    n_acts: np.ndarray  # int64 [d, S_max]
    abstract: np.ndarray  # int64 [d, S]
    region_of: np.ndarray  # int64 [d, S_max]
    context: np.ndarray  # int64 [d, S]
    explore: np.ndarray  # float64 [6]: Exploration.as_array()
    alpha_p: np.ndarray  # float64 [5]: the learning rate's Schedule.as_array()
    gamma: float
    ints: np.ndarray  # int64 [N_INTS]
    slot: np.ndarray  # int64 [depth]: per frame, the index j of its choice (-1 exit, -2 unknown)
    vbuf: np.ndarray  # float64 [T]: V(t, x) of the tables below the level being valued
    qbuf: np.ndarray  # float64 [K]
    valid: np.ndarray  # bool [K]
    scratch: np.ndarray  # float64 [N_SCRATCH]
