"""The conventions every exercise checker shares (chapters 1-8).

A checker is a function ``check_x(student_fn)`` decorated with :func:`checker`. It
calls the student's function through :func:`call` (on copies of its inputs, with a
time limit), compares results with :func:`compare` or :func:`as_array`, and signals a
wrong answer with :func:`fail`. The decorator turns that into exactly one of:

* a success line, ``✓ Exercise 1.1 (discounted_return): all 10 checks passed``;
* for an unattempted exercise (the function still raises ``NotImplementedError``),
  one line, ``Exercise 1.1 is not attempted yet: replace `raise NotImplementedError`
  with your answer`` and no traceback;
* a :class:`CheckFailed` (an ``AssertionError``) whose message says what was wrong and
  gives a hint about that mistake. It is raised from the decorator, so the traceback
  a student sees never shows the checker's own lines (which hold the answer).

An error inside the student's code (a ``NameError``, an ``IndexError`` ...) is
reported as such, with its message, so the student can find the line.
"""

from __future__ import annotations

import copy
import functools
import signal
import threading
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = [
    "CheckFailed",
    "as_array",
    "call",
    "checker",
    "compare",
    "fail",
]

#: seconds a student's function may run in one call before the check gives up
TIME_LIMIT = 10.0


class CheckFailed(AssertionError):
    """A wrong answer; the message says what and how to fix it."""


class _NotAttempted(Exception):
    pass


class _StudentError(Exception):
    pass


def fail(message: str) -> None:
    """Reject the answer with ``message`` (what went wrong and a hint)."""
    raise CheckFailed(message)


def checker(exercise: str, name: str) -> Callable[[Callable[..., Any]], Callable]:
    """Decorate a checker: ``exercise`` is its label ("Exercise 1.1"), ``name`` the
    student function's name. The checker returns the number of checks it ran.

    The label can be changed per call with ``check_x(fn, exercise="Exercise 4.2")``
    when a chapter numbers its exercises differently.
    """

    def wrap(check: Callable[..., int]) -> Callable[..., None]:
        @functools.wraps(check)
        def run(*args: Any, exercise: str = exercise, **kwargs: Any) -> None:
            label = f"{exercise} ({name})"
            try:
                n = check(*args, **kwargs)
            except _NotAttempted:
                print(
                    f"{exercise} is not attempted yet: replace "
                    "`raise NotImplementedError` with your answer"
                )
                return
            except _StudentError as err:
                message = f"{label}: {err}"
            except CheckFailed as err:
                message = f"{label}: {err}"
            else:
                print(f"\u2713 {label}: all {n} checks passed")
                return
            raise CheckFailed(message) from None

        return run

    return wrap


class _Timeout(Exception):
    pass


def _alarm(signum: int, frame: Any) -> None:
    raise _Timeout


