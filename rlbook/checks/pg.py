"""Exercise checkers for chapter 6 (policy gradients and actor-critic).

Each ``check_*(student_fn)`` calls the student's function on copies of hand-made and
seeded random cases, compares with :mod:`rlbook.pg`'s answer, prints one success
line, or raises ``AssertionError`` with a hint naming the mistake it recognises.
A function that still raises ``NotImplementedError`` gets one line saying the
exercise is not attempted yet (:mod:`rlbook.checks._common`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from rlbook.checks._common import as_array, call, checker, compare, fail
from rlbook.pg import returns_to_go, softmax

__all__ = [
    "check_actor_critic_update",
    "check_baseline_advantage",
    "check_grad_log_softmax",
]


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and bool(np.allclose(a, b, atol=1e-6, rtol=0))


def _reject(got: np.ndarray, want: np.ndarray, what: str, hint: str) -> None:
    """Fail with the hint: the largest difference when the shapes agree, else the
    two shapes."""
    if got.shape != want.shape:
        fail(f"{what}: expected shape {want.shape}, got {got.shape}. {hint}")
    compare(got, want, what, hint)


# ------------------------------------------------------------ Exercise 6.1
def _grad_cases() -> list[tuple[np.ndarray, np.ndarray, int, str]]:
    rng = np.random.default_rng(61)
    cases = [
        (np.zeros((3, 2)), np.array([1.0, -2.0, 0.5]), 0, "theta = 0 (uniform policy)"),
        (
            np.array([[1.0, -1.0, 0.0], [0.5, 0.5, 2.0]]),
            np.array([2.0, 1.0]),
            2,
            "three actions",
        ),
    ]
    for d, A in [(4, 2), (5, 3), (3, 4), (3, 3)]:
        cases.append(
            (
                rng.normal(size=(d, A)),
                rng.normal(size=d),
                int(rng.integers(A)),
                "random",
            )
        )
    return cases


@checker("Exercise 6.1", "grad_log_softmax")
def check_grad_log_softmax(fn: Callable[[Any, Any, int], Any]) -> int:
    """Check Exercise 6.1: ``fn(theta, x, a)`` returns
    :math:`\\nabla_\\theta \\log \\pi(a \\mid x)` for logits ``x @ theta``
    (``theta`` of shape (n_features, n_actions)), i.e. ``np.outer(x, e_a - pi)``."""
    cases = _grad_cases()
    for theta, x, a, label in cases:
        out, _ = call(fn, theta, x, a, names=("theta", "x", "a"))
        got = as_array(out, "grad_log_softmax")
        pi = softmax(x @ theta)
        e = np.eye(theta.shape[1])[a]
        want = np.outer(x, e - pi)
        if _same(got, want):
            continue
        what = f"grad_log_softmax ({label}, action {a})"
        if got.shape == want.T.shape and _same(got.T, want):
            hint = (
                "Your gradient is transposed: it must have theta's shape "
                "(n_features, n_actions), one column per action."
            )
        elif got.shape != want.shape:
            hint = f"The gradient has theta's shape {theta.shape}."
        elif _same(got, np.outer(x, e)):
            hint = (
                "You forgot the -pi term: log pi(a|x) = z_a - log sum_b exp(z_b), "
                "and the log-sum-exp contributes -x pi_b to every column b."
            )
        elif _same(got, np.outer(x, e + pi * (1 - 2 * e))):
            hint = (
                "The columns of the actions not taken have the wrong sign: "
                "they are -x pi_b (raising another action's logit lowers "
                "pi(a|x))."
            )
        elif _same(got, -want):
            hint = "The sign is flipped: the gradient of log pi is x (e_a - pi)."
        elif _same(got, np.outer(x, e - pi) * pi[a]) or _same(
            got, np.outer(x, pi[a] * (e - pi))
        ):
            hint = (
                "That is the gradient of pi(a|x); the log's gradient divides "
                "it by pi(a|x)."
            )
        else:
            hint = (
                "Write log pi(a|x) as z_a - log sum_b exp(z_b) with z = x @ theta "
                "and differentiate each term with respect to column b of theta."
            )
        _reject(got, want, what, hint)
    return len(cases)


# ------------------------------------------------------------ Exercise 6.2
def _advantage_cases() -> list[tuple[np.ndarray, np.ndarray, float, str]]:
    """Arrays, as the chapter passes them (``rewards.shape`` and ``G - b`` work).
    The first case tells the TD error, the same-step reward and G_t - b_t apart;
    the zero baseline comes after it, where those three would coincide."""
    rng = np.random.default_rng(62)
    cases = [
        ([1.0, 1.0, 1.0], [1.5, 1.0, 0.5], 0.5, "a value baseline"),
        ([1.0, 1.0, 1.0], [0.0, 0.0, 0.0], 0.5, "zero baseline"),
        ([0.0, 0.0, 10.0], [5.0, 5.0, 5.0], 0.9, "a constant baseline"),
        ([2.0], [0.5], 0.99, "one step"),
    ]
    for _ in range(4):
        T = int(rng.integers(2, 20))
        cases.append(
            (
                rng.normal(size=T),
                rng.normal(size=T),
                float(rng.uniform(0.5, 1.0)),
                "random",
            )
        )
    return [(np.asarray(r, float), np.asarray(b, float), g, w) for r, b, g, w in cases]


@checker("Exercise 6.2", "baseline_advantage")
def check_baseline_advantage(fn: Callable[[Any, Any, float], Any]) -> int:
    """Check Exercise 6.2: ``fn(rewards, baseline, gamma)`` returns
    :math:`A_t = G_t - b_t` with :math:`G_t` the returns to go."""
    cases = _advantage_cases()
    for rewards, b, gamma, label in cases:
        out, _ = call(fn, rewards, b, gamma, names=("rewards", "baseline", "gamma"))
        got = as_array(out, "advantage")
        r, base = np.asarray(rewards), np.asarray(b)
        G = returns_to_go(r, gamma)
        want = G - base
        if _same(got, want):
            continue
        what = f"advantage ({label}, gamma={gamma:.2f})"
        if got.shape != want.shape:
            hint = f"Return one advantage per step: shape {want.shape}."
        elif _same(got, G + base):
            hint = "The baseline is subtracted, not added: A_t = G_t - b_t."
        elif _same(got, G):
            hint = "You did not subtract the baseline b_t."
        elif _same(got, G[0] - base):
            hint = (
                "Every step got the full return G_0; weight step t by the "
                "return from t on, G_t (rlbook.pg.returns_to_go)."
            )
        elif _same(got, r + gamma * np.append(base[1:], 0.0) - base):
            hint = (
                "That is the TD error r_t + gamma b_(t+1) - b_t, actor-critic's "
                "weight; REINFORCE weights step t by the whole return from t on "
                "minus the baseline."
            )
        elif _same(got, r - base):
            hint = (
                "That weights each action by its own step's reward only (the "
                "source text's formula); use the return from t on, G_t."
            )
        elif _same(got, base - G):
            hint = "The sign is flipped: A_t = G_t - b_t."
        else:
            hint = (
                "A_t is the discounted return from step t to the end of the "
                "episode, minus the baseline at step t."
            )
        _reject(got, want, what, hint)
    return len(cases)


# ------------------------------------------------------------ Exercise 6.3
def _reference_ac(
    theta, w, x, a, r, x_next, terminated, gamma, alpha_actor, alpha_critic
):
    v_next = 0.0 if terminated else float(x_next @ w)
    delta = r + gamma * v_next - float(x @ w)
    pi = softmax(x @ theta)
    e = np.eye(theta.shape[1])[a]
    return (
        theta + alpha_actor * delta * np.outer(x, e - pi),
        w + alpha_critic * delta * x,
        delta,
    )


def _ac_cases() -> list[tuple]:
    rng = np.random.default_rng(63)
    cases = [
        (
            np.zeros((2, 2)),
            np.array([1.0, 0.5]),
            np.array([1.0, 2.0]),
            1,
            0.5,
            np.array([0.5, 1.0]),
            False,
            0.9,
            0.1,
            0.2,
            "a small hand case",
        ),
        (
            np.array([[0.5, -0.5, 0.0], [1.0, 0.0, -1.0], [0.0, 0.2, 0.1]]),
            np.array([0.3, -0.2, 1.0]),
            np.array([1.0, 1.0, -1.0]),
            0,
            1.0,
            np.array([2.0, -1.0, 0.5]),
            True,
            0.99,
            0.05,
            0.1,
            "a terminal transition",
        ),
    ]
    for terminated in (False, True, False):
        d, A = int(rng.integers(3, 6)), int(rng.integers(2, 4))
        cases.append(
            (
                rng.normal(size=(d, A)),
                rng.normal(size=d),
                rng.normal(size=d),
                int(rng.integers(A)),
                float(rng.normal()),
                rng.normal(size=d),
                terminated,
                float(rng.uniform(0.8, 1.0)),
                0.1,
                0.3,
                "random, terminal" if terminated else "random",
            )
        )
    return cases


def _critic_hint(got_w: np.ndarray, case: tuple, delta: float) -> str:
    """The mistake a wrong critic weight ``got_w`` most likely comes from."""
    theta, w, x, a, r, x_next, term, gamma, aa, ac, _ = case
    _, nomask_w, _ = _reference_ac(theta, w, x, a, r, x_next, False, gamma, aa, ac)
    if term and _same(got_w, nomask_w):
        return (
            "After a terminal transition there is no next state: the TD "
            "error is r - V(x), without gamma * V(x_next)."
        )
    _, undiscounted_w, _ = _reference_ac(theta, w, x, a, r, x_next, term, 1.0, aa, ac)
    if gamma != 1.0 and _same(got_w, undiscounted_w) and not term:
        return (
            "gamma is missing: the next state's value is discounted, "
            "delta = r + gamma * V(x_next) - V(x)."
        )
    if _same(got_w, w - ac * delta * x):
        return (
            "The critic moves V(x) towards the target: w += alpha_critic * delta * x."
        )
    if _same(got_w, w) and term:
        return (
            "On a terminal transition only V(x_next) is dropped: the TD error "
            "is r - V(x), not 0, and the critic still moves."
        )
    if _same(got_w, w):
        return "w did not change: update it in place or return it."
    return (
        "The critic takes one semi-gradient TD(0) step: w moves along the TD "
        "error times the gradient of V(x) = x @ w."
    )


def _actor_hint(
    got_theta: np.ndarray,
    want_theta: np.ndarray,
    want_w: np.ndarray,
    case: tuple,
    delta: float,
) -> str:
    """The mistake a wrong actor parameter ``got_theta`` most likely comes from."""
    theta, w, x, a, r, x_next, term, gamma, aa, ac, _ = case
    _, _, delta_new = _reference_ac(theta, want_w, x, a, r, x_next, term, gamma, aa, ac)
    pi = softmax(x @ theta)
    e = np.eye(theta.shape[1])[a]
    if got_theta.T.shape == want_theta.shape and _same(got_theta.T, want_theta):
        return (
            "theta came back transposed: keep its shape (n_features, "
            "n_actions), one column per action."
        )
    if got_theta.shape != want_theta.shape:
        return f"theta must keep its shape {theta.shape}."
    if _same(got_theta, theta + aa * delta_new * np.outer(x, e - pi)):
        return (
            "The actor used the TD error recomputed after the critic's "
            "update; compute delta once, before updating either."
        )
    if _same(got_theta, theta + aa * delta * np.outer(x, e)):
        return "The actor's gradient lacks the -pi term: np.outer(x, e_a - pi)."
    if _same(got_theta, theta - aa * delta * np.outer(x, e - pi)):
        return "The actor climbs: theta += alpha_actor * delta * grad log pi(a|x)."
    if _same(got_theta, theta):
        return "theta did not change: update it in place or return it."
    return (
        "The actor moves theta along the TD error times the gradient of "
        "log pi(a|x) (Exercise 6.1)."
    )


@checker("Exercise 6.3", "actor_critic_update")
def check_actor_critic_update(fn: Callable[..., Any]) -> int:
    """Check Exercise 6.3: ``fn(theta, w, x, a, r, x_next, terminated, gamma,
    alpha_actor, alpha_critic)`` does one one-step actor-critic update with a linear
    critic ``V(x) = x @ w`` and a linear softmax actor (logits ``x @ theta``) and
    returns ``(theta, w)``, or updates both arrays in place and returns None."""
    cases = _ac_cases()
    names = ("theta", "w", "x", "a", "r", "x_next", "terminated", "gamma")
    for case in cases:
        theta, w, x, a, r, x_next, term, gamma, aa, ac, label = case
        out, copies = call(
            fn,
            theta,
            w,
            x,
            a,
            r,
            x_next,
            term,
            gamma,
            aa,
            ac,
            names=names,
            mutates=True,
        )
        if out is None:  # updated in place
            got_theta, got_w = copies[0], copies[1]
        elif isinstance(out, (tuple, list)) and len(out) == 2:
            got_theta, got_w = out
            if np.shape(got_theta) == w.shape and np.shape(got_w) == theta.shape:
                fail("you returned (w, theta); return them in the order (theta, w)")
        elif isinstance(out, (tuple, list)):
            fail(
                f"you returned a {type(out).__name__} of {len(out)}; return a "
                "tuple of 2, (theta, w), or update both in place and return None"
            )
        else:
            fail(
                "return (theta, w), or update both arrays in place and return "
                f"None; got {type(out).__name__}"
            )
        got_theta = as_array(got_theta, "theta")
        got_w = as_array(got_w, "w")
        want_theta, want_w, delta = _reference_ac(
            theta, w, x, a, r, x_next, term, gamma, aa, ac
        )
        what = f"actor_critic_update ({label})"
        if not _same(got_w, want_w):
            hint = _critic_hint(got_w, case, delta)
            _reject(got_w, want_w, what + ", w", hint)
        if _same(got_theta, want_theta):
            continue
        hint = _actor_hint(got_theta, want_theta, want_w, case, delta)
        _reject(got_theta, want_theta, what + ", theta", hint)
    return len(cases)
