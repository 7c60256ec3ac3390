"""Sutton & Barto's gridworlds as Gymnasium environments with exact models (chapter 3).

:class:`GridWorldEnv` is a rectangular grid with optional walls, terminal cells and
"teleport" cells; :func:`example_3_5` and :func:`example_4_1` configure it as the
gridworlds of Sutton & Barto (2018), Example 3.5 (Figures 3.2 and 3.5) and Example 4.1
(Figure 4.1). Every environment exposes its model twice: ``env.P`` in Gymnasium's
toy-text format and ``env.to_mdp(gamma)`` as a :class:`~rlbook.mdp.TabularMDP`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rlbook._validate import check_index, check_int, check_number
from rlbook.mdp import TabularMDP

__all__ = [
    "ACTION_DELTAS",
    "DOWN",
    "LEFT",
    "RIGHT",
    "UP",
    "GridWorldEnv",
    "example_3_5",
    "example_4_1",
]

UP, RIGHT, DOWN, LEFT = 0, 1, 2, 3
#: ``(drow, dcol)`` of actions 0..3 = UP, RIGHT, DOWN, LEFT (also CliffWalking's order)
ACTION_DELTAS: tuple[tuple[int, int], ...] = ((-1, 0), (0, 1), (1, 0), (0, -1))
Cell = tuple[int, int]


class GridWorldEnv(gym.Env):
    """A deterministic gridworld with walls, terminal cells and teleports.

    ## Description
    The agent moves on a ``rows x cols`` grid. States are numbered row-major,
    ``s = row * cols + col``; the top-left cell is state 0.

    ## Action Space
    ``Discrete(4)``: 0 = up, 1 = right, 2 = down, 3 = left (Gymnasium CliffWalking's
    order).

    ## Observation Space
    ``Discrete(rows * cols)``: the agent's cell index. Wall cells are never occupied.

    ## Rewards
    ``step_reward`` for every move (including a move into a terminal cell),
    ``off_grid_reward`` instead when the move would leave the grid or enter a wall
    (the agent stays put). From a teleport cell every action earns that teleport's
    reward and moves the agent to its target cell.

    ## Starting State
    Drawn uniformly from ``start_cells`` (by default every non-terminal, non-wall
    cell) with the environment's ``np_random``.

    ## Episode End
    Termination: entering a terminal cell. Truncation: after ``max_episode_steps``
    steps (continuing tasks such as Example 3.5 end only this way).

    ## Arguments
    ``rows, cols`` grid size; ``walls`` cells that cannot be entered; ``terminals``
    absorbing goal cells; ``teleports`` mapping a cell to ``(target_cell, reward)``;
    ``step_reward``, ``off_grid_reward``; ``start_cells``; ``max_episode_steps``
    (None: never truncate); ``render_mode`` ``"ansi"`` or None.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 4}

    def __init__(
        self,
        rows: int = 4,
        cols: int = 4,
        *,
        walls: Iterable[Cell] = (),
        terminals: Iterable[Cell] = (),
        teleports: Mapping[Cell, tuple[Cell, float]] | None = None,
        step_reward: float = 0.0,
        off_grid_reward: float | None = None,
        start_cells: Iterable[Cell] | None = None,
        max_episode_steps: int | None = 100,
        render_mode: str | None = None,
    ) -> None:
        self.rows = check_int(rows, "rows", low=1)
        self.cols = check_int(cols, "cols", low=1)
        self.walls = frozenset(self._cell(c, "walls") for c in walls)
        self.terminals = frozenset(self._cell(c, "terminals") for c in terminals)
        self.teleports = self._check_teleports(teleports or {})
        self.step_reward = check_number(step_reward, "step_reward")
        self.off_grid_reward = (
            self.step_reward
            if off_grid_reward is None
            else check_number(off_grid_reward, "off_grid_reward")
        )
        free = [
            (r, c)
            for r in range(self.rows)
            for c in range(self.cols)
            if (r, c) not in self.walls and (r, c) not in self.terminals
        ]
        starts = (
            free
            if start_cells is None
            else [self._cell(c, "start_cells") for c in start_cells]
        )
        if not starts or any(c in self.walls | self.terminals for c in starts):
            raise ValueError("start_cells must be non-empty free cells")
        self.start_states = np.array(sorted(self.to_state(c) for c in starts))
        #: toy-text convention: the start distribution (uniform over start_cells)
        self.initial_state_distrib = np.zeros(self.rows * self.cols)
        self.initial_state_distrib[self.start_states] = 1.0 / len(self.start_states)
        if max_episode_steps is not None:
            max_episode_steps = check_int(max_episode_steps, "max_episode_steps", low=1)
        self.max_episode_steps = max_episode_steps
        if render_mode not in (None, "ansi"):
            raise ValueError(f"render_mode must be None or 'ansi', got {render_mode!r}")
        self.render_mode = render_mode
        self.n_states = self.rows * self.cols
        self.observation_space = spaces.Discrete(self.n_states)
        self.action_space = spaces.Discrete(4)
        self.P = self._build_model()
        self.s = int(self.start_states[0])
        self._t = 0
        self._started = False  # step() needs a reset() first, as Gymnasium's

    # ----------------------------------------------------------------- cells
    def _check_teleports(
        self, teleports: Mapping[Cell, tuple[Cell, float]]
    ) -> dict[Cell, tuple[Cell, float]]:
        """Teleports as ``{cell: (target, reward)}``: finite rewards, no wall
        involved (walls are never occupied)."""
        checked = {
            self._cell(c, "teleports"): (
                self._cell(t, "teleports target"),
                check_number(r, f"the reward of teleport {tuple(c)}"),
            )
            for c, (t, r) in teleports.items()
        }
        clash = self.walls & (self.terminals | set(checked))
        if clash:
            raise ValueError(f"cells {sorted(clash)} cannot be walls and also special")
        onto_wall = sorted(c for c, (t, _) in checked.items() if t in self.walls)
        if onto_wall:
            c = onto_wall[0]
            raise ValueError(
                f"teleport {c} leads onto the wall {checked[c][0]}; walls can "
                "never be occupied"
            )
        return checked

    def _cell(self, cell: Any, name: str) -> Cell:
        try:
            r, c = (int(v) for v in cell)
        except (TypeError, ValueError):
            raise ValueError(
                f"{name} must hold (row, col) pairs, got {cell!r}"
            ) from None
        if not (0 <= r < self.rows and 0 <= c < self.cols):
            raise ValueError(
                f"{name} cell {(r, c)} is outside the {self.rows}x{self.cols} grid"
            )
        return (r, c)

    def to_state(self, cell: Cell) -> int:
        """Row-major index of ``(row, col)``."""
        return int(cell[0]) * self.cols + int(cell[1])

    def to_cell(self, state: int) -> Cell:
        """``(row, col)`` of a state index."""
        return divmod(int(state), self.cols)

    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)``, for :mod:`rlbook.plots`."""
        return (self.rows, self.cols)

    @property
    def wall_mask(self) -> np.ndarray:
        """``(S,)`` bool, True on walls."""
        m = np.zeros(self.n_states, bool)
        m[[self.to_state(c) for c in self.walls]] = True
        return m

    @property
    def terminal_mask(self) -> np.ndarray:
        """``(S,)`` bool, True on terminal cells."""
        m = np.zeros(self.n_states, bool)
        m[[self.to_state(c) for c in self.terminals]] = True
        return m

    # ----------------------------------------------------------------- model
    def _move(self, cell: Cell, action: int) -> tuple[Cell, float, bool]:
        if cell in self.teleports:
            target, reward = self.teleports[cell]
            return target, reward, target in self.terminals
        dr, dc = ACTION_DELTAS[action]
        r, c = cell[0] + dr, cell[1] + dc
        if not (0 <= r < self.rows and 0 <= c < self.cols) or (r, c) in self.walls:
            return cell, self.off_grid_reward, False
        return (r, c), self.step_reward, (r, c) in self.terminals

    def _build_model(
        self,
    ) -> dict[int, dict[int, list[tuple[float, int, float, bool]]]]:
        P: dict[int, dict[int, list[tuple[float, int, float, bool]]]] = {}
        for s in range(self.n_states):
            cell = self.to_cell(s)
            P[s] = {}
            for a in range(4):
                if cell in self.terminals or cell in self.walls:
                    # walls are never entered: kept in the numbering as absorbing
                    # states of value 0, like terminal cells
                    P[s][a] = [(1.0, s, 0.0, True)]
                else:
                    nxt, r, term = self._move(cell, a)
                    P[s][a] = [(1.0, self.to_state(nxt), r, term)]
        return P

    def to_mdp(self, gamma: float) -> TabularMDP:
        """The exact model as a :class:`~rlbook.mdp.TabularMDP` with discount ``gamma``.

        Terminal cells are terminal states. Wall cells stay in the state numbering
        (so arrays line up with the grid) as unreachable absorbing states of value 0,
        marked terminal too, so that episodic (gamma = 1) grids with walls solve.
        """
        return TabularMDP.from_gymnasium(self, gamma)

    # ------------------------------------------------------------ Gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[int, dict[str, Any]]:
        super().reset(seed=seed)
        self.s = int(self.np_random.choice(self.start_states))
        self._t = 0
        self._started = True
        return self.s, {}

    def step(self, action: Any) -> tuple[int, float, bool, bool, dict[str, Any]]:
        if not self._started:
            raise RuntimeError("call reset() before step()")
        action = check_index(action, 4, "action")  # a bool is not an action
        ((_, s_next, reward, terminated),) = self.P[self.s][action]
        self.s = int(s_next)
        self._t += 1
        truncated = (
            not terminated
            and self.max_episode_steps is not None
            and self._t >= self.max_episode_steps
        )
        return self.s, float(reward), bool(terminated), bool(truncated), {}

    def render(self) -> str | None:
        if self.render_mode != "ansi":
            return None
        lines = []
        for r in range(self.rows):
            row = []
            for c in range(self.cols):
                cell = (r, c)
                if self.to_state(cell) == self.s:
                    row.append("@")
                elif cell in self.walls:
                    row.append("#")
                elif cell in self.terminals:
                    row.append("T")
                elif cell in self.teleports:
                    row.append("*")
                else:
                    row.append(".")
            lines.append(" ".join(row))
        return "\n".join(lines) + "\n"


def example_3_5(**kwargs: Any) -> GridWorldEnv:
    """Sutton & Barto Example 3.5: the 5x5 grid with teleports A and B.

    From A = (0, 1) every action earns +10 and moves to A' = (4, 1); from B = (0, 3)
    every action earns +5 and moves to B' = (2, 3). Moves off the grid earn -1 and
    leave the agent in place; all other moves earn 0. A continuing task (discount
    0.9 in the book); episodes end only by truncation.
    """
    params: dict[str, Any] = {
        "teleports": {(0, 1): ((4, 1), 10.0), (0, 3): ((2, 3), 5.0)},
        "step_reward": 0.0,
        "off_grid_reward": -1.0,
    }
    params.update(kwargs)
    return GridWorldEnv(5, 5, **params)


def example_4_1(**kwargs: Any) -> GridWorldEnv:
    """Sutton & Barto Example 4.1: the 4x4 grid whose two opposite corners are terminal.

    Every move earns -1 (moves off the grid leave the agent in place); the task is
    episodic and undiscounted (gamma = 1).
    """
    params: dict[str, Any] = {
        "terminals": [(0, 0), (3, 3)],
        "step_reward": -1.0,
    }
    params.update(kwargs)
    return GridWorldEnv(4, 4, **params)
