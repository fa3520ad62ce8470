"""One engine for temporally extended actions.

Digney's behaviours, Sutton's options, Dietterich's MAXQ subtasks, Parr's HAM machines and
Morimoto's sub-goals differ in how their inner policies and terminations are *learned*, not in
how they are *executed*: each runs until it terminates and returns a reward sum, a discount and
a duration to whoever invoked it. This module is that shared execution: a call stack run by one
compiled loop over a :class:`~hrlkit.TabularModel`. An algorithm supplies four compiled hooks and
its state (``algo``, any tuple of arrays); it never writes its own loop.

Ids: 0..n_actions-1 are primitive actions; ids ≥ n_actions are *controllers* (composite
actions), one of which is the root. A frame on the stack is one active controller. When frame f
chooses child u in state x_v and u finishes in x_w after k steps, the engine calls
``transition`` for frame f with the SMDP transition (x_v, u, r, γ^k, k, x_w, terminated,
truncated); for a primitive u, k = 1 and r is the env's reward.

Hooks (all ``numba.njit``; ``stack`` is a :class:`CallStack`, ``f`` the frame index):

- ``choose(algo, node, x, stack, f, rng) -> int``: the child that controller ``node`` picks in x.
- ``terminates(algo, node, x, stack, f, rng) -> bool``: does the frame stop here? Asked only
  after the frame has run at least one primitive step, so no call has zero duration, and at
  most once per frame and primitive step. When the root terminates, the episode ends.
- ``transition(algo, stack, f, child, r, discount, k, x_w, terminated, truncated) -> float``:
  learn from frame f's finished choice (its x_v is ``stack.x_choice[f]``); return the reward the
  frame credits to itself for it (usually ``r``; Digney adds the frame's own r_FEAT and r_LOW).
- ``on_step(algo, stack, depth, x, a, r, x_next, terminated, rng) -> None``: every primitive
  step, before any ``transition`` (feature detection, intra-option learning, statistics).
- optional ``interrupts(algo, stack, x, rng) -> int``: after every primitive step that did not
  end the episode (with the innermost rule before the innermost frame's termination is
  asked; with the outermost rule only if no frame terminated), the frame g whose descendants
  stop now (interrupted options, Sutton, Precup &
  Singh 1999, §5), or -1. Frames below g return to their parents as if they had terminated in
  x (``transition`` is called for each, innermost first); then frame g runs on as usual.
  Omitted (None), the engine compiles without it.

Termination of nested calls is a modelling decision, fixed per compiled copy:

- ``"innermost"`` (default): only the innermost frame is asked, after each of its primitive
  steps and after each of its children returns. An ancestor whose condition holds while a
  descendant runs notices only when control comes back to it (options that call options,
  Sutton, Precup & Singh 1999; one reading of Digney's nested behaviours).
- ``"outermost"``: after each primitive step every active frame is asked, outermost first;
  the first whose termination holds returns together with all its descendants, innermost
  first (``transition`` is called for each, the last for the frame's own invoker); if it is
  the root, the episode ends. This is Dietterich's rule for MAXQ subtasks (2000, §3): a
  subtask ends as soon as its own or any ancestor's termination predicate holds.

Speed: the engine is compiled with :data:`~hrlkit.core.drivers.HOT_LOOP` (no reference
counting, so nothing in it or in a hook may allocate), and hooks should be compiled with
``nb.njit(**HOT_LOOP, forceinline=True)``, their helpers ``inline="always"``. Inlined, a hook
costs only its arithmetic; out of line, each call copies every array of ``algo`` and of the
stack as separate arguments (~200 words for MAXQ's state), and with reference counting adds an
atomic update per array, which cost more than the learning itself (MAXQ-Q on Taxi ran ~20×
slower). Callers that enter the engine many times for short runs can skip Numba's type dispatch
with :meth:`Engine.specialise`.

Each algorithm gets its own compiled copy of the engine, ``engine(tag, choose, terminates,
transition, on_step[, interrupts])``, with the hooks bound as compile-time constants and its own
entry in Numba's disk cache. (Passed as arguments, the hooks' types would enter the cache key;
their names hold memory addresses, so a later process never found the entry, recompiled, and
appended another copy to the cache file.) A world whose every (x, u) has a single outcome runs
in a second copy that draws the outcome's uniform number without searching the cumulative
distribution, and a PCG64 Generator in one whose own draws are inlined without checking the
generator (:mod:`hrlkit.core.rng`); results are those of the general copy, draw for draw.

Each frame accumulates ret ← ret + γ_ret^k·ρ over its children's returns ρ, so that with
γ_ret = γ a controller's return is Σ_i γ^i r_i (SMDP); with γ_ret = 1 it is the plain sum
(Digney Eq. 10).
"""

