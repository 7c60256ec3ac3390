"""Learning curves and convergence plots (chapters 3, 4 and 8)."""

from __future__ import annotations

from typing import Any

import numpy as np

from rlbook.stats import moving_average

__all__ = ["moving_average", "plot_learning_curve", "plot_convergence"]


def plot_learning_curve(
    ax: Any,
    y: Any,
    window: int | None = None,
    *,
    x: Any = None,
    label: str | None = None,
    color: Any = None,
    raw_alpha: float = 0.25,
) -> Any:
    """Plot ``y`` per episode (faint) and its ``window``-point moving average (bold).

    The moving average is drawn at the last episode of each window. Returns the line
    of the smoothed curve (or of the raw curve when ``window`` is None).
    """
    y = np.asarray(y, dtype=float)
    x = np.arange(1, y.size + 1) if x is None else np.asarray(x)
    if x.shape != y.shape:
        raise ValueError(f"x has shape {x.shape} but y has shape {y.shape}")
    if window is None:
        (line,) = ax.plot(x, y, color=color, label=label)
        return line
    (raw,) = ax.plot(x, y, color=color, alpha=raw_alpha, linewidth=0.8)
    (line,) = ax.plot(
        x[window - 1 :], moving_average(y, window), color=raw.get_color(), label=label
    )
    return line


def plot_convergence(
    ax: Any, deltas: Any, *, label: str | None = None, rate: float | None = None
) -> None:
    """Plot per-sweep changes ``max_s |V_k - V_{k-1}|`` on a log scale.

    With ``rate`` (for example gamma), also draws the reference line
    ``deltas[0] * rate**k`` that a contraction with that modulus cannot exceed.
    """
    d = np.asarray(deltas, dtype=float)
    k = np.arange(1, d.size + 1)
    ax.semilogy(k, d, marker=".", label=label)
    if rate is not None:
        ax.semilogy(
            k,
            d[0] * rate ** (k - 1),
            "k--",
            linewidth=1,
            label=f"{d[0]:.3g} x {rate:g}^(k-1)",
        )
    ax.set_xlabel("sweep k")
    ax.set_ylabel(r"$\max_s |V_k(s) - V_{k-1}(s)|$")
