"""Value heat maps and policy arrows on rectangular grids (chapters 3 and 4).

Values and policies are flat arrays over states numbered row-major, ``s = row * ncols
+ col`` (the numbering of Gymnasium's toy-text grids and of
:mod:`rlbook.envs.gridworld`). Each function takes the grid ``shape`` and, for arrows,
the displacement of every action, so nothing assumes a particular grid or action order.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import matplotlib
import matplotlib.patches
import numpy as np

from rlbook.envs.gridworld import ACTION_DELTAS

__all__ = [
    "CLIFFWALKING_ACTIONS",
    "FROZENLAKE_ACTIONS",
    "GRIDWORLD_ACTIONS",
    "plot_policy",
    "plot_values",
]

#: (drow, dcol) of actions 0..3 = UP, RIGHT, DOWN, LEFT (gridworlds, CliffWalking)
GRIDWORLD_ACTIONS = ACTION_DELTAS
CLIFFWALKING_ACTIONS = ACTION_DELTAS
#: (drow, dcol) of FrozenLake's actions 0..3 = LEFT, DOWN, RIGHT, UP
FROZENLAKE_ACTIONS: tuple[tuple[int, int], ...] = ((0, -1), (1, 0), (0, 1), (-1, 0))


def _grid(values: Any, shape: Sequence[int], name: str) -> np.ndarray:
    shape = tuple(int(n) for n in shape)
    if len(shape) != 2 or min(shape) < 1:
        raise ValueError(f"shape must be (rows, cols) of positive ints, got {shape}")
    arr = np.asarray(values)
    if arr.ndim == 0:
        raise ValueError(
            f"{name} must be an array with one entry per cell "
            f"({shape[0] * shape[1]} for shape {shape}), got a scalar {values!r}"
        )
    if arr.shape[0] != shape[0] * shape[1]:
        raise ValueError(
            f"{name} has {arr.shape[0]} entries but shape {shape} has "
            f"{shape[0] * shape[1]} cells"
        )
    return arr


def plot_values(
    ax: Any,
    V: Any,
    shape: Sequence[int],
    *,
    fmt: str = "{:.1f}",
    cmap: str = "viridis",
    mask: Any = None,
    title: str | None = None,
    fontsize: float | None = None,
    colorbar: bool = False,
    corner_numbers: bool = False,
    vmin: float | None = None,
    vmax: float | None = None,
    terminal: Any = None,
) -> Any:
    """Heat map of state values with each value written in its cell.

    Parameters
    ----------
    ax : matplotlib Axes
    V : array_like, shape (rows * cols,)
        One value per state, row-major.
    shape : (rows, cols)
    fmt : str
        Format of the numbers, e.g. ``"{:.1f}"``; ``""`` writes none.
    mask : array_like of bool, shape (rows * cols,), optional
        Cells drawn grey with no number (walls, cliff, unused states).
    colorbar : bool
        Add a colour bar beside the axes.
    corner_numbers : bool
        Write the numbers in the top-left corner of each cell instead of its
        centre, leaving room for :func:`plot_policy`'s arrows.
    vmin, vmax : float, optional
        Ends of the colour scale (default: this panel's own minimum and maximum).
        Give every panel of a comparison the same ``vmin, vmax`` -- and one colour
        bar -- so that equal colours mean equal values across the panels.
    terminal : array_like of bool, shape (rows * cols,), optional
        Terminal cells, drawn hatched (their value is 0 by definition).

    Returns
    -------
    The ``AxesImage``.
    """
    V = _grid(V, shape, "V").astype(float)
    rows, cols = int(shape[0]), int(shape[1])
    grid = V.reshape(rows, cols)
    hidden = _hidden(mask, shape).reshape(rows, cols)
    shown = np.ma.masked_array(grid, hidden)
    cm = matplotlib.colormaps[cmap].with_extremes(bad="0.75")
    im = ax.imshow(shown, cmap=cm, vmin=vmin, vmax=vmax)
    if terminal is not None:
        _hatch(ax, _grid(terminal, shape, "terminal").astype(bool), cols)
    if fmt:
        size = fontsize or max(6.0, 12.0 - 0.6 * max(rows, cols))
        _write_values(ax, im, grid, hidden, fmt, size, corner_numbers)
    _cell_axes(ax, rows, cols)
    if title:
        ax.set_title(title)
    if colorbar:
        ax.figure.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
    return im


def _hidden(mask: Any, shape: Sequence[int]) -> np.ndarray:
    """The flat boolean ``mask`` (all False when it is None)."""
    if mask is None:
        return np.zeros(int(shape[0]) * int(shape[1]), bool)
    return _grid(mask, shape, "mask").astype(bool)


def _write_values(
    ax: Any,
    im: Any,
    grid: np.ndarray,
    hidden: np.ndarray,
    fmt: str,
    size: float,
    corner: bool,
) -> None:
    """Write each shown cell's value, white on dark colours and black on light
    ones (by the colour's luma), in its centre or its top-left ``corner``."""
    dx, dy, ha, va = (
        (-0.45, -0.42, "left", "top") if corner else (0.0, 0.0, "center", "center")
    )
    for (r, c), v in np.ndenumerate(grid):
        if hidden[r, c]:
            continue
        red, green, blue, _ = im.cmap(im.norm(v))
        dark = 0.299 * red + 0.587 * green + 0.114 * blue < 0.5
        ax.text(
            c + dx,
            r + dy,
            fmt.format(v),
            ha=ha,
            va=va,
            fontsize=size,
            color="white" if dark else "black",
        )


def _cell_axes(ax: Any, rows: int, cols: int) -> None:
    """Ticks at the cells' centres, white lines between the cells."""
    ax.set_xticks(np.arange(cols))
    ax.set_yticks(np.arange(rows))
    ax.set_xticks(np.arange(cols + 1) - 0.5, minor=True)
    ax.set_yticks(np.arange(rows + 1) - 0.5, minor=True)
    ax.grid(which="minor", color="w", linewidth=1)
    ax.tick_params(which="minor", length=0)
    ax.set_xlabel("column")
    ax.set_ylabel("row")


def _hatch(ax: Any, cells: np.ndarray, cols: int) -> None:
    """Hatch the cells where ``cells`` (flat, row-major) is true."""
    for s in np.flatnonzero(cells):
        r, c = divmod(int(s), cols)
        ax.add_patch(
            matplotlib.patches.Rectangle(
                (c - 0.5, r - 0.5),
                1,
                1,
                fill=False,
                hatch="//",
                edgecolor="0.35",
                linewidth=0,
                label="terminal" if s == np.flatnonzero(cells)[0] else None,
            )
        )


def plot_policy(
    ax: Any,
    actions: Any,
    shape: Sequence[int],
    *,
    action_deltas: Sequence[tuple[int, int]] = GRIDWORLD_ACTIONS,
    mask: Any = None,
    color: str = "k",
    scale: float = 0.35,
) -> list[Any]:
    """Draw a policy as arrows, one per chosen action, from the centre of each cell.

    Parameters
    ----------
    ax : matplotlib Axes (typically the one :func:`plot_values` drew on)
    actions : array_like
        ``(S,)`` action indices, or an ``(S, A)`` boolean mask (for instance
        :func:`rlbook.dp.optimal_actions`) to draw every tied action.
    shape : (rows, cols)
    action_deltas : sequence of (drow, dcol)
        Where each action moves, indexed by action: :data:`GRIDWORLD_ACTIONS`
        (UP, RIGHT, DOWN, LEFT), :data:`FROZENLAKE_ACTIONS` (LEFT, DOWN, RIGHT, UP).
    mask : array_like of bool, optional
        Cells with no arrow (terminal states, walls).

    Returns
    -------
    list of the arrow artists.
    """
    arr = _grid(actions, shape, "actions")
    rows, cols = int(shape[0]), int(shape[1])
    n_act = len(action_deltas)
    if arr.ndim == 1:
        a = arr.astype(int)
        if np.any((a < 0) | (a >= n_act)):
            raise ValueError(f"actions must be in [0, {n_act - 1}] for action_deltas")
        chosen = np.zeros((arr.shape[0], n_act), bool)
        chosen[np.arange(arr.shape[0]), a] = True
    elif arr.ndim == 2 and arr.shape[1] == n_act:
        chosen = arr.astype(bool)
    else:
        raise ValueError(
            f"actions must be (S,) ints or an (S, {n_act}) mask, got shape {arr.shape}"
        )
    hidden = _hidden(mask, shape)
    artists = []
    for s in range(rows * cols):
        if hidden[s]:
            continue
        r, c = divmod(s, cols)
        for a in np.flatnonzero(chosen[s]):
            dr, dc = action_deltas[a]
            artists.append(
                ax.annotate(
                    "",
                    xy=(c + scale * dc, r + scale * dr),
                    xytext=(c, r),
                    arrowprops={"arrowstyle": "->", "color": color, "lw": 1.5},
                )
            )
    return artists
