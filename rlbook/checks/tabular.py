"""Exercise checkers for chapter 4 (Q-learning, ε-greedy, Expected SARSA).

Each ``check_*(student_fn)`` runs the student's function on small cases with known
answers, prints one success line, or raises ``AssertionError`` with a hint.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = [
    "check_epsilon_greedy",
    "check_expected_sarsa_target",
    "check_optimistic_agent",
    "check_q_update",
]


# ----------------------------------------------------------------- Q update
def _reference_q_update(Q, s, a, r, s_next, done, alpha, gamma):
    Q = Q.copy()
    target = r if done else r + gamma * Q[s_next].max()
    Q[s, a] += alpha * (target - Q[s, a])
    return Q


def _q_cases() -> list[tuple]:
    """(Q, s, a, r, s_next, done, alpha, gamma, what-it-tests)."""
    base = np.array(
        [[0.0, 0.0], [1.0, -2.0], [3.0, 5.0], [-1.0, -4.0], [0.5, 0.5]], dtype=float
    )
    return [
        (np.zeros((5, 2)), 0, 1, 10.0, 3, False, 0.1, 0.9, "the seed's example"),
        (base, 1, 0, 1.0, 2, False, 0.5, 0.9, "bootstrapping from max_a Q(s', a)"),
        (base, 2, 1, -1.0, 3, False, 0.2, 0.5, "a negative next-state value"),
        (base, 3, 1, 2.0, 2, True, 0.5, 0.9, "a terminal transition"),
        (base, 2, 0, 0.0, 2, False, 1.0, 1.0, "alpha = 1 and s' = s"),
    ]


def _hint_q(case, got: np.ndarray) -> str:
    Q, s, a, r, s_next, done, alpha, gamma, what = case
    want = _reference_q_update(Q, s, a, r, s_next, done, alpha, gamma)
    changed = np.argwhere(~np.isclose(got, Q))
    if changed.size == 0:
        return "Q did not change: update Q[s, a] in place or return the new table"
    if len(changed) > 1 or tuple(changed[0]) != (s, a):
        return "only Q[s, a] may change"
    if done:
        boot = _reference_q_update(Q, s, a, r, s_next, False, alpha, gamma)
        if np.isclose(got[s, a], boot[s, a]):
            return (
                "after a terminal transition (done=True) there is no next state: "
                "the target is r alone, with no gamma * max Q(s', .)"
            )
    if np.isclose(got[s, a], Q[s, a] + alpha * (r + gamma * Q[s].max() - Q[s, a])):
        return "bootstrap from the next state's row Q[s_next], not Q[s]"
    full_step = r if done else r + gamma * Q[s_next].max()
    if alpha < 1 and np.isclose(got[s, a], full_step):
        return "move Q[s, a] only a step alpha towards the target"
    mean_boot = Q[s, a] + alpha * (r + gamma * Q[s_next].mean() - Q[s, a])
    if not done and np.isclose(got[s, a], mean_boot):
        return "Q-learning's target uses the max over next actions, not the mean"
    return (
        f"in the case '{what}' Q[{s}, {a}] should become {want[s, a]:.4f} "
        f"but is {got[s, a]:.4f}"
    )


def check_q_update(student_fn: Callable[..., Any]) -> None:
    """Check ``student_fn(Q, s, a, r, s_next, done, alpha, gamma)``, the Q-learning
    update

    .. math:: Q(s, a) \\leftarrow Q(s, a) + \\alpha [r + \\gamma (1 - d)
              \\max_{a'} Q(s', a') - Q(s, a)].

    It may change ``Q`` in place or return the new table.

    Examples
    --------
    >>> def q_update(Q, s, a, r, s_next, done, alpha, gamma):
    ...     target = r if done else r + gamma * Q[s_next].max()
    ...     Q[s, a] += alpha * (target - Q[s, a])
    >>> check_q_update(q_update)
    check_q_update: all 5 cases agree with the Q-learning update.
    """
    cases = _q_cases()
    for case in cases:
        Q, s, a, r, s_next, done, alpha, gamma, what = case
        table = Q.copy()
        out = student_fn(table, s, a, r, s_next, done, alpha, gamma)
        got = np.asarray(out if out is not None else table, dtype=float)
        if got.shape != Q.shape:
            raise AssertionError(
                f"check_q_update: expected a table of shape {Q.shape}, got {got.shape}"
            )
        want = _reference_q_update(Q, s, a, r, s_next, done, alpha, gamma)
        if not np.allclose(got, want, atol=1e-9):
            raise AssertionError(f"check_q_update: {_hint_q(case, got)}")
    print(f"check_q_update: all {len(cases)} cases agree with the Q-learning update.")


# ------------------------------------------------------------- ε-greedy
_N_DRAWS = 4000
_N_REPEAT = 200  # draws repeated with an identically seeded rng


def _draw_actions(student_fn, q_row, epsilon, seed, n) -> list[int]:
    """``n`` actions of the student's function from ``default_rng(seed)``."""
    rng = np.random.default_rng(seed)
    actions = []
    for _ in range(n):
        a = student_fn(np.array(q_row, dtype=float), epsilon, rng)
        if isinstance(a, (bool, np.bool_)) or not isinstance(a, (int, np.integer)):
            raise AssertionError(
                f"check_epsilon_greedy: return an int action, got {a!r}"
            )
        if not 0 <= a < len(q_row):
            raise AssertionError(
                f"check_epsilon_greedy: action {int(a)} is outside 0..{len(q_row) - 1}"
            )
        actions.append(int(a))
    return actions


def _frequencies(actions: list[int], n_actions: int) -> np.ndarray:
    return np.bincount(actions, minlength=n_actions) / len(actions)


def check_epsilon_greedy(student_fn: Callable[..., Any]) -> None:
    """Check ``student_fn(q_row, epsilon, rng) -> int``: ε-greedy with ties broken at
    random.

    The action frequencies over 4000 draws must match

    .. math:: \\pi(a) = \\frac{\\varepsilon}{A} + (1 - \\varepsilon)
              \\frac{[a \\text{ is a best action}]}{\\#\\text{best actions}}

    within 5 standard errors, in five cases (one with tied best actions and
    ε > 0). The student's function must draw all its randomness from ``rng``: the
    first 200 draws are repeated with an identically seeded generator and must
    give the same actions (a function using ``np.random.*``, ``random.*`` or a
    generator of its own does not).

    Examples
    --------
    >>> from rlbook.tabular import epsilon_greedy
    >>> check_epsilon_greedy(epsilon_greedy)
    check_epsilon_greedy: frequencies match in 5 cases; actions reproducible from rng.
    """
    from rlbook.tabular import epsilon_greedy_probs

    cases = [
        ([0.0, 3.0, 1.0, 2.0], 0.0, "epsilon = 0, one best action"),
        ([1.0, 5.0, 5.0, 0.0], 0.0, "epsilon = 0, two tied best actions"),
        ([0.0, 0.0, 1.0], 1.0, "epsilon = 1"),
        ([2.0, 0.0, 1.0, 0.0], 0.3, "epsilon = 0.3"),
        ([5.0, 5.0, 0.0], 0.3, "epsilon = 0.3, two tied best actions"),
    ]
    for i, (q_row, eps, what) in enumerate(cases):
        actions = _draw_actions(student_fn, q_row, eps, 100 + i, _N_DRAWS)
        got = _frequencies(actions, len(q_row))
        want = epsilon_greedy_probs(q_row, eps)
        tol = 5 * np.sqrt(want * (1 - want) / _N_DRAWS) + 1e-9
        if np.all(np.abs(got - want) <= tol):
            again = _draw_actions(student_fn, q_row, eps, 100 + i, _N_REPEAT)
            if again != actions[:_N_REPEAT]:
                raise AssertionError(
                    f"check_epsilon_greedy ({what}): two runs with identically "
                    "seeded rng gave different actions: draw all randomness from "
                    "the rng argument (not np.random.*, random.* or a generator "
                    "of your own)"
                )
            continue
        q = np.array(q_row)
        best = np.flatnonzero(q == q.max())
        others = np.flatnonzero(q != q.max())
        if len(best) > 1 and got[best[0]] > 0.99 - eps:
            hint = (
                "ties always go to the first best action (np.argmax does that): "
                "choose uniformly among all actions with the largest value"
            )
        elif eps == 0.0 and got[best].sum() < 0.99:
            hint = (
                "with epsilon = 0 the action must always be a best action "
                "(explore with probability epsilon, not 1 - epsilon)"
            )
        elif eps > 0 and abs(got[best].sum() - (1 - eps)) <= 0.03 < eps / len(q_row):
            hint = (
                "when exploring, draw uniformly among ALL actions (the greedy one "
                "included), so a best action has probability 1 - eps + eps / A"
            )
        elif eps > 0 and abs(got[best].sum() - eps) <= 0.03:
            hint = "explore with probability epsilon, exploit with 1 - epsilon"
        elif eps > 0 and len(best) > 1 and others.size and got[others].sum() == 0:
            hint = (
                "explore with probability epsilon in every state, also when several "
                "actions tie for best: every other action gets epsilon / A"
            )
        else:
            shown = ", ".join(f"{p:.3f}" for p in got)
            expect = ", ".join(f"{p:.3f}" for p in want)
            hint = f"frequencies [{shown}], expected about [{expect}]"
        raise AssertionError(f"check_epsilon_greedy ({what}): {hint}")
    print(
        f"check_epsilon_greedy: frequencies match in {len(cases)} cases; "
        "actions reproducible from rng."
    )


# --------------------------------------------------------- Expected SARSA
def check_expected_sarsa_target(student_fn: Callable[..., Any]) -> None:
    """Check ``student_fn(r, q_next_row, epsilon, gamma, done) -> float``, the
    Expected SARSA target
    :math:`y = r + \\gamma (1 - d) \\sum_{a'} \\pi(a' \\mid s') Q(s', a')` with
    :math:`\\pi` ε-greedy (ties sharing the greedy probability).

    Examples
    --------
    >>> from rlbook.tabular import epsilon_greedy_probs
    >>> def target(r, q_next, epsilon, gamma, done):
    ...     if done:
    ...         return r
    ...     return r + gamma * epsilon_greedy_probs(q_next, epsilon) @ q_next
    >>> check_expected_sarsa_target(target)
    check_expected_sarsa_target: all 5 targets are right.
    """
    from rlbook.tabular import epsilon_greedy_probs

    cases = [
        (-1.0, [2.0, 0.0], 0.5, 1.0, False),
        (0.0, [1.0, 3.0, -1.0, 0.0], 0.1, 0.9, False),
        (1.0, [4.0, 4.0, 0.0], 0.3, 0.5, False),
        (2.0, [1.0, 5.0], 0.2, 0.9, True),
        (0.5, [1.0, -1.0, 2.0], 0.0, 1.0, False),
    ]
    for r, q_next, eps, gamma, done in cases:
        q = np.array(q_next)
        want = r if done else r + gamma * float(epsilon_greedy_probs(q, eps) @ q)
        got = float(student_fn(r, q.copy(), eps, gamma, done))
        if math.isclose(got, want, abs_tol=1e-9):
            continue
        if done and math.isclose(
            got, r + gamma * float(epsilon_greedy_probs(q, eps) @ q)
        ):
            hint = "a terminal transition (done=True) has target r alone"
        elif math.isclose(got, r + gamma * q.max()):
            hint = "that is Q-learning's target: average over the eps-greedy policy"
        elif math.isclose(got, r + gamma * q.mean()):
            hint = "that is the uniform average: weight by the eps-greedy probabilities"
        else:
            hint = f"for Q(s', .) = {q_next}, eps = {eps}, expected {want:.4f}"
        raise AssertionError(f"check_expected_sarsa_target: got {got:.4f}; {hint}")
    print(f"check_expected_sarsa_target: all {len(cases)} targets are right.")


# ------------------------------------------------------- optimistic start
_OPTIMISTIC_SEEDS = (0, 1, 2)
_OPTIMISTIC_EPISODES = 100


def check_optimistic_agent(make_agent: Callable[[int], Any]) -> None:
    """Check ``make_agent(seed)``: an untrained Q-learning agent for CliffWalking
    (48 states, 4 actions) with α = 0.5, γ = 1, ε = 0 and every entry of its table
    at +1 ("optimism in the face of uncertainty").

    The checker then trains the agents of seeds 0, 1, 2 for 100 episodes with
    :func:`rlbook.tabular.train` and requires every greedy path from the start to
    be the optimal 13 steps: with ε = 0 the optimism alone makes the agent explore.

    Examples
    --------
    >>> from rlbook.tabular import QLearningAgent
    >>> def make_agent(seed):
    ...     agent = QLearningAgent(48, 4, alpha=0.5, gamma=1.0, epsilon=0.0, seed=seed)
    ...     agent.q_table[:] = 1.0
    ...     return agent
    >>> check_optimistic_agent(make_agent)  # doctest: +NORMALIZE_WHITESPACE
    check_optimistic_agent: all 3 seeds walk the 13-step path after 100 episodes
    with ε = 0; the first episode took 372 to 484 steps.
    """
    import gymnasium as gym

    from rlbook.rollout import run_episode
    from rlbook.tabular import QLearningAgent, train

    first, agents = [], []
    for seed in _OPTIMISTIC_SEEDS:
        agent = make_agent(seed)
        if not isinstance(agent, QLearningAgent):
            raise AssertionError(
                "check_optimistic_agent: return a rlbook.tabular.QLearningAgent, got "
                f"{type(agent).__name__}"
            )
        if agent.q_table.shape != (48, 4):
            raise AssertionError(
                "check_optimistic_agent: CliffWalking has 48 states and 4 actions; "
                f"the table is {agent.q_table.shape}"
            )
        if not np.all(agent.q_table == 1.0):
            raise AssertionError(
                "check_optimistic_agent: start every entry of the table at +1 "
                f"(agent.q_table[:] = 1.0); its entries range from "
                f"{agent.q_table.min():g} to {agent.q_table.max():g}"
            )
        if agent.epsilon != 0.0:
            raise AssertionError(
                f"check_optimistic_agent: epsilon is {agent.epsilon:g}; set "
                "epsilon=0.0 so that the optimism alone drives the exploration"
            )
        if (agent.alpha, agent.gamma) != (0.5, 1.0):
            raise AssertionError(
                f"check_optimistic_agent: use alpha=0.5 and gamma=1.0 (got "
                f"alpha={agent.alpha:g}, gamma={agent.gamma:g})"
            )
        env = gym.make("CliffWalking-v1")
        log = train(env, agent, _OPTIMISTIC_EPISODES, seed=seed).history
        first.append(int(log["length"].iloc[0]))
        agents.append((agent, env))
    for seed, (agent, env) in zip(_OPTIMISTIC_SEEDS, agents, strict=True):
        path = run_episode(agent, env, seed=0, max_steps=100)
        if path.length != 13:
            raise AssertionError(
                f"check_optimistic_agent: with seed {seed} the greedy path has "
                f"{path.length} steps after {_OPTIMISTIC_EPISODES} episodes, not 13"
            )
    print(
        f"check_optimistic_agent: all {len(agents)} seeds walk the 13-step path "
        f"after {_OPTIMISTIC_EPISODES} episodes\nwith ε = 0; the first episode took "
        f"{min(first)} to {max(first)} steps."
    )
