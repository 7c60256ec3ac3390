"""Exercise checkers for chapter 8, the CS229 inverted pendulum.

Each ``check_*(student_fn)`` runs the student's version of one assignment function on
small hand-made models (through :func:`rlbook.checks._common.call`: on copies, with a
time limit), compares it with :mod:`rlbook.model_based` and prints one line on
success. A wrong answer raises :class:`~rlbook.checks._common.CheckFailed` with a
hint about the mistake made: the checkers compute the common wrong variants on the
same input and name the one the answer matches. An unattempted exercise gets one
"not attempted yet" line.

:func:`check_learner` runs the student's five functions together in the
assignment's loop and compares the run with :func:`rlbook.model_based.run_cs229`.
"""

from __future__ import annotations

import copy
import functools
from collections.abc import Callable
from typing import Any

import numpy as np

from rlbook import model_based as ref
from rlbook.checks._common import as_array, call, checker, compare, fail
from rlbook.stats import moving_average

__all__ = [
    "check_choose_action",
    "check_initialize_mdp_data",
    "check_learner",
    "check_plateau_stop",
    "check_tolerance_run",
    "check_update_mdp_transition_counts_reward_counts",
    "check_update_mdp_transition_probs_reward",
    "check_update_mdp_value",
]

_KEYS = ("transition_counts", "transition_probs", "reward_counts", "reward", "value")

# (state, action, new_state, reward) on a 4-state model; state 3 plays "failure".
_TRANSITIONS = [
    (0, 1, 1, 0),
    (1, 1, 2, 0),
    (2, 0, 3, -1),
    (0, 1, 2, 0),
    (0, 1, 1, 0),
    (1, 0, 3, -1),
    (2, 0, 1, 0),
]


def _data(num_states: int, seed: int = 0) -> dict[str, Any]:
    return ref.initialize_mdp_data(num_states, np.random.default_rng(seed))


def _observed(transitions=_TRANSITIONS, num_states: int = 4) -> dict[str, Any]:
    data = _data(num_states)
    for s, a, s2, r in transitions:
        ref.update_mdp_transition_counts_reward_counts(data, s, a, s2, r)
    return data


def _updated(got: Any, given: dict[str, Any]) -> dict[str, Any]:
    """The model after an update: the returned dict if the function returned one
    (a correct variant), else the dict it was given and changed in place."""
    return got if isinstance(got, dict) else given


def _need_keys(data: Any, what: str) -> dict[str, Any]:
    if data is None:
        fail(f"{what}: your function returned None; did you forget `return`?")
    if not isinstance(data, dict):
        fail(f"{what}: return a dict of arrays, got {type(data).__name__}")
    for key in _KEYS:
        if key not in data:
            fail(f"{what}: the dict has no key {key!r}")
    return data


# ------------------------------------------------------------- Exercise 8.1
@checker("Exercise 8.1", "initialize_mdp_data")
def check_initialize_mdp_data(student_fn: Callable[..., dict]) -> int:
    """``initialize_mdp_data(num_states, rng)``: shapes, uniform P, zero counts and
    rewards, values in ``[0, 0.1)`` drawn from ``rng``."""
    n = 5
    data, _ = call(student_fn, n, np.random.default_rng(1), mutates=True)
    data = _need_keys(data, f"initialize_mdp_data({n}, rng)")
    shapes = {
        "transition_counts": (n, n, 2),
        "transition_probs": (n, n, 2),
        "reward_counts": (n, 2),
        "reward": (n,),
        "value": (n,),
    }
    for key, shape in shapes.items():
        as_array(data[key], f"{key} for {n} states", shape)
    if not np.allclose(data["transition_probs"], 1.0 / n):
        fail("every transition probability should start at 1 / num_states")
    for key in ("transition_counts", "reward_counts", "reward"):
        if np.any(np.asarray(data[key]) != 0):
            fail(f"{key} should start at zero: nothing has been observed yet")
    value = np.asarray(data["value"], dtype=float)
    if np.any(value < 0) or np.any(value >= 0.1):
        fail("initial values should be small random numbers in [0, 0.1)")
    again, _ = call(student_fn, n, np.random.default_rng(1), mutates=True)
    other, _ = call(student_fn, n, np.random.default_rng(2), mutates=True)
    if not np.array_equal(_need_keys(again, "a second call")["value"], value):
        fail("the same rng seed should give the same values: draw them from rng")
    if np.array_equal(_need_keys(other, "a third call")["value"], value):
        fail("different rng seeds gave the same values: draw them from rng")
    want = np.random.default_rng(1).random(n) * 0.1
    compare(
        value,
        want,
        "value",
        "draw all of them at once, rng.random(num_states) * 0.1, so that your "
        "learner makes the same random draws as rlbook's",
        atol=1e-15,
    )
    return 8


