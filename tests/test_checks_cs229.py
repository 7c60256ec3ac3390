"""The chapter 8 checkers accept correct answers and reject the classic wrong ones."""

import numpy as np
import pytest

from rlbook import model_based as mb
from rlbook.checks import cs229 as checks
from rlbook.stats import moving_average


# ------------------------------------------------------------ correct ones
@pytest.mark.parametrize(
    ("check", "fn", "line"),
    [
        (checks.check_initialize_mdp_data, mb.initialize_mdp_data, "initialize"),
        (checks.check_choose_action, mb.choose_action, "choose_action"),
        (
            checks.check_update_mdp_transition_counts_reward_counts,
            mb.update_mdp_transition_counts_reward_counts,
            "counts",
        ),
        (
            checks.check_update_mdp_transition_probs_reward,
            mb.update_mdp_transition_probs_reward,
            "probs",
        ),
        (checks.check_update_mdp_value, mb.update_mdp_value, "value"),
        (checks.check_tolerance_run, checks._tolerance_run, "failures_and_level"),
        (checks.check_plateau_stop, checks._plateau_stop, "stop_at"),
    ],
)
def test_reference_passes_with_one_line(check, fn, line, capsys):
    check(fn)
    out = capsys.readouterr().out
    assert out.count("\n") == 1 and line in out and out.startswith("\u2713 Exercise 8.")
    assert "checks passed" in out


def _unattempted(*args):
    raise NotImplementedError


@pytest.mark.parametrize(
    "check",
    [
        checks.check_initialize_mdp_data,
        checks.check_choose_action,
        checks.check_update_mdp_transition_counts_reward_counts,
        checks.check_update_mdp_transition_probs_reward,
        checks.check_update_mdp_value,
        checks.check_tolerance_run,
        checks.check_plateau_stop,
    ],
)
def test_unattempted_gets_one_line(check, capsys):
    check(_unattempted)
    out = capsys.readouterr().out
    assert out.count("\n") == 1 and "is not attempted yet" in out
    assert "Traceback" not in out


def test_learner_unattempted_gets_one_line(capsys):
    checks.check_learner(mb.initialize_mdp_data, *[_unattempted] * 4)
    out = capsys.readouterr().out
    assert out.count("\n") == 1 and "Your learner (Exercises 8.1-8.5) is not" in out


def test_learner_same_run(capsys):
    res = mb.run_cs229(0)
    checks.check_learner(
        mb.initialize_mdp_data,
        mb.choose_action,
        mb.update_mdp_transition_counts_reward_counts,
        mb.update_mdp_transition_probs_reward,
        mb.update_mdp_value,
        reference=res,
    )
    out = capsys.readouterr().out
    assert "exactly rlbook's run: 129 failures" in out and "\u2713" in out


def choose_exact_ties(state, mdp_data, rng):
    q0, q1 = _q(state, mdp_data)
    if q0 == q1:
        return 0 if rng.random() < 0.5 else 1
    return 0 if q0 > q1 else 1


def test_learner_different_but_learning_run_is_explained(capsys):
    # exact == ties: a rounding-level decision that changes seed 0's whole run
    checks.check_learner(
        mb.initialize_mdp_data,
        choose_exact_ties,
        mb.update_mdp_transition_counts_reward_counts,
        mb.update_mdp_transition_probs_reward,
        mb.update_mdp_value,
    )
    out = capsys.readouterr().out
    assert "differs from mb.run_cs229(0) from trial" in out and "rounding" in out
    assert "\u2713" in out


def test_learner_that_does_not_learn_fails():
    def probs_no_sign(mdp_data):
        mb.update_mdp_transition_probs_reward(mdp_data)
        mdp_data["reward"][:] = -mdp_data["reward"]

    with pytest.raises(AssertionError, match="it did not learn"):
        checks.check_learner(
            mb.initialize_mdp_data,
            mb.choose_action,
            mb.update_mdp_transition_counts_reward_counts,
            probs_no_sign,
            mb.update_mdp_value,
        )


# ------------------------------------------------------------- wrong ones
def init_ignores_rng(num_states, rng):
    data = mb.initialize_mdp_data(num_states, np.random.default_rng(0))
    data["value"][:] = 0.05
    return data


def init_zero_probs(num_states, rng):
    data = mb.initialize_mdp_data(num_states, rng)
    data["transition_probs"][:] = 0.0
    return data


