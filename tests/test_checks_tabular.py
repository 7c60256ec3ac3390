"""The chapter 4 checkers accept correct answers and reject typical mistakes with the
right hint."""

from __future__ import annotations

import random

import numpy as np
import pytest

from rlbook.checks.tabular import (
    check_epsilon_greedy,
    check_expected_sarsa_target,
    check_optimistic_agent,
    check_q_update,
    check_sarsa_loop,
)
from rlbook.tabular import (
    ExpectedSarsaAgent,
    QLearningAgent,
    epsilon_greedy,
    epsilon_greedy_probs,
)


# ------------------------------------------------------------- Q update
def q_right(Q, s, a, r, s_next, done, alpha, gamma):
    target = r if done else r + gamma * Q[s_next].max()
    Q[s, a] += alpha * (target - Q[s, a])


def q_right_returning(Q, s, a, r, s_next, done, alpha, gamma):
    Q = Q.copy()
    q_right(Q, s, a, r, s_next, done, alpha, gamma)
    return Q


def q_no_terminal(Q, s, a, r, s_next, done, alpha, gamma):
    Q[s, a] += alpha * (r + gamma * Q[s_next].max() - Q[s, a])


def q_wrong_row(Q, s, a, r, s_next, done, alpha, gamma):
    target = r if done else r + gamma * Q[s].max()
    Q[s, a] += alpha * (target - Q[s, a])


def q_no_alpha(Q, s, a, r, s_next, done, alpha, gamma):
    Q[s, a] = r if done else r + gamma * Q[s_next].max()


def q_mean(Q, s, a, r, s_next, done, alpha, gamma):
    target = r if done else r + gamma * Q[s_next].mean()
    Q[s, a] += alpha * (target - Q[s, a])


def q_copy_no_return(Q, s, a, r, s_next, done, alpha, gamma):
    Q = Q.copy()
    q_right(Q, s, a, r, s_next, done, alpha, gamma)


def q_whole_row(Q, s, a, r, s_next, done, alpha, gamma):
    target = r if done else r + gamma * Q[s_next].max()
    Q[s] += alpha * (target - Q[s])


def q_seed_typo(Q, s, a, r, s_next, done, alpha, gamma):
    """The source text's update: argmax-then-index, no terminal handling."""
    best_next = np.argmax(Q[s_next])
    Q[s, a] += alpha * (r + gamma * Q[s_next, best_next] - Q[s, a])


def q_returns_td_error(Q, s, a, r, s_next, done, alpha, gamma):
    """In place, returning the TD error as rlbook's own update does."""
    delta = (r if done else r + gamma * np.max(Q[s_next])) - Q[s, a]
    Q[s, a] = Q[s, a] + alpha * delta
    return delta


def q_returns_list(Q, s, a, r, s_next, done, alpha, gamma):
    return q_right_returning(Q, s, a, r, s_next, done, alpha, gamma).tolist()


def q_returns_td_error_only(Q, s, a, r, s_next, done, alpha, gamma):
    return (r if done else r + gamma * Q[s_next].max()) - Q[s, a]


def q_not_attempted(Q, s, a, r, s_next, done, alpha, gamma):
    raise NotImplementedError


@pytest.mark.parametrize(
    "fn", [q_right, q_right_returning, q_returns_td_error, q_returns_list]
)
def test_check_q_update_accepts(fn, capsys):
    check_q_update(fn)
    assert capsys.readouterr().out == (
        "\u2713 Exercise 4.2 (q_update): all 5 checks passed\n"
    )


def test_check_q_update_not_attempted(capsys):
    check_q_update(q_not_attempted)
    assert capsys.readouterr().out == (
        "Exercise 4.2 is not attempted yet: replace `raise NotImplementedError` "
        "with your answer\n"
    )


@pytest.mark.parametrize(
    "fn, match",
    [
        (q_no_terminal, r"terminal transition .* the target is r alone"),
        (q_seed_typo, r"terminal transition"),
        (q_wrong_row, r"bootstrap from the next state's row Q\[s_next\]"),
        (q_no_alpha, r"only a step alpha towards the target"),
        (q_mean, r"max over next actions, not the mean"),
        (q_copy_no_return, r"Q did not change"),
        (q_whole_row, r"only Q\[s, a\] may change"),
        (q_returns_td_error_only, r"returned .* and left Q unchanged"),
        (lambda *args: "Q", r"expected numbers, got the string 'Q'"),
        (lambda *args: np.zeros(3), r"expected shape \(5, 2\), got \(3,\)"),
        (lambda Q, *args: Q.T.copy(), r"transposed"),
        (lambda Q, *args: Q[99], r"raised IndexError"),
    ],
)
def test_check_q_update_rejects(fn, match):
    with pytest.raises(AssertionError, match=match):
        check_q_update(fn)