# ------------------------------------------------------------- Exercise 8.2
_TIE_HINT = (
    "on a tie use `0 if rng.random() < 0.5 else 1` (one draw from the rng passed "
    "in, not np.random) and count as a tie |q0 - q1| <= mb.TIE_TOLERANCE"
)


def _q(state: int, data: dict[str, Any]) -> tuple[float, float]:
    P, V = data["transition_probs"], data["value"]
    return float(P[state, :, 0] @ V), float(P[state, :, 1] @ V)


def _wrong_choices(state: int, data: dict[str, Any]) -> list[tuple[int, str]]:
    """What each common mistake picks in a clear-cut ``state`` (no tie)."""
    P, V, R = data["transition_probs"], data["value"], data["reward"]
    q0, q1 = _q(state, data)
    wrong = []
    for g in (0.995, 1.0):
        r0, r1 = (float(P[state, :, a] @ (R + g * V)) for a in (0, 1))
        if abs(r0 - r1) > ref.TIE_TOLERANCE:
            wrong.append(
                (
                    0 if r0 > r1 else 1,
                    "you compared sum_s' P(s'|s,a) (R(s') + gamma V(s')); compare "
                    "sum_s' P(s'|s,a) V(s') only: V(s') = R(s') + ... already holds "
                    "the reward of s', so adding R counts it twice",
                )
            )
    reach = [np.max(np.where(P[state, :, a] > 0, V, -np.inf)) for a in (0, 1)]
    if reach[0] != reach[1]:
        wrong.append(
            (
                int(reach[1] > reach[0]),
                "you chose the action that can reach the best state; compare the "
                "expected next values sum_s' P(s'|s,a) V(s') (the probabilities "
                "weigh each next state)",
            )
        )
    wrong.append(
        (
            1 if q0 > q1 else 0,
            "you chose the action with the smaller expected next value (argmin, "
            "or the comparison the wrong way round); choose the better action, "
            "the larger sum_s' P(s'|s,a) V(s')",
        )
    )
    return wrong


def _clear_model() -> dict[str, Any]:
    """Three clear-cut states, each isolating one mistake: in state 1 only argmin
    is wrong, in state 0 "the best reachable state" misleads, in state 2 adding
    R(s') inside the sum flips the choice (R != 0)."""
    data = _data(4)
    data["value"][:] = [1.0, 1.5, 0.0, 1.2]
    data["reward"][:] = [0.0, 0.0, 0.0, -1.0]
    P = data["transition_probs"]
    P[:] = 0.0
    P[0, :, 0] = [1.0, 0.0, 0.0, 0.0]  # action 0: surely V = 1.0
    P[0, :, 1] = [0.0, 0.5, 0.5, 0.0]  # action 1: 1.5 or 0, expected 0.75
    P[1, :, 0] = [0.0, 0.0, 1.0, 0.0]  # expected 0.0
    P[1, :, 1] = [0.0, 1.0, 0.0, 0.0]  # expected 1.5
    P[2, :, 0] = [0.0, 0.0, 0.0, 1.0]  # V = 1.2, but R = -1 on entering
    P[2, :, 1] = [1.0, 0.0, 0.0, 0.0]  # V = 1.0, R = 0
    P[3, :, 0] = P[3, :, 1] = 0.25  # uniform rows: an exact tie
    return data