def call(
    fn: Callable[..., Any],
    *args: Any,
    names: Sequence[str] = (),
    mutates: bool = False,
    time_limit: float = TIME_LIMIT,
) -> tuple[Any, tuple[Any, ...]]:
    """Call the student's ``fn`` on deep copies of ``args``, with a time limit.

    Parameters
    ----------
    fn : callable
    *args
        The inputs; the student receives copies, so nothing of the checker's changes.
    names : sequence of str
        The inputs' names, for messages ("your function changed its input rewards").
    mutates : bool
        True when the exercise may (or must) update an input in place; otherwise a
        changed input is a wrong answer.
    time_limit : float
        Seconds (a SIGALRM timer; where the platform has none, no limit).

    Returns
    -------
    (result, copies)
        What ``fn`` returned, and the copies it was given (after the call), so a
        checker can accept an in-place answer.
    """
    if not callable(fn):
        raise CheckFailed(
            f"pass your function itself (check_x(my_function)), got {fn!r}"
        )
    copies = tuple(copy.deepcopy(a) for a in args)
    use_alarm = hasattr(signal, "setitimer") and (
        threading.current_thread() is threading.main_thread()
    )
    if use_alarm:
        previous = signal.signal(signal.SIGALRM, _alarm)
        signal.setitimer(signal.ITIMER_REAL, time_limit)
    try:
        result = fn(*copies)
    except NotImplementedError:
        raise _NotAttempted from None
    except _Timeout:
        raise _StudentError(
            f"your function ran for more than {time_limit:g} s and was stopped: "
            "look for a loop whose stopping condition is never met"
        ) from None
    except CheckFailed:
        raise
    except Exception as err:
        raise _StudentError(
            f"your function raised {type(err).__name__}: {err}"
        ) from None
    finally:
        if use_alarm:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, previous)
    if not mutates:
        for i, (orig, after) in enumerate(zip(args, copies, strict=True)):
            if not _same(orig, after):
                what = names[i] if i < len(names) else f"argument {i + 1}"
                fail(
                    f"your function changed its input {what}; leave the inputs as "
                    "they are and return a new result (work on a copy)"
                )
    return result, copies


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (
            isinstance(b, np.ndarray)
            and isinstance(a, np.ndarray)
            and a.shape == b.shape
            and bool(np.array_equal(a, b, equal_nan=a.dtype.kind == "f"))
        )
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    try:
        return bool(a == b)
    except Exception:
        return a is b


def as_array(got: Any, what: str, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """The student's result as a float array of ``shape``, or a :func:`fail` that
    names what came back instead (None: a missing ``return``; a string; a shape).
    """
    if got is None:
        fail(f"{what}: your function returned None; did you forget `return`?")
    if isinstance(got, (str, bytes)):
        fail(f"{what}: expected numbers, got the string {got!r}")
    try:
        arr = np.asarray(got, dtype=float)
    except (TypeError, ValueError):
        fail(f"{what}: expected numbers, got {type(got).__name__} {got!r:.60}")
    if shape is not None and arr.shape != tuple(shape):
        hint = ""
        if arr.ndim == 2 and arr.shape == tuple(shape)[::-1]:
            hint = " (transposed?)"
        fail(f"{what}: expected shape {tuple(shape)}, got {arr.shape}{hint}")
    return arr


def compare(
    got: Any,
    want: Any,
    what: str,
    hint: str = "",
    *,
    atol: float = 1e-6,
    rtol: float = 0.0,
) -> np.ndarray:
    """Fail unless ``got`` equals ``want`` within ``atol + rtol * |want|``.

    The message shows the largest difference, where it is, and the tolerance, not
    two rounded arrays that look the same.

    >>> compare([1.0, 2.0], [1.0, 2.0], "V")
    array([1., 2.])
    >>> compare([1.0, 2.5], [1.0, 2.0], "V", "check the discount")
    Traceback (most recent call last):
    ...
    rlbook.checks._common.CheckFailed: V: largest difference 0.5 at [1] \
(got 2.5, expected 2), tolerance 1e-06. check the discount
    """
    want_arr = np.asarray(want, dtype=float)
    arr = as_array(got, what, want_arr.shape)
    diff = np.abs(arr - want_arr)
    bad = ~(diff <= atol + rtol * np.abs(want_arr))  # NaN counts as bad
    if bad.any():
        err = np.where(np.isnan(diff), np.inf, diff)
        idx = np.unravel_index(int(np.argmax(err)), arr.shape) if arr.ndim else ()
        where = f" at [{', '.join(str(int(i)) for i in idx)}]" if idx else ""
        tol = f"{atol:g}" + (f" + {rtol:g}*|expected|" if rtol else "")
        fail(
            f"{what}: largest difference {float(diff[idx]):.3g}{where} "
            f"(got {float(arr[idx]):.6g}, expected {float(want_arr[idx]):.6g}), "
            f"tolerance {tol}. {hint}".rstrip()
        )
    return arr
