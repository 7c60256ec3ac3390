"""Drawing helpers for chapter 4: Q-tables on grids and paths through them.

Built on :mod:`rlbook.plots.grid`: states are numbered row-major, ``s = row * ncols +
col``, and every function takes the grid ``shape`` and the displacement of each action
(``CLIFFWALKING_ACTIONS``, ``FROZENLAKE_ACTIONS``), so none assumes a particular grid.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from rlbook.dp import optimal_actions
from rlbook.plots.grid import CLIFFWALKING_ACTIONS, plot_policy, plot_values

__all__ = [
    "CLIFF_SHAPE",
    "cliff_mask",
    "mean_and_se",
    "plot_grid_paths",
    "plot_mean_band",
    "plot_q_table",
]

#: rows, columns of Gymnasium's CliffWalking (start 36, goal 47, cliff 37..46)
CLIFF_SHAPE = (4, 12)


def cliff_mask() -> np.ndarray:
    """``(48,)`` boolean mask of CliffWalking's cliff cells (states 37 to 46)."""
    mask = np.zeros(CLIFF_SHAPE[0] * CLIFF_SHAPE[1], dtype=bool)
    mask[37:47] = True
    return mask


def plot_q_table(
    ax: Any,
    Q: Any,
    shape: Sequence[int],
    *,
    action_deltas: Sequence[tuple[int, int]] = CLIFFWALKING_ACTIONS,
    mask: Any = None,
    fmt: str = "{:.1f}",
    cmap: str = "viridis",
    title: str | None = None,
    atol: float = 1e-9,
    colorbar: bool = False,
    arrow_scale: float = 0.35,
    fontsize: float | None = None,
) -> tuple[Any, list[Any]]:
    """Heat map of :math:`\\max_a Q(s, a)` with arrows for the greedy actions.

    Every action within ``atol`` of the best gets an arrow, so ties (for instance
    states never visited, still all 0) show as several arrows.

    Parameters
    ----------
    ax : matplotlib Axes
    Q : array_like, shape (rows * cols, A)
    shape : (rows, cols)
    action_deltas : sequence of (drow, dcol), one per action
    mask : array_like of bool, shape (rows * cols,), optional
        Cells drawn grey, without number or arrow (cliff, holes, goal).
    fmt, cmap, title, colorbar, fontsize
        Passed to :func:`rlbook.plots.grid.plot_values`.
    atol : float
        Tolerance for "tied with the best".
    arrow_scale : float
        Arrow length as a fraction of a cell.
    fontsize : float, optional
        Size of the numbers (by default chosen from the grid size).

    Returns
    -------
    (AxesImage, list of arrow artists)
    """
    Q = np.asarray(Q, dtype=float)
    if Q.ndim != 2 or Q.shape[1] != len(action_deltas) or Q.shape[0] != np.prod(shape):
        raise ValueError(
            f"Q must have shape ({int(np.prod(shape))}, {len(action_deltas)}) for a "
            f"{tuple(shape)} grid and {len(action_deltas)} actions, got {Q.shape}"
        )
    V = Q.max(axis=1)
    im = plot_values(
        ax,
        V,
        shape,
        fmt=fmt,
        cmap=cmap,
        mask=mask,
        title=title,
        colorbar=colorbar,
        fontsize=fontsize or max(6.0, 11.0 - 0.4 * max(int(n) for n in shape)),
        corner_numbers=True,  # arrows start at the centre: no overlap
    )
    arrows = plot_policy(
        ax,
        optimal_actions(Q, atol=atol),
        shape,
        action_deltas=action_deltas,
        mask=mask,
        scale=arrow_scale,
    )
    return im, arrows