def _tie_model() -> tuple[dict[str, Any], dict[int, str]]:
    """A 14-state model with exact ties, near ties (1e-16), close calls (1e-7,
    a tie for np.isclose) and clear choices."""
    data = _data(14)
    V = data["value"]
    V[:] = np.linspace(0.1, 1.3, 14)
    V[1] = V[0] + 1e-16  # a near tie: rounding-sized difference (~1e-16)
    V[13] = V[12] + 1e-7  # a close call: a real difference, np.isclose's tie
    P = data["transition_probs"]
    kinds = {}
    for s in (2, 3, 4, 5):  # both rows uniform: an exact tie
        kinds[s] = "exact tie"
    for s, (a, b) in zip((6, 7), [(0, 1), (1, 0)], strict=True):
        P[s] = 0.0
        P[s, a, 0] = P[s, b, 1] = 1.0  # V[0] against V[1]: a 1e-16 "difference"
        kinds[s] = "near tie (the two expected values differ by 1e-16)"
    for s, (a, b) in zip((8, 9), [(12, 13), (13, 12)], strict=True):
        P[s] = 0.0
        P[s, a, 0] = P[s, b, 1] = 1.0
        kinds[s] = (
            "clear choice: the expected values differ by 1e-7, more than "
            "mb.TIE_TOLERANCE (np.isclose would call it a tie)"
        )
    for s, (a, b) in zip((10, 11), [(11, 2), (3, 10)], strict=True):
        P[s] = 0.0
        P[s, a, 0] = P[s, b, 1] = 1.0
        kinds[s] = "clear choice"
    return data, kinds


def _choose(fn: Callable, state: int, data: dict, rng: np.random.Generator):
    """Call the student's choose_action; returns (action, the rng after)."""
    got, (_, after, rng_after) = call(
        fn, state, data, rng, names=("state", "mdp_data", "rng"), mutates=True
    )
    for key in _KEYS:
        if not np.array_equal(after[key], data[key]):
            fail(f"choose_action changed mdp_data[{key!r}]; it should only read it")
    if isinstance(got, (bool, np.bool_)) or got not in (0, 1):
        fail(f"choose_action must return the action 0 or 1, got {got!r}")
    return int(got), rng_after


@checker("Exercise 8.2", "choose_action")
def check_choose_action(student_fn: Callable[..., int]) -> int:
    """``choose_action(state, mdp_data, rng)``: the action with the larger expected
    next value ``sum_s' P(s'|s,a) V(s')``, ties broken at random.

    Clear-cut states (one where the best reachable state misleads, one where adding
    ``R(s')`` inside the sum flips the choice) each get the hint of the mistake the
    answer matches; then the frequency of each action on an exact tie; then the
    actions are compared call by call with :func:`rlbook.model_based.choose_action`
    on a shared seeded generator, over exact ties, near ties (1e-16), close calls
    (1e-7) and clear choices: only the same draw (``rng.random() < 0.5``) and the same
    tolerance (:data:`rlbook.model_based.TIE_TOLERANCE`) give the same sequence, and
    so the same run as ``run_cs229`` in the chapter.
    """
    data = _clear_model()
    for state in (1, 0, 2):
        want = ref.choose_action(state, data, np.random.default_rng(0))
        for seed in range(3):
            got, _ = _choose(student_fn, state, data, np.random.default_rng(seed))
            if got == want:
                continue
            hint = next(h for a, h in _wrong_choices(state, data) if a == got)
            q0, q1 = _q(state, data)
            fail(
                f"in state {state} (expected next values {q0:.3g} for action 0, "
                f"{q1:.3g} for action 1) the better action is {want}, got {got}: "
                f"{hint}"
            )
    rng = np.random.default_rng(0)
    picks = []
    for _ in range(400):  # state 3 keeps uniform rows: an exact tie
        action, rng = _choose(student_fn, 3, data, rng)
        picks.append(action)
    ones = sum(picks)
    if ones in (0, 400):
        fail(
            f"on an exact tie choose_action returned {picks[0]} all 400 times; break "
            "ties at random with rng (np.argmax always picks 0)"
        )
    if not 140 <= ones <= 260:
        fail(f"on an exact tie action 1 came {ones} times in 400; expected about half")
    model, kinds = _tie_model()
    order = np.random.default_rng(7).choice(sorted(kinds), size=120).tolist()
    for seed in range(3):
        mine, theirs = np.random.default_rng(seed), np.random.default_rng(seed)
        for n_call, state in enumerate(order, start=1):
            got, mine = _choose(student_fn, state, model, mine)
            want = ref.choose_action(state, model, theirs)
            if got != want:
                fail(
                    f"with np.random.default_rng({seed}) your action at call "
                    f"{n_call} (state {state}, a {kinds[state]}) was {got}, "
                    f"mb.choose_action gives {want} on the same generator: "
                    f"{_TIE_HINT}"
                )
    return 4


