"""rlbook.checks.basics: right answers (written several ways) pass, the mistakes
students write fail with a hint that names the mistake."""

import numpy as np
import pytest

from rlbook import checks


def passes(check, fn, capsys):
    check(fn)
    out = capsys.readouterr().out
    assert out.startswith("\u2713 Exercise ") and "checks passed" in out, out


def fails(check, fn, match):
    with pytest.raises(AssertionError, match=match) as info:
        check(fn)
    return str(info.value)


# ------------------------------------------------------------------ Exercise 1.1
def disc_backward(rewards, gamma):
    G = 0.0
    for r in reversed(rewards):
        G = r + gamma * G
    return G


def disc_numpy(rewards, gamma):
    r = np.asarray(rewards, dtype=float)
    return np.sum(r * gamma ** np.arange(len(r)))  # a numpy scalar


def disc_forward_recursion(rewards, gamma):
    G = 0.0
    for r in rewards:
        G = r + gamma * G
    return G


def disc_off_by_one(rewards, gamma):
    return float(sum(gamma ** (t + 1) * r for t, r in enumerate(rewards)))


def disc_none_for_empty(rewards, gamma):
    if not rewards:
        return None
    return disc_backward(rewards, gamma)


@pytest.mark.parametrize("fn", [disc_backward, disc_numpy])
def test_discounted_return_right(fn, capsys):
    passes(checks.check_discounted_return, fn, capsys)


@pytest.mark.parametrize(
    "fn, match",
    [
        (disc_forward_recursion, r"Exercise 1\.1.*Work backwards"),
        (disc_off_by_one, "The first reward is not discounted"),
        (disc_none_for_empty, "empty list of rewards your function returned None"),
        (lambda r, g: sum(r), "plain sum ignores gamma"),
        (lambda r, g: "3", "got the string"),
    ],
)
def test_discounted_return_wrong(fn, match):
    fails(checks.check_discounted_return, fn, match)


def test_not_attempted_is_one_line_and_failures_hide_the_checker(capsys):
    def todo(rewards, gamma):
        raise NotImplementedError

    checks.check_discounted_return(todo)
    out = capsys.readouterr().out
    assert out == (
        "Exercise 1.1 is not attempted yet: replace `raise NotImplementedError` "
        "with your answer\n"
    )
    with pytest.raises(AssertionError) as info:
        checks.check_discounted_return(disc_off_by_one)
    tb = info.value.__traceback__
    while tb.tb_next is not None:
        tb = tb.tb_next
    assert tb.tb_frame.f_code.co_filename.endswith("_common.py")  # not basics.py
    assert "np.sum" not in str(info.value) and "arange" not in str(info.value)


# ------------------------------------------------------------------ Exercise 1.2
def rtg_array(rewards, gamma):
    G, running = np.zeros(len(rewards)), 0.0
    for t in reversed(range(len(rewards))):
        running = rewards[t] + gamma * running
        G[t] = running
    return G


def rtg_list(rewards, gamma):
    out, G = [], 0.0
    for r in reversed(rewards):
        G = r + gamma * G
        out.append(G)
    return out[::-1]


def rtg_reversed(rewards, gamma):
    return rtg_list(rewards, gamma)[::-1]


def rtg_forward(rewards, gamma):
    G, out = 0.0, []
    for r in rewards:
        G = r + gamma * G
        out.append(G)
    return np.array(out)


@pytest.mark.parametrize("fn", [rtg_array, rtg_list])
def test_returns_to_go_right(fn, capsys):
    passes(checks.check_returns_to_go, fn, capsys)


@pytest.mark.parametrize(
    "fn, match",
    [
        (rtg_reversed, "Your array is reversed"),
        (rtg_forward, "Work backwards"),
        (lambda r, g: np.zeros(1), "expected shape"),
        (lambda r, g: None, "returned None"),
    ],
)
def test_returns_to_go_wrong(fn, match):
    fails(checks.check_returns_to_go, fn, match)


def test_a_function_that_changes_its_input_is_told():
    def pops(rewards, gamma):
        out = rtg_list(rewards, gamma)
        rewards.clear()
        return out

    fails(checks.check_returns_to_go, pops, "changed its input rewards")


# ------------------------------------------------------------------ Exercise 2.1
def pm_einsum(P, R, pi):
    return np.einsum("sa,sat->st", pi, P), (pi * R).sum(axis=1)


def pm_loops(P, R, pi):
    S, A = pi.shape
    P_pi = [
        [sum(pi[s, a] * P[s, a, t] for a in range(A)) for t in range(S)]
        for s in range(S)
    ]
    return P_pi, [sum(pi[s, a] * R[s, a] for a in range(A)) for s in range(S)]


@pytest.mark.parametrize("fn", [pm_einsum, pm_loops])
def test_policy_model_right(fn, capsys):
    passes(checks.check_policy_model, fn, capsys)


@pytest.mark.parametrize(
    "fn, match",
    [
        (lambda P, R, pi: (P.mean(axis=1), R.mean(axis=1)), "averaged over actions"),
        (
            lambda P, R, pi: (pm_einsum(P, R, pi)[0].T, pm_einsum(P, R, pi)[1]),
            "transposed",
        ),
        (lambda P, R, pi: pm_einsum(P, R, pi)[0], "return the pair"),
    ],
)
def test_policy_model_wrong(fn, match):
    fails(checks.check_policy_model, fn, match)