# ------------------------------------------------------------- ε-greedy
def eg_argmax_ties(q_row, epsilon, rng):
    if rng.random() < epsilon:
        return int(rng.integers(len(q_row)))
    return int(np.argmax(q_row))


def eg_excludes_greedy(q_row, epsilon, rng):
    best = int(rng.choice(np.flatnonzero(q_row == np.max(q_row))))
    if rng.random() < epsilon:
        others = [a for a in range(len(q_row)) if a != best]
        return int(rng.choice(others))
    return best


def eg_swapped(q_row, epsilon, rng):
    if rng.random() < 1 - epsilon:
        return int(rng.integers(len(q_row)))
    best = np.flatnonzero(q_row == np.max(q_row))
    return int(rng.choice(best))


def eg_always_random(q_row, epsilon, rng):
    return int(rng.integers(len(q_row)))


def eg_numpy_int(q_row, epsilon, rng):
    return np.float64(epsilon_greedy(q_row, epsilon, rng))


def eg_out_of_range(q_row, epsilon, rng):
    return len(q_row)


def eg_own_generator(q_row, epsilon, rng):
    """Right frequencies, but from a generator of its own, not the rng argument."""
    return epsilon_greedy(q_row, epsilon, np.random.default_rng())


_MODULE_RNG = np.random.default_rng(0)


def eg_module_generator(q_row, epsilon, rng):
    """Right frequencies from a seeded module-level generator: still not rng."""
    return epsilon_greedy(q_row, epsilon, _MODULE_RNG)


def eg_global_random(q_row, epsilon, rng):
    """Explores with Python's global random module (as the source text does)."""
    if random.random() < epsilon:
        return random.randrange(len(q_row))
    return int(rng.choice(np.flatnonzero(q_row == np.max(q_row))))


def eg_ties_skip_exploration(q_row, epsilon, rng):
    """Handles ties first and forgets to explore then: right for every case with
    a unique best action or epsilon = 0, wrong for [5, 5, 0] with epsilon = 0.3."""
    best = np.flatnonzero(q_row == np.max(q_row))
    if best.size > 1:
        return int(rng.choice(best))
    if rng.random() < epsilon:
        return int(rng.integers(len(q_row)))
    return int(best[0])


def test_check_epsilon_greedy_accepts(capsys):
    check_epsilon_greedy(epsilon_greedy)
    assert capsys.readouterr().out == (
        "\u2713 Exercise 4.1 (my_epsilon_greedy): all 5 checks passed\n"
    )


def test_check_epsilon_greedy_accepts_the_notebook_solution(capsys):
    def my_epsilon_greedy(q_row, epsilon, rng):
        q_row = np.asarray(q_row, dtype=float)
        if rng.random() < epsilon:
            return int(rng.integers(q_row.size))
        return int(rng.choice(np.flatnonzero(q_row == q_row.max())))

    check_epsilon_greedy(my_epsilon_greedy)
    assert "all 5 checks passed" in capsys.readouterr().out


def test_check_epsilon_greedy_accepts_numpy_integer_actions(capsys):
    check_epsilon_greedy(lambda q, e, rng: np.int64(epsilon_greedy(q, e, rng)))
    assert "all 5 checks passed" in capsys.readouterr().out


def test_check_epsilon_greedy_accepts_a_list_and_one_draw(capsys):
    """Written differently: a list row, one uniform drawn for both decisions."""

    def one_draw(q_row, epsilon, rng):
        q = list(q_row)
        best = [a for a, v in enumerate(q) if v == max(q)]
        u = rng.random()
        if u < epsilon:
            return min(int(u / epsilon * len(q)), len(q) - 1)
        return best[int(rng.integers(len(best)))]

    check_epsilon_greedy(one_draw)
    assert "all 5 checks passed" in capsys.readouterr().out


def eg_fresh_seeded_generator(q_row, epsilon, rng):
    """Makes its own default_rng(0) in every call: reproducible, never random."""
    return epsilon_greedy(q_row, epsilon, np.random.default_rng(0))


@pytest.mark.parametrize(
    "fn, match",
    [
        (eg_argmax_ties, r"ties always go to the first best action"),
        (eg_excludes_greedy, r"draw uniformly among ALL actions"),
        (eg_swapped, r"explore with probability epsilon"),
        (eg_always_random, r"with epsilon = 0 the action must always be a best"),
        (eg_numpy_int, r"return an int action"),
        (eg_out_of_range, r"action 4 is outside 0..3"),
        (eg_own_generator, r"did not draw from the rng argument"),
        (eg_module_generator, r"did not draw from the rng argument"),
        (
            eg_fresh_seeded_generator,
            r"did not draw from the rng.*default_rng\(0\)",
        ),
        (eg_global_random, r"did not draw from the rng argument"),
        (lambda q, e, rng: None, r"return an int action, got None"),
        (
            eg_ties_skip_exploration,
            r"\(epsilon = 0.3, two tied best actions\) explore with probability "
            r"epsilon in every state, also when several actions tie",
        ),
    ],
)
def test_check_epsilon_greedy_rejects(fn, match):
    with pytest.raises(AssertionError, match=match):
        check_epsilon_greedy(fn)