# ------------------------------------------------------------- Exercise 8.3
def _count(fn: Callable, data: dict, transition: tuple) -> dict[str, Any]:
    got, (after, *_) = call(
        fn,
        data,
        *transition,
        names=("mdp_data", "state", "action", "new_state", "reward"),
        mutates=True,
    )
    return _need_keys(_updated(got, after), "after one transition")


def _layout_probe(student_fn: Callable) -> None:
    """One transition whose indices are all 0 or 1, so any index order runs; find
    where the count went."""
    s, a, s2 = 0, 0, 1
    data = _count(student_fn, _data(4), (s, a, s2, 0))
    counts = np.asarray(data["transition_counts"], dtype=float)
    if counts[s, s2, a] == 1 and counts.sum() == 1:
        return
    for name, index in [
        ("[state, action, new_state]", (s, a, s2)),
        ("[new_state, state, action]", (s2, s, a)),
        ("[action, state, new_state]", (a, s, s2)),
    ]:
        if counts[index] == 1 and counts.sum() == 1:
            fail(
                f"for the transition state {s}, action {a} -> new_state {s2} you "
                f"counted at transition_counts{name}; the layout is "
                "transition_counts[state, new_state, action]"
            )
    fail(
        f"after the transition state {s}, action {a} -> new_state {s2}, "
        f"transition_counts[{s}, {s2}, {a}] should be 1 and every other entry 0; "
        f"got {counts.sum():g} in all"
    )


@checker("Exercise 8.3", "update_mdp_transition_counts_reward_counts")
def check_update_mdp_transition_counts_reward_counts(
    student_fn: Callable[..., None],
) -> int:
    """``update_mdp_transition_counts_reward_counts(mdp_data, s, a, s_next, r)``:
    counts of ``(s, s_next, a)``, visits and -1 rewards of ``s_next``. The function
    may update ``mdp_data`` in place or return the updated dict."""
    _layout_probe(student_fn)
    data = _data(4)
    before = copy.deepcopy(data)
    for transition in _TRANSITIONS:
        data = _count(student_fn, data, transition)
    expected = _observed()
    compare(
        data["transition_counts"],
        expected["transition_counts"],
        "transition_counts after 7 transitions",
        "add 1 at [state, new_state, action] per transition",
    )
    visits, fails = expected["reward_counts"][:, 1], expected["reward_counts"][:, 0]
    got = as_array(data["reward_counts"], "reward_counts", (4, 2))
    if np.array_equal(got[:, ::-1], expected["reward_counts"]):
        fail(
            "the two columns of reward_counts are swapped: column 0 counts the -1 "
            "rewards, column 1 the visits"
        )
    by_state = np.bincount([s for s, *_ in _TRANSITIONS], minlength=4)
    if np.array_equal(got[:, 1], by_state):
        fail(
            "reward_counts[:, 1] counted the state you left; count the visit to "
            "new_state (the reward is credited to the state entered)"
        )
    if not np.array_equal(got[:, 1], visits):
        fail(
            f"reward_counts[:, 1] should count visits to each new_state: expected "
            f"{visits.tolist()}, got {got[:, 1].tolist()}"
        )
    if not np.array_equal(got[:, 0], fails):
        fail(
            f"reward_counts[:, 0] should count -1 rewards on entering each new_state: "
            f"expected {fails.tolist()}, got {got[:, 0].tolist()}"
        )
    for key in ("transition_probs", "reward", "value"):
        if not np.array_equal(data[key], before[key]):
            fail(f"{key} must not change per step, only when the pole falls")
    return 5


# ------------------------------------------------------------- Exercise 8.4
def _estimate(fn: Callable, data: dict) -> dict[str, Any]:
    got, (after,) = call(fn, data, names=("mdp_data",), mutates=True)
    return _need_keys(_updated(got, after), "after the update")