from __future__ import annotations

import time
import types
from collections.abc import Callable
from typing import Any, NamedTuple

import numba as nb
import numpy as np

from hrlkit.core import jit_cache  # noqa: F401  (before any cached njit: see its docstring)
from hrlkit.core.drivers import LearnResult
from hrlkit.core.kernels import HOT_LOOP, sample_index_with
from hrlkit.core.rng import draw, is_inlinable
from hrlkit.errors import ConfigError

EPISODE_TRUNCATED, EPISODE_TERMINATED, EPISODE_ROOT_DONE = 0, 1, 2


class CallStack(NamedTuple):
    """The active controllers, innermost last; ``depth[0]`` frames are in use.

    Per frame: ``node`` (controller id), ``x_start`` (state where it was invoked), ``x_choice``
    and ``child`` (its current choice and where it made it), ``ret``, ``disc`` and ``k`` (reward,
    γ_ret^k and primitive steps since it was invoked). ``clock`` = [primitive steps, episodes].
    """

    node: np.ndarray
    x_start: np.ndarray
    x_choice: np.ndarray
    child: np.ndarray
    ret: np.ndarray
    disc: np.ndarray
    k: np.ndarray
    depth: np.ndarray
    clock: np.ndarray

    @classmethod
    def empty(cls, capacity: int) -> CallStack:
        return cls(
            np.zeros(capacity, np.int64),
            np.zeros(capacity, np.int64),
            np.zeros(capacity, np.int64),
            np.full(capacity, -1, np.int64),
            np.zeros(capacity),
            np.ones(capacity),
            np.zeros(capacity, np.int64),
            np.zeros(1, np.int64),
            np.zeros(2, np.int64),
        )

    @property
    def capacity(self) -> int:
        return int(self.node.shape[0])


@nb.njit(cache=True, inline="always")
def on_stack(stack: CallStack, node: int) -> bool:
    """Is controller ``node`` active anywhere on the stack (a recursion guard for choose hooks)."""
    for f in range(stack.depth[0]):
        if stack.node[f] == node:
            return True
    return False


@nb.njit(cache=True, inline="always")
def frame_steps(stack: CallStack, f: int) -> int:
    """Primitive steps since frame f was invoked: its finished children's and those of its
    active descendants (with the innermost rule, f is the innermost frame when asked, and this
    is ``stack.k[f]``)."""
    n = 0
    for g in range(f, stack.depth[0]):
        n += stack.k[g]
    return n


@nb.njit(cache=True, inline="always")
def _push(stack: CallStack, node: int, x: int) -> None:
    f = stack.depth[0]
    if f >= stack.node.shape[0]:
        raise RuntimeError(
            "call stack overflow: controllers nested deeper than the stack "
            "capacity; raise it or guard recursion in choose()"
        )
    stack.node[f] = node
    stack.x_start[f] = x
    stack.x_choice[f] = x
    stack.child[f] = -1
    stack.ret[f] = 0.0
    stack.disc[f] = 1.0
    stack.k[f] = 0
    stack.depth[0] = f + 1


@nb.njit(cache=True, inline="always")
def _credit(stack: CallStack, f: int, rho: float, child_disc: float, child_k: int) -> None:
    stack.ret[f] += stack.disc[f] * rho
    stack.disc[f] *= child_disc
    stack.k[f] += child_k


@nb.njit(inline="always")
def _return(
    algo, transition, stack: CallStack, g: int, x: int, ended: bool, truncated: bool
) -> None:
    """Frame g's controller ends in x: its invoker (frame g − 1) learns from the SMDP transition
    and is credited with the return."""
    stack.depth[0] = g
    rho = transition(
        algo,
        stack,
        g - 1,
        stack.node[g],
        stack.ret[g],
        stack.disc[g],
        stack.k[g],
        x,
        ended,
        truncated,
    )
    _credit(stack, g - 1, rho, stack.disc[g], stack.k[g])


def _unbound_hook(*args):
    raise TypeError("run_episodes is a template: run it through engine(tag, hooks)")


# the template's hooks and termination rule; each Engine compiles a copy of run_episodes with
# its own bound here
choose = terminates = transition = on_step = _unbound_hook
interrupts = None
outermost = False
deterministic = False  # every (x, u) of the world has one outcome (the copies of _pick)
pcg64 = False  # the Generator is PCG64 (rng.is_inlinable): the engine's draws unchecked