def plot_grid_paths(
    ax: Any,
    paths: Mapping[str, Sequence[int]],
    shape: Sequence[int] = CLIFF_SHAPE,
    *,
    mask: Any = None,
    colors: Sequence[Any] | None = None,
    marks: Mapping[int, str] | None = None,
    title: str | None = None,
) -> list[Any]:
    """Draw state sequences as lines through the cell centres of a grid.

    Parameters
    ----------
    ax : matplotlib Axes
    paths : mapping label -> sequence of states
        For example ``{"Q-learning": run_episode(...).states}``.
    shape : (rows, cols)
        The grid, CliffWalking's 4 x 12 by default.
    mask : array_like of bool, shape (rows * cols,), optional
        Cells to shade (the cliff); :func:`cliff_mask` for CliffWalking.
    colors : sequence, optional
        One colour per path.
    marks : mapping state -> str, optional
        Letters written in cells, e.g. ``{36: "S", 47: "G"}`` for CliffWalking.
    title : str, optional

    Returns
    -------
    list of Line2D, one per path (labelled for a legend).
    """
    rows, cols = int(shape[0]), int(shape[1])
    shade = np.zeros((rows, cols))
    if mask is not None:
        m = np.asarray(mask, dtype=bool)
        if m.shape != (rows * cols,):
            raise ValueError(f"mask must have shape ({rows * cols},), got {m.shape}")
        shade = m.reshape(rows, cols).astype(float)
    ax.imshow(shade, cmap="Greys", vmin=0, vmax=2.5)
    ax.set_xticks(np.arange(cols + 1) - 0.5, minor=True)
    ax.set_yticks(np.arange(rows + 1) - 0.5, minor=True)
    ax.grid(which="minor", color="0.6", linewidth=0.8)
    ax.tick_params(which="both", length=0, labelbottom=False, labelleft=False)
    lines = []
    n = max(len(paths), 1)
    for i, (label, states) in enumerate(paths.items()):
        s = np.asarray(states, dtype=int)
        if s.ndim != 1 or s.size == 0 or s.min() < 0 or s.max() >= rows * cols:
            raise ValueError(f"path {label!r} must be states in [0, {rows * cols - 1}]")
        r, c = np.divmod(s, cols)
        offset = (i - (n - 1) / 2) * 0.12  # keep overlapping paths apart
        color = None if colors is None else colors[i]
        (line,) = ax.plot(
            c + offset,
            r + offset,
            marker="o",
            markersize=3,
            linewidth=2,
            color=color,
            label=f"{label} ({s.size - 1} step{'' if s.size == 2 else 's'})",
        )
        lines.append(line)
    for state, text in (marks or {}).items():
        r, c = divmod(int(state), cols)
        ax.text(c, r, text, ha="center", va="center", fontsize=12, weight="bold")
    if title:
        ax.set_title(title)
    return lines


def mean_and_se(runs: Any) -> tuple[np.ndarray, np.ndarray]:
    """Mean over runs (axis 0) and its standard error, ``std(ddof=1) / sqrt(n)``.

    >>> m, se = mean_and_se([[0.0, 1.0], [2.0, 3.0]])
    >>> m.tolist(), se.tolist()
    ([1.0, 2.0], [1.0, 1.0])
    """
    y = np.asarray(runs, dtype=float)
    if y.ndim < 1 or y.shape[0] < 2:
        raise ValueError(
            f"runs must hold at least 2 runs along axis 0, got shape {y.shape}"
        )
    return y.mean(axis=0), y.std(axis=0, ddof=1) / np.sqrt(y.shape[0])


def plot_mean_band(
    ax: Any,
    x: Any,
    runs: Any,
    *,
    label: str | None = None,
    color: Any = None,
    band_alpha: float = 0.25,
) -> Any:
    """The mean over runs as a line with a ± 1 standard error band around it.

    Parameters
    ----------
    ax : matplotlib Axes
    x : array_like, shape (T,)
    runs : array_like, shape (n_runs, T), n_runs >= 2
    label, color : passed to ``ax.plot``
    band_alpha : float
        Opacity of the band.

    Returns
    -------
    the mean's Line2D
    """
    mean, se = mean_and_se(runs)
    x = np.asarray(x)
    if x.shape != mean.shape:
        raise ValueError(f"x has shape {x.shape} but each run has shape {mean.shape}")
    (line,) = ax.plot(x, mean, label=label, color=color)
    ax.fill_between(
        x, mean - se, mean + se, color=line.get_color(), alpha=band_alpha, linewidth=0
    )
    return line