def init_missing_key(num_states, rng):
    data = mb.initialize_mdp_data(num_states, rng)
    del data["reward_counts"]
    return data


@pytest.mark.parametrize(
    ("fn", "match"),
    [
        (init_ignores_rng, "different rng seeds"),
        (init_zero_probs, "1 / num_states"),
        (init_missing_key, "reward_counts"),
    ],
)
def test_initialize_rejects(fn, match):
    with pytest.raises(AssertionError, match=match):
        checks.check_initialize_mdp_data(fn)


def choose_argmax(state, mdp_data, rng):
    P, V = mdp_data["transition_probs"], mdp_data["value"]
    return int(np.argmax([P[state, :, 0] @ V, P[state, :, 1] @ V]))


def choose_best_reachable(state, mdp_data, rng):
    P, V = mdp_data["transition_probs"], mdp_data["value"]
    best = [np.max(np.where(P[state, :, a] > 0, V, -np.inf)) for a in (0, 1)]
    if best[0] == best[1]:
        return mb.sample_random_action(rng)
    return int(best[1] > best[0])


def choose_reversed(state, mdp_data, rng):
    return 1 - mb.choose_action(state, mdp_data, rng)


def _q(state, mdp_data):
    P, V = mdp_data["transition_probs"], mdp_data["value"]
    return P[state, :, 0] @ V, P[state, :, 1] @ V


def choose_global_random(state, mdp_data, rng):
    q0, q1 = _q(state, mdp_data)
    if abs(q0 - q1) <= mb.TIE_TOLERANCE:
        return 0 if np.random.random() < 0.5 else 1  # noqa: NPY002 (on purpose)
    return 0 if q0 > q1 else 1


def choose_integers(state, mdp_data, rng):
    q0, q1 = _q(state, mdp_data)
    if abs(q0 - q1) <= mb.TIE_TOLERANCE:
        return int(rng.integers(2))  # fair, but not the reference's draw
    return 0 if q0 > q1 else 1


def choose_exact_equality(state, mdp_data, rng):
    q0, q1 = _q(state, mdp_data)
    if q0 == q1:  # the assignment's test: misses ties broken by rounding
        return 0 if rng.random() < 0.5 else 1
    return 0 if q0 > q1 else 1


def choose_with_np_sum(state, mdp_data, rng):
    """Correct, with the expected values summed another way."""
    P, V = mdp_data["transition_probs"], mdp_data["value"]
    q0, q1 = np.sum(P[state, :, 0] * V), np.sum(V * P[state, :, 1])
    if abs(q0 - q1) <= mb.TIE_TOLERANCE:
        return mb.sample_random_action(rng)
    return int(q1 > q0)


def choose_numpy_int(state, mdp_data, rng):
    """Correct, returning a numpy integer."""
    return np.int64(mb.choose_action(state, mdp_data, rng))


@pytest.mark.parametrize("fn", [choose_with_np_sum, choose_numpy_int])
def test_choose_action_accepts_right_variants(fn, capsys):
    checks.check_choose_action(fn)
    assert "checks passed" in capsys.readouterr().out


def choose_r_inside(state, mdp_data, rng):
    P, V, R = mdp_data["transition_probs"], mdp_data["value"], mdp_data["reward"]
    q0, q1 = P[state, :, 0] @ (R + 0.995 * V), P[state, :, 1] @ (R + 0.995 * V)
    if abs(q0 - q1) <= mb.TIE_TOLERANCE:
        return mb.sample_random_action(rng)
    return 0 if q0 > q1 else 1


def choose_argmin(state, mdp_data, rng):
    q0, q1 = _q(state, mdp_data)
    if abs(q0 - q1) <= mb.TIE_TOLERANCE:
        return mb.sample_random_action(rng)
    return 0 if q0 < q1 else 1


def choose_isclose(state, mdp_data, rng):
    q0, q1 = _q(state, mdp_data)
    if np.isclose(q0, q1):
        return mb.sample_random_action(rng)
    return 0 if q0 > q1 else 1


def choose_none(state, mdp_data, rng):
    mb.choose_action(state, mdp_data, rng)


