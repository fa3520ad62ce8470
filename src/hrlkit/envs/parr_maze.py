"""Parr & Russell's maze (1998), as reconstructed in a public data file: a Gymnasium env and a
TabularModel."""

from __future__ import annotations

from importlib import resources

import gymnasium as gym
import numpy as np

from hrlkit.envs.grid import Grid
from hrlkit.envs.tabular import TableEnv, check_render_mode
from hrlkit.errors import ConfigError


def _read_map() -> tuple[str, ...]:
    """The 84 rows of the shipped map ``envs/maps/parr_maze.txt``, top row first."""
    text = resources.files("hrlkit.envs").joinpath("maps/parr_maze.txt").read_text("ascii")
    return tuple(text.split())


#: the map, row 0 at the top: 'w' wall, '-' free, 'a' the start, 'g' the goal
MAP = _read_map()
#: rooms are ROOM × ROOM blocks of cells: the map is a 7 × 7 grid of rooms
ROOM = 12
NORTH, SOUTH, WEST, EAST = 0, 1, 2, 3  # the order of hrlkit.envs.grid.MOVES
ACTION_NAMES = ("north", "south", "west", "east")
#: the two directions at right angles to each move: where a slip goes
PERPENDICULAR = ((WEST, EAST), (WEST, EAST), (NORTH, SOUTH), (NORTH, SOUTH))

GRID = Grid(MAP, "Parr maze", wall="w")
CELLS = GRID.cells
START = next(cell for cell in CELLS if MAP[cell[0]][cell[1]] == "a")
GOAL = next(cell for cell in CELLS if MAP[cell[0]][cell[1]] == "g")
state_of = GRID.state_of
neighbour = GRID.neighbour


def cell_of(state: int) -> tuple[int, int]:
    """(row, col) of a state index."""
    return CELLS[state]


def room_of(state: int) -> tuple[int, int]:
    """(room row, room col) of the 12 × 12 room a state lies in."""
    row, col = CELLS[state]
    return row // ROOM, col // ROOM


def slip_outcomes(state: int, move: int, p_move: float) -> dict[int, float]:
    """Where ``move`` leads: as meant with probability ``p_move``, else to either side (a
    right angle) with (1 − p_move)/2 each; a wall leaves the state unchanged. {state: p}."""
    out: dict[int, float] = {}
    for m, p in ((move, p_move), *((side, (1.0 - p_move) / 2.0) for side in PERPENDICULAR[move])):
        if p > 0.0:
            t = neighbour(state, m)
            out[t] = out.get(t, 0.0) + p
    return out


class ParrMazeEnv(TableEnv):
    """Parr & Russell's maze navigation task (1998), on a public reconstruction of its map.

    ## Description
    The 84 × 84 grid of :data:`MAP` (3,568 free cells, row 0 at the top), a 7 × 7 grid of
    12 × 12 rooms, some of them solid; the open rooms join into hallways and intersections and
    hold small obstacles. The start is the top-left cell (0, 0); the goal is the cell (72, 72),
    the corner of the bottom-right room. Dietterich (2000, JAIR 13, §7.3, "Parr and Russell's
    maze") describes the task: actions succeed with probability 0.8 and slip to the left or
    right of the intended direction with probability 0.1 each; a move into a wall leaves the
    agent where it is.

    The map is the file ``options/tasks/Parr.txt`` of the public repository
    ``jinnaiyuu/Optimal-Options-ICML-2019`` (Jinnai et al., ICML 2019), shipped unchanged as
    ``hrlkit/envs/maps/parr_maze.txt``: 84 lines of 84 characters, 'w' a wall, '-' a free
    cell, 'a' the start, 'g' the goal; line i is row i, character j column j. The rooms are
    read from it as 12 × 12 blocks (84 = 7·12; every all-wall block is a solid room).

    ## Action space
    ``Discrete(4)``: 0 north, 1 south, 2 west, 3 east.

    ## Observation space
    ``Discrete(3568)``: the index of the free cell in row-major order (:func:`state_of`,
    :func:`cell_of`; :func:`room_of` its room).

    ## Starting state
    ``start`` (default (0, 0), the map's 'a').

    ## Rewards
    −1 on every step, the step into the goal included.

    ## Episode end
    Terminates on entering the goal. Never truncated (registered without a TimeLimit;
    learners run on a step budget).

    ## Arguments
    ``move_probability`` in [0, 1] (0.8): the rest splits evenly between the two sides;
    ``start`` and ``goal``: free (row, col) cells; ``render_mode`` ``"ansi"`` or ``"rgb_array"``
    (the map with the start ``S``, the goal ``G`` and the agent ``@``).

    ## References
    R. Parr, S. Russell, "Reinforcement learning with hierarchies of machines", NIPS 10 (1998)
    1043-1049. T. G. Dietterich, "Hierarchical reinforcement learning with the MAXQ value
    function decomposition", JAIR 13 (2000) 227-303, §7.3. The map: Y. Jinnai, J. W. Park,
    D. Abel, G. Konidaris, "Discovering options for exploration by minimizing cover time",
    ICML 2019, repository jinnaiyuu/Optimal-Options-ICML-2019, options/tasks/Parr.txt.

    ## Version history
    v0: first version.
    """

    model_name = "hrlkit/ParrMaze-v0"

    def __init__(
        self,
        move_probability: float = 0.8,
        start: tuple[int, int] = START,
        goal: tuple[int, int] = GOAL,
        render_mode: str | None = None,
    ) -> None:
        self.render_mode = check_render_mode(self, render_mode)
        if not 0.0 <= move_probability <= 1.0:
            raise ConfigError(f"move_probability={move_probability} is outside [0, 1]")
        self.start = GRID.resolve(start, "start")
        self.goal = GRID.resolve(goal, "goal")
        if self.start == self.goal:
            raise ConfigError("start and goal are the same cell; choose different cells")
        self.move_probability = float(move_probability)
        n = len(CELLS)
        self.goal_state = GRID.index[self.goal]
        self.observation_space = gym.spaces.Discrete(n)
        self.action_space = gym.spaces.Discrete(4)
        self.P = {s: {a: self._outcomes(s, a) for a in range(4)} for s in range(n)}
        self.initial_state_distrib = np.eye(n)[GRID.index[self.start]]
        self._state = 0

    def text(self) -> str:
        """The maze with the start ``S``, the goal ``G`` and the agent ``@``."""
        marks = {GRID.index[self.start]: "S", self.goal_state: "G"}
        return GRID.draw({**marks, self._state: "@"})

    def _outcomes(self, s: int, a: int) -> list[tuple[float, int, float, bool]]:
        targets = slip_outcomes(s, a, self.move_probability)
        return [(p, t, -1.0, t == self.goal_state) for t, p in targets.items()]
