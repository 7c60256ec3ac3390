"""Model-free tabular control: ε-greedy, Q-learning, SARSA, Expected SARSA (chapter 4).

Every agent keeps a table ``q_table[s, a]`` (shape ``(S, A)``, floats, zeros at the
start) and learns from single transitions ``(s, a, r, s')`` by a temporal-difference
update

.. math:: Q(s, a) \\leftarrow Q(s, a) + \\alpha \\,[\\,y - Q(s, a)\\,]

whose target ``y`` is what tells the three methods apart:

* Q-learning: :math:`y = r + \\gamma \\max_{a'} Q(s', a')` (off-policy; its fixed point
  is ``Q*``, the Bellman optimality equation);
* SARSA: :math:`y = r + \\gamma Q(s', a')` with ``a'`` the action actually taken next
  (on-policy);
* Expected SARSA: :math:`y = r + \\gamma \\sum_{a'} \\pi(a' \\mid s') Q(s', a')` with
  ``pi`` the ε-greedy policy.

After a *terminal* transition (``done=True``; Gymnasium's ``terminated``) there is no
next state to bootstrap from and ``y = r``. A *truncated* episode (a time limit) is
not terminal: its last transition still bootstraps.

Conventions
-----------
* ``choose_action`` is ε-greedy and breaks ties among the best actions at random, so
  a table of zeros does not always pick action 0 (the seed text's ``np.argmax`` does).
* ``greedy_action`` (used by :func:`rlbook.rollout.evaluate`) is a pure function of
  the table: the best action, ties going to the lowest index as in
  :func:`rlbook.dp.greedy_policy`. It draws no random numbers, so evaluating an agent
  never changes its training, and the greedy policy ``greedy_policy()`` is one fixed
  ``(S,)`` array that :func:`rlbook.dp.policy_evaluation` can evaluate exactly.
* Randomness comes only from the agent's ``np.random.default_rng(seed)`` and from
  ``env.reset(seed=...)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pandas as pd

from rlbook._validate import check_bool, check_index, check_int, check_seed, check_unit
from rlbook.exploration import (
    ConstantSchedule,
    ExponentialSchedule,
    LinearSchedule,
    UniformStream,
    epsilon_greedy,
    epsilon_greedy_probs,
    select_epsilon_greedy,
)
from rlbook.mdp import TabularMDP, as_policy_matrix
from rlbook.rollout import PolicyAgent, TrainingRun, make_history

__all__ = [
    "ConstantSchedule",
    "ExpectedSarsaAgent",
    "ExponentialSchedule",
    "LinearSchedule",
    "PolicyAgent",
    "QLearningAgent",
    "SarsaAgent",
    "epsilon_greedy",
    "epsilon_greedy_probs",
    "expected_return_within",
    "train",
]


# ------------------------------------------------------------------ agents
class _TabularAgent:
    """Shared state and action selection of the tabular TD agents."""

    #: whether ``update`` needs the next action (SARSA)
    needs_next_action = False

    def __init__(
        self,
        n_states: int,
        n_actions: int,
        alpha: float = 0.1,
        gamma: float = 0.9,
        epsilon: float = 0.1,
        seed: int | None = 0,
    ) -> None:
        self.n_states = check_int(n_states, "n_states", low=1)
        self.n_actions = check_int(n_actions, "n_actions", low=1)
        self.alpha = alpha
        self.gamma = gamma
        self.epsilon = epsilon
        self.rng = np.random.default_rng(check_seed(seed, allow_none=True))
        self.q_table = np.zeros((self.n_states, self.n_actions))
        self._uniform = UniformStream(self.rng)

    # validated hyperparameters (a schedule may change epsilon between episodes)
    @property
    def alpha(self) -> float:
        """Step size α in (0, 1]."""
        return self._alpha

    @alpha.setter
    def alpha(self, value: float) -> None:
        self._alpha = check_unit(value, "alpha", open_low=True)

    @property
    def gamma(self) -> float:
        """Discount factor γ in [0, 1]."""
        return self._gamma

    @gamma.setter
    def gamma(self, value: float) -> None:
        self._gamma = check_unit(value, "gamma")

    @property
    def epsilon(self) -> float:
        """Exploration probability ε in [0, 1]."""
        return self._epsilon

    @epsilon.setter
    def epsilon(self, value: float) -> None:
        self._epsilon = check_unit(value, "epsilon")

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(n_states={self.n_states}, "
            f"n_actions={self.n_actions}, alpha={self.alpha:g}, "
            f"gamma={self.gamma:g}, epsilon={self.epsilon:g})"
        )

    # ---------------------------------------------------- action selection
    def _act(self, state: int) -> int:
        """ε-greedy with random tie-breaking, without argument checks: the one
        implementation in :func:`rlbook.exploration.select_epsilon_greedy`."""
        return select_epsilon_greedy(
            self.q_table[state].tolist(), self._epsilon, self._uniform
        )

    def choose_action(self, state: int) -> int:
        """ε-greedy action in ``state``, ties among the best actions broken at random.

        With probability ε a uniformly random action, else a uniformly random one of
        the actions maximising ``q_table[state]`` (see :func:`epsilon_greedy`).
        """
        return self._act(check_index(state, self.n_states, "state"))

    def greedy_action(self, state: int) -> int:
        """``argmax_a Q(state, a)``, ties to the lowest index; draws no randomness.

        This is the action :func:`rlbook.rollout.evaluate` uses.
        """
        row = self.q_table[check_index(state, self.n_states, "state")].tolist()
        return row.index(max(row))

    def greedy_policy(self) -> np.ndarray:
        """The greedy policy of the table, ``(S,)`` ints (ties to the lowest index)."""
        return np.argmax(self.q_table, axis=1)

    def _check_transition(
        self, state: Any, action: Any, reward: Any, next_state: Any
    ) -> tuple[int, int, float, int]:
        s = check_index(state, self.n_states, "state")
        a = check_index(action, self.n_actions, "action")
        s2 = check_index(next_state, self.n_states, "next_state")
        try:
            r = float(reward)
        except (TypeError, ValueError):
            raise ValueError(f"reward must be a number, got {reward!r}") from None
        if not math.isfinite(r):
            raise ValueError(f"reward must be finite, got {r}")
        return s, a, r, s2

    def _apply(self, s: int, a: int, target: float) -> float:
        """``Q[s, a] += alpha * (target - Q[s, a])``; returns the TD error."""
        row = self.q_table[s]
        delta = target - row[a]
        row[a] += self._alpha * delta
        return float(delta)


class QLearningAgent(_TabularAgent):
    """Tabular Q-learning (Watkins, 1989), the seed text's agent corrected.

    The update after a transition ``(s, a, r, s')`` is

    .. math:: Q(s, a) \\leftarrow Q(s, a) + \\alpha \\left[ r + \\gamma (1 - d)
              \\max_{a'} Q(s', a') - Q(s, a) \\right]

    with ``d = 1`` when the transition terminated the episode.

    Parameters
    ----------
    n_states, n_actions : int
        Size of the table ``q_table``, shape ``(n_states, n_actions)``, zeros at the
        start.
    alpha : float in (0, 1]
        Step size.
    gamma : float in [0, 1]
        Discount factor.
    epsilon : float in [0, 1]
        Exploration probability of :meth:`choose_action`.
    seed : int >= 0 or None
        Seed of the agent's ``np.random.default_rng`` (None: fresh entropy).

    Raises
    ------
    ValueError
        A size that is not a positive integer, ``alpha``, ``gamma``, ``epsilon``
        out of range (also when set later), or ``seed`` not an int >= 0 or None.
        :meth:`update` raises it for a state or action out of range, a reward
        that is not a finite number, or ``done`` that is not a bool.

    Examples
    --------
    The seed text's example: 5 states, 2 actions, one transition ``(0, 1, 10, 3)``.
    Every value starts at 0, so the target is ``10 + 0.9 * 0`` and
    ``Q[0, 1] = 0 + 0.1 * (10 - 0) = 1``.

    >>> agent = QLearningAgent(n_states=5, n_actions=2)
    >>> agent.update(0, 1, 10.0, 3)
    10.0
    >>> agent.q_table[0]
    array([0., 1.])
    >>> agent.update(3, 0, 1.0, 0, done=True)  # terminal: target is r, no max
    1.0
    >>> float(agent.q_table[3, 0])
    0.1
    """

    def update(
        self,
        state: int,
        action: int,
        reward: float,
        next_state: int,
        done: bool = False,
    ) -> float:
        """Apply the Q-learning update for one transition; returns the TD error
        :math:`y - Q(s, a)` before the step.

        ``done`` is Gymnasium's ``terminated`` (not ``truncated``): when True the
        target is ``reward`` alone.
        """
        s, a, r, s2 = self._check_transition(state, action, reward, next_state)
        return self._learn(s, a, r, s2, check_bool(done, "done"))

    def _learn(self, s: int, a: int, r: float, s2: int, done: bool) -> float:
        target = r if done else r + self._gamma * max(self.q_table[s2].tolist())
        return self._apply(s, a, target)


class SarsaAgent(_TabularAgent):
    """Tabular SARSA: on-policy TD control.

    .. math:: Q(s, a) \\leftarrow Q(s, a) + \\alpha \\left[ r + \\gamma (1 - d)
              Q(s', a') - Q(s, a) \\right]

    where ``a'`` is the action the agent *will take* in ``s'`` (chosen by
    :meth:`choose_action` before the update). Parameters as :class:`QLearningAgent`.

    Examples
    --------
    >>> agent = SarsaAgent(3, 2, alpha=0.5, gamma=1.0)
    >>> agent.q_table[1] = [4.0, -2.0]
    >>> agent.update(0, 0, -1.0, 1, next_action=1)  # target -1 + Q[1, 1] = -3
    -3.0
    >>> float(agent.q_table[0, 0])
    -1.5
    """

    needs_next_action = True

    def update(
        self,
        state: int,
        action: int,
        reward: float,
        next_state: int,
        next_action: int | None,
        done: bool = False,
    ) -> float:
        """Apply the SARSA update; returns the TD error. ``next_action`` may be None
        only when ``done`` is True (nothing is bootstrapped then)."""
        s, a, r, s2 = self._check_transition(state, action, reward, next_state)
        if check_bool(done, "done"):
            return self._learn(s, a, r, s2, 0, True)
        if next_action is None:
            raise ValueError("next_action is required unless done=True")
        a2 = check_index(next_action, self.n_actions, "next_action")
        return self._learn(s, a, r, s2, a2, False)

    def _learn(self, s: int, a: int, r: float, s2: int, a2: int, done: bool) -> float:
        target = r if done else r + self._gamma * float(self.q_table[s2, a2])
        return self._apply(s, a, target)


class ExpectedSarsaAgent(_TabularAgent):
    """Tabular Expected SARSA: the SARSA target averaged over the ε-greedy policy.

    .. math:: Q(s, a) \\leftarrow Q(s, a) + \\alpha \\left[ r + \\gamma (1 - d)
              \\sum_{a'} \\pi(a' \\mid s') Q(s', a') - Q(s, a) \\right]

    with :math:`\\pi` the agent's own ε-greedy policy (ties shared equally, see
    :func:`epsilon_greedy_probs`). With ``epsilon = 0`` this is Q-learning.
    Parameters as :class:`QLearningAgent`.

    Examples
    --------
    ``pi(.|s') = (0.75, 0.25)`` for ``Q[1] = (2, 0)`` and ``epsilon = 0.5``, so the
    target is ``0 + 1.0 * (0.75 * 2 + 0.25 * 0) = 1.5``.

    >>> agent = ExpectedSarsaAgent(2, 2, alpha=1.0, gamma=1.0, epsilon=0.5)
    >>> agent.q_table[1] = [2.0, 0.0]
    >>> agent.update(0, 0, 0.0, 1)
    1.5
    """

    def update(
        self,
        state: int,
        action: int,
        reward: float,
        next_state: int,
        done: bool = False,
    ) -> float:
        """Apply the Expected SARSA update; returns the TD error."""
        s, a, r, s2 = self._check_transition(state, action, reward, next_state)
        return self._learn(s, a, r, s2, check_bool(done, "done"))

    def _learn(self, s: int, a: int, r: float, s2: int, done: bool) -> float:
        if done:
            return self._apply(s, a, r)
        row = self.q_table[s2].tolist()
        eps = self._epsilon
        # the tied maxima share 1 - eps equally; their mean is the max itself
        expected = (eps / len(row)) * sum(row) + (1.0 - eps) * max(row)
        return self._apply(s, a, r + self._gamma * expected)


# -------------------------------------------------------------- training
def _discrete_size(space: Any, name: str) -> int:
    n = getattr(space, "n", None)
    if n is None or getattr(space, "start", 0) != 0:
        raise ValueError(
            f"env.{name} must be gymnasium.spaces.Discrete(n) starting at 0, "
            f"got {space!r}"
        )
    return int(n)


def train(
    env: Any,
    agent: _TabularAgent | Callable[[int], _TabularAgent],
    episodes: int,
    seed: int = 0,
    *,
    epsilon: Callable[[int], float] | None = None,
    max_steps: int | None = None,
) -> pd.DataFrame:
    """Run ``episodes`` learning episodes of a tabular agent in a Gymnasium env.

    The loop (one step of it, for Q-learning and Expected SARSA)::

        a = agent.choose_action(s)                        # ε-greedy
        s2, r, terminated, truncated, _ = env.step(a)
        agent.update(s, a, r, s2, done=terminated)         # truncation bootstraps
        s = s2

    SARSA chooses ``a2`` in ``s2`` first, updates with it and then takes it.

    Two departures from :mod:`rlbook.rollout`, the episode loop every other
    chapter shares, both deliberate:

    * ``train`` has its own loop, with the agent's unchecked ``_act``/``_learn``
      and no per-step argument checks, so that it runs at well over half the speed
      of a bare ``env.step`` loop (``benchmarks/bench_tabular.py``); the
      environment's spaces are checked once, before the first episode.
    * Its step cap defaults to *none* (``max_steps=None``): an episode runs until
      the environment terminates or truncates it, whereas
      :func:`rlbook.rollout.run_episode` stops at the env's
      ``spec.max_episode_steps`` or 10 000 steps. A learner must not have its
      episodes cut silently; a greedy evaluation must always return.

    Parameters
    ----------
    env : gymnasium.Env
        Discrete observation and action spaces of the agent's sizes.
    agent : QLearningAgent, SarsaAgent or ExpectedSarsaAgent, or a factory
        The agent, trained in place; or ``agent(seed) -> agent``, called with
        ``seed`` to make a fresh one (what :func:`rlbook.rollout.train_seeds`
        needs: ``train_seeds(train, make_env, seeds, agent=factory, episodes=...)``).
    episodes : int
        Number of episodes.
    seed : int
        The first episode starts from ``env.reset(seed=seed)``, later ones from
        ``env.reset()``, continuing the environment's generator (the Gymnasium
        convention). The agent's own randomness comes from its ``seed``.
    epsilon : callable, optional
        A schedule ``episode -> epsilon`` (:class:`LinearSchedule` ...) assigned to
        ``agent.epsilon`` before each episode. Without it ε stays as it is.
    max_steps : int, optional
        Cut an episode after this many steps (it is then *truncated*: the last
        update still bootstraps). Default None: no cap beyond the environment's
        own time limit. Needed for environments with no time limit when an early
        policy may never finish; CliffWalking always finishes under ε > 0.

    Returns
    -------
    rlbook.rollout.TrainingRun
        ``run.agent`` the trained agent; ``run.history`` one row per episode:
        ``episode`` (0-based), ``step`` (cumulative env steps), ``return``
        (undiscounted sum of rewards), ``length`` (steps), ``terminated`` (bool;
        False means truncated), ``epsilon`` (used in that episode).

    Raises
    ------
    ValueError
        ``episodes``, ``max_steps`` not positive integers, ``seed`` not an int >= 0,
        ``agent`` not one of the three tabular agents, or env spaces that are not
        ``Discrete`` from 0 or do not match the agent's table.

    Examples
    --------
    >>> import gymnasium as gym
    >>> env = gym.make("CliffWalking-v1")
    >>> agent = QLearningAgent(48, 4, alpha=0.5, gamma=1.0, epsilon=0.1, seed=0)
    >>> run = train(env, agent, episodes=200, seed=0)
    >>> list(run.history.columns)
    ['episode', 'step', 'return', 'length', 'terminated', 'epsilon']
    >>> int(run.history["length"].iloc[-20:].min())  # the optimal path has 13 steps
    13
    """
    episodes = check_int(episodes, "episodes", low=1)
    seed = check_seed(seed)
    if not isinstance(agent, _TabularAgent) and callable(agent):
        agent = agent(seed)
    if not isinstance(agent, _TabularAgent):
        raise ValueError(
            f"agent must be a QLearningAgent, SarsaAgent or ExpectedSarsaAgent, "
            f"got {type(agent).__name__}"
        )
    n_states = _discrete_size(env.observation_space, "observation_space")
    n_actions = _discrete_size(env.action_space, "action_space")
    if (n_states, n_actions) != (agent.n_states, agent.n_actions):
        raise ValueError(
            f"env has {n_states} states and {n_actions} actions but the agent's "
            f"table is {agent.n_states} x {agent.n_actions}"
        )
    limit = math.inf if max_steps is None else check_int(max_steps, "max_steps", low=1)
    step, act, learn = env.step, agent._act, agent._learn
    sarsa = agent.needs_next_action
    rows_ret, rows_len, rows_eps, rows_term = [], [], [], []
    for episode in range(episodes):
        if epsilon is not None:
            agent.epsilon = epsilon(episode)
        s, _ = env.reset(seed=seed) if episode == 0 else env.reset()
        total, t, terminated = 0.0, 0, False
        a = act(s)
        while True:
            s2, r, terminated, truncated, _ = step(a)
            t += 1
            total += r
            stop = terminated or truncated or t >= limit
            if sarsa:
                a2 = 0 if terminated else act(s2)
                learn(s, a, r, s2, a2, terminated)
            else:
                learn(s, a, r, s2, terminated)
                a2 = act(s2) if not stop else 0
            if stop:
                break
            s, a = s2, a2
        rows_ret.append(float(total))
        rows_len.append(t)
        rows_eps.append(agent.epsilon)
        rows_term.append(bool(terminated))
    history = make_history(rows_ret, rows_len, rows_term, epsilon=rows_eps)
    return TrainingRun(agent, history)


# ------------------------------------------------------ exact evaluation
def expected_return_within(
    mdp: TabularMDP, policy: Any, start: Any, horizon: int
) -> float:
    """Exact expected undiscounted return of ``policy`` in the first ``horizon``
    steps, from the start distribution ``start``.

    Propagates the state distribution :math:`d_{t+1} = d_t P_\\pi` over live states
    and sums :math:`\\sum_{t < horizon} d_t\\, r_\\pi`; terminal states absorb. This is
    what a Gymnasium ``TimeLimit(horizon)`` episode earns on average, so for
    FrozenLake (reward 1 only at the goal) it is the success probability of the
    policy within the time limit.

    Parameters
    ----------
    mdp : TabularMDP
    policy : array_like, (S,) actions or (S, A) probabilities
    start : int or array_like, shape (S,)
        Start state, or start distribution.
    horizon : int
        Number of steps.

    Examples
    --------
    A coin-flip chain: each step succeeds (reward 1, terminal) with probability 1/2.

    >>> mdp = TabularMDP([[[0.5, 0.5]], [[0.0, 1.0]]], [[0.5], [0.0]], 1.0,
    ...                  terminal=[False, True])
    >>> expected_return_within(mdp, [0, 0], start=0, horizon=3)
    0.875
    """
    if not isinstance(mdp, TabularMDP):
        raise ValueError(f"mdp must be a TabularMDP, got {type(mdp).__name__}")
    pi = as_policy_matrix(mdp, policy)
    horizon = check_int(horizon, "horizon", low=1)
    S = mdp.n_states
    if isinstance(start, (int, np.integer)) and not isinstance(start, bool):
        d = np.zeros(S)
        d[mdp.check_state(start, "start")] = 1.0
    else:
        d = np.asarray(start, dtype=float)
        if d.shape != (S,) or np.any(d < 0) or abs(d.sum() - 1.0) > 1e-8:
            raise ValueError(
                f"start must be a state or a distribution of shape ({S},) summing to 1"
            )
    live = ~mdp.terminal_mask
    P_pi = np.einsum("sa,sat->st", pi, mdp.P) * live[:, None]
    r_pi = np.einsum("sa,sa->s", pi, mdp.R) * live
    total = 0.0
    for _ in range(horizon):
        total += float(d @ r_pi)
        d = d @ P_pi
    return total