# ------------------------------------------------------------------ Exercise 2.2
def nsd_right(P, start, n):
    d = np.eye(P.shape[0])[start]
    for _ in range(n):
        d = d @ P
    return d


def nsd_column(P, start, n):
    d = np.eye(P.shape[0])[start]
    for _ in range(n):
        d = P @ d
    return d


def nsd_one_more(P, start, n):
    return nsd_right(P, start, n + 1)


def test_n_step_distribution(capsys):
    passes(checks.check_n_step_distribution, nsd_right, capsys)
    fails(checks.check_n_step_distribution, nsd_column, "wrong side")
    fails(checks.check_n_step_distribution, nsd_one_more, "Off by one step")


# ------------------------------------------------------------------ Exercise 3.1
def pe_live(P, R, gamma, pi, terminal):
    P_pi, r_pi = pm_einsum(P, R, pi)
    live = ~np.asarray(terminal, bool)
    V = np.zeros(len(r_pi))
    A = np.eye(live.sum()) - gamma * P_pi[np.ix_(live, live)]
    V[live] = np.linalg.solve(A, r_pi[live])
    return V


def pe_live_list(P, R, gamma, pi, terminal):
    return pe_live(P, R, gamma, pi, terminal).tolist()


def pe_full_solve(P, R, gamma, pi, terminal):  # singular at gamma = 1
    P_pi, r_pi = pm_einsum(P, R, pi)
    return np.linalg.solve(np.eye(len(r_pi)) - gamma * P_pi, r_pi)


def pe_300_sweeps(P, R, gamma, pi, terminal):
    P_pi, r_pi = pm_einsum(P, R, pi)
    r_pi = r_pi * ~terminal
    P_pi = P_pi * ~terminal[:, None]
    V = np.zeros(len(r_pi))
    for _ in range(300):
        V = r_pi + gamma * P_pi @ V
    return V


@pytest.mark.parametrize("fn", [pe_live, pe_live_list])
def test_policy_evaluation_right(fn, capsys):
    passes(checks.check_policy_evaluation, fn, capsys)


@pytest.mark.parametrize(
    "fn, match",
    [
        (pe_full_solve, r"Example 4\.1.*LinAlgError.*I - P_pi singular.*non-terminal"),
        (pe_300_sweeps, "not exact.*not a fixed number of sweeps"),
        (lambda P, R, g, pi, t: pe_live(P, R, 0.5, pi, t), "largest difference"),
    ],
)
def test_policy_evaluation_wrong(fn, match):
    fails(checks.check_policy_evaluation, fn, match)


# ------------------------------------------------------------------ Exercise 3.2
def bb_vector(P, R, gamma, V):
    return (R + gamma * P @ V).max(axis=1)


def bb_loops(P, R, gamma, V):
    S, A = R.shape
    return [max(R[s, a] + gamma * P[s, a] @ V for a in range(A)) for s in range(S)]


@pytest.mark.parametrize("fn", [bb_vector, bb_loops])
def test_bellman_backup_right(fn, capsys):
    passes(checks.check_bellman_backup, fn, capsys)


@pytest.mark.parametrize(
    "fn, match",
    [
        (lambda P, R, g, V: (R + g * P @ V).mean(axis=1), "average over actions"),
        (lambda P, R, g, V: (R + P @ V).max(axis=1), "discounted by gamma"),
        (lambda P, R, g, V: R + g * P @ V, "one value per state"),
        (lambda P, R, g, V: (R + g * P @ V).max(axis=0), "not over the states"),
    ],
)
def test_bellman_backup_wrong(fn, match):
    msg = fails(checks.check_bellman_backup, fn, match)
    assert ".max(axis=1)" not in msg and "P @ V" not in msg  # no one-line answer


# ------------------------------------------------------------------ Exercise 3.3
def _vi(stop):
    def vi(P, R, gamma, tol):
        V = np.zeros(P.shape[0])
        while True:
            new = bb_vector(P, R, gamma, V)
            if stop(np.abs(new - V), tol):
                return new
            V = new

    return vi


vi_right = _vi(lambda change, tol: change.max() < tol)
vi_state_0 = _vi(lambda change, tol: change[0] < tol)
vi_mean = _vi(lambda change, tol: change.mean() < tol)
vi_loose = _vi(lambda change, tol: change.max() < 10 * tol)


def vi_returns_previous(P, R, gamma, tol):  # returns V, not new: also right
    V = np.zeros(P.shape[0])
    while True:
        new = bb_vector(P, R, gamma, V)
        if np.max(np.abs(new - V)) < tol:
            return V
        V = new


def vi_in_place(P, R, gamma, tol):  # Gauss-Seidel: also right
    V = np.zeros(P.shape[0])
    while True:
        delta = 0.0
        for s in range(len(V)):
            v = max(R[s] + gamma * P[s] @ V)
            delta, V[s] = max(delta, abs(v - V[s])), v
        if delta < tol:
            return V


@pytest.mark.parametrize("fn", [vi_right, vi_returns_previous, vi_in_place])
def test_value_iteration_right(fn, capsys):
    passes(checks.check_value_iteration, fn, capsys)


@pytest.mark.parametrize(
    "fn, match",
    [
        (vi_state_0, "stopped when state 0 stopped changing"),
        (vi_mean, "stopped on the mean change"),
        (vi_loose, "use the tolerance you were given"),
        (lambda P, R, g, tol: bb_vector(P, R, g, np.zeros(P.shape[0])), "tolerance"),
    ],
)
def test_value_iteration_wrong(fn, match):
    fails(checks.check_value_iteration, fn, match)