@pytest.mark.parametrize(
    ("fn", "match"),
    [
        (choose_argmax, "np.argmax always picks 0"),
        (choose_best_reachable, "can reach the best state"),
        (choose_reversed, "better action"),
        (choose_argmin, "smaller expected next value"),
        (choose_r_inside, r"R\(s'\) \+ gamma V\(s'\).*counts it twice"),
        (choose_isclose, r"differ by 1e-7.*np.isclose"),
        (choose_none, "return the action 0 or 1, got None"),
        (choose_global_random, r"same generator.*rng.random\(\) < 0.5.*np.random"),
        (choose_integers, r"same generator.*rng.random\(\) < 0.5.*TIE_TOLERANCE"),
        (choose_exact_equality, r"near tie.*1e-16.*mb.TIE_TOLERANCE"),
    ],
)
def test_choose_action_rejects(fn, match):
    with pytest.raises(AssertionError, match=match):
        checks.check_choose_action(fn)


def counts_swapped(mdp_data, state, action, new_state, reward):
    mb.update_mdp_transition_counts_reward_counts(
        mdp_data, new_state, action, state, reward
    )


def counts_no_visits(mdp_data, state, action, new_state, reward):
    mdp_data["transition_counts"][state, new_state, action] += 1
    if reward == -1:
        mdp_data["reward_counts"][new_state, 0] += 1


def counts_updates_probs(mdp_data, state, action, new_state, reward):
    mb.update_mdp_transition_counts_reward_counts(
        mdp_data, state, action, new_state, reward
    )
    mb.update_mdp_transition_probs_reward(mdp_data)


def counts_sas_layout(mdp_data, state, action, new_state, reward):
    mdp_data["transition_counts"][state, action, new_state] += 1
    mdp_data["reward_counts"][new_state, 1] += 1
    if reward == -1:
        mdp_data["reward_counts"][new_state, 0] += 1


def counts_visits_of_state(mdp_data, state, action, new_state, reward):
    mdp_data["transition_counts"][state, new_state, action] += 1
    mdp_data["reward_counts"][state, 1] += 1
    if reward == -1:
        mdp_data["reward_counts"][new_state, 0] += 1


def counts_columns_swapped(mdp_data, state, action, new_state, reward):
    mdp_data["transition_counts"][state, new_state, action] += 1
    mdp_data["reward_counts"][new_state, 0] += 1
    if reward == -1:
        mdp_data["reward_counts"][new_state, 1] += 1


def counts_returned(mdp_data, state, action, new_state, reward):
    """Correct, returning a new dict instead of updating in place."""
    data = {
        k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in mdp_data.items()
    }
    mb.update_mdp_transition_counts_reward_counts(
        data, state, action, new_state, reward
    )
    return data


def test_counts_accepts_a_returned_dict(capsys):
    checks.check_update_mdp_transition_counts_reward_counts(counts_returned)
    assert "checks passed" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("fn", "match"),
    [
        (
            counts_sas_layout,
            r"counted at transition_counts\[state, action, new_state\]",
        ),
        (counts_visits_of_state, "counted the state you left"),
        (counts_columns_swapped, "columns of reward_counts are swapped"),
        (counts_swapped, r"\[state, new_state, action\]"),
        (counts_no_visits, "visits"),
        (counts_updates_probs, "only when the pole falls"),
    ],
)
def test_counts_rejects(fn, match):
    with pytest.raises(AssertionError, match=match):
        checks.check_update_mdp_transition_counts_reward_counts(fn)


def probs_seed_literal(mdp_data):
    """The assignment's sample solution as printed: `== 0` and the dead update."""
    counts = mdp_data["transition_counts"]
    for i in range(counts.shape[0]):
        if mdp_data["reward_counts"][i, 1] == 0:
            for j in range(2):
                denom = np.sum(counts[i, :, j])
                if denom == 0:
                    continue
                    for k in range(counts.shape[0]):  # unreachable
                        mdp_data["transition_probs"][i, k, j] = counts[i, k, j] / denom
            with np.errstate(invalid="ignore"):
                mdp_data["reward"][i] = (
                    mdp_data["reward_counts"][i, 0] / mdp_data["reward_counts"][i, 1]
                )


def probs_dead_update(mdp_data):
    """`> 0` fixed, but the probability update still sits under `continue`."""
    rc = mdp_data["reward_counts"]
    visited = rc[:, 1] > 0
    mdp_data["reward"][visited] = -rc[visited, 0] / rc[visited, 1]


def probs_no_sign(mdp_data):
    mb.update_mdp_transition_probs_reward(mdp_data)
    mdp_data["reward"][:] = -mdp_data["reward"]


