"""Checks of the hyperparameters every learner shares (its learning rate and exploration), each
a one-line ConfigError naming the argument and the fix."""

from __future__ import annotations

from hrlkit.core.exploration import Exploration
from hrlkit.core.schedules import Schedule, as_schedule
from hrlkit.errors import ConfigError


def check_alpha(alpha: float | Schedule) -> Schedule:
    """A learning rate: a number in (0, 1] or a Schedule starting in (0, 1]."""
    schedule = as_schedule(alpha, "alpha")
    if not 0.0 < schedule.start <= 1.0:
        raise ConfigError(
            f"alpha={schedule.start} is outside (0, 1]; choose a learning rate "
            "greater than 0 and at most 1"
        )
    return schedule


def check_exploration(exploration: Exploration) -> Exploration:
    if not isinstance(exploration, Exploration):
        raise ConfigError(
            f"exploration={exploration!r} is not an exploration object; use "
            "hrlkit.EpsilonGreedy, hrlkit.Boltzmann or hrlkit.Greedy"
        )
    if exploration.schedule.per == "visit":
        raise ConfigError(
            "exploration schedules count steps or episodes, not visits; "
            "use per='step' or per='episode'"
        )
    return exploration
