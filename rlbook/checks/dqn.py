"""Exercise checkers for chapter 5 (deep Q-networks).

``check_linear_backward`` checks a student's backward pass of the affine layer
against centred finite differences; ``check_dqn_targets`` checks the TD targets of a
batch with the terminal mask. Each prints one success line or raises
``AssertionError`` with a hint naming the mistake.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from rlbook.checks._common import as_array, call, checker, fail
from rlbook.nn import gradient_check

__all__ = ["check_dqn_targets", "check_linear_backward"]


# --------------------------------------------------------------- linear backward

_BATCH, _N_IN, _N_OUT = 5, 4, 3  # all different, so a transpose shows in the shape


def _linear_case(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(_BATCH, _N_IN))
    W = rng.normal(size=(_N_IN, _N_OUT))
    b = rng.normal(size=_N_OUT)
    dout = rng.normal(size=(_BATCH, _N_OUT))
    return x, W, b, dout


def _unpack_grads(out: Any) -> tuple[Any, Any, Any]:
    """(dx, dW, db) from a tuple/list of three or a dict keyed dx/dW/db or x/W/b."""
    if isinstance(out, Mapping):
        for keys in (("dx", "dW", "db"), ("x", "W", "b")):
            if all(k in out for k in keys):
                return tuple(out[k] for k in keys)  # type: ignore[return-value]
        fail(
            "return (dx, dW, db), or a dict with the keys 'dx', 'dW', 'db'; "
            f"got a dict with the keys {', '.join(map(repr, out))}"
        )
    if isinstance(out, (tuple, list)) and len(out) == 3:
        return out[0], out[1], out[2]
    if out is None:
        fail("your function returned None; did you forget `return dx, dW, db`?")
    fail(f"return the three gradients (dx, dW, db), got {type(out).__name__}")


def _hint_linear(name: str, got: np.ndarray, x, W, dout) -> str:
    """A hint for a gradient ``name`` in {"dx", "dW", "db"} that is wrong."""
    want = {"dx": dout @ W.T, "dW": x.T @ dout, "db": dout.sum(axis=0)}[name]
    if name == "dW":
        if got.shape == want.T.shape and np.allclose(got, want.T):
            return (
                f"dW has shape {got.shape} but W has shape {W.shape}: dW is the "
                "transpose of the answer; dL/dW = x.T @ dout"
            )
        if got.shape == want.shape and np.allclose(got, want / len(x)):
            return "dW is averaged over the batch; the loss's gradient is the sum"
    if name == "db":
        if got.shape == dout.shape:
            return (
                f"db has shape {got.shape}, one row per example; b is shared by the "
                "whole batch, so sum dout over the batch: db = dout.sum(axis=0)"
            )
        if got.shape == want.shape and np.allclose(got, dout.mean(axis=0)):
            return "db is the mean of dout over the batch; it is the sum"
        if got.shape == (len(x),):
            return "db sums over the wrong axis: sum over the batch, axis=0"
    if name == "dx":
        if got.shape == (len(x), W.shape[1]) or got.shape == (W.shape[1], len(x)):
            return (
                f"dx has shape {got.shape} but x has shape {x.shape}: "
                "dL/dx = dout @ W.T"
            )
        if got.shape == x.shape and np.allclose(got, dout @ W.T * 0):
            return "dx is zero: the gradient flows to the input through W"
    expected = W.shape if name == "dW" else want.shape
    if got.shape != expected:
        return f"{name} has shape {got.shape}, expected {expected}"
    return f"{name} disagrees with finite differences of the loss sum(out * dout)"


def _tolerance(g: np.ndarray) -> float:
    """Relative-error tolerance for a gradient of ``g``'s dtype: 1e-6 in float64,
    100 machine epsilons in a coarser float (1.2e-5 in float32)."""
    if np.issubdtype(g.dtype, np.floating):
        return max(1e-6, 100 * float(np.finfo(g.dtype).eps))
    return 1e-6


@checker("Exercise 5.1", "linear_backward")
def check_linear_backward(student_fn: Callable[..., Any]) -> int:
    """Check ``student_fn(dout, x, W, b) -> (dx, dW, db)``, the backward pass of
    ``out = x @ W + b`` for a batch ``x`` (batch, n_in), ``W`` (n_in, n_out), ``b``
    (n_out,), given ``dout = dL/dout`` (batch, n_out).

    The answer is compared with centred finite differences of the loss
    ``L = sum(out * dout)``, whose gradient with respect to ``out`` is ``dout``,
    within a tolerance that follows the answer's dtype: 1e-6 relative error in
    float64, ``100 * eps`` (about 1.2e-5) in float32, as the course's networks are.
    It may return a tuple/list ``(dx, dW, db)`` or a dict with the keys ``dx``,
    ``dW``, ``db``.

    Examples
    --------
    >>> def linear_backward(dout, x, W, b):
    ...     return dout @ W.T, x.T @ dout, dout.sum(axis=0)
    >>> check_linear_backward(linear_backward)
    ✓ Exercise 5.1 (linear_backward): all 9 checks passed
    """
    n = 0
    for seed in (0, 1, 2):
        x, W, b, dout = _linear_case(seed)
        out, _ = call(student_fn, dout, x, W, b, names=("dout", "x", "W", "b"))
        raw = _unpack_grads(out)
        grads = [
            as_array(g, name) for g, name in zip(raw, ("dx", "dW", "db"), strict=True)
        ]
        tols = [_tolerance(np.asarray(g)) for g in raw]
        params = {"x": x.copy(), "W": W.copy(), "b": b.copy()}

        def loss(p=params, dout=dout) -> float:
            return float(np.sum((p["x"] @ p["W"] + p["b"]) * dout))

        for name, key, g, tol in zip(
            ("dx", "dW", "db"), ("x", "W", "b"), grads, tols, strict=True
        ):
            p = params[key]
            if g.shape != p.shape:
                fail(_hint_linear(name, g, x, W, dout))
            err = gradient_check(loss, {key: p}, {key: g})
            if err > tol:
                fail(
                    f"{_hint_linear(name, g, x, W, dout)} (largest relative error "
                    f"{err:.2g} against centred differences, tolerance {tol:.2g})"
                )
            n += 1
    return n


# --------------------------------------------------------------- DQN targets


def _target_cases() -> list[tuple]:
    """(reward, terminated, q_next, gamma, what-it-tests): a batch of 5 with 5
    actions (square, so a max over the wrong axis gives wrong values, not an
    error) and one of 6 with 2 actions (CartPole's)."""
    rng = np.random.default_rng(5)
    q_sq = rng.normal(size=(5, 5)).round(2) * 4
    q_cp = rng.normal(size=(6, 2)).round(2) * 4
    r5 = np.array([1.0, 0.0, -1.0, 1.0, 2.0])
    r6 = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 1.0])
    term5 = np.array([0, 0, 1, 0, 1], dtype=bool)
    term6 = np.array([0, 0, 0, 0, 0, 1], dtype=bool)
    return [
        (r5, np.zeros(5, dtype=bool), q_sq, 0.99, "no terminal step"),
        (r5, term5, q_sq, 0.9, "two terminal steps"),
        (r5, term5, -np.abs(q_sq), 0.5, "Q < 0"),
        (r5, np.ones(5, dtype=bool), q_sq, 0.99, "every step terminal"),
        (r6, term6, q_cp, 0.99, "CartPole: the pole falls at the last step"),
    ]


