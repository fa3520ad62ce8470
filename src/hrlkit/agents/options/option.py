"""The Markov option ⟨I, π, β⟩ (Sutton, Precup & Singh 1999), the unit SMDP Q-learning, the
option models and intra-option learning work with."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hrlkit.errors import ConfigError


@dataclass(frozen=True)
class Option:
    """A Markov option (Sutton, Precup & Singh 1999): ⟨I, π, β⟩ over a finite state space.

    ``initiation[x]``: may the option start in x; ``policy[x]``: the primitive action it takes in
    x; ``termination[x]``: β(x), the probability that it stops on arriving in x.
    """

    initiation: np.ndarray
    policy: np.ndarray
    termination: np.ndarray
    name: str = "option"

    def check(self, n_states: int, n_actions: int) -> None:
        for field, arr in (
            ("initiation", self.initiation),
            ("policy", self.policy),
            ("termination", self.termination),
        ):
            if np.shape(arr) != (n_states,):
                raise ConfigError(
                    f"option '{self.name}': {field} has shape {np.shape(arr)}; it "
                    f"needs one entry per state, ({n_states},)"
                )
        if not np.any(self.initiation):
            raise ConfigError(
                f"option '{self.name}' has an empty initiation set; it could never be chosen"
            )
        beta = np.asarray(self.termination, dtype=np.float64)
        if np.any(~np.isfinite(beta)) or np.any((beta < 0) | (beta > 1)):
            raise ConfigError(f"option '{self.name}': termination probabilities must be in [0, 1]")
        policy = np.asarray(self.policy)
        if not np.issubdtype(policy.dtype, np.integer):
            raise ConfigError(
                f"option '{self.name}': policy has dtype {policy.dtype}; it must hold integer "
                "primitive actions"
            )
        initiation = np.asarray(self.initiation)
        if initiation.dtype != np.bool_ and not np.isin(initiation, (0, 1)).all():
            raise ConfigError(
                f"option '{self.name}': initiation must be a boolean mask over the states "
                "(True where the option may start)"
            )
        if np.any((policy < 0) | (policy >= n_actions)):
            raise ConfigError(
                f"option '{self.name}': policy actions must be primitive actions 0..{n_actions - 1}"
            )
