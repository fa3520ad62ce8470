"""Digney's animat grid world (Digney 1998, Section 4), as a Gymnasium env."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from hrlkit.core.model import TabularModel, value_iteration
from hrlkit.envs.tabular import check_render_mode, text_to_rgb
from hrlkit.errors import ConfigError

UP, DOWN, LEFT, RIGHT, STAY = 0, 1, 2, 3, 4
ACTION_NAMES = ("up", "down", "left", "right", "stay")
_MOVES = ((0, 1), (0, -1), (-1, 0), (1, 0), (0, 0))  # (ΔD0, ΔD1) per action

# The paper's world (Digney 1998, Fig. 2b, as reconstructed in the seeds README): 10 × 6, start
# column on the left, goals A (9,0), B (7,5), C (7,0), a barrier between columns 5 and 6 with
# its door on row 3.
PAPER_MAP = """\
S.....|.B..
S.....|....
S.........
S.....|....
S.....|....
S.....|.C.A
"""

# Fig. 6: the second barrier between columns 1 and 2 on rows 2..5 forces the animat down.
PAPER_SECOND_BARRIER = """\
S.|....|.B..
S.|....|....
S.|........
S.|....|....
S.....|....
S.....|.C.A
"""


@dataclass(frozen=True)
class Event:
    """A scheduled change of the world, applied when trial (episode) ``trial`` begins.

    ``activate``: goal letters that become active; ``walls``: a map of the same size whose thin
    walls and blocked cells are added to the world (its other symbols are ignored).
    """

    trial: int
    activate: str = ""
    walls: str | None = None


#: the paper's door in the first barrier: its entrance and exit cells (D0, D1)
PAPER_DOOR = ((5, 3), (6, 3))
PAPER_EVENTS = (Event(150, activate="C"), Event(200, walls=PAPER_SECOND_BARRIER))


@dataclass(frozen=True)
class GridMap:
    """A parsed map: cell kinds and thin walls, indexed [D0, D1]."""

    width: int
    height: int
    blocked: np.ndarray  # bool [W, H]
    wall_east: np.ndarray  # bool [W, H]: a wall between (x, y) and (x + 1, y)
    wall_north: np.ndarray  # bool [W, H]: a wall between (x, y) and (x, y + 1)
    starts: tuple[tuple[int, int], ...]
    goals: dict[str, tuple[int, int]]


def parse_map(text: str) -> GridMap:
    """Parse the ASCII map syntax described in :class:`AnimatWorld`."""
    lines = [line.rstrip() for line in text.strip("\n").splitlines()]
    if not lines or not any(lines):
        raise ConfigError("the map is empty; give one line per row of cells")
    # a wall line (only '-' and spaces) sits between the cell rows above and below it
    rows: list[str] = []
    north_marks: dict[int, str] = {}  # index of the cell row *below* the wall line -> marks
    pending: str | None = None
    for line in lines:
        if line and set(line) <= {"-", " "}:
            if not rows:
                raise ConfigError("a wall line of '-' cannot be the first line of the map")
            pending = line
            continue
        rows.append(line)
        if pending is not None:
            north_marks[len(rows) - 1] = pending
            pending = None
    if pending is not None:
        raise ConfigError("a wall line of '-' cannot be the last line of the map")
    cells = [row.replace("|", "") for row in rows]
    width, height = len(cells[0]), len(cells)
    if any(len(c) != width for c in cells):
        lengths = sorted({len(c) for c in cells})
        raise ConfigError(
            f"the map's rows have different lengths {lengths} (without '|'); make every row "
            f"{width} cells wide"
        )
    blocked = np.zeros((width, height), dtype=bool)
    wall_east = np.zeros((width, height), dtype=bool)
    wall_north = np.zeros((width, height), dtype=bool)
    starts: list[tuple[int, int]] = []
    goals: dict[str, tuple[int, int]] = {}
    for i, row in enumerate(rows):
        y = height - 1 - i
        x = 0
        for j, ch in enumerate(row):
            if ch == "|":
                if x == 0 or j + 1 >= len(row) or row[j + 1] == "|":
                    raise ConfigError(
                        f"map row {i + 1}: '|' must stand between two cells (column {j + 1})"
                    )
                wall_east[x - 1, y] = True
                continue
            if ch == "#":
                blocked[x, y] = True
            elif ch == "S":
                starts.append((x, y))
            elif ch.isupper() and ch.isalpha():
                if ch in goals:
                    raise ConfigError(f"goal '{ch}' appears twice in the map; name each goal once")
                goals[ch] = (x, y)
            elif ch != ".":
                raise ConfigError(
                    f"unknown map symbol '{ch}' in row {i + 1}; use . # S | or a capital letter"
                )
            x += 1
    for i, marks in north_marks.items():
        y = height - 1 - i  # the wall line is above cell row i
        if len(marks) > width:
            raise ConfigError(f"a wall line is {len(marks)} long; the map is {width} cells wide")
        for x, ch in enumerate(marks):
            wall_north[x, y] = ch == "-"
    if not starts:
        raise ConfigError("the map has no start cell; mark at least one cell with 'S'")
    return GridMap(width, height, blocked, wall_east, wall_north, tuple(starts), goals)


class AnimatWorld(gym.Env):
    """Digney's animat in a bounded grid world with goals that appear and barriers that grow.

    ## Description
    The animat perceives only its cell. It starts in one of the start cells and seeks a goal
    cell; goals can be active or inactive, and walls can be added while it learns, by scheduled
    events (Digney 1998, "Learning hierarchical control structures for multiple tasks and
    changing environments", Section 4). The default world is the paper's: 10 columns (D0) by 6
    rows (D1), the start column D0 = 0, goals A (9,0), B (7,5), C (7,0), and a barrier between
    columns 5 and 6 whose door is on row 3 (entrance (5,3), exit (6,3)). A and B are active
    from the start; C becomes active at trial 150; a second barrier between columns 1 and 2 on
    rows 2..5 appears at trial 200.

    ## Map syntax
    One line per row, the first line the top row (the highest D1), the last line D1 = 0;
    columns D0 from 0 at the left. ``.`` a free cell, ``#`` a blocked cell, ``S`` a start cell,
    any other capital letter a goal cell named by that letter. Thin walls between two free
    cells: ``|`` between two cells of a row is a wall between them (it takes no column); a line
    of only ``-`` and spaces between two rows puts a wall under each ``-``, between the cell of
    that column above and the one below. The paper's barrier is a ``|`` after column 5 on every
    row but row 3.

    ## Action space
    ``Discrete(5)``: 0 up (D1 + 1), 1 down, 2 left (D0 − 1), 3 right, 4 stay (the numbering of
    the paper's primitive behaviours Q0..Q4). An action achieves its intended move with
    probability ``1 − slip`` (0.75); otherwise one of the other four actions is taken, each with
    probability ``slip / 4``. Moving into a wall, a blocked cell or the border leaves the animat
    where it is.

    ## Observation space
    ``Discrete(width·height)``: the cell, encoded as ``obs = D1·width + D0``.

    ## Starting state
    Uniformly one of the ``S`` cells.

    ## Rewards
    ``goal_reward`` (0) on entering an active goal cell, ``step_reward`` (−1) on every other
    step (Digney Eq. 8 with R_EXT = 1: "0 if the external task is achieved, −R_EXT otherwise").

    ## Episode end
    Terminated on entering the target goal, if it is active: ``reset(options={"target": "B"})``
    chooses one; without a target, any active goal ends the episode. Truncated after
    ``max_episode_steps`` (registered: 300 = the paper-scale trial budget).
    ``info["goal"]`` names the active goal the animat is on ("" elsewhere).

    ## Arguments
    ``map``: the map text (default: the paper's); ``active``: goals active from the start
    (default: A and B for the paper's map, every goal of a user's map); ``events``: scheduled
    :class:`Event` s, by trial (default: the paper's for the paper's map, none for a user's map);
    ``slip`` (0.25); ``step_reward`` (−1), ``goal_reward`` (0). Trials count resets; one trial
    is one unit of the paper's time. :meth:`tabular_model` gives the current world as a
    :class:`~hrlkit.TabularModel`, :meth:`expected_steps` the optimal expected steps to a goal.

    ## Version history
    v0: first version.
    """

    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 4}  # noqa: RUF012

    def __init__(
        self,
        map: str | None = None,
        active: str | None = None,
        events: Sequence[Event] | None = None,
        slip: float = 0.25,
        step_reward: float = -1.0,
        goal_reward: float = 0.0,
        render_mode: str | None = None,
    ) -> None:
        paper = map is None
        self.map_text = PAPER_MAP if map is None else map
        self.grid = parse_map(self.map_text)
        goals = self.grid.goals
        self.initial_active = ("AB" if paper else "".join(goals)) if active is None else active
        self.events = tuple(PAPER_EVENTS if paper else ()) if events is None else tuple(events)
        if not 0.0 <= slip <= 1.0:
            raise ConfigError(f"slip={slip} is outside [0, 1]; give a probability")
        if not (np.isfinite(step_reward) and np.isfinite(goal_reward)):
            raise ConfigError("step_reward and goal_reward must be finite numbers")
        for letter in self.initial_active + "".join(e.activate for e in self.events):
            if letter not in goals:
                raise ConfigError(
                    f"goal '{letter}' is not in the map (its goals: {''.join(goals) or 'none'}); "
                    "activate only goals the map has"
                )
        self._event_walls = [
            parse_map(e.walls) if e.walls is not None else None for e in self.events
        ]
        for walls in self._event_walls:
            if walls is not None and (walls.width, walls.height) != (
                self.grid.width,
                self.grid.height,
            ):
                raise ConfigError("an event's wall map must have the same size as the world map")
        self.slip = float(slip)
        self.step_reward = float(step_reward)
        self.goal_reward = float(goal_reward)
        self.render_mode = check_render_mode(self, render_mode)
        self.width, self.height = self.grid.width, self.grid.height
        n = self.width * self.height
        self.observation_space = gym.spaces.Discrete(n)
        self.action_space = gym.spaces.Discrete(5)
        self.trial = -1
        self.target: str | None = None
        self._x = self.encode(*self.grid.starts[0])
        self._restart()
        for goal in self.grid.goals.values():  # checked on the world with every wall it will get
            self._check_reachable(goal)
        self._restart()

    # --- world state -------------------------------------------------------------------------
    def _restart(self) -> None:
        self.active = set(self.initial_active)
        self.blocked = self.grid.blocked.copy()
        self.wall_east = self.grid.wall_east.copy()
        self.wall_north = self.grid.wall_north.copy()
        self.applied = 0
        self.version = 0
        self._tables()

    def _apply(self, i: int) -> None:
        event, walls = self.events[i], self._event_walls[i]
        self.active |= set(event.activate)
        if walls is not None:
            self.blocked |= walls.blocked
            self.wall_east |= walls.wall_east
            self.wall_north |= walls.wall_north
        self.version += 1

    def set_trial(self, trial: int) -> None:
        """Bring the world to the state it has at the start of trial ``trial``."""
        if trial < self.trial:
            self._restart()
        self.trial = trial
        version = self.version
        for i in range(len(self.events)):
            if self.events[i].trial <= trial and not self.applied & (1 << i):
                self._apply(i)
                self.applied |= 1 << i
        if self.version != version:
            self._tables()

    def encode(self, d0: int, d1: int) -> int:
        """The observation of cell (D0, D1): D1·width + D0."""
        return d1 * self.width + d0

    def decode(self, obs: int) -> tuple[int, int]:
        """The cell (D0, D1) of an observation."""
        return int(obs) % self.width, int(obs) // self.width

    def _move(self, x: int, y: int, a: int) -> tuple[int, int]:
        dx, dy = _MOVES[a]
        nx, ny = x + dx, y + dy
        if not (0 <= nx < self.width and 0 <= ny < self.height) or self.blocked[nx, ny]:
            return x, y
        if (dx == 1 and self.wall_east[x, y]) or (dx == -1 and self.wall_east[nx, y]):
            return x, y
        if (dy == 1 and self.wall_north[x, y]) or (dy == -1 and self.wall_north[x, ny]):
            return x, y
        return nx, ny

    def _tables(self) -> None:
        """Deterministic successor of every (cell, action), and the goal cell letters."""
        n = self.width * self.height
        self._succ = np.zeros((n, 5), dtype=np.int64)
        for s in range(n):
            x, y = self.decode(s)
            for a in range(5):
                self._succ[s, a] = self.encode(*self._move(x, y, a))
        self._goal_at = {self.encode(*xy): g for g, xy in self.grid.goals.items()}

    def _check_reachable(self, goal: tuple[int, int]) -> None:
        for i in range(len(self.events)):
            self._apply(i)
        self._tables()
        seen = {self.encode(*s) for s in self.grid.starts}
        frontier = list(seen)
        while frontier:
            s = frontier.pop()
            for s2 in self._succ[s]:
                if int(s2) not in seen:
                    seen.add(int(s2))
                    frontier.append(int(s2))
        if self.encode(*goal) not in seen:
            letter = next(g for g, xy in self.grid.goals.items() if xy == goal)
            raise ConfigError(
                f"goal '{letter}' at {goal} cannot be reached from any start cell; "
                "open a way to it in the map"
            )

    def goal_cell(self, letter: str) -> int:
        """The observation of goal ``letter``'s cell."""
        if letter not in self.grid.goals:
            raise ConfigError(
                f"goal '{letter}' is not in the map; its goals: {''.join(self.grid.goals)}"
            )
        return self.encode(*self.grid.goals[letter])

    # --- models --------------------------------------------------------------------------------
    def tabular_model(self, targets: str | None = None) -> TabularModel:
        """The world as it is now, as a TabularModel.

        Entering an active goal in ``targets`` terminates (None: every active goal; "": none,
        which is what an agent that decides for itself when a trial ends runs on).
        """
        n = self.width * self.height
        ends = self.active if targets is None else set(targets) & self.active
        end_cells = {self.encode(*self.grid.goals[g]) for g in ends}
        reward_cells = {self.encode(*self.grid.goals[g]) for g in self.active}
        p_other = self.slip / 4.0
        next_state = np.zeros((n, 5, 5), dtype=np.int64)
        prob = np.zeros((n, 5, 5))
        reward = np.zeros((n, 5, 5))
        terminated = np.zeros((n, 5, 5), dtype=bool)
        for s in range(n):
            for a in range(5):
                for k in range(5):  # outcome k = the action actually taken
                    s2 = int(self._succ[s, k])
                    next_state[s, a, k] = s2
                    prob[s, a, k] = 1.0 - self.slip if k == a else p_other
                    reward[s, a, k] = self.goal_reward if s2 in reward_cells else self.step_reward
                    terminated[s, a, k] = s2 in end_cells
        initial = np.zeros(n)
        for start in self.grid.starts:
            initial[self.encode(*start)] = 1.0 / len(self.grid.starts)
        return TabularModel(
            next_state,
            prob,
            reward,
            terminated,
            np.full((n, 5), 5, dtype=np.int64),
            initial,
            name="hrlkit/Animat-v0",
        )

    def expected_steps(self, goal: str) -> np.ndarray:
        """Optimal expected number of steps from every cell to goal ``goal`` (value iteration on
        the world as it is now, with a cost of 1 per step); 0 at the goal itself."""
        model = self.tabular_model(targets=goal) if goal in self.active else None
        if model is None:
            raise ConfigError(f"goal '{goal}' is not active now; activate it before asking")
        steps_model = dataclasses.replace(model, reward=-np.ones_like(model.reward))
        V = -value_iteration(steps_model, 1.0, tol=1e-9).max(axis=1)
        V[self.goal_cell(goal)] = 0.0
        return V

    # --- Gymnasium API -------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[int, dict[str, Any]]:
        super().reset(seed=seed)
        self.set_trial(self.trial + 1)
        self.target = (options or {}).get("target")
        if self.target is not None and self.target not in self.grid.goals:
            raise ConfigError(f"target '{self.target}' is not a goal of the map")
        start = self.grid.starts[int(self.np_random.integers(len(self.grid.starts)))]
        self._x = self.encode(*start)
        return self._x, {"goal": "", "trial": self.trial}

    def step(self, action: int) -> tuple[int, float, bool, bool, dict[str, Any]]:
        a = int(action)
        if self.np_random.random() < self.slip:
            a = int((a + 1 + self.np_random.integers(4)) % 5)  # one of the other four
        self._x = int(self._succ[self._x, a])
        goal = self._goal_at.get(self._x, "")
        on_active = goal in self.active
        reward = self.goal_reward if on_active else self.step_reward
        terminated = on_active and (self.target is None or goal == self.target)
        return self._x, reward, terminated, False, {"goal": goal if on_active else ""}

    def render(self) -> str | np.ndarray | None:
        """``"ansi"``: :meth:`text`; ``"rgb_array"``: that text as an image; None without a
        render mode."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; gym.make(..., render_mode=)")
            return None
        text = self.text()
        return text if self.render_mode == "ansi" else text_to_rgb(text)

    def text(self) -> str:
        """The world as text: walls ``#`` and ``|``, goals by letter (lower case while
        inactive), the animat ``@``."""
        rows = []
        for y in range(self.height - 1, -1, -1):
            line = ""
            for x in range(self.width):
                s = self.encode(x, y)
                ch = "#" if self.blocked[x, y] else self._goal_at.get(s, ".")
                if ch not in ("#", ".") and ch not in self.active:
                    ch = ch.lower()
                line += "@" if s == self._x else ch
                if x < self.width - 1 and self.wall_east[x, y]:
                    line += "|"
            rows.append(line)
        return "\n".join(rows) + "\n"