def _reference_targets(reward, terminated, q_next, gamma) -> np.ndarray:
    mask = 1.0 - np.asarray(terminated, dtype=float)
    return reward + gamma * mask * np.max(q_next, axis=1)


def _hint_targets(case, got: np.ndarray) -> str:
    reward, terminated, q_next, gamma, what = case
    term = np.asarray(terminated, dtype=float)
    close = lambda v: v.shape == got.shape and np.allclose(got, v)  # noqa: E731
    if close(reward + gamma * q_next.max(axis=1)) and term.any():
        return (
            "no terminal mask: after a terminal step (the pole fell) there is no "
            "next state, so y = r there; multiply the bootstrap by (1 - terminated)"
        )
    if close((1 - term) * (reward + gamma * q_next.max(axis=1))):
        return "the mask removed the reward too: a terminal step still earns r"
    if close(reward + gamma * term * q_next.max(axis=1)):
        return "the mask is inverted: bootstrap where terminated is False"
    if close(reward + gamma * (1 - term) * q_next.mean(axis=1)):
        return "use the max over next actions, not the mean"
    if close(reward + (1 - term) * q_next.max(axis=1)) and gamma != 1:
        return "the bootstrap is not discounted: multiply it by gamma"
    if close(reward + gamma * (1 - term) * q_next[:, 0]):
        return "take the max over the actions, not the first action's value"
    if close(reward + gamma * (1 - term) * q_next.max(axis=0)):
        return (
            "the max is over the wrong axis: q_next is (batch, n_actions), take "
            "the max over the actions, axis=1"
        )
    return (
        f"in the case '{what}' the targets should be "
        f"{np.round(_reference_targets(*case[:4]), 4).tolist()}, "
        f"got {np.round(got, 4).tolist()}"
    )