TERMINATION_RULES = ("innermost", "outermost")

# tag → the hooks bound under it in this process (module.qualname of each)
_BOUND: dict[str, tuple[str, ...]] = {}


def run_episodes(
    world,
    algo,
    root,
    n_actions,
    gamma_return,
    max_episode_steps,
    n_episodes,
    step_budget,
    stack,
    rng,
    out_return,
    out_length,
    out_status,
):
    """Run up to ``n_episodes`` episodes or ``step_budget`` primitive steps, whichever is first.

    ``world`` is ``TabularModel.arrays()``. Per episode it writes the undiscounted env return,
    the length and how it ended (EPISODE_TERMINATED, EPISODE_TRUNCATED — the model's step limit
    or the budget — or EPISODE_ROOT_DONE) into ``out_*[episode]``. Returns (episodes, steps).
    The hooks are the engine's (:func:`engine`), fixed when it is compiled.
    """
    next_state, cum_prob, reward, terminated, n_outcomes, init_cdf = world
    steps = 0
    episodes = 0
    while episodes < n_episodes and steps < step_budget:
        x = sample_index_with(init_cdf, init_cdf.shape[0], rng, pcg64)
        stack.depth[0] = 0
        _push(stack, root, x)
        total = 0.0
        length = 0
        status = EPISODE_TRUNCATED
        while True:
            f = stack.depth[0] - 1
            node = stack.node[f]
            # (with outermost termination every frame was asked after the step; see below)
            if not outermost and stack.k[f] > 0 and terminates(algo, node, x, stack, f, rng):
                if f == 0:
                    status = EPISODE_ROOT_DONE
                    break
                _return(algo, transition, stack, f, x, False, False)
                continue
            u = choose(algo, node, x, stack, f, rng)
            stack.x_choice[f] = x
            stack.child[f] = u
            if u >= n_actions:
                _push(stack, u, x)
                continue
            if deterministic:
                draw(rng, pcg64)  # the one outcome's draw: the stream stays that of sampling
                k = 0
            else:
                k = sample_index_with(cum_prob[x, u], n_outcomes[x, u], rng, pcg64)
            x_next = next_state[x, u, k]
            r = reward[x, u, k]
            ended = terminated[x, u, k]
            steps += 1
            length += 1
            total += r
            stack.clock[0] += 1
            cut = (max_episode_steps > 0 and length >= max_episode_steps) or steps >= step_budget
            truncated = cut and not ended
            on_step(algo, stack, f + 1, x, u, r, x_next, ended, rng)
            rho = transition(algo, stack, f, u, r, gamma_return, 1, x_next, ended, truncated)
            _credit(stack, f, rho, gamma_return, 1)
            x = x_next
            if ended or cut:
                status = EPISODE_TERMINATED if ended else EPISODE_TRUNCATED
                # every active controller's pending choice ends here
                for g in range(f, 0, -1):
                    _return(algo, transition, stack, g, x, ended, truncated)
                break
            if outermost:
                # the outermost frame whose termination holds returns, with its descendants
                # innermost first (Dietterich 2000 §3); each frame is asked once per step
                g = -1
                for h in range(f + 1):
                    if terminates(algo, stack.node[h], x, stack, h, rng):
                        g = h
                        break
                if g >= 0:
                    for h in range(f, g, -1):
                        _return(algo, transition, stack, h, x, False, False)
                    if g == 0:
                        status = EPISODE_ROOT_DONE
                        break
                    _return(algo, transition, stack, g, x, False, False)
                    continue
            if interrupts is not None:
                g = interrupts(algo, stack, x, rng)
                for h in range(f, g if g >= 0 else f, -1):
                    _return(algo, transition, stack, h, x, False, False)
        stack.depth[0] = 0
        out_return[episodes] = total
        out_length[episodes] = length
        out_status[episodes] = status
        episodes += 1
        stack.clock[1] += 1
    return episodes, steps


