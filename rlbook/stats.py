"""Summary statistics of learning runs, shared by the learners and the plots.

:func:`moving_average` smooths learning curves (chapters 4 and 8); it lives below
both :mod:`rlbook.model_based` and :mod:`rlbook.plots` so neither copies it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from rlbook._validate import check_array

__all__ = ["moving_average"]


def moving_average(x: Any, window: int) -> np.ndarray:
    """Trailing mean over ``window`` points: entry ``i`` averages ``x[i-window+1..i]``.

    The result has ``len(x) - window + 1`` entries (the "valid" part of the
    convolution), so it is defined only once a full window is available.

    Each mean is summed from its own ``window`` points (a sliding window, pairwise
    summation), not as a difference of running totals: a running total
    ``cumsum(x)[i] - cumsum(x)[i - window]`` loses every digit of small values
    after a large one (``[1e16, 1, 1, 1]`` would give means of 0). NaN and
    infinity are rejected, since one of them would spoil ``window`` means.

    Raises
    ------
    ValueError
        ``x`` not a 1-D array of finite numbers, or ``window`` not an integer in
        ``[1, len(x)]``.

    Examples
    --------
    >>> moving_average([1, 2, 3, 4, 5], 2)
    array([1.5, 2.5, 3.5, 4.5])
    >>> moving_average([1e16, 1, 1, 1], 2)[1:]
    array([1., 1.])
    """
    x = check_array(x, "x", ndim=1)
    if (
        isinstance(window, (bool, np.bool_))
        or not isinstance(window, (int, np.integer))
        or window < 1
    ):
        raise ValueError(f"window must be a positive integer, got {window!r}")
    if window > x.size:
        raise ValueError(f"window = {window} is longer than x ({x.size} points)")
    return sliding_window_view(x, window).mean(axis=1)