def _is_column_broadcast(case, got: np.ndarray) -> bool:
    """Is ``got`` the (batch, batch) table a max with keepdims=True gives?"""
    reward, terminated, q_next, gamma, _ = case
    mask = 1.0 - np.asarray(terminated, dtype=float)
    col = q_next.max(axis=1, keepdims=True)
    return any(
        np.allclose(got, v)
        for v in (reward + gamma * mask * col, reward + gamma * mask[:, None] * col)
    )


@checker("Exercise 5.2", "dqn_targets")
def check_dqn_targets(student_fn: Callable[..., Any]) -> int:
    """Check ``student_fn(reward, terminated, q_next, gamma) -> y``, the DQN targets
    of a batch:

    .. math:: y_i = r_i + \\gamma \\, (1 - \\text{terminated}_i)
              \\max_{a'} \\bar Q(s'_i, a'),

    with ``reward`` (batch,) floats, ``terminated`` (batch,) booleans (as the
    exercise gives them: ``~terminated``, ``np.where(terminated, ...)`` and
    ``q[terminated] = 0`` all work), ``q_next`` (batch, n_actions) the target
    network's values of the next states. A list or an array of shape (batch,) or
    (batch, 1) is accepted.

    Examples
    --------
    >>> def dqn_targets(reward, terminated, q_next, gamma):
    ...     return reward + gamma * (1 - terminated) * q_next.max(axis=1)
    >>> check_dqn_targets(dqn_targets)
    ✓ Exercise 5.2 (dqn_targets): all 5 checks passed
    """
    cases = _target_cases()
    for case in cases:
        reward, terminated, q_next, gamma, what = case
        out, _ = call(
            student_fn,
            reward,
            terminated,
            q_next,
            gamma,
            names=("reward", "terminated", "q_next", "gamma"),
            mutates=True,  # only the returned targets count
        )
        if out is None:
            fail("your function returned None; return the array of targets y")
        got = as_array(out, "y")
        n = len(reward)
        if got.shape == (n, 1):
            got = got[:, 0]
        if got.shape != (n,):
            hint = ""
            if got.shape == (n, n) and _is_column_broadcast(case, got):
                hint = (
                    ": the max kept its axis (keepdims=True gives shape "
                    f"({n}, 1)), which broadcast against the ({n},) rewards into a "
                    f"({n}, {n}) table; drop keepdims, or flatten the max"
                )
            elif got.shape == (q_next.shape[1],) or got.shape == (n, q_next.shape[1]):
                hint = (
                    ": take the max over the actions, axis=1 (one value per "
                    "transition), not over the batch"
                )
            fail(
                f"expected one target per transition, shape ({n},), "
                f"got {got.shape}{hint}"
            )
        want = _reference_targets(reward, terminated, q_next, gamma)
        if not np.allclose(got, want, atol=1e-9):
            fail(_hint_targets(case, got))
    return len(cases)