def probs_unseen_zero(mdp_data):
    counts = mdp_data["transition_counts"]
    totals = counts.sum(axis=1, keepdims=True)
    mdp_data["transition_probs"][:] = counts / np.maximum(totals, 1)
    rc = mdp_data["reward_counts"]
    visited = rc[:, 1] > 0
    mdp_data["reward"][visited] = -rc[visited, 0] / rc[visited, 1]


def probs_resets_unvisited(mdp_data):
    mb.update_mdp_transition_probs_reward(mdp_data)
    mdp_data["reward"][mdp_data["reward_counts"][:, 1] == 0] = 0.0


@pytest.mark.parametrize(
    ("fn", "match"),
    [
        (probs_seed_literal, "NaN.*> 0"),
        (lambda d: None if d.clear() else None, "no key"),
        (probs_dead_update, "continue"),
        (probs_no_sign, "sign"),
        (probs_unseen_zero, "never tried"),
        (probs_resets_unvisited, "never entered"),
    ],
)
def test_probs_rejects(fn, match):
    with pytest.raises(AssertionError, match=match):
        checks.check_update_mdp_transition_probs_reward(fn)


def value_gauss_seidel(mdp_data, tolerance, gamma):
    P, R, V = mdp_data["transition_probs"], mdp_data["reward"], mdp_data["value"]
    sweeps = 0
    while True:
        sweeps += 1
        delta = 0.0
        for s in range(V.size):
            old = V[s]
            V[s] = R[s] + gamma * max(P[s, :, 0] @ V, P[s, :, 1] @ V)
            delta = max(delta, abs(V[s] - old))
        if delta < tolerance:
            return sweeps == 1


def value_always_true(mdp_data, tolerance, gamma):
    mb.update_mdp_value(mdp_data, tolerance, gamma)
    return True


def value_one_sweep_only(mdp_data, tolerance, gamma):
    return mb.update_mdp_value(mdp_data, tolerance, gamma, max_iter=1)


def value_not_stored(mdp_data, tolerance, gamma):
    copy = dict(mdp_data, value=mdp_data["value"].copy())
    return mb.update_mdp_value(copy, tolerance, gamma)


def _sweep(mdp_data, gamma, V):
    P, R = mdp_data["transition_probs"], mdp_data["reward"]
    return R + gamma * np.einsum("ska,k->sa", P, V).max(axis=1)


def _value_loop(stop):
    def update(mdp_data, tolerance, gamma):
        V, sweeps = mdp_data["value"].copy(), 0
        while True:
            sweeps += 1
            new = _sweep(mdp_data, gamma, V)
            done = stop(new, V, tolerance, gamma)
            V = new
            if done:
                mdp_data["value"][:] = V
                return sweeps == 1

    return update


value_no_abs = _value_loop(lambda new, V, tol, g: np.max(new - V) < tol)
value_l2 = _value_loop(lambda new, V, tol, g: np.linalg.norm(new - V) < tol)
value_strict = _value_loop(
    lambda new, V, tol, g: np.max(np.abs(new - V)) < tol * (1 - g) / g
)
value_right = _value_loop(lambda new, V, tol, g: np.max(np.abs(new - V)) < tol)


def value_r_inside(mdp_data, tolerance, gamma):
    P, R, V = mdp_data["transition_probs"], mdp_data["reward"], mdp_data["value"]
    sweeps = 0
    while True:
        sweeps += 1
        new = np.einsum("ska,k->sa", P, R + gamma * V).max(axis=1)
        delta = np.max(np.abs(new - V))
        V[:] = new
        if delta < tolerance:
            return sweeps == 1


def value_numpy_bool(mdp_data, tolerance, gamma):
    """Correct, returning np.bool_."""
    return np.bool_(mb.update_mdp_value(mdp_data, tolerance, gamma))


@pytest.mark.parametrize("fn", [value_right, value_numpy_bool])
def test_value_accepts_right_variants(fn, capsys):
    checks.check_update_mdp_value(fn)
    assert "checks passed" in capsys.readouterr().out


def value_two_sweeps_count(mdp_data, tolerance, gamma):
    """Right values, but 'one sweep' read as 'at most two sweeps'."""
    V, sweeps = mdp_data["value"].copy(), 0
    while True:
        sweeps += 1
        new = _sweep(mdp_data, gamma, V)
        delta = np.max(np.abs(new - V))
        V = new
        if delta < tolerance:
            mdp_data["value"][:] = V
            return sweeps <= 2


