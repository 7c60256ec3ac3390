"""Comparing the course's learners side by side (chapter 9).

Learners from different chapters log one row per episode with the same columns
(``seed, episode, step, return, ...``; ``step`` is the cumulative number of
environment steps at the episode's end), but their runs have different lengths
and their episodes end at different steps. To draw them on shared axes,
:func:`resample_curves` reads each seed's (smoothed) curve at the same
environment-step counts; :func:`plot_band` draws the median over seeds with the
interquartile range around it. :class:`ResultTable` shows a table of
pre-formatted strings as HTML in a notebook and as aligned plain text elsewhere,
both independent of the pandas version.
"""

from __future__ import annotations

import html
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import pandas as pd

__all__ = [
    "ResultTable",
    "format_cells",
    "plot_band",
    "resample_curves",
    "steps_to_reach",
]


def resample_curves(
    curves: pd.DataFrame,
    grid: Any,
    *,
    x: str = "step",
    y: str = "return",
    window: int = 1,
    by: str = "seed",
) -> np.ndarray:
    """Each run's learning curve read at the environment-step counts ``grid``.

    For run ``i`` (the rows with one value of ``by``, in order of first
    appearance) and grid point ``g``, the entry is the mean of ``y`` over the
    last ``window`` episodes that had ended by step ``g`` (fewer at the start of
    a run): what the learner was achieving after ``g`` steps of experience. It is
    NaN before the run's first episode ended. After the run's last episode the
    final value is held: a run that stopped (solved, or out of budget) keeps its
    final policy.

    Parameters
    ----------
    curves : pandas.DataFrame
        One row per episode with columns ``by``, ``x`` (non-decreasing within a
        run) and ``y``.
    grid : array_like, shape (G,)
        Increasing step counts at which to read the curves.
    x, y, by : str
        Column names: step count, value, run identifier.
    window : int
        Episodes in the trailing mean (1: no smoothing).

    Returns
    -------
    ndarray, shape (runs, G)

    Raises
    ------
    ValueError
        A missing column, a grid that is not one-dimensional and increasing, a
        ``window`` below 1, or steps that decrease within a run.

    Examples
    --------
    >>> runs = pd.DataFrame(
    ...     {"seed": [0, 0, 1], "step": [10, 30, 20], "return": [1.0, 3.0, 5.0]}
    ... )
    >>> resample_curves(runs, [5, 10, 25, 40])
    array([[nan,  1.,  1.,  3.],
           [nan, nan,  5.,  5.]])
    >>> resample_curves(runs, [40], window=2)[0].tolist()
    [2.0]
    """
    missing = [c for c in (by, x, y) if c not in curves.columns]
    if missing:
        raise ValueError(f"curves has no column {missing[0]!r}")
    grid = np.asarray(grid, dtype=float)
    if grid.ndim != 1 or grid.size == 0 or np.any(np.diff(grid) <= 0):
        raise ValueError("grid must be a non-empty, increasing 1-D array")
    if isinstance(window, bool) or not isinstance(window, (int, np.integer)):
        raise ValueError(f"window must be a positive integer, got {window!r}")
    if window < 1:
        raise ValueError(f"window must be a positive integer, got {window!r}")
    out = []
    for run_id, run in curves.groupby(by, sort=False):
        steps = run[x].to_numpy(dtype=float)
        if np.any(np.diff(steps) < 0):
            raise ValueError(f"{x} decreases within run {by} = {run_id}")
        smooth = run[y].rolling(window, min_periods=1).mean().to_numpy(dtype=float)
        last = np.searchsorted(steps, grid, side="right") - 1  # last ended episode
        values = np.full(grid.size, np.nan)
        ok = last >= 0
        values[ok] = smooth[last[ok]]
        out.append(values)
    return np.array(out).reshape(len(out), grid.size)


def steps_to_reach(
    curves: pd.DataFrame,
    level: float,
    *,
    x: str = "step",
    y: str = "return",
    window: int = 1,
    by: str = "seed",
) -> pd.Series:
    """Per run, the step count ``x`` at the end of the first episode where the
    mean of ``y`` over the last ``window`` episodes (a full window: one lucky
    early episode does not count) reaches ``level``; NaN if it never does.
    Indexed by ``by``, in order of first appearance.

    Examples
    --------
    >>> runs = pd.DataFrame(
    ...     {"seed": [0, 0, 0, 1], "step": [10, 30, 60, 20], "return": [1, 5, 9, 2]}
    ... )
    >>> steps_to_reach(runs, 5).tolist()
    [30.0, nan]
    >>> steps_to_reach(runs, 5, window=2).tolist()
    [60.0, nan]
    """
    missing = [c for c in (by, x, y) if c not in curves.columns]
    if missing:
        raise ValueError(f"curves has no column {missing[0]!r}")
    if isinstance(window, bool) or not isinstance(window, (int, np.integer)):
        raise ValueError(f"window must be a positive integer, got {window!r}")
    if window < 1:
        raise ValueError(f"window must be a positive integer, got {window!r}")
    out = {}
    for run_id, run in curves.groupby(by, sort=False):
        smooth = run[y].rolling(window, min_periods=window).mean().to_numpy(float)
        hit = np.flatnonzero(smooth >= level)
        out[run_id] = float(run[x].iloc[hit[0]]) if hit.size else np.nan
    return pd.Series(out, name=f"{x} to reach {level:g}", dtype=float).rename_axis(by)