# --------------------------------------------------------- Expected SARSA
def es_right(r, q_next, epsilon, gamma, done):
    return (
        r if done else r + gamma * float(epsilon_greedy_probs(q_next, epsilon) @ q_next)
    )


def es_by_hand(r, q_next, epsilon, gamma, done):
    """Written differently: a loop over actions, a list, ties found by hand."""
    if done:
        return r
    q = list(q_next)
    best = [a for a in range(len(q)) if q[a] == max(q)]
    total = 0.0
    for a in range(len(q)):
        p = epsilon / len(q) + ((1 - epsilon) / len(best) if a in best else 0.0)
        total += p * q[a]
    return r + gamma * total


def es_split_mistake(r, q_next, epsilon, gamma, done):
    """The common mistake: greedy 1 - eps, each other action eps / (A - 1)."""
    if done:
        return r
    q = np.asarray(q_next)
    p = np.full(q.size, epsilon / (q.size - 1))
    p[np.argmax(q)] = 1 - epsilon
    return r + gamma * float(p @ q)


@pytest.mark.parametrize(
    "fn", [es_right, es_by_hand, lambda *a: np.float64(es_right(*a))]
)
def test_check_expected_sarsa_accepts(fn, capsys):
    check_expected_sarsa_target(fn)
    assert capsys.readouterr().out == (
        "\u2713 Exercise 4.3 (expected_sarsa_target): all 5 checks passed\n"
    )


@pytest.mark.parametrize(
    "fn, match",
    [
        (
            es_split_mistake,
            r"^Exercise 4.3 .*\(r = -1, Q\(s', .\) = \[3.0, 0.0, 1.0\].*"
            r"1 - eps and each other action eps / \(A - 1\)",
        ),
        (
            lambda r, q, e, g, d: r + g * q.mean() if not d else r,
            r"\[3.0, 0.0, 1.0\].*plain mean of Q",
        ),
        (
            lambda r, q, e, g, d: r + g * q.max() if not d else r,
            r"\[3.0, 0.0, 1.0\].*Q-learning's target",
        ),
        (
            lambda r, q, e, g, d: es_right(r, q, e, g, False),
            r"done\) got .*r alone",
        ),
        (lambda r, q, e, g, d: es_right(r, q, e, 1.0, d), r"by gamma"),
        (lambda r, q, e, g, d: 0.0, r"largest difference .* tolerance"),
        (lambda r, q, e, g, d: None, r"returned None"),
        (lambda r, q, e, g, d: "1.5", r"got the string"),
        (lambda r, q, e, g, d: [r, r], r"expected shape \(\), got \(2,\)"),
    ],
)
def test_check_expected_sarsa_rejects(fn, match):
    with pytest.raises(AssertionError, match=match):
        check_expected_sarsa_target(fn)


# ------------------------------------------------------------- SARSA loop
def sarsa_right(env, agent, episodes, seed):
    returns = []
    for episode in range(episodes):
        s, _ = env.reset(seed=seed) if episode == 0 else env.reset()
        a, total = agent.choose_action(s), 0.0
        while True:
            s2, r, terminated, truncated, _ = env.step(a)
            total += r
            a2 = None if terminated else agent.choose_action(s2)
            agent.update(s, a, r, s2, a2, done=terminated)
            if terminated or truncated:
                break
            s, a = s2, a2
        returns.append(total)
    return returns


def sarsa_other_style(env, agent, episodes, seed):
    """Written differently: a while-not-done loop, an array of returns."""
    out = np.zeros(episodes)
    s, _ = env.reset(seed=seed)
    for k in range(episodes):
        if k:
            s, _ = env.reset()
        a = agent.choose_action(s)
        done = False
        while not done:
            s2, r, term, trunc, _ = env.step(a)
            out[k] += r
            a2 = 0 if term else agent.choose_action(s2)
            agent.update(s, a, r, s2, a2, term)
            s, a, done = s2, a2, term or trunc
    return out


def sarsa_chooses_twice(env, agent, episodes, seed):
    """Bootstraps on one a' and then draws another one to take."""
    returns = []
    for episode in range(episodes):
        s, _ = env.reset(seed=seed) if episode == 0 else env.reset()
        total, done = 0.0, False
        while not done:
            a = agent.choose_action(s)
            s2, r, terminated, truncated, _ = env.step(a)
            total += r
            a2 = None if terminated else agent.choose_action(s2)
            agent.update(s, a, r, s2, a2, done=terminated)
            s, done = s2, terminated or truncated
        returns.append(total)
    return returns