def value_cold_start(mdp_data, tolerance, gamma):
    """Synchronous, but from zeros instead of the stored values."""
    mdp_data["value"][:] = 0.0
    return mb.update_mdp_value(mdp_data, tolerance, gamma)


def value_cold_start_own_array(mdp_data, tolerance, gamma):
    """From zeros, in a fresh array that is then stored."""
    data = dict(mdp_data, value=np.zeros_like(mdp_data["value"]))
    flag = mb.update_mdp_value(data, tolerance, gamma)
    mdp_data["value"][:] = data["value"]
    return flag


@pytest.mark.parametrize(
    ("fn", "match"),
    [
        (value_gauss_seidel, "Gauss-Seidel"),
        (value_always_true, "expected False"),
        (value_one_sweep_only, "values after one sweep: repeat sweeps"),
        (value_not_stored, "did not change: store the result.*mdp_data\\['value'\\]"),
        (value_two_sweeps_count, "converges in two sweeps.*expected False, got True"),
        (value_no_abs, r"misses abs\(\)"),
        (value_l2, "Euclidean norm"),
        (value_strict, r"tolerance \* \(1 - gamma\) / gamma"),
        (value_r_inside, "R\\(s\\) goes outside the sum"),
        (value_cold_start, r"warm-start from mdp_data\['value'\]"),
        (value_cold_start_own_array, r"warm-start from mdp_data\['value'\]"),
    ],
)
def test_value_rejects(fn, match):
    with pytest.raises(AssertionError, match=match):
        checks.check_update_mdp_value(fn)


# ------------------------------------------------- closing exercises
def tolerance_ignored(seed, tolerance):
    res = mb.run_cs229(seed)
    return res.num_failures, float(np.mean(res.log_steps[-30:]))


def tolerance_mean_of_all(seed, tolerance):
    res = mb.run_cs229(seed, tolerance=tolerance)
    return res.num_failures, float(res.log_steps.mean())


def tolerance_log_of_mean(seed, tolerance):
    res = mb.run_cs229(seed, tolerance=tolerance)
    return res.num_failures, float(np.log(res.steps_to_failure[-30:].mean()))


def tolerance_not_a_pair(seed, tolerance):
    return mb.run_cs229(seed, tolerance=tolerance).num_failures


@pytest.mark.parametrize(
    ("fn", "match"),
    [
        (tolerance_ignored, "pass tolerance=tolerance"),
        (tolerance_mean_of_all, "last 30 trials"),
        (tolerance_log_of_mean, "average the logs"),
        (tolerance_not_a_pair, "return a pair"),
    ],
)
def test_tolerance_run_rejects(fn, match):
    with pytest.raises(AssertionError, match=match):
        checks.check_tolerance_run(fn)


def stop_zero_based(steps):
    k = checks._plateau_stop(steps)
    return None if k is None else k - 1


def stop_never_none(steps):
    k = checks._plateau_stop(steps)
    return len(steps) if k is None else k


def stop_adjacent_windows(steps):
    """Compares m_k with m_{k-1} instead of m_{k-30}."""
    m = moving_average(np.log(np.asarray(steps, dtype=float)), 30)
    hits = np.flatnonzero(np.diff(m) <= 0.1)
    return None if hits.size == 0 else int(hits[0]) + 31


def stop_raw_steps(steps):
    """Averages the steps, not their logs."""
    return checks._plateau_stop(np.exp(np.asarray(steps, dtype=float) / 100))


@pytest.mark.parametrize(
    ("fn", "match"),
    [
        (stop_zero_based, "1-based"),
        (stop_never_none, "return None"),
        (stop_adjacent_windows, "earliest trial is 60"),
        (stop_raw_steps, "expected"),
    ],
)
def test_plateau_stop_rejects(fn, match):
    with pytest.raises(AssertionError, match=match):
        checks.check_plateau_stop(fn)


def test_plateau_reference_by_hand():
    # log steps 0 for 30 trials, then 1: m_k = (k - 30) / 30 for 30 <= k <= 60, 1 after.
    steps = np.exp(np.r_[np.zeros(30), np.ones(60)])
    # k = 60: m_60 - m_30 = 1 - 0 > 0.1; k = 87: m_87 - m_57 = 1 - 0.9 = 0.1 (<=).
    assert checks._plateau_stop(steps) in (87, 88)  # 0.1 is at the rounding edge
    assert checks._plateau_stop(np.full(90, 5.0)) == 60
    assert checks._plateau_stop(np.full(59, 5.0)) is None
