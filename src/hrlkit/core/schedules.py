"""Parameters that change over time: learning rates, ε, inverse temperatures."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numba as nb
import numpy as np

from hrlkit.core import jit_cache  # noqa: F401  (before any cached njit: see its docstring)
from hrlkit.errors import ConfigError

KINDS = ("constant", "linear", "exponential", "inverse")
COUNTERS = ("step", "episode", "visit")
PER_STEP, PER_EPISODE, PER_VISIT = 0, 1, 2

# slots of a Schedule's array form (:meth:`Schedule.as_array`), as the compiled code reads them
KIND, START, RATE, LIMIT, COUNTER = range(5)
SCHEDULE_SIZE = 5
# slots of the cache of :func:`schedule_value_cached`: the last counter, its value, settled
CACHED_N, CACHED_VALUE, CACHED_SETTLED = range(3)


@dataclass(frozen=True)
class Schedule:
    """A value v(n) of a counter n (steps, episodes, or visits of the state-action pair).

    constant: v = start; linear: v = start + rate·n; exponential: v = start·rateⁿ;
    inverse: v = start / (1 + rate·n) (with ``per="visit"``, a Robbins–Monro learning rate).
    ``limit`` clips v in the direction it moves (a floor when it falls, a ceiling when it rises).
    Dietterich's cooling temperature is
    ``Schedule(50, "exponential", 0.9879, limit=…, per="episode")``.
    """

    start: float
    kind: Literal["constant", "linear", "exponential", "inverse"] = "constant"
    rate: float = 0.0
    limit: float | None = None
    per: Literal["step", "episode", "visit"] = "step"

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ConfigError(f"schedule kind '{self.kind}' is unknown; use one of {KINDS}")
        if self.per not in COUNTERS:
            raise ConfigError(f"schedule counter '{self.per}' is unknown; use one of {COUNTERS}")
        if not math.isfinite(self.start) or not math.isfinite(self.rate):
            raise ConfigError("schedule start and rate must be finite numbers")
        if self.kind == "exponential" and self.rate <= 0:
            raise ConfigError(f"an exponential schedule needs rate > 0; got {self.rate}")
        if self.kind == "inverse" and self.rate < 0:
            raise ConfigError(f"an inverse schedule needs rate >= 0; got {self.rate}")

    def value(self, n: int | float) -> float:
        return float(schedule_value(self.as_array(), float(n)))

    def as_array(self) -> np.ndarray:
        """[kind, start, rate, limit, counter] as the compiled code reads it (limit NaN: none);
        the slots are :data:`KIND`, :data:`START`, :data:`RATE`, :data:`LIMIT`, :data:`COUNTER`."""
        limit = np.nan if self.limit is None else float(self.limit)
        return np.array(
            [KINDS.index(self.kind), self.start, self.rate, limit, COUNTERS.index(self.per)],
            dtype=np.float64,
        )

    @property
    def counter(self) -> int:
        return COUNTERS.index(self.per)


def as_schedule(value: float | Schedule, name: str) -> Schedule:
    """Accept a number (a constant) or a Schedule; reject anything that is not finite."""
    if isinstance(value, Schedule):
        return value
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}={value!r} is not a number or a Schedule") from None
    if not math.isfinite(number):
        raise ConfigError(f"{name}={value} is not finite; give a finite number")
    return Schedule(number)


@nb.njit(cache=True)
def _moving(kind: int, start: float, rate: float, limit: float, n: float) -> float:
    """v(n) of a linear (1), exponential (2) or inverse (3) schedule, clipped at ``limit``.

    Takes scalars, not the parameter array: an out-of-line call with an array argument pays
    reference counting on every call.
    """
    if kind == 1:
        v = start + rate * n
    elif kind == 2:
        v = start * rate**n
    else:
        v = start / (1.0 + rate * n)
    if np.isnan(limit) or (kind == 1 and rate == 0.0) or (kind == 2 and rate == 1.0):
        return v  # no limit, or a schedule that does not move: nothing to clip
    rising = (kind == 1 and rate > 0.0) or (kind == 2 and rate > 1.0)
    return min(v, limit) if rising else max(v, limit)


@nb.njit(cache=True, inline="always")
def schedule_value(p: np.ndarray, n: float) -> float:
    """v(n) for the array form of a Schedule.

    The constant case returns at once and the others are one out-of-line call, so that the
    compiler does not speculatively evaluate a power on every step of a hot loop.
    """
    kind = int(p[KIND])
    if kind == 0:
        return p[START]
    return _moving(kind, p[START], p[RATE], p[LIMIT], n)


@nb.njit(cache=True, inline="always")
def schedule_value_cached(p: np.ndarray, n: float, cache: np.ndarray) -> float:
    """v(n) as :func:`schedule_value`, for a counter n that never falls, remembering the last
    (n, v, settled) in ``cache`` (start it as [NaN, 0, 0]).

    v is re-evaluated only when n changes, and never again once it has reached its limit: every
    moving schedule is monotone in n towards its limit, so from there on it is clipped to the
    limit exactly. A per-step cooling schedule thus costs one power per step until it settles,
    then none.
    """
    if n == cache[CACHED_N] or cache[CACHED_SETTLED] != 0.0:
        return cache[CACHED_VALUE]
    v = schedule_value(p, n)
    cache[CACHED_N] = n
    cache[CACHED_VALUE] = v
    cache[CACHED_SETTLED] = 1.0 if v == p[LIMIT] else 0.0  # at the limit (a NaN limit: never)
    return v