def sarsa_truncation_as_done(env, agent, episodes, seed):
    returns = []
    for episode in range(episodes):
        s, _ = env.reset(seed=seed) if episode == 0 else env.reset()
        a, total = agent.choose_action(s), 0.0
        while True:
            s2, r, terminated, truncated, _ = env.step(a)
            total += r
            done = terminated or truncated
            a2 = None if done else agent.choose_action(s2)
            agent.update(s, a, r, s2, a2, done=done)
            if done:
                break
            s, a = s2, a2
        returns.append(total)
    return returns


def sarsa_reseeds(env, agent, episodes, seed):
    returns = []
    for _ in range(episodes):
        s, _ = env.reset(seed=seed)
        a, total = agent.choose_action(s), 0.0
        while True:
            s2, r, terminated, truncated, _ = env.step(a)
            total += r
            a2 = None if terminated else agent.choose_action(s2)
            agent.update(s, a, r, s2, a2, done=terminated)
            if terminated or truncated:
                break
            s, a = s2, a2
        returns.append(total)
    return returns


def sarsa_no_return(env, agent, episodes, seed):
    sarsa_right(env, agent, episodes, seed)


@pytest.mark.parametrize("fn", [sarsa_right, sarsa_other_style])
def test_check_sarsa_loop_accepts(fn, capsys):
    check_sarsa_loop(fn)
    assert capsys.readouterr().out == (
        "\u2713 Exercise 4.4 (sarsa_train): all 3 checks passed\n"
    )


@pytest.mark.parametrize(
    "fn, match",
    [
        (
            sarsa_chooses_twice,
            r"the action a' you bootstrap on must be the one",
        ),
        (sarsa_truncation_as_done, r"truncated\) does not end the task"),
        (sarsa_reseeds, r"seed only the first reset"),
        (sarsa_no_return, r"returned None"),
        (lambda env, agent, n, seed: [0.0] * n, r"first episode with env.reset\(seed"),
    ],
)
def test_check_sarsa_loop_rejects(fn, match):
    with pytest.raises(AssertionError, match=match):
        check_sarsa_loop(fn)


# ------------------------------------------------------- optimistic start
def optimistic(seed, q0=1.0, cls=QLearningAgent, **kwargs):
    params = {"alpha": 0.1, "gamma": 0.99, "epsilon": 0.0, "seed": seed, **kwargs}
    agent = cls(16, 4, **params)
    agent.q_table[:] = q0
    return agent


def test_check_optimistic_agent_accepts(capsys):
    check_optimistic_agent(optimistic)
    assert capsys.readouterr().out == (
        "\u2713 Exercise 4.5 (optimistic_agent): all 3 checks passed\n"
    )


def optimistic_live_only(seed):
    """Holes and goal left at 0: their rows are never used, so also right."""
    agent = optimistic(seed)
    agent.q_table[[5, 7, 11, 12, 15]] = 0.0
    return agent


def test_check_optimistic_agent_accepts_terminal_rows_left_at_zero(capsys):
    check_optimistic_agent(optimistic_live_only)
    assert "all 3 checks passed" in capsys.readouterr().out


def half_optimistic(seed):
    agent = optimistic(seed)
    agent.q_table[:8] = 0.0
    return agent


@pytest.mark.parametrize(
    "make_agent, match",
    [
        (lambda s: optimistic(s, q0=0.0), r"start every entry .* at \+1 .* 0 to 0"),
        (half_optimistic, r"start every entry .* range from 0 to 1"),
        (lambda s: optimistic(s, epsilon=0.1), r"epsilon is 0.1; set epsilon=0.0"),
        (lambda s: optimistic(s, gamma=0.9), r"use alpha=0.1 and gamma=0.99"),
        (lambda s: optimistic(s, cls=ExpectedSarsaAgent), r"return a .*QLearningAgent"),
        (lambda s: QLearningAgent(48, 4), r"16 states and 4 actions"),
        (lambda s: "agent", r"got str"),
    ],
)
def test_check_optimistic_agent_rejects(make_agent, match):
    with pytest.raises(AssertionError, match=match):
        check_optimistic_agent(make_agent)


def test_check_optimistic_agent_rejects_too_few_episodes_of_learning(monkeypatch):
    """The success check itself: after 20 episodes the policy is not yet good."""
    import rlbook.checks.tabular as mod

    monkeypatch.setattr(mod, "_OPTIMISTIC_EPISODES", 20)
    with pytest.raises(AssertionError, match=r"probability 0\.\d+ after 20"):
        check_optimistic_agent(optimistic)
