"""Exercise checkers for chapter 7 (PPO and continuous actions).

Each ``check_*(student_fn)`` calls the student's function on copies of hand-made and
seeded random cases, compares with :mod:`rlbook.ppo` / :mod:`rlbook.pg`'s answer,
prints one success line, or raises ``AssertionError`` with a hint naming the
mistake it recognises. A function that still raises ``NotImplementedError`` gets
one line saying the exercise is not attempted yet (:mod:`rlbook.checks._common`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from rlbook.checks._common import as_array, call, checker, compare, fail
from rlbook.pg import gae
from rlbook.ppo import clipped_surrogate

__all__ = [
    "check_clipped_surrogate",
    "check_gae_truncation",
    "check_gaussian_score",
]


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and bool(np.allclose(a, b, atol=1e-6, rtol=1e-6))


def _reject(got: np.ndarray, want: np.ndarray, what: str, hint: str) -> None:
    if got.shape != want.shape:
        fail(f"{what}: expected shape {want.shape}, got {got.shape}. {hint}")
    compare(got, want, what, hint)


def _pair(out: Any, what: str) -> tuple[Any, Any]:
    if not isinstance(out, (tuple, list)) or len(out) != 2:
        fail(f"{what} must return a pair (two values), got {type(out).__name__}")
    return out[0], out[1]


# ------------------------------------------------------------ Exercise 7.1
def _surrogate_cases() -> list[tuple[np.ndarray, np.ndarray, float, str]]:
    rng = np.random.default_rng(71)
    cases = [
        (
            np.array([1.5, 1.5, 0.5, 0.5]),
            np.array([1.0, -1.0, 1.0, -1.0]),
            0.2,
            "the four regions",
        ),
        (np.ones(3), np.array([0.5, -2.0, 1.0]), 0.2, "ratio 1 (the first epoch)"),
    ]
    for eps in (0.1, 0.2, 0.3):
        r = rng.uniform(0.4, 1.6, 12)
        cases.append((r, rng.normal(size=12), eps, f"random, eps={eps}"))
    return cases


def _surrogate_hint(L, d, r, A, eps) -> str:
    """The mistake a wrong ``(L, dL/dratio)`` most likely comes from."""
    n = r.size
    clipped = np.clip(r, 1 - eps, 1 + eps)
    if np.isclose(L, np.mean(clipped * A)):
        return (
            "That is the clipped term alone; PPO takes the minimum of the clipped "
            "and the unclipped term, min(r A, clip(r) A)."
        )
    if np.isclose(L, np.mean(np.maximum(r * A, clipped * A))):
        return "Use the minimum (the pessimistic bound), not the maximum."
    if np.isclose(L, np.mean(np.minimum(r * A, r * np.clip(A, -eps, eps)))) or (
        np.isclose(L, np.mean(np.minimum(r * A, clipped * np.clip(A, -eps, eps))))
    ):
        return "Clip the ratio to [1 - eps, 1 + eps], not the advantage."
    if np.isclose(L, np.sum(np.minimum(r * A, clipped * A))):
        return "The surrogate is the mean over the samples, not the sum."
    if d is not None and _same(d, A / n):
        return (
            "Your derivative ignores the clip: where the min picks the clipped "
            "term (A > 0 and r > 1 + eps, or A < 0 and r < 1 - eps) it is 0."
        )
    if d is not None and _same(d, np.where(np.abs(r - 1) > eps, 0.0, A / n)):
        return (
            "The derivative is 0 only where the clipped term is the smaller one: "
            "r > 1 + eps with A > 0, or r < 1 - eps with A < 0. A ratio outside "
            "the range on the other side still gets the gradient A / n."
        )
    if d is not None and _same(d, n * clipped_surrogate(r, A, eps)[1]):
        return "The derivative of a mean carries the factor 1 / n."
    return (
        "L = mean(min(r A, clip(r, 1 - eps, 1 + eps) A)); dL/dr_t = A_t / n unless "
        "the clipped term is the smaller one, then 0."
    )


@checker("Exercise 7.1", "clipped_surrogate")
def check_clipped_surrogate(fn: Callable[[Any, Any, float], Any]) -> int:
    """Check Exercise 7.1: ``fn(ratio, advantages, eps)`` returns ``(L, dL)``,
    the clipped surrogate :math:`L = \\frac1n \\sum_t \\min(r_t A_t,
    \\mathrm{clip}(r_t, 1-\\epsilon, 1+\\epsilon) A_t)` and its derivative in each
    ratio (an array of n)."""
    cases = _surrogate_cases()
    for r, A, eps, label in cases:
        out, _ = call(fn, r, A, eps, names=("ratio", "advantages", "eps"))
        L_got, d_got = _pair(out, "clipped_surrogate")
        L_got = float(as_array(L_got, "L").reshape(-1)[0])
        d_got = as_array(d_got, "dL")
        L, d = clipped_surrogate(r, A, eps)
        what = f"clipped_surrogate ({label})"
        if not np.isclose(L_got, L, atol=1e-8, rtol=1e-8):
            _reject(
                np.array([L_got]),
                np.array([L]),
                what + ", L",
                _surrogate_hint(L_got, None, r, A, eps),
            )
        if not _same(d_got, d):
            _reject(
                d_got, d, what + ", dL/dratio", _surrogate_hint(L, d_got, r, A, eps)
            )
    return len(cases)


# ------------------------------------------------------------ Exercise 7.2
def _gauss_cases() -> list[tuple[np.ndarray, np.ndarray, np.ndarray, str]]:
    rng = np.random.default_rng(72)
    cases = [
        (np.array([1.0]), np.array([0.0]), np.array([0.0]), "sigma = 1"),
        (
            np.array([0.5, -1.0]),
            np.array([0.0, 0.0]),
            np.log([2.0, 0.5]),
            "two actions, sigma 2 and 0.5",
        ),
    ]
    for m in (1, 2, 3):
        cases.append(
            (rng.normal(size=m), rng.normal(size=m), rng.uniform(-1, 1, m), "random")
        )
    return cases


def _gauss_hint(dmu, ds, a, mu, s) -> str:
    sd = np.exp(s)
    want_mu, want_s = (a - mu) / sd**2, (a - mu) ** 2 / sd**2 - 1
    if dmu is not None and _same(dmu, (a - mu) / sd):
        return "d log pi / d mu divides by the variance sigma^2, not by sigma."
    if dmu is not None and _same(dmu, -want_mu):
        return "The sign is flipped: d log pi / d mu = (a - mu) / sigma^2."
    if dmu is not None and _same(dmu, a - mu):
        return "Divide by sigma^2: d log pi / d mu = (a - mu) / sigma^2."
    if ds is not None and _same(ds, (a - mu) ** 2 / sd**2):
        return (
            "The log-sigma gradient lacks the -1 from the normaliser: log pi has "
            "-log sigma, whose derivative in log sigma is -1."
        )
    if ds is not None and _same(ds, (a - mu) ** 2 / sd**3 - 1 / sd):
        return (
            "That is the derivative in sigma; the parameter is log sigma, so "
            "multiply by d sigma / d log sigma = sigma."
        )
    if ds is not None and _same(ds, -want_s):
        return "The sign is flipped: d log pi / d log sigma = (a - mu)^2 / sigma^2 - 1."
    return (
        "log pi = -(a - mu)^2 / (2 sigma^2) - log sigma - log(2 pi) / 2 per "
        "component, sigma = exp(log_std)."
    )


@checker("Exercise 7.2", "gaussian_score")
def check_gaussian_score(fn: Callable[[Any, Any, Any], Any]) -> int:
    """Check Exercise 7.2: ``fn(a, mu, log_std)`` returns ``(d_mu, d_log_std)``,
    the gradient of :math:`\\log N(a; \\mu, \\mathrm{diag}(\\sigma^2))` with
    :math:`\\sigma = e^{\\text{log\\_std}}` (arrays of the action's length)."""
    cases = _gauss_cases()
    for a, mu, s, label in cases:
        out, _ = call(fn, a, mu, s, names=("a", "mu", "log_std"))
        dmu, ds = _pair(out, "gaussian_score")
        dmu = (
            as_array(dmu, "d_mu").reshape(-1)
            if np.ndim(dmu)
            else as_array([dmu], "d_mu")
        )
        ds = (
            as_array(ds, "d_log_std").reshape(-1)
            if np.ndim(ds)
            else as_array([ds], "d_log_std")
        )
        sd = np.exp(s)
        want_mu, want_s = (a - mu) / sd**2, (a - mu) ** 2 / sd**2 - 1
        what = f"gaussian_score ({label})"
        if not _same(dmu, want_mu):
            _reject(dmu, want_mu, what + ", d_mu", _gauss_hint(dmu, None, a, mu, s))
        if not _same(ds, want_s):
            _reject(ds, want_s, what + ", d_log_std", _gauss_hint(None, ds, a, mu, s))
    return len(cases)


# ------------------------------------------------------------ Exercise 7.3
def _gae_cases() -> list[tuple]:
    rng = np.random.default_rng(73)
    F = False
    cases = [
        (
            [1.0, 1.0, 1.0, 1.0],
            [0.5, 0.5, 0.5, 0.5],
            [0.5, 3.0, 0.5, 0.5],
            [F, F, F, F],
            [F, True, F, F],
            0.9,
            0.8,
            "a time limit after step 1",
        ),
        (
            [1.0, 0.0, 2.0],
            [0.0, 1.0, 1.0],
            [1.0, 9.0, 0.5],
            [F, True, F],
            [F, F, F],
            0.9,
            0.95,
            "a termination after step 1",
        ),
    ]
    for _ in range(3):
        T = int(rng.integers(6, 15))
        term = rng.random(T) < 0.15
        trunc = (rng.random(T) < 0.2) & ~term
        trunc[int(rng.choice(np.flatnonzero(~term[:-1])))] = True  # one at least
        cases.append(
            (
                list(rng.normal(size=T)),
                list(rng.normal(size=T)),
                list(rng.normal(size=T)),
                list(term),
                list(trunc & ~term),
                float(rng.uniform(0.8, 1.0)),
                float(rng.uniform(0.5, 1.0)),
                "random",
            )
        )
    return cases


def _gae_hint(got, case) -> str:
    r, v, nv, term, trunc, g, lam, _ = case
    r, v, nv = (np.asarray(x, float) for x in (r, v, nv))
    term, trunc = np.asarray(term, bool), np.asarray(trunc, bool)
    if _same(got, gae(r, v, nv, term | trunc, g, lam)):
        return (
            "A time limit is not a termination: the truncated step still "
            "bootstraps from V of the state it reached (next_values[t]); only the "
            "sum stops there."
        )
    if _same(got, gae(r, v, nv, term, g, lam)):
        return (
            "The advantage leaks across the time limit into the previous episode: "
            "stop the sum at a truncated step (but keep its bootstrap)."
        )
    if _same(got, gae(r, v, nv, term, g, 1.0, truncated=trunc)):
        return "The recursion multiplies by gamma * lam, not gamma alone."
    if _same(got, gae(r, v, nv, np.zeros_like(term), g, lam, truncated=term | trunc)):
        return "After a terminating step nothing is bootstrapped: drop gamma V(s')."
    return (
        "delta_t = r_t + gamma (1 - term_t) next_values[t] - values[t]; "
        "A_t = delta_t + gamma lam (1 - term_t)(1 - trunc_t) A_{t+1}."
    )


@checker("Exercise 7.3", "gae_truncation")
def check_gae_truncation(fn: Callable[..., Any]) -> int:
    """Check Exercise 7.3: ``fn(rewards, values, next_values, terminated,
    truncated, gamma, lam)`` returns GAE(λ) for a batch of concatenated episodes
    in which time limits (``truncated``) and terminations both end episodes."""
    cases = _gae_cases()
    names = ("rewards", "values", "next_values", "terminated", "truncated")
    for case in cases:
        r, v, nv, term, trunc, g, lam, label = case
        out, _ = call(fn, r, v, nv, term, trunc, g, lam, names=names)
        got = as_array(out, "advantages").reshape(-1)
        want = gae(
            np.asarray(r),
            np.asarray(v),
            np.asarray(nv),
            np.asarray(term),
            g,
            lam,
            truncated=np.asarray(trunc),
        )
        if not _same(got, want):
            _reject(got, want, f"gae ({label})", _gae_hint(got, case))
    return len(cases)