@checker("Exercise 8.4", "update_mdp_transition_probs_reward")
def check_update_mdp_transition_probs_reward(student_fn: Callable[..., None]) -> int:
    """``update_mdp_transition_probs_reward(mdp_data)``: maximum-likelihood P for
    tried pairs, uniform rows kept for untried ones, mean reward for visited
    states (in place or returned)."""
    data = _estimate(student_fn, _observed())
    expected = _observed()
    ref.update_mdp_transition_probs_reward(expected)
    P = as_array(data["transition_probs"], "transition_probs", (4, 4, 2))
    R = as_array(data["reward"], "reward", (4,))
    if np.isnan(P).any() or np.isnan(R).any():
        fail(
            "NaN in the model: a 0 / 0 for a state or pair never seen. Estimate only "
            "where the count is > 0 (the source text's code tests == 0)"
        )
    if np.allclose(P, 1 / 4):
        fail(
            "transition_probs did not change at all: is the update unreachable (for "
            "example indented under a `continue`)?"
        )
    for s, a in [(0, 1), (1, 0), (1, 1), (2, 0)]:
        compare(
            P[s, :, a],
            expected["transition_probs"][s, :, a],
            f"P[{s}, :, {a}]",
            "a tried pair's row is counts / total: transition_counts[s, :, a] / "
            "transition_counts[s, :, a].sum()",
            atol=1e-12,
        )
    for s, a in [(0, 0), (2, 1), (3, 0), (3, 1)]:
        if not np.allclose(P[s, :, a], 0.25):
            fail(
                f"(state {s}, action {a}) was never tried: its row should stay "
                f"uniform (0.25 each), got {np.round(P[s, :, a], 3).tolist()}"
            )
    if R[3] > 0:
        fail(
            "R(3) should be -1 (every entry into state 3 gave -1): check the sign; "
            "reward_counts[:, 0] counts -1 rewards, so R = -count / visits"
        )
    compare(R, expected["reward"], "reward", "R(s) = -(-1 rewards) / visits")
    start = _observed()
    start["reward"][0] = -0.5  # never entered: must keep its reward
    data = _estimate(student_fn, start)
    if data["reward"][0] != -0.5:
        fail("state 0 was never entered: its reward must be left unchanged")
    return 6


# ------------------------------------------------------------- Exercise 8.5
def _random_model(seed: int, n: int = 6) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    data = ref.initialize_mdp_data(n, rng)
    P = rng.random((n, n, 2)) ** 3
    data["transition_probs"][:] = P / P.sum(axis=1, keepdims=True)
    data["reward"][:] = -(rng.random(n) < 0.3).astype(float)
    return data


def _fixed_point(data: dict[str, Any], gamma: float) -> np.ndarray:
    star = copy.deepcopy(data)
    ref.update_mdp_value(star, 1e-13, gamma)
    return star["value"]


def _shifted(seed: int, gamma: float, shift: float) -> dict[str, Any]:
    """A random model warm-started at its fixed point plus ``shift``: every sweep
    moves the values towards it (up for a negative shift, down for a positive)."""
    data = _random_model(seed)
    data["value"][:] = _fixed_point(data, gamma) + shift
    return data


def _sweeps(data: dict, tol: float, gamma: float, *, stop, backup=None, one=False):
    """Value iteration with a chosen stopping rule or backup (the variants)."""
    P, R = data["transition_probs"], data["reward"]
    V = np.array(data["value"], dtype=float)
    for sweep in range(1, 100_001):
        if backup is None:
            new = R + gamma * np.einsum("ska,k->sa", P, V).max(axis=1)
        else:
            new = backup(P, R, V, gamma)
        done = stop(new, V, tol, gamma) or one
        V = new
        if done:
            return V, sweep == 1
    return V, False


def _gauss_seidel(P, R, V, gamma):
    V = V.copy()
    for s in range(V.size):
        V[s] = R[s] + gamma * max(P[s, :, 0] @ V, P[s, :, 1] @ V)
    return V


def _r_inside(P, R, V, gamma):
    return np.einsum("ska,k->sa", P, R + gamma * V).max(axis=1)


