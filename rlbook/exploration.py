"""Exploration shared by every learner: ε-greedy and the ε/α schedules (chapters 4-6).

There is one ε-greedy here, :func:`select_epsilon_greedy`, written in terms of a
source of U[0, 1) draws. :func:`epsilon_greedy` feeds it ``rng.random``; the tabular
and DQN agents feed it a :class:`UniformStream`, which draws the same numbers from the
same generator in blocks (faster). So for one seed both choose the same actions.

The rule: with probability ε an action uniform over all ``A`` actions, otherwise one
uniform over the actions of largest value (ties broken at random, so a table of
zeros does not always pick action 0 as ``np.argmax`` does).

Schedules map a counter ``k`` (an episode for the tabular learners, an environment
step for DQN) to a rate and are plain callables, ``schedule(k) -> float``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rlbook._validate import check_array, check_int, check_rng, check_unit

__all__ = [
    "ConstantSchedule",
    "ExponentialSchedule",
    "LinearSchedule",
    "UniformStream",
    "epsilon_greedy",
    "epsilon_greedy_probs",
    "select_epsilon_greedy",
]

_BLOCK = 4096  # uniforms drawn from the generator at a time by UniformStream


class UniformStream:
    """U[0, 1) draws from ``rng`` handed out one at a time, drawn in blocks.

    ``stream()`` returns the same numbers, in the same order, as successive calls
    of ``rng.random()`` would; it is only faster.

    >>> a, b = np.random.default_rng(3), np.random.default_rng(3)
    >>> s = UniformStream(a)
    >>> [s() for _ in range(3)] == [b.random() for _ in range(3)]
    True
    """

    __slots__ = ("_buf", "_pos", "rng")

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = check_rng(rng)
        self._buf: list[float] = []
        self._pos = 0

    def __call__(self) -> float:
        if self._pos == len(self._buf):
            self._buf = self.rng.random(_BLOCK).tolist()
            self._pos = 0
        u = self._buf[self._pos]
        self._pos += 1
        return u


def select_epsilon_greedy(
    row: Sequence[float], epsilon: float, uniform: Callable[[], float]
) -> int:
    """The ε-greedy choice from one row of action values, without argument checks.

    Draws one uniform ``u``: explore when ``u < epsilon`` and then draw a second
    uniform for the action; exploit otherwise, drawing a second uniform only when
    several actions tie for the maximum.

    Parameters
    ----------
    row : list of float, length A
        ``Q(s, .)`` as a Python list (``q_table[s].tolist()``).
    epsilon : float in [0, 1]
    uniform : callable
        Returns the next U[0, 1) draw (``rng.random`` or a :class:`UniformStream`).
    """
    n = len(row)
    if uniform() < epsilon:
        return min(int(uniform() * n), n - 1)  # guard u * n rounding up to n
    best = max(row)
    if row.count(best) == 1:
        return row.index(best)
    ties = [a for a in range(n) if row[a] == best]
    return ties[min(int(uniform() * len(ties)), len(ties) - 1)]


def _check_q_row(q_row: Any) -> np.ndarray:
    q = check_array(q_row, "q_row", ndim=1)
    if q.size == 0:
        raise ValueError("q_row must be a non-empty 1-D array, got shape (0,)")
    return q


def epsilon_greedy(q_row: Any, epsilon: float, rng: np.random.Generator) -> int:
    """Pick an action ε-greedily from one row of a Q-table, ties broken at random.

    With probability ``epsilon`` the action is uniform over all ``A`` actions;
    otherwise it is uniform over the actions with the largest value. So a unique best
    action has probability :math:`1 - \\varepsilon + \\varepsilon / A` and every
    other action :math:`\\varepsilon / A` (:func:`epsilon_greedy_probs`).

    Parameters
    ----------
    q_row : array_like, shape (A,)
        ``Q(s, .)`` for the current state.
    epsilon : float
        Exploration probability in ``[0, 1]``.
    rng : numpy.random.Generator

    Returns
    -------
    int
        The action.

    Raises
    ------
    ValueError
        ``epsilon`` outside ``[0, 1]``; ``q_row`` not a non-empty 1-D array of
        finite numbers (a NaN would never equal the maximum); ``rng`` not a
        Generator.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> epsilon_greedy([0.0, 2.0, 1.0], 0.0, rng)
    1
    >>> sorted({epsilon_greedy([1.0, 1.0, 0.0], 0.0, rng) for _ in range(50)})
    [0, 1]
    """
    q = _check_q_row(q_row)
    eps = check_unit(epsilon, "epsilon")
    check_rng(rng)
    return select_epsilon_greedy(q.tolist(), eps, rng.random)


def epsilon_greedy_probs(q_row: Any, epsilon: float) -> np.ndarray:
    """The probabilities :func:`epsilon_greedy` gives each action.

    .. math:: \\pi(a \\mid s) = \\frac{\\varepsilon}{A} + (1 - \\varepsilon)
              \\frac{[a \\in \\arg\\max Q(s, \\cdot)]}{|\\arg\\max Q(s, \\cdot)|}

    Parameters
    ----------
    q_row : array_like, shape (A,)
    epsilon : float in [0, 1]

    Returns
    -------
    ndarray, shape (A,), summing to 1.

    Raises
    ------
    ValueError
        ``epsilon`` outside ``[0, 1]``, or ``q_row`` not a non-empty 1-D array of
        finite numbers.

    Examples
    --------
    >>> epsilon_greedy_probs([0.0, 1.0, 1.0, 0.0], 0.2)
    array([0.05, 0.45, 0.45, 0.05])
    """
    q = _check_q_row(q_row)
    eps = check_unit(epsilon, "epsilon")
    best = q == q.max()
    return eps / q.size + (1.0 - eps) * best / best.sum()


# --------------------------------------------------------------- schedules
@dataclass(frozen=True)
class ConstantSchedule:
    """A rate that stays ``value`` for every ``k``.

    >>> ConstantSchedule(0.1)(500)
    0.1
    """

    value: float

    def __post_init__(self) -> None:
        check_unit(self.value, "value")

    def __call__(self, k: int) -> float:
        return float(self.value)


@dataclass(frozen=True)
class LinearSchedule:
    """Straight line from ``start`` (k = 0) to ``end`` (k = ``steps``), then ``end``:
    :math:`\\varepsilon_k = start + (end - start) \\min(k / steps, 1)`.

    >>> sched = LinearSchedule(1.0, 0.1, steps=10)
    >>> [round(sched(k), 2) for k in (0, 5, 10, 20)]
    [1.0, 0.55, 0.1, 0.1]
    """

    start: float
    end: float
    steps: int

    def __post_init__(self) -> None:
        check_unit(self.start, "start")
        check_unit(self.end, "end")
        check_int(self.steps, "steps", low=1)

    def __call__(self, k: int) -> float:
        if type(k) is not int:  # NaN, a float or a bool would give a wrong epsilon
            k = check_int(k, "k")
        frac = min(max(k, 0) / self.steps, 1.0)
        return float(self.start + (self.end - self.start) * frac)


@dataclass(frozen=True)
class ExponentialSchedule:
    """Geometric decay towards a floor: :math:`\\varepsilon_k = \\max(end,\\;
    start \\cdot decay^k)`.

    >>> sched = ExponentialSchedule(1.0, 0.05, decay=0.5)
    >>> [sched(k) for k in (0, 1, 2, 10)]
    [1.0, 0.5, 0.25, 0.05]
    """

    start: float
    end: float
    decay: float

    def __post_init__(self) -> None:
        check_unit(self.start, "start")
        check_unit(self.end, "end")
        check_unit(self.decay, "decay", open_low=True)

    def __call__(self, k: int) -> float:
        if type(k) is not int:
            k = check_int(k, "k")
        return float(max(self.end, self.start * self.decay ** max(k, 0)))