def plot_band(
    ax: Any,
    grid: Any,
    values: Any,
    *,
    label: str | None = None,
    color: Any = None,
    min_runs: int = 1,
    alpha: float = 0.2,
) -> Any:
    """Draw the median over runs of ``values`` (shape ``(runs, G)``, from
    :func:`resample_curves`) against ``grid``, with the 25-75 % range shaded.

    At each grid point only the runs with a value count; points where fewer than
    ``min_runs`` runs have one are left out. Returns the median's line.
    """
    grid = np.asarray(grid, dtype=float)
    values = np.atleast_2d(np.asarray(values, dtype=float))
    if values.shape[1] != grid.size:
        raise ValueError(
            f"values has {values.shape[1]} columns but grid has {grid.size} points"
        )
    have = np.sum(~np.isnan(values), axis=0)
    keep = have >= max(1, min_runs)
    med = np.full(grid.size, np.nan)
    lo, hi = med.copy(), med.copy()
    if keep.any():
        lo[keep], med[keep], hi[keep] = np.nanpercentile(
            values[:, keep], [25, 50, 75], axis=0
        )
    (line,) = ax.plot(grid, med, color=color, label=label)
    ax.fill_between(grid, lo, hi, color=line.get_color(), alpha=alpha, linewidth=0)
    return line


Formatter = str | Callable[[Any], str]


def format_cells(
    frame: pd.DataFrame,
    formats: Mapping[str, Formatter] | None = None,
    missing: str = "—",
) -> pd.DataFrame:
    """A copy of ``frame`` with every cell turned into a string.

    ``formats`` maps a column to a format spec (``".3f"``, ``",.0f"``, ``".0%"``) or
    a function ``value -> str``; other columns use ``str``. Missing values (None,
    NaN) become ``missing`` whatever the format.

    Examples
    --------
    >>> df = pd.DataFrame({"a": [0.5, None], "b": ["x", "y"]})
    >>> format_cells(df, {"a": ".0%"}).to_dict("list")
    {'a': ['50%', '—'], 'b': ['x', 'y']}
    """
    formats = dict(formats or {})
    unknown = sorted(set(formats) - set(frame.columns))
    if unknown:
        raise ValueError(f"formats names a column frame does not have: {unknown[0]!r}")

    def cell(value: Any, fmt: Formatter) -> str:
        if value is None or (isinstance(value, float) and np.isnan(value)):
            return missing
        if value is pd.NA or value is pd.NaT:
            return missing
        return fmt(value) if callable(fmt) else format(value, fmt)

    out = pd.DataFrame(index=frame.index)
    for col in frame.columns:
        fmt = formats.get(col, str)
        out[col] = [cell(v, fmt) for v in frame[col].tolist()]
    return out


class ResultTable:
    """A table of strings that shows as HTML in a notebook and as plain text in a
    terminal, a test or a plain-text output (both built here, not by pandas, so
    that stored outputs do not change with the pandas version).

    Parameters
    ----------
    frame : pandas.DataFrame
        Cells already formatted (:func:`format_cells`); the index is the first
        column, headed by ``frame.index.name`` (empty when None).
    caption : str, optional
        A line shown above the table.

    Examples
    --------
    >>> t = ResultTable(pd.DataFrame({"steps": ["10", "2,000"]}, index=["A", "B"]))
    >>> print(t)
       steps
    A     10
    B  2,000
    """

    def __init__(self, frame: pd.DataFrame, caption: str | None = None) -> None:
        self.frame = frame.astype(str)
        self.caption = caption

    def _rows(self) -> tuple[list[str], list[list[str]]]:
        head = [str(self.frame.index.name or "")] + [str(c) for c in self.frame.columns]
        body = [
            [str(i), *row]
            for i, row in zip(
                self.frame.index, self.frame.to_numpy().tolist(), strict=True
            )
        ]
        return head, body

    def __str__(self) -> str:
        head, body = self._rows()
        widths = [max(len(r[j]) for r in [head, *body]) for j in range(len(head))]

        def line(r: list[str]) -> str:
            first = r[0].ljust(widths[0])
            rest = [v.rjust(w) for v, w in zip(r[1:], widths[1:], strict=True)]
            return "  ".join([first, *rest]).rstrip()

        lines = [line(head), *(line(r) for r in body)]
        if self.caption:
            lines.insert(0, self.caption)
        return "\n".join(lines)

    __repr__ = __str__

    def _repr_html_(self) -> str:
        head, body = self._rows()
        esc = html.escape
        parts = ['<table class="rlbook-results">']
        if self.caption:
            parts.append(f"<caption>{esc(self.caption)}</caption>")
        header = "".join(f"<th>{esc(h)}</th>" for h in head)
        parts.append(f"<thead><tr>{header}</tr></thead>")
        parts.append("<tbody>")
        for r in body:
            cells = "".join(f"<td>{esc(v)}</td>" for v in r[1:])
            parts.append(f"<tr><th>{esc(r[0])}</th>{cells}</tr>")
        parts.append("</tbody></table>")
        return "\n".join(parts)