def _max_abs(new, V, tol, gamma):
    return np.max(np.abs(new - V)) < tol


_VARIANTS = [
    (
        "no_abs",
        {"stop": lambda new, V, tol, g: np.max(new - V) < tol},
        "your stopping test misses abs(): max(new - V) < tolerance stops at once "
        "when the values go down; use max(abs(new - V)) < tolerance",
    ),
    (
        "one_sweep",
        {"stop": _max_abs, "one": True},
        "these are the values after one sweep: repeat sweeps until no value "
        "changes by tolerance (a while loop), then store and return",
    ),
    (
        "cold",
        {"stop": _max_abs, "cold": True},
        "warm-start from mdp_data['value'] (do not start from zeros)",
    ),
    (
        "gauss_seidel",
        {"stop": _max_abs, "backup": _gauss_seidel},
        "you updated V in place, state by state (Gauss-Seidel): compute the whole "
        "new vector from the previous sweep's values, then replace",
    ),
    (
        "r_inside",
        {"stop": _max_abs, "backup": _r_inside},
        "R(s) goes outside the sum: V(s) = R(s) + gamma max_a sum_s' P(s'|s,a) "
        "V(s'), not max_a sum_s' P(s'|s,a) (R(s') + gamma V(s'))",
    ),
    (
        "l2",
        {"stop": lambda new, V, tol, g: np.linalg.norm(new - V) < tol},
        "your stopping test uses the Euclidean norm of the change; use the largest "
        "change, max(abs(new - V)) < tolerance",
    ),
    (
        "strict_tol",
        {"stop": lambda new, V, tol, g: np.max(np.abs(new - V)) < tol * (1 - g) / g},
        "you stopped at a change below tolerance * (1 - gamma) / gamma (the bound "
        "that guarantees V within tolerance of the fixed point); the assignment, "
        "and the one-sweep rule, compare the change itself with tolerance",
    ),
]


def _diagnose(start: dict, V: np.ndarray, tol: float, gamma: float, case: str):
    """Name the variant the student's values match, or report the difference."""
    for _, kwargs, hint in _VARIANTS:
        kwargs = dict(kwargs)
        data = copy.deepcopy(start)
        if kwargs.pop("cold", False):
            data["value"][:] = 0.0
        want, _ = _sweeps(data, tol, gamma, **kwargs)
        if np.allclose(V, want, rtol=0, atol=1e-9):
            fail(f"{case}: {hint}")
    if np.allclose(V, start["value"], rtol=0, atol=0):
        fail(
            f"{case}: mdp_data['value'] did not change: store the result of value "
            "iteration in mdp_data['value']"
        )
    expected = copy.deepcopy(start)
    ref.update_mdp_value(expected, tol, gamma)
    compare(V, expected["value"], f"{case}: values", atol=1e-9)


def _value_case(fn: Callable, start: dict, tol: float, gamma: float, case: str):
    got, (after, *_) = call(
        fn,
        start,
        tol,
        gamma,
        names=("mdp_data", "tolerance", "gamma"),
        mutates=True,
    )
    if isinstance(got, np.ndarray) or not isinstance(got, (bool, np.bool_)):
        fail(
            f"{case}: return True or False (whether the first sweep converged), got "
            f"{got!r:.60}; store the values in mdp_data['value']"
        )
    V = as_array(after["value"], "mdp_data['value']", (start["value"].size,))
    expected = copy.deepcopy(start)
    want = ref.update_mdp_value(expected, tol, gamma)
    if not np.allclose(V, expected["value"], rtol=0, atol=1e-9):
        _diagnose(start, V, tol, gamma, case)
    if bool(got) != want:
        fail(f"{case}: expected {want}, got {bool(got)}")


def _two_sweep_model(gamma: float, tol: float) -> dict[str, Any]:
    """Value iteration from the stored values takes exactly 2 sweeps: from ``V* +
    c`` a sweep changes every value by ``(1 - gamma) c``, then ``(1 - gamma) gamma
    c``. With ``gamma = 0.5`` and ``c = 3 tol``: 1.5 tol, then 0.75 tol."""
    return _shifted(3, gamma, 3 * tol)


