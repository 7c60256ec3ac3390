"""Argument validators shared by every layer of rlbook (private).

One rule everywhere: a ``bool`` is never a number or an integer (``True`` is not a
step size, a seed or a sweep count), NaN and infinity are rejected unless a
function says otherwise, and every message names the argument and what was wrong,
e.g. ``ValueError("max_iter must be an integer >= 1, got True")``. User input gets
exceptions, never ``assert`` (asserts vanish under ``python -O``).

Each validator returns the value converted to a plain Python type (or an array), so
callers write ``n = check_int(n, "n", low=1)`` and use the result.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

__all__ = [
    "check_array",
    "check_bool",
    "check_choice",
    "check_config",
    "check_discrete",
    "check_feature_env",
    "check_index",
    "check_int",
    "check_number",
    "check_rng",
    "check_seed",
    "check_unit",
    "check_widths",
]


def _is_bool(value: Any) -> bool:
    return isinstance(value, (bool, np.bool_))


def _is_real(value: Any) -> bool:
    return not _is_bool(value) and isinstance(
        value, (int, float, np.integer, np.floating)
    )


def _range_text(low: float | None, high: float | None, open_low: bool) -> str:
    lo = "" if low is None else (f"> {low:g}" if open_low else f">= {low:g}")
    hi = "" if high is None else f"<= {high:g}"
    return " and ".join(p for p in (lo, hi) if p)


def check_int(
    value: Any, name: str, *, low: int | None = None, high: int | None = None
) -> int:
    """``value`` as an ``int`` in ``[low, high]``, else a ``ValueError`` naming it.

    Python and numpy integers are accepted; bools, floats (even ``3.0``) and strings
    are not.

    Examples
    --------
    >>> check_int(3, "episodes", low=1)
    3
    >>> check_int(True, "max_iter", low=1)
    Traceback (most recent call last):
    ...
    ValueError: max_iter must be an integer >= 1, got True
    """
    if (
        type(value) is int
        and (low is None or value >= low)
        and (high is None or value <= high)
    ):
        return value  # the fast, common case
    bounds = _range_text(low, high, False)
    what = f"an integer {bounds}" if bounds else "an integer"
    if _is_bool(value) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be {what}, got {value!r}")
    v = int(value)
    if (low is not None and v < low) or (high is not None and v > high):
        raise ValueError(f"{name} must be {what}, got {v}")
    return v


def check_number(
    value: Any,
    name: str,
    *,
    low: float | None = None,
    high: float | None = None,
    open_low: bool = False,
    finite: bool = True,
) -> float:
    """``value`` as a ``float`` in the given range, else a ``ValueError`` naming it.

    ``open_low=True`` excludes ``low`` itself. NaN is always rejected; infinity
    unless ``finite=False``.

    Examples
    --------
    >>> check_number(0.5, "alpha", low=0, high=1, open_low=True)
    0.5
    >>> check_number(float("nan"), "step_reward")
    Traceback (most recent call last):
    ...
    ValueError: step_reward must be a finite number, got nan
    """
    if _is_bool(value) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if math.isnan(v) or (finite and math.isinf(v)):
        raise ValueError(f"{name} must be a finite number, got {v}")
    too_low = low is not None and (v <= low if open_low else v < low)
    too_high = high is not None and v > high
    if too_low or too_high:
        raise ValueError(
            f"{name} must be {_range_text(low, high, open_low)}, got {v:g}"
        )
    return v


def check_unit(value: Any, name: str, *, open_low: bool = False) -> float:
    """A probability-like number in ``[0, 1]`` (``(0, 1]`` with ``open_low``).

    Examples
    --------
    >>> check_unit(0.1, "epsilon")
    0.1
    >>> check_unit(0, "alpha", open_low=True)
    Traceback (most recent call last):
    ...
    ValueError: alpha must be in (0, 1], got 0
    """
    lo = "(0, 1]" if open_low else "[0, 1]"
    if _is_bool(value) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number in {lo}, got {value!r}")
    v = float(value)
    if not (0.0 < v <= 1.0 if open_low else 0.0 <= v <= 1.0):  # NaN fails both
        raise ValueError(f"{name} must be in {lo}, got {v:g}")
    return v


def check_bool(value: Any, name: str) -> bool:
    """``value`` as a ``bool``; numbers and strings are rejected (``"False"`` is
    truthy, so accepting it would be a silent wrong answer).

    >>> check_bool(np.True_, "done")
    True
    """
    if _is_bool(value):
        return bool(value)
    raise ValueError(
        f"{name} must be a bool, got {value!r} of type {type(value).__name__}"
    )


def check_seed(
    seed: Any, name: str = "seed", *, allow_none: bool = False
) -> int | None:
    """A seed for ``np.random.default_rng``: an int >= 0 (or None when allowed).

    >>> check_seed(-1)
    Traceback (most recent call last):
    ...
    ValueError: seed must be an int >= 0, got -1
    """
    what = "an int >= 0 or None" if allow_none else "an int >= 0"
    if seed is None and allow_none:
        return None
    if _is_bool(seed) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"{name} must be {what}, got {seed!r}")
    return int(seed)


def check_rng(rng: Any, name: str = "rng") -> np.random.Generator:
    """A ``numpy.random.Generator`` (what ``np.random.default_rng(seed)`` returns).

    >>> check_rng(np.random.RandomState(0))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: rng must be a numpy Generator (...), got RandomState
    """
    if not isinstance(rng, np.random.Generator):
        raise ValueError(
            f"{name} must be a numpy Generator (np.random.default_rng(seed)), "
            f"got {type(rng).__name__}"
        )
    return rng


def check_index(value: Any, n: int, name: str) -> int:
    """``value`` as an int in ``[0, n)`` (a state or an action), else a ValueError.

    >>> check_index(2, 3, "action")
    2
    >>> check_index(3, 3, "state")
    Traceback (most recent call last):
    ...
    ValueError: state = 3 is out of range [0, 2]
    """
    if type(value) is int and 0 <= value < n:  # the fast, common case
        return value
    if _is_bool(value) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer in [0, {n - 1}], got {value!r}")
    if not 0 <= int(value) < n:
        raise ValueError(f"{name} = {int(value)} is out of range [0, {n - 1}]")
    return int(value)


def check_choice(value: Any, name: str, choices: tuple[Any, ...]) -> Any:
    """``value`` if it is one of ``choices``, else a ValueError listing them.

    >>> check_choice("relu", "activation", ("relu", "tanh"))
    'relu'
    """
    if not any(value is c or (type(value) is type(c) and value == c) for c in choices):
        listed = ", ".join(repr(c) for c in choices)
        raise ValueError(f"{name} must be one of {listed}, got {value!r}")
    return value


def check_array(
    value: Any,
    name: str,
    *,
    ndim: int | None = None,
    shape: tuple[int | None, ...] | None = None,
    dtype: Any = float,
    finite: bool = True,
    allow_empty: bool = True,
) -> np.ndarray:
    """``value`` as a numpy array of ``dtype`` with the given ``ndim``/``shape``.

    ``shape`` may hold None for a free axis. NaN and infinity are rejected unless
    ``finite=False``; the message names the first offending index. The package's
    rule on types holds: for a numeric ``dtype``, bools, strings (even ``"1.5"``)
    and complex numbers are rejected, not converted. ``allow_empty=False``
    rejects an array with no entries.

    Examples
    --------
    >>> check_array([[1, 2]], "W", shape=(1, None)).shape
    (1, 2)
    >>> check_array(3.0, "V", ndim=1)
    Traceback (most recent call last):
    ...
    ValueError: V must be a 1-D array, got a scalar
    >>> check_array(["0.5", "0.5"], "p")
    Traceback (most recent call last):
    ...
    ValueError: p must be an array of numbers, got strings: ['0.5', '0.5']
    """
    arr = _as_typed_array(value, name, np.dtype(dtype))
    if not allow_empty and arr.size == 0:
        raise ValueError(f"{name} must not be empty, got shape {arr.shape}")
    if ndim is not None and arr.ndim != ndim:
        got = "a scalar" if arr.ndim == 0 else f"shape {arr.shape}"
        raise ValueError(f"{name} must be a {ndim}-D array, got {got}")
    if shape is not None:
        ok = arr.ndim == len(shape) and all(
            want is None or want == got
            for want, got in zip(shape, arr.shape, strict=False)
        )
        if not ok:
            want = "(" + ", ".join("any" if d is None else str(d) for d in shape) + ")"
            raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    if finite and arr.dtype.kind in "fc" and not np.isfinite(arr).all():
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        where = f"[{', '.join(map(str, bad))}]" if bad else ""
        label = name.rsplit(": ", 1)[-1]  # "MLP[4, 2]: x" -> x[0] = nan
        raise ValueError(f"{name} must be finite, got {label}{where} = {arr[bad]}")
    return arr


_KIND_NAMES = {"b": "bools", "c": "complex numbers", "U": "strings", "S": "bytes"}


def _as_typed_array(value: Any, name: str, dtype: np.dtype) -> np.ndarray:
    """``value`` as an array of ``dtype``; a bool, string or complex input for a
    numeric (or real) ``dtype`` is an error, not a cast."""
    try:
        raw = value if isinstance(value, np.ndarray) else np.asarray(value)
        kind = raw.dtype.kind
        numeric = dtype.kind in "iuf"
        if (numeric and kind in "bcUSVMm") or (dtype.kind == "b" and kind in "cUS"):
            what = _KIND_NAMES.get(kind, f"dtype {raw.dtype}")
            raise ValueError(f"{name} must be an array of numbers, got {what}")
        if kind == "O" and not all(_is_real(v) for v in raw.flat):
            raise ValueError(f"{name} must be an array of numbers, got non-numbers")
        if kind == "c" and dtype.kind != "c":  # a cast would drop the imaginary part
            raise ValueError(f"{name} must be an array of numbers, got complex numbers")
        return raw if raw.dtype == dtype else raw.astype(dtype)
    except ValueError as err:
        if str(err).startswith(f"{name} must"):
            raise ValueError(f"{err}: {value!r}"[:300]) from None
        raise ValueError(f"{name} must be an array of numbers, got {value!r}") from None
    except (TypeError, OverflowError):
        raise ValueError(f"{name} must be an array of numbers, got {value!r}") from None


def check_config(
    config: Any,
    cls: type,
    overrides: dict[str, Any] | None = None,
    *,
    what: str | None = None,
) -> Any:
    """The settings to use: ``config``, an instance of the dataclass ``cls``
    (None: its defaults), with the fields in ``overrides`` replaced.

    ``what`` names an override in the error for an unknown one (default: "<cls>
    field").

    >>> from rlbook.exploration import LinearSchedule
    >>> check_config(LinearSchedule(1.0, 0.1, 10), LinearSchedule, {"steps": 5})
    LinearSchedule(start=1.0, end=0.1, steps=5)
    >>> check_config(None, LinearSchedule, {"stop": 5})
    Traceback (most recent call last):
    ...
    ValueError: unknown LinearSchedule field(s) stop; known: start, end, steps
    """
    overrides = {} if overrides is None else dict(overrides)
    if config is not None and not isinstance(config, cls):
        article = "an" if cls.__name__[0] in "AEIOU" else "a"
        raise ValueError(
            f"config must be {article} {cls.__name__}, got {type(config).__name__}"
        )
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(overrides) - set(names))
    if unknown:
        raise ValueError(
            f"unknown {what or cls.__name__ + ' field'}(s) {', '.join(unknown)}; "
            f"known: {', '.join(names)}"
        )
    if config is None:
        return cls(**overrides)
    return dataclasses.replace(config, **overrides) if overrides else config


def check_widths(value: Any, name: str, *, allow_empty: bool = False) -> tuple:
    """A tuple of layer widths, each an integer >= 1 (``()``, no hidden layer,
    only with ``allow_empty``).

    >>> check_widths((64, 64), "hidden")
    (64, 64)
    >>> check_widths([64], "hidden")
    Traceback (most recent call last):
    ...
    ValueError: hidden must be a non-empty tuple of widths, got [64]
    """
    what = "a tuple of widths" if allow_empty else "a non-empty tuple of widths"
    if not isinstance(value, tuple) or not (value or allow_empty):
        raise ValueError(f"{name} must be {what}, got {value!r}")
    return tuple(check_int(w, f"{name}[{i}]", low=1) for i, w in enumerate(value))


def check_discrete(space: Any, name: str) -> int:
    """The ``n`` of a ``gymnasium.spaces.Discrete(n)`` space that starts at 0.

    >>> import gymnasium as gym
    >>> check_discrete(gym.spaces.Discrete(4), "env.action_space")
    4
    >>> check_discrete(gym.spaces.Discrete(3, start=1), "env.action_space")
    Traceback (most recent call last):
    ...
    ValueError: env.action_space must be gymnasium.spaces.Discrete(n) starting at 0, got Discrete(3, start=1)
    """  # noqa: E501
    n = getattr(space, "n", None)
    if n is None or int(getattr(space, "start", 0)) != 0:
        raise ValueError(
            f"{name} must be gymnasium.spaces.Discrete(n) starting at 0, got {space!r}"
        )
    return int(n)


def check_feature_env(env: Any) -> tuple[int, int]:
    """``(n_features, n_actions)`` of an env whose observations are flat feature
    vectors (a 1-D ``Box``) and whose actions are ``Discrete(n)`` from 0, as
    CartPole-v1's: the envs the function-approximation learners take."""
    space = getattr(env, "observation_space", None)
    shape = getattr(space, "shape", None)
    if shape is None or len(shape) != 1:
        raise ValueError(
            f"env.observation_space must be a 1-D Box of features, got {space!r}"
        )
    return int(shape[0]), check_discrete(
        getattr(env, "action_space", None), "env.action_space"
    )