class Engine:
    """:func:`run_episodes` compiled and cached for one algorithm's hooks (module docstring)."""

    def __init__(self, tag: str, choose: Any, terminates: Any, transition: Any, on_step: Any,
                 interrupts: Any = None, termination: str = "innermost") -> None:  # fmt: skip
        if termination not in TERMINATION_RULES:
            raise ConfigError(
                f"termination={termination!r}: choose one of {', '.join(TERMINATION_RULES)}"
            )
        hooks = (choose, terminates, transition, on_step, interrupts)
        names = tuple(f"{getattr(h, '__module__', '')}.{getattr(h, '__qualname__', h)}"
                      for h in hooks)  # fmt: skip
        if _BOUND.setdefault(tag, names) != names:
            raise ConfigError(
                f"engine tag {tag!r} is already bound to other hooks ({', '.join(_BOUND[tag])});"
                " give this hook set a tag of its own"
            )
        bound = dict(run_episodes.__globals__, choose=choose, terminates=terminates,
                     transition=transition, on_step=on_step, interrupts=interrupts,
                     outermost=termination == "outermost")  # fmt: skip
        name = f"run_episodes_{tag}" + ("_outermost" if termination == "outermost" else "")
        # a copy per kind of world (any; one outcome per (x, u): no search of its distribution,
        # same draws) and of generator (any; PCG64: the engine's own draws inlined with no
        # check), each compiled when first run
        self._dispatchers = {}
        for one_outcome in (False, True):
            for inline in (False, True):
                suffix = ("_deterministic" if one_outcome else "") + ("_pcg64" if inline else "")
                copy = types.FunctionType(run_episodes.__code__,
                                          dict(bound, deterministic=one_outcome, pcg64=inline),
                                          name + suffix, run_episodes.__defaults__)  # fmt: skip
                copy.__qualname__ = copy.__name__
                copy.__doc__ = run_episodes.__doc__
                self._dispatchers[one_outcome, inline] = nb.njit(**HOT_LOOP)(copy)

    def _pick(self, args: tuple[Any, ...]) -> Any:
        """The copy for the arguments of :func:`run_episodes`: for its world (deterministic if
        every (x, u) has at most one outcome) and its Generator."""
        return self._dispatchers[bool(np.all(args[0][4] <= 1)), is_inlinable(args[9])]

    def __call__(self, *args: Any) -> tuple[int, int]:
        """Run :func:`run_episodes` with these arguments."""
        return self._pick(args)(*args)

    def learn(self, model: Any, algo: Any, root: int, gamma_return: float, steps: int,
              depth: int, rng: np.random.Generator, episodes: int | None = None,
              clock: np.ndarray | None = None) -> LearnResult:  # fmt: skip
        """Run episodes of ``model`` (a TabularModel) until ``steps`` primitive steps are spent
        (or ``episodes`` episodes have ended, if given), with a stack ``depth`` deep. A
        ``clock`` ([steps, episodes] of earlier calls) starts the stack's clock, so schedules
        continue from there, and is advanced in place."""
        n = steps if episodes is None else min(steps, episodes)
        out_return = np.zeros(n)
        out_length = np.zeros(n, dtype=np.int64)
        out_status = np.zeros(n, dtype=np.int64)
        stack = CallStack.empty(depth)
        if clock is not None:
            stack.clock[:] = clock
        start = time.perf_counter()
        done, used = self(model.arrays(), algo, root, model.n_actions, gamma_return,
                          model.max_episode_steps or 0, n, steps, stack,
                          rng, out_return, out_length, out_status)  # fmt: skip
        if clock is not None:
            clock[:] = stack.clock
        return LearnResult(out_return[:done].copy(), out_length[:done].copy(),
                           out_status[:done] == EPISODE_TERMINATED, int(used),
                           time.perf_counter() - start)  # fmt: skip

    def specialise(self, *args: Any) -> Callable[..., tuple[int, int]]:
        """The engine compiled (or loaded) for arguments of exactly these types, to call with
        the same arguments as :func:`run_episodes`.

        It skips Numba's type dispatch on every call, which costs ~30 µs for an algorithm state
        of twenty arrays: more than a short episode. Only for callers that run many short calls
        on arguments whose types cannot change (same dtypes and dimensions): the compiled code
        does not check them. It is the copy for ``args``'s world and Generator (see
        :meth:`_pick`), so later calls must pass worlds and Generators of the same kind.
        """
        dispatcher = self._pick(args)
        if not hasattr(dispatcher, "typeof_pyval"):  # NUMBA_DISABLE_JIT: plain Python
            return dispatcher
        return dispatcher.compile(tuple(dispatcher.typeof_pyval(a) for a in args))


def engine(tag: str, choose: Any, terminates: Any, transition: Any, on_step: Any,
           interrupts: Any = None, termination: str = "innermost") -> Engine:  # fmt: skip
    """The shared engine compiled with one algorithm's hooks, cached under ``tag`` (one tag per
    hook set, e.g. ``engine("smdp", ...)``; a tag already bound to other hooks in this process
    is refused). ``termination`` is the rule of the module docstring: ``"innermost"`` or
    ``"outermost"``."""
    return Engine(tag, choose, terminates, transition, on_step, interrupts, termination)