@checker("Exercise 8.5", "update_mdp_value")
def check_update_mdp_value(student_fn: Callable[..., bool]) -> int:
    """``update_mdp_value(mdp_data, tolerance, gamma)``: synchronous value iteration
    warm-started from ``mdp_data["value"]``, True iff it converged in one sweep.

    Cases: models warm-started below and above their fixed point (values rising,
    values falling) and from random values (many sweeps: False), a model that
    converges in exactly two sweeps (False), and a warm start at the fixed point
    (one sweep: True). Values must equal synchronous sweeps from the stored values;
    values that match a common mistake (no ``abs``, one sweep per call, a cold start,
    Gauss-Seidel, ``R`` inside the sum, an L2 or ``tol (1 - gamma) / gamma`` stop)
    get that mistake's hint.
    """
    gamma, tol = 0.9, 1e-3
    cases = [
        (_shifted(1, gamma, -0.05), gamma, "warm-started below the fixed point"),
        (_random_model(0), gamma, "from random initial values"),
        (_shifted(2, gamma, 0.05), gamma, "warm-started above the fixed point"),
        (_two_sweep_model(0.5, tol), 0.5, "this model converges in two sweeps"),
    ]
    for start, g, case in cases:
        _value_case(student_fn, start, tol, g, case)
    at_star = _random_model(0)
    at_star["value"][:] = _fixed_point(at_star, gamma)
    _value_case(student_fn, at_star, tol, gamma, "warm-started at the fixed point")
    return len(cases) + 1


# ------------------------------------------------------ the five together
@checker("Your learner (Exercises 8.1-8.5)", "cs229_main_loop")
def check_learner(
    initialize: Callable,
    choose: Callable,
    update_counts: Callable,
    update_model: Callable,
    update_value: Callable,
    *,
    seed: int = 0,
    reference: ref.CS229Result | None = None,
) -> int:
    """Run the five functions in :func:`rlbook.model_based.cs229_main_loop` and
    compare the run with ``reference`` (``mb.run_cs229(seed)`` by default).

    The same run, trial for trial, passes. A different run that still learned is
    explained, not failed: one value different in its 16th digit (``rng.random(n) /
    10`` instead of ``* 0.1``, a sum taken in another order) can flip one tie or one
    one-sweep test, and from there the run takes another course. A run that did not
    learn fails with a pointer to the checks above.
    """
    run = functools.partial(
        ref.cs229_main_loop,
        seed,
        initialize=initialize,
        choose=choose,
        update_counts=update_counts,
        update_model=update_model,
        update_value=update_value,
    )
    yours, _ = call(run, time_limit=600.0)
    theirs = ref.run_cs229(seed) if reference is None else reference
    a, b = yours.steps_to_failure, theirs.steps_to_failure
    if np.array_equal(a, b):
        print(f"Your functions make exactly rlbook's run: {a.size} failures.")
        return 2
    level = float(moving_average(np.log(a), min(30, a.size))[-1]) if a.size else 0.0
    if a.size < 30 or level < 4.0:
        fail(
            f"your learner stopped after {a.size} failures at a mean log(steps) of "
            f"{level:.2f} (rlbook's: {b.size} failures, about 5): it did not learn. "
            "Rerun the five check cells above; each names the mistake it finds"
        )
    k = int(np.argmax(a[: min(a.size, b.size)] != b[: min(a.size, b.size)])) + 1
    print(
        f"Your run differs from mb.run_cs229({seed}) from trial {k} on: yours stopped "
        f"after {a.size} failures at a final mean log(steps) of {level:.2f}, rlbook's "
        f"after {b.size}. Your functions pass every check and your learner learns, "
        "so the difference is almost certainly rounding: one number that differs in "
        "its last digit (rng.random(n) / 10 instead of * 0.1, a sum in another order) "
        "can flip one tie or one one-sweep test, and the run takes another course "
        "from there (section 8.7 shows the same with exact == ties). The chapter "
        "goes on with rlbook's run."
    )
    return 2


# ------------------------------------------------- closing exercises of ch. 7
_WINDOW = 30


def _tolerance_run(seed: int, tolerance: float) -> tuple[int, float]:
    res = ref.run_cs229(seed, tolerance=tolerance)
    return res.num_failures, float(np.mean(res.log_steps[-_WINDOW:]))


