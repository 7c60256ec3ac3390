"""Exercise checkers for chapters 1-3.

Each ``check_*`` calls the student's function (on copies, with a time limit) on
hand-made and random (seeded) cases, compares with an independent answer and prints
one success line; an unattempted exercise gets one "not attempted yet" line; a wrong
answer raises :class:`~rlbook.checks._common.CheckFailed` with a hint that names the
mistake when it is a common one (see :mod:`rlbook.checks._common`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from rlbook.checks._common import _StudentError, as_array, call, checker, compare, fail
from rlbook.dp import bellman_optimality, policy_evaluation, value_iteration
from rlbook.envs.gridworld import example_4_1
from rlbook.mdp import TabularMDP, uniform_random_policy

__all__ = [
    "check_bellman_backup",
    "check_discounted_return",
    "check_n_step_distribution",
    "check_policy_evaluation",
    "check_policy_model",
    "check_returns_to_go",
    "check_value_iteration",
]


def _random_mdp(
    rng: np.random.Generator, S: int, A: int, gamma: float, terminal: Any = None
) -> TabularMDP:
    P = rng.random((S, A, S)) ** 3
    P /= P.sum(axis=2, keepdims=True)
    R = rng.normal(size=(S, A))
    if terminal is not None:  # absorbing, reward 0
        P[terminal] = 0.0
        P[terminal, :, terminal] = 1.0
        R[terminal] = 0.0
    return TabularMDP(P, R, gamma, terminal=terminal)


def _matches(got: np.ndarray, want: Any, atol: float = 1e-6) -> bool:
    want = np.asarray(want, dtype=float)
    return got.shape == want.shape and bool(np.allclose(got, want, atol=atol, rtol=0))


# ------------------------------------------------------------------- chapter 1
def _discounted(rewards: Any, gamma: float) -> float:
    r = np.asarray(rewards, dtype=float)
    return float(np.sum(r * gamma ** np.arange(r.size)))


def _return_hint(got: np.ndarray, rewards: list, gamma: float) -> str:
    r = np.asarray(rewards, dtype=float)
    if r.size > 1 and _matches(got, _discounted(r[::-1], gamma)):
        return (
            "Your answer weights the LAST reward by 1 and the first by gamma**(T-1): "
            "a recursion G = r + gamma * G run forwards. Work backwards through the "
            "rewards (or weight r[t] by gamma**t)."
        )
    if _matches(got, gamma * _discounted(r, gamma)):
        return "The first reward is not discounted: its weight is gamma**0 = 1."
    if _matches(got, float(r.sum())) and gamma != 1:
        return "Each reward r[t] is weighted by gamma**t; the plain sum ignores gamma."
    return "G_0 = r[0] + gamma * r[1] + gamma**2 * r[2] + ..."


@checker("Exercise 1.1", "discounted_return")
def check_discounted_return(fn: Callable[[Any, float], float]) -> int:
    """Check ``fn(rewards, gamma) -> G_0 = sum_t gamma**t * rewards[t]``."""
    cases = [
        ([1.0, 1.0, 1.0], 0.5, "three rewards of 1 with gamma 0.5"),
        ([0.0, 0.0, 10.0], 0.9, "a reward of 10 two steps ahead"),
        ([5.0, -1.0], 0.0, "gamma = 0: only the first reward counts"),
        ([1.0, 2.0, 3.0], 1.0, "gamma = 1: the plain sum"),
        ([3.0, 0.0, 1.0], 0.5, "rewards that differ"),
        ([], 0.9, "no rewards at all"),
    ]
    rng = np.random.default_rng(1)
    for _ in range(5):
        r = rng.normal(size=int(rng.integers(2, 30)))
        cases.append((r.tolist(), float(rng.uniform(0.1, 0.95)), "random rewards"))
    for rewards, gamma, label in cases:
        got, _ = call(fn, list(rewards), gamma, names=("rewards", "gamma"))
        if got is None and not rewards:
            fail(
                "for an empty list of rewards your function returned None; no "
                "rewards means a return of 0.0 (start the sum at 0.0 and return it)"
            )
        what = f"discounted_return({rewards[:4]}{'...' if len(rewards) > 4 else ''}, "
        what += f"gamma={gamma:.2f}) ({label})"
        got = as_array(got, what, ())
        compare(
            got, _discounted(rewards, gamma), what, _return_hint(got, rewards, gamma)
        )
    return len(cases)


def _to_go(r: np.ndarray, gamma: float) -> np.ndarray:
    return np.array([_discounted(r[t:], gamma) for t in range(r.size)])


def _to_go_hint(got: np.ndarray, r: np.ndarray, gamma: float) -> str:
    want = _to_go(r, gamma)
    if r.size > 1 and _matches(got, want[::-1]):
        return (
            "Your array is reversed: G[0] must be the return from the FIRST step. "
            "Collecting values while walking backwards gives [G_{T-1}, ..., G_0]; "
            "reverse the list at the end, or write G[t] directly into an array."
        )
    forward = np.array([_discounted(r[t::-1], gamma) for t in range(r.size)])
    if r.size > 1 and _matches(got, forward):
        return (
            "Your G[t] sums the rewards BEFORE t (a recursion G = r + gamma * G run "
            "forwards). Work backwards: G[t] = r[t] + gamma * G[t+1], starting "
            "after the last step with G = 0."
        )
    return "Work backwards: G[t] = r[t] + gamma * G[t+1], with G after the end 0."


@checker("Exercise 1.2", "returns_to_go")
def check_returns_to_go(fn: Callable[[Any, float], Any]) -> int:
    """Check ``fn(rewards, gamma) -> G`` with ``G[t] = sum_k gamma**k rewards[t+k]``."""
    cases = [([1.0, 0.0, 2.0], 0.5), ([0.0, 0.0, 10.0], 0.9), ([2.0], 0.3)]
    rng = np.random.default_rng(2)
    for _ in range(5):
        r = rng.normal(size=int(rng.integers(2, 25)))
        cases.append((r.tolist(), float(rng.uniform(0.1, 0.95))))
    for rewards, gamma in cases:
        r = np.asarray(rewards)
        got, _ = call(fn, list(rewards), gamma, names=("rewards", "gamma"))
        what = f"returns_to_go({rewards[:3]}..., gamma={gamma:.2f})"
        got = as_array(got, what, (r.size,))
        compare(got, _to_go(r, gamma), what, _to_go_hint(got, r, gamma))
    return len(cases)


# ------------------------------------------------------------------- chapter 2
def _pair(got: Any, what: str) -> tuple[Any, Any]:
    if not isinstance(got, (tuple, list)) or len(got) != 2:
        fail(f"{what}: return the pair (P_pi, r_pi), got {type(got).__name__}")
    return got[0], got[1]


@checker("Exercise 2.1", "policy_model")
def check_policy_model(fn: Callable[[Any, Any, Any], tuple[Any, Any]]) -> int:
    """Check ``fn(P, R, pi) -> (P_pi, r_pi)``, the Markov chain a policy induces:
    ``P_pi[s, s'] = sum_a pi[s, a] P[s, a, s']`` and
    ``r_pi[s] = sum_a pi[s, a] R[s, a]``.
    """
    rng = np.random.default_rng(3)
    n = 0
    for S, A in [(2, 2), (3, 2), (5, 3), (6, 4)]:
        mdp = _random_mdp(rng, S, A, 0.9)
        pi = rng.random((S, A))
        pi /= pi.sum(axis=1, keepdims=True)
        got, _ = call(fn, mdp.P, mdp.R, pi, names=("P", "R", "pi"))
        P_pi, r_pi = _pair(got, f"policy_model for S={S}, A={A}")
        P_pi = as_array(P_pi, f"P_pi for S={S}, A={A}", (S, S))
        want_P, want_r = mdp.policy_model(pi)
        hint = "Weight P[s, a, :] by pi[s, a] and sum over the actions a."
        if _matches(P_pi, mdp.P.mean(axis=1)):
            hint = "You averaged over actions equally; weight each by pi[s, a]."
        elif _matches(P_pi, want_P.T):
            hint = "P_pi is transposed: row s must hold the next-state probabilities."
        compare(P_pi, want_P, f"P_pi for S={S}, A={A}", hint)
        r_pi = as_array(r_pi, f"r_pi for S={S}, A={A}", (S,))
        hint = "Weight R[s, a] by pi[s, a] and sum over the actions a."
        if _matches(r_pi, mdp.R.mean(axis=1)):
            hint = "You averaged over actions equally; weight each by pi[s, a]."
        compare(r_pi, want_r, f"r_pi for S={S}, A={A}", hint)
        n += 2
    return n


@checker("Exercise 2.2", "n_step_distribution")
def check_n_step_distribution(fn: Callable[[Any, int, int], Any]) -> int:
    """Check ``fn(P_pi, start, n) -> d`` with ``d[s] = Pr(s_n = s | s_0 = start)``."""
    rng = np.random.default_rng(4)
    n_checks = 0
    for S in (2, 4, 7):
        M = rng.random((S, S))
        M /= M.sum(axis=1, keepdims=True)
        for start, n in [(0, 0), (S - 1, 1), (1 % S, 5)]:
            got, _ = call(fn, M, start, n, names=("P_pi", "start", "n"))
            what = f"distribution after n={n} steps from state {start}"
            got = as_array(got, what, (S,))
            one_hot = np.eye(S)[start]
            hint = (
                "Start from the one-hot vector of `start` and multiply by P_pi on "
                "the right n times (d_{t+1} = d_t P_pi)."
            )
            if n and _matches(got, np.linalg.matrix_power(M, n) @ one_hot):
                hint = (
                    "You multiplied on the wrong side (P_pi @ d): the distribution "
                    "is a row vector, d_{t+1} = d_t @ P_pi."
                )
            elif _matches(got, one_hot @ np.linalg.matrix_power(M, n + 1)) or (
                n and _matches(got, one_hot @ np.linalg.matrix_power(M, n - 1))
            ):
                hint = "Off by one step: n = 0 must return the one-hot start vector."
            compare(got, one_hot @ np.linalg.matrix_power(M, n), what, hint)
            n_checks += 1
    return n_checks


# ------------------------------------------------------------------- chapter 3
_SINGULAR_HINT = (
    "with gamma = 1 the terminal states' rows make I - P_pi singular (an absorbing "
    "state's row of P_pi is its own one-hot vector, so that row of I - P_pi is all "
    "zeros). Their values are 0 by definition: solve the system over the "
    "non-terminal states only, live = ~terminal, "
    "(I - P_pi[live][:, live]) V[live] = r_pi[live], and set V[terminal] = 0."
)


def _evaluation_cases(rng: np.random.Generator) -> list[tuple[TabularMDP, Any, str]]:
    cases = []
    for S, A, gamma in [(2, 2, 0.5), (4, 3, 0.9), (6, 2, 0.99)]:
        mdp = _random_mdp(rng, S, A, gamma)
        pi = rng.random((S, A))
        cases.append((mdp, pi / pi.sum(axis=1, keepdims=True), f"S={S}, gamma={gamma}"))
    ends = np.arange(5) >= 3
    mdp = _random_mdp(rng, 5, 2, 0.9, terminal=ends)
    cases.append((mdp, uniform_random_policy(mdp), "gamma=0.9 with terminal states"))
    mdp = example_4_1().to_mdp(1.0)
    cases.append((mdp, uniform_random_policy(mdp), "Example 4.1 (gamma = 1)"))
    return cases


@checker("Exercise 3.1", "evaluate_policy")
def check_policy_evaluation(fn: Callable[..., Any]) -> int:
    """Check ``fn(P, R, gamma, pi, terminal) -> V^pi``, the exact values of a
    stochastic policy (one linear solve), including a ``gamma = 1`` episodic case
    (Sutton & Barto's Example 4.1) where terminal states must be left out of it."""
    cases = _evaluation_cases(np.random.default_rng(5))
    for mdp, pi, label in cases:
        args = (mdp.P, mdp.R, mdp.gamma, pi, mdp.terminal_mask)
        try:
            got, _ = call(fn, *args, names=("P", "R", "gamma", "pi", "terminal"))
        except _StudentError as err:
            if mdp.gamma == 1 and ("LinAlgError" in str(err) or "ingular" in str(err)):
                fail(f"V^pi for {label}: {err}. {_SINGULAR_HINT}")
            raise
        what = f"V^pi for {label}"
        got = as_array(got, what, (mdp.n_states,))
        want = policy_evaluation(mdp, pi)
        hint = "Solve (I - gamma P_pi) V = r_pi with np.linalg.solve."
        if mdp.gamma == 1:
            hint = "With gamma = 1, " + _SINGULAR_HINT
        elif np.all(np.isfinite(got)) and np.max(np.abs(got - want)) < 0.1 * (
            1 + np.max(np.abs(want))
        ):
            hint = (
                "Close, but not exact: the exercise asks for the exact solution of "
                "the linear system (np.linalg.solve), not a fixed number of sweeps "
                "of iterative evaluation, which is still off where gamma is near 1."
            )
        compare(got, want, what, hint, atol=1e-8)
    return len(cases)


def _backup_hint(got: np.ndarray, mdp: TabularMDP, V: np.ndarray) -> str:
    Q = mdp.R + mdp.gamma * np.einsum("sat,t->sa", mdp.P, V)
    if _matches(got, Q.mean(axis=1)):
        return (
            "That is the average over actions (the random policy's backup); the "
            "optimality backup takes the best action in each state."
        )
    if _matches(got, (mdp.R + np.einsum("sat,t->sa", mdp.P, V)).max(axis=1)):
        return "The next state's value must be discounted by gamma."
    if _matches(got, mdp.R.max(axis=1) + mdp.gamma * V):
        return "Average V over the next states with P[s, a, :] for each action."
    return (
        "For every pair (s, a): R[s, a] plus gamma times the expected value of the "
        "next state under P[s, a, :]; then the best action of each state."
    )


@checker("Exercise 3.2", "bellman_backup")
def check_bellman_backup(fn: Callable[[Any, Any, float, Any], Any]) -> int:
    """Check ``fn(P, R, gamma, V) -> T V`` with
    ``(T V)(s) = max_a [R[s, a] + gamma * sum_s' P[s, a, s'] V[s']]``."""
    rng = np.random.default_rng(6)
    n = 0
    for S, A, gamma in [(2, 3, 0.9), (3, 4, 0.5), (8, 3, 0.99), (4, 4, 0.8)]:
        mdp = _random_mdp(rng, S, A, gamma)
        V = rng.normal(size=S)
        got, _ = call(fn, mdp.P, mdp.R, gamma, V, names=("P", "R", "gamma", "V"))
        what = f"one backup for S={S}, A={A}"
        arr = np.asarray(got) if got is not None else None
        if arr is not None and arr.shape == (S, A):
            fail(
                f"{what}: return one value per state, shape ({S},), not the "
                f"{arr.shape} action values: the backup keeps the best action of "
                "each state"
            )
        if arr is not None and arr.shape == (A,) and A != S:
            fail(
                f"{what}: got shape ({A},): the max must run over the actions of "
                "each state, not over the states"
            )
        got = as_array(got, what, (S,))
        compare(got, bellman_optimality(mdp, V), what, _backup_hint(got, mdp, V))
        n += 1
    return n


def _slow_tail_mdp(gamma: float = 0.9, S: int = 10) -> TabularMDP:
    """States 0..S-2 absorb with reward 0 at once; state S-1 loops with reward 1.

    Only the last state's value moves, by gamma**k at sweep k, so the stopping
    rule max |change| < tol leaves an error of at most tol * gamma / (1 - gamma)
    and meets that bound almost exactly: a rule that looks only at state 0, at the
    mean change, or uses a looser tolerance stops too early and misses it.
    """
    P = np.zeros((S, 2, S))
    P[np.arange(S), :, np.arange(S)] = 1.0
    R = np.zeros((S, 2))
    R[-1] = 1.0
    return TabularMDP(P, R, gamma)


def _early_stop_hint(mdp: TabularMDP, got: np.ndarray, tol: float) -> str:
    """Name the stopping rule that reproduces ``got``, if a common wrong one does."""
    run = value_iteration(mdp, tol=1e-13, max_iter=10_000, record=True)
    changes = np.abs(np.diff(run.history, axis=0))  # (sweeps, S)
    at_state_0 = (
        "you stopped when state 0 stopped changing; stop only when the change of "
        "EVERY state is below tol (the largest change, np.max(np.abs(new - V)))"
    )
    on_mean = (
        "you stopped on the mean change; the mean hides one state that still "
        "moves: stop on the largest change, np.max(np.abs(new - V))"
    )
    loose = (
        "you stopped too early: use the tolerance you were given (the largest "
        "change must be below tol itself)"
    )
    rules = {
        at_state_0: changes[:, 0] < tol,
        on_mean: changes.mean(axis=1) < tol,
        loose: changes.max(axis=1) < 10 * tol,
    }
    for hint, stop in rules.items():
        k = int(np.argmax(stop)) + 1 if stop.any() else None
        if k is not None and (
            _matches(got, run.history[k]) or _matches(got, run.history[k - 1])
        ):
            return hint
    return "Repeat the backup until the largest change over all states is below tol."


@checker("Exercise 3.3", "my_value_iteration")
def check_value_iteration(fn: Callable[[Any, Any, float, float], Any]) -> int:
    """Check ``fn(P, R, gamma, tol) -> V``: stopping when no state changes by
    ``tol`` or more leaves ``max_s |V_{k+1}(s) - v*(s)| <= tol * gamma / (1 - gamma)``
    (and ``tol / (1 - gamma)`` for the previous iterate ``V_k``, also accepted).

    One case is built so that these bounds are nearly tight; a stopping test on one
    state, on the mean change, or a looser tolerance stops too early there."""
    rng = np.random.default_rng(7)
    cases = [
        (_random_mdp(rng, S, A, g), 1e-6)
        for S, A, g in [(3, 2, 0.5), (5, 3, 0.9), (10, 4, 0.95)]
    ]
    cases.append((_slow_tail_mdp(), 1e-4))
    for mdp, tol in cases:
        S, A, gamma = mdp.n_states, mdp.n_actions, mdp.gamma
        got, _ = call(fn, mdp.P, mdp.R, gamma, tol, names=("P", "R", "gamma", "tol"))
        what = f"v* for S={S}, A={A}, gamma={gamma}, tol={tol:g}"
        got = as_array(got, what, (S,))
        bound = tol / (1 - gamma)
        compare(
            got,
            value_iteration(mdp, tol=1e-13).V,
            what,
            _early_stop_hint(mdp, got, tol),
            atol=bound * (1 + 1e-9) + 1e-12,
        )
    return len(cases)
