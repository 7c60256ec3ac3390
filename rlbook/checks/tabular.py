"""Exercise checkers for chapter 4 (ε-greedy, Q-learning, Expected SARSA, the SARSA
loop, optimistic initialisation).

Each ``check_*(student_fn)`` follows :mod:`rlbook.checks._common`: one success line,
one "not attempted yet" line for an unattempted exercise, or a ``CheckFailed``
(an ``AssertionError``) whose message names the mistake.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from rlbook.checks._common import as_array, call, checker, compare, fail

__all__ = [
    "check_epsilon_greedy",
    "check_expected_sarsa_target",
    "check_optimistic_agent",
    "check_q_update",
    "check_sarsa_loop",
]


# ------------------------------------------------------------- ε-greedy
_N_DRAWS = 4000
_N_REPEAT = 200  # draws repeated with an identically seeded rng

_EG_CASES = [
    ([0.0, 3.0, 1.0, 2.0], 0.0, "epsilon = 0, one best action"),
    ([1.0, 5.0, 5.0, 0.0], 0.0, "epsilon = 0, two tied best actions"),
    ([0.0, 0.0, 1.0], 1.0, "epsilon = 1"),
    ([2.0, 0.0, 1.0, 0.0], 0.3, "epsilon = 0.3"),
    ([5.0, 5.0, 0.0], 0.3, "epsilon = 0.3, two tied best actions"),
]

_USE_RNG = (
    "your function did not draw from the rng argument: take every random number "
    "from rng (rng.random(), rng.integers(...)), not from np.random.*, random.* or "
    "a np.random.default_rng of your own (a fresh default_rng(0) in every call "
    "repeats the same 'random' number forever)"
)


def _draw_actions(fn: Callable, q_row: list, eps: float, seed: int, n: int) -> tuple:
    """``n`` actions of ``fn`` from ``default_rng(seed)``, and whether it drew."""

    def many(q, e, rng):
        return [fn(q.copy(), e, rng) for _ in range(n)]

    q = np.array(q_row, dtype=float)
    actions, copies = call(many, q, eps, np.random.default_rng(seed), mutates=True)
    fresh = np.random.default_rng(seed).bit_generator.state
    drew = copies[2].bit_generator.state != fresh
    for a in actions:
        if isinstance(a, (bool, np.bool_)) or not isinstance(a, (int, np.integer)):
            fail(f"return an int action, got {a!r}")
        if not 0 <= a < len(q_row):
            fail(f"action {int(a)} is outside 0..{len(q_row) - 1}")
    return [int(a) for a in actions], drew


def _hint_epsilon_greedy(got: np.ndarray, want: np.ndarray, q_row: list, eps: float):
    q = np.array(q_row)
    best = np.flatnonzero(q == q.max())
    others = np.flatnonzero(q != q.max())
    if len(best) > 1 and got[best[0]] > 0.99 - eps:
        return (
            "ties always go to the first best action (np.argmax does that): "
            "choose uniformly among all actions with the largest value"
        )
    if eps == 0.0 and got[best].sum() < 0.99:
        return (
            "with epsilon = 0 the action must always be a best action "
            "(explore with probability epsilon, not 1 - epsilon)"
        )
    if eps > 0 and abs(got[best].sum() - (1 - eps)) <= 0.03 < eps / len(q_row):
        return (
            "when exploring, draw uniformly among ALL actions (the greedy one "
            "included), so a best action has probability 1 - eps + eps / A"
        )
    if eps > 0 and abs(got[best].sum() - eps) <= 0.03:
        return "explore with probability epsilon, exploit with 1 - epsilon"
    if eps > 0 and len(best) > 1 and others.size and got[others].sum() == 0:
        return (
            "explore with probability epsilon in every state, also when several "
            "actions tie for best: every other action gets epsilon / A"
        )
    shown = ", ".join(f"{p:.3f}" for p in got)
    expect = ", ".join(f"{p:.3f}" for p in want)
    return f"action frequencies [{shown}], expected about [{expect}]"


@checker("Exercise 4.1", "my_epsilon_greedy")
def check_epsilon_greedy(student_fn: Callable[..., Any]) -> int:
    """Check ``student_fn(q_row, epsilon, rng) -> int``: ε-greedy with ties broken at
    random.

    The action frequencies over 4000 draws must match

    .. math:: \\pi(a) = \\frac{\\varepsilon}{A} + (1 - \\varepsilon)
              \\frac{[a \\text{ is a best action}]}{\\#\\text{best actions}}

    within 5 standard errors, in five cases (tied best actions, ε = 0, 0.3, 1).
    All randomness must come from ``rng``: a case that needs a random draw must
    advance it, and 200 draws repeated from an identically seeded generator must
    give the same actions.

    Examples
    --------
    >>> from rlbook.exploration import epsilon_greedy
    >>> check_epsilon_greedy(epsilon_greedy)
    ✓ Exercise 4.1 (my_epsilon_greedy): all 5 checks passed
    """
    from rlbook.exploration import epsilon_greedy_probs

    for i, (q_row, eps, what) in enumerate(_EG_CASES):
        actions, drew = _draw_actions(student_fn, q_row, eps, 100 + i, _N_DRAWS)
        q = np.array(q_row)
        needs_draw = eps > 0 or np.count_nonzero(q == q.max()) > 1
        if needs_draw and not drew:
            fail(f"({what}) {_USE_RNG}")
        got = np.bincount(actions, minlength=len(q_row)) / len(actions)
        want = epsilon_greedy_probs(q_row, eps)
        tol = 5 * np.sqrt(want * (1 - want) / _N_DRAWS) + 1e-9
        if not np.all(np.abs(got - want) <= tol):
            fail(f"({what}) {_hint_epsilon_greedy(got, want, q_row, eps)}")
        again, _ = _draw_actions(student_fn, q_row, eps, 100 + i, _N_REPEAT)
        if again != actions[:_N_REPEAT]:
            fail(
                f"({what}) two runs with identically seeded rng gave different "
                "actions: draw all randomness from the rng argument (not "
                "np.random.*, random.* or a generator of your own)"
            )
    return len(_EG_CASES)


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


def _hint_q(case: tuple, got: np.ndarray) -> str:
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


def _q_result(out: Any, table: np.ndarray, before: np.ndarray, what: str):
    """The updated table: ``out`` when it is a table, else the table the student
    was given (in place; a returned TD error or None is fine then)."""
    if out is None or (np.ndim(out) == 0 and not isinstance(out, (str, bytes))):
        if out is not None and np.array_equal(table, before):
            fail(
                f"({what}) your function returned {out!r} and left Q unchanged: "
                "update Q[s, a] in place (returning the TD error as well is fine) "
                "or return the new table"
            )
        return table
    return as_array(out, f"({what}) the returned table", before.shape)


@checker("Exercise 4.2", "q_update")
def check_q_update(student_fn: Callable[..., Any]) -> int:
    """Check ``student_fn(Q, s, a, r, s_next, done, alpha, gamma)``, the Q-learning
    update

    .. math:: Q(s, a) \\leftarrow Q(s, a) + \\alpha [r + \\gamma (1 - d)
              \\max_{a'} Q(s', a') - Q(s, a)].

    It may change ``Q`` in place (and return nothing, or the TD error, as
    ``rlbook.tabular.QLearningAgent.update`` does) or return the new table.

    Examples
    --------
    >>> def q_update(Q, s, a, r, s_next, done, alpha, gamma):
    ...     target = r if done else r + gamma * Q[s_next].max()
    ...     Q[s, a] += alpha * (target - Q[s, a])
    >>> check_q_update(q_update)
    ✓ Exercise 4.2 (q_update): all 5 checks passed
    """
    cases = _q_cases()
    for case in cases:
        Q, s, a, r, s_next, done, alpha, gamma, what = case
        out, copies = call(
            student_fn,
            Q.copy(),
            s,
            a,
            r,
            s_next,
            done,
            alpha,
            gamma,
            names=("Q", "s", "a", "r", "s_next", "done", "alpha", "gamma"),
            mutates=True,
        )
        got = _q_result(out, copies[0], Q, what)
        want = _reference_q_update(Q, s, a, r, s_next, done, alpha, gamma)
        if not np.allclose(got, want, atol=1e-9):
            fail(_hint_q(case, got))
    return len(cases)


# --------------------------------------------------------- Expected SARSA
#: (r, Q(s', .), epsilon, gamma, done). The first case has A = 3, where the
#: 1 - eps / eps / (A - 1) mistake, the plain mean and the max all differ.
_ES_CASES = [
    (-1.0, [3.0, 0.0, 1.0], 0.3, 1.0, False),
    (0.0, [1.0, 3.0, -1.0, 0.0], 0.1, 0.9, False),
    (1.0, [4.0, 4.0, 0.0], 0.3, 0.5, False),
    (2.0, [1.0, 5.0], 0.2, 0.9, True),
    (0.5, [1.0, -1.0, 2.0], 0.0, 1.0, False),
]


def _expected_sarsa_mistakes(r, q, eps, gamma, done) -> list[tuple[float, str]]:
    """(value, hint) of each common wrong answer for one case."""
    from rlbook.exploration import epsilon_greedy_probs

    n = q.size
    greedy = np.zeros(n)
    greedy[int(np.argmax(q))] = 1.0
    split = (1 - eps) * greedy + (eps / (n - 1)) * (1 - greedy) if n > 1 else greedy
    right = float(epsilon_greedy_probs(q, eps) @ q)
    mistakes = [
        (r + gamma * right, "a terminal transition (done=True) has target r alone"),
        (
            r + gamma * float(split @ q),
            "you gave the best action 1 - eps and each other action eps / (A - 1); "
            "exploring picks among ALL A actions, the best one included, so the "
            "best action has 1 - eps + eps / A and every other one eps / A",
        ),
        (
            r + gamma * float(q.mean()),
            "that is the plain mean of Q(s', .) (the policy of epsilon = 1): weight "
            "each action by its eps-greedy probability",
        ),
        (
            r + gamma * float(q.max()),
            "that is Q-learning's target (the max): "
            "average over the eps-greedy policy instead",
        ),
        (r + right, "multiply the expected next value by gamma"),
    ]
    return mistakes if done else mistakes[1:]


@checker("Exercise 4.3", "expected_sarsa_target")
def check_expected_sarsa_target(student_fn: Callable[..., Any]) -> int:
    """Check ``student_fn(r, q_next_row, epsilon, gamma, done) -> float``, the
    Expected SARSA target
    :math:`y = r + \\gamma (1 - d) \\sum_{a'} \\pi(a' \\mid s') Q(s', a')` with
    :math:`\\pi` ε-greedy (ties sharing the greedy probability).

    Examples
    --------
    >>> from rlbook.exploration import epsilon_greedy_probs
    >>> def target(r, q_next, epsilon, gamma, done):
    ...     if done:
    ...         return r
    ...     return r + gamma * epsilon_greedy_probs(q_next, epsilon) @ q_next
    >>> check_expected_sarsa_target(target)
    ✓ Exercise 4.3 (expected_sarsa_target): all 5 checks passed
    """
    from rlbook.exploration import epsilon_greedy_probs

    for r, q_next, eps, gamma, done in _ES_CASES:
        q = np.array(q_next)
        want = r if done else r + gamma * float(epsilon_greedy_probs(q, eps) @ q)
        what = f"r = {r:g}, Q(s', .) = {q_next}, eps = {eps:g}, gamma = {gamma:g}"
        what += ", done" if done else ""
        out, _ = call(
            student_fn, r, q, eps, gamma, done, names=("r", "q_next", "epsilon")
        )
        got = float(as_array(out, f"({what}) the target", ()))
        if math.isclose(got, want, abs_tol=1e-9):
            continue
        for value, hint in _expected_sarsa_mistakes(r, q, eps, gamma, done):
            if math.isclose(got, value, abs_tol=1e-9):
                fail(f"({what}) got {got:.4f}: {hint}")
        compare(got, want, f"({what}) the target")
    return len(_ES_CASES)


# ------------------------------------------------------------- SARSA loop
class _RecordingEnv:
    """A toy-text env that remembers every reset seed and every action."""

    def __init__(self, env: Any) -> None:
        self.env = env
        self.observation_space, self.action_space = (
            env.observation_space,
            env.action_space,
        )
        self.seeds: list[Any] = []
        self.actions: list[int] = []
        self.ends: list[tuple[bool, bool]] = []  # (terminated, truncated) per step

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self.seeds.append(seed)
        return self.env.reset(seed=seed)

    def step(self, action: int):
        self.actions.append(int(action))
        out = self.env.step(action)
        self.ends.append((bool(out[2]), bool(out[3])))
        return out


def _sarsa_setup(seed: int) -> tuple[Any, Any]:
    import gymnasium as gym

    from rlbook.tabular import FastToyTextEnv, SarsaAgent

    class RecordingSarsa(SarsaAgent):
        def update(self, state, action, reward, next_state, next_action, done=False):
            self.calls.append((next_action, done))
            return super().update(state, action, reward, next_state, next_action, done)

    agent = RecordingSarsa(16, 4, alpha=0.5, gamma=0.95, epsilon=0.2, seed=seed)
    agent.calls = []
    # random start values, so that every bootstrap (or its absence) shows
    agent.q_table[:] = np.random.default_rng(seed + 7).uniform(0, 1, (16, 4))
    env = FastToyTextEnv(gym.make("FrozenLake-v1"))
    env.max_episode_steps = 20  # so that some episodes end by truncation
    return _RecordingEnv(env), agent


def _hint_sarsa(env: _RecordingEnv, agent: Any) -> str | None:
    if not env.seeds or env.seeds[0] is None:
        return "start the first episode with env.reset(seed=seed)"
    if any(s is not None for s in env.seeds[1:]):
        return "seed only the first reset; later episodes call env.reset()"
    if len(agent.calls) != len(env.actions):
        return (
            f"{len(env.actions)} steps but {len(agent.calls)} calls of agent.update: "
            "update once after every step"
        )
    for t, ((a2, done), (term, trunc)) in enumerate(
        zip(agent.calls, env.ends, strict=True)
    ):
        if done != term:
            if trunc and done:
                return (
                    "a time limit (truncated) does not end the task: its last "
                    "update still bootstraps, so pass done=terminated"
                )
            return (
                "pass done=terminated: after a hole or the goal nothing is bootstrapped"
            )
        taken = t + 1 < len(env.actions) and env.actions[t + 1] == a2
        if not (done or trunc or taken):  # after a truncation a2 is never taken
            return (
                "the action a' you bootstrap on must be the one you take next: choose "
                "a2 = agent.choose_action(s2) before the update, pass it to "
                "agent.update, then step with a2 (do not choose again)"
            )
    return None


@checker("Exercise 4.4", "sarsa_train")
def check_sarsa_loop(student_fn: Callable[..., Any], episodes: int = 40) -> int:
    """Check ``student_fn(env, agent, episodes, seed) -> list of returns``, SARSA's
    episode loop, against :func:`rlbook.tabular.train` on the same seed.

    The checker runs both on slippery FrozenLake (a :class:`~rlbook.tabular.
    FastToyTextEnv` with a 20-step limit, so that
    some episodes are truncated) with a :class:`~rlbook.tabular.SarsaAgent`
    whose table starts at random values, and compares the returns of every
    episode and the final table. It records every reset, step and update, so a
    mismatch is named: an unseeded first reset, a reseed every episode, ``a'``
    chosen twice, ``done`` not equal to ``terminated``.

    Examples
    --------
    >>> def sarsa_train(env, agent, episodes, seed):
    ...     returns = []
    ...     for episode in range(episodes):
    ...         s, _ = env.reset(seed=seed) if episode == 0 else env.reset()
    ...         a, total = agent.choose_action(s), 0.0
    ...         while True:
    ...             s2, r, terminated, truncated, _ = env.step(a)
    ...             total += r
    ...             a2 = None if terminated else agent.choose_action(s2)
    ...             agent.update(s, a, r, s2, a2, done=terminated)
    ...             if terminated or truncated:
    ...                 break
    ...             s, a = s2, a2
    ...         returns.append(total)
    ...     return returns
    >>> check_sarsa_loop(sarsa_train)
    ✓ Exercise 4.4 (sarsa_train): all 3 checks passed
    """
    from rlbook.tabular import train

    seed = 3
    ref_env, ref_agent = _sarsa_setup(seed)
    want = train(ref_env, ref_agent, episodes, seed=seed).history["return"]
    env, agent = _sarsa_setup(seed)
    out, (env, agent, _, _) = call(
        student_fn, env, agent, episodes, seed, names=("env", "agent"), mutates=True
    )
    got = as_array(out, "the returns", None)
    if got.shape != (episodes,):
        fail(
            f"return one total reward per episode: {episodes} numbers, "
            f"got shape {got.shape}"
        )
    hint = _hint_sarsa(env, agent)
    if hint is not None:
        fail(hint)
    compare(got, want.to_numpy(), "the returns per episode")
    compare(agent.q_table, ref_agent.q_table, "the final Q-table", atol=1e-9)
    return 3


# ------------------------------------------------------- optimistic start
_OPTIMISTIC_SEEDS = (0, 1, 2)
_OPTIMISTIC_EPISODES = 1000
_OPTIMISTIC_SUCCESS = 0.7  # the optimal stationary policy reaches 0.7402


def _check_optimistic(agent: Any) -> None:
    from rlbook.tabular import QLearningAgent

    if not isinstance(agent, QLearningAgent):
        fail(f"return a rlbook.tabular.QLearningAgent, got {type(agent).__name__}")
    if agent.q_table.shape != (16, 4):
        fail(
            "FrozenLake has 16 states and 4 actions; the table is "
            f"{agent.q_table.shape}"
        )
    live = np.ones(16, dtype=bool)
    live[[5, 7, 11, 12, 15]] = False  # holes and goal: their rows are never used
    if not np.all(agent.q_table[live] == 1.0):
        fail(
            "start every entry of the table at +1 (agent.q_table[:] = 1.0); its "
            f"entries range from {agent.q_table.min():g} to {agent.q_table.max():g}"
        )
    if agent.epsilon != 0.0:
        fail(
            f"epsilon is {agent.epsilon:g}; set epsilon=0.0 so that the optimism "
            "alone drives the exploration"
        )
    if (agent.alpha, agent.gamma) != (0.1, 0.99):
        fail(
            f"use alpha=0.1 and gamma=0.99 (got alpha={agent.alpha:g}, "
            f"gamma={agent.gamma:g})"
        )


@checker("Exercise 4.5", "optimistic_agent")
def check_optimistic_agent(make_agent: Callable[[int], Any]) -> int:
    """Check ``make_agent(seed)``: an untrained Q-learning agent for slippery
    FrozenLake (16 states, 4 actions) with α = 0.1, γ = 0.99, ε = 0 and every
    entry of its table at +1, above any return the lake pays ("optimism in the
    face of uncertainty").

    The checker trains the agents of seeds 0, 1, 2 for 1000 episodes with
    :func:`rlbook.tabular.train` and requires each greedy policy to reach the goal
    within the 100-step limit with probability at least 0.7 (computed exactly;
    the optimum is 0.7442). With ε = 0 the optimism alone makes the agent explore.

    Examples
    --------
    >>> from rlbook.tabular import QLearningAgent
    >>> def make_agent(seed):
    ...     agent = QLearningAgent(16, 4, alpha=0.1, gamma=0.99, epsilon=0.0, seed=seed)
    ...     agent.q_table[:] = 1.0
    ...     return agent
    >>> check_optimistic_agent(make_agent)
    ✓ Exercise 4.5 (optimistic_agent): all 3 checks passed
    """
    import gymnasium as gym

    from rlbook.dp import expected_return_within
    from rlbook.mdp import TabularMDP
    from rlbook.tabular import FastToyTextEnv, train

    lake = gym.make("FrozenLake-v1")
    mdp = TabularMDP.from_gymnasium(lake, gamma=0.99)
    for seed in _OPTIMISTIC_SEEDS:
        agent, _ = call(make_agent, seed, names=("seed",))
        _check_optimistic(agent)
        train(FastToyTextEnv(lake), agent, _OPTIMISTIC_EPISODES, seed=seed)
        success = expected_return_within(mdp, agent.greedy_policy(), 0, 100)
        if success < _OPTIMISTIC_SUCCESS:
            fail(
                f"with seed {seed} the greedy policy succeeds with probability "
                f"{success:.3f} after {_OPTIMISTIC_EPISODES} episodes (at least "
                f"{_OPTIMISTIC_SUCCESS} expected)"
            )
    return len(_OPTIMISTIC_SEEDS)