@checker("Exercise 8.6", "failures_and_level")
def check_tolerance_run(student_fn: Callable[..., Any]) -> int:
    """``failures_and_level(seed, tolerance)``: run the CS229 learner with
    ``tolerance`` and return ``(failures until it stopped, mean log(steps to
    failure) over the last 30 trials)``."""
    cases = [(0, 0.1), (2, 0.05), (1, 0.1)]
    for seed, tolerance in cases:
        got, _ = call(student_fn, seed, tolerance, time_limit=120.0)
        if not (isinstance(got, (tuple, list)) and len(got) == 2):
            fail(f"return a pair (failures, final level), got {got!r:.60}")
        failures, level = got
        res = ref.run_cs229(seed, tolerance=tolerance)
        want_failures = res.num_failures
        want_level = float(np.mean(res.log_steps[-_WINDOW:]))
        if failures != want_failures:
            default = ref.run_cs229(seed).num_failures
            hint = (
                "It is the default tolerance's count: pass tolerance=tolerance to "
                "mb.run_cs229."
                if failures == default
                else "Use res.num_failures of mb.run_cs229(seed, tolerance=...)."
            )
            fail(
                f"seed {seed}, tolerance {tolerance}: the run stops after "
                f"{want_failures} failures, you returned {failures!r}. {hint}"
            )
        level = float(as_array(level, "the final level", ()))
        if not np.isclose(level, want_level, rtol=0, atol=1e-9):
            if np.isclose(level, res.log_steps.mean()):
                hint = "average only the last 30 trials, not all of them"
            elif np.isclose(level, np.log(res.steps_to_failure[-_WINDOW:].mean())):
                hint = "average the logs (res.log_steps), not the steps"
            else:
                hint = "use moving_average(res.log_steps, 30)[-1]"
            fail(
                f"seed {seed}, tolerance {tolerance}: the final level is "
                f"{want_level:.3f}, you returned {level:.3f}: {hint}"
            )
    return len(cases)


def _plateau_stop(steps_to_failure: Any, window: int = _WINDOW, rise: float = 0.1):
    return ref.plateau_stop(steps_to_failure, window, rise)


def _plateau_cases() -> list[tuple[str, np.ndarray]]:
    t = np.arange(200)
    return [
        ("constant trials", np.full(90, 100)),
        ("a curve that rises and then stays flat", np.exp(np.minimum(2 + t / 20, 6))),
        ("a curve that keeps rising (0.3 per 30 trials)", np.exp(2 + t / 100)),
        ("only 50 trials", np.full(50, 100)),
        ("seed 0's run", ref.run_cs229(0).steps_to_failure),
    ]


def _plateau_hint(got: Any, want: int | None) -> str:
    if want is None:
        return (
            "return None when the rule never fires (fewer than 60 trials, or the "
            "average keeps rising)"
        )
    if got is None:
        return f"the rule fires at trial {want}"
    if got == want - 1:
        return "return the 1-based trial number (the failures so far), not an index"
    if got < 2 * _WINDOW:
        return (
            "m_{k-30} needs trials k-59 .. k-30, so the earliest trial is 60; "
            "compare moving averages 30 trials apart"
        )
    return "compare m_k with m_{k-30} for k = 60, 61, ... and stop at the first"


@checker("Exercise 8.10", "stop_at")
def check_plateau_stop(student_fn: Callable[..., Any]) -> int:
    """``stop_at(steps_to_failure)``: the 1-based trial at which the rule "the
    30-trial mean of log steps has risen by at most 0.1 over the last 30 trials"
    first fires (``m_k - m_{k-30} <= 0.1``, so ``k >= 60``), or None if it never
    does within the given trials."""
    cases = _plateau_cases()
    for name, steps in cases:
        want = _plateau_stop(steps)
        got, _ = call(student_fn, np.array(steps), names=("steps_to_failure",))
        if got is not None and (
            isinstance(got, (bool, np.bool_)) or not isinstance(got, (int, np.integer))
        ):
            fail(f"return a trial number (int) or None, got {got!r:.60}")
        if got != want:
            fail(f"{name}: expected {want}, got {got}: {_plateau_hint(got, want)}")
    return len(cases)
