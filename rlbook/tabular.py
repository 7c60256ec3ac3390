"""Model-free tabular learning (chapter 4): Q-learning, SARSA, Expected SARSA and
Double Q-learning agents, their training loop :func:`train`, a fast drop-in for the
toy-text environments (:class:`FastToyTextEnv`), and two small tasks run as one numpy
batch of independent runs: TD(0)/Monte Carlo prediction on the random walk and the
maximization-bias example.

Every agent keeps a table ``q_table[s, a]`` (shape ``(S, A)``, floats, zeros at the
start) and learns from single transitions ``(s, a, r, s')`` by a temporal-difference
update

.. math:: Q(s, a) \\leftarrow Q(s, a) + \\alpha \\,[\\,y - Q(s, a)\\,]

whose target ``y`` is what tells the methods apart:

* Q-learning: :math:`y = r + \\gamma \\max_{a'} Q(s', a')` (off-policy; its fixed point
  is ``Q*``, the Bellman optimality equation);
* SARSA: :math:`y = r + \\gamma Q(s', a')` with ``a'`` the action actually taken next
  (on-policy);
* Expected SARSA: :math:`y = r + \\gamma \\sum_{a'} \\pi(a' \\mid s') Q(s', a')` with
  ``pi`` the ε-greedy policy;
* Double Q-learning: two tables, one choosing the best next action and the other
  valuing it (:class:`DoubleQLearningAgent`).

After a *terminal* transition (``done=True``; Gymnasium's ``terminated``) there is no
next state to bootstrap from and ``y = r``. A *truncated* episode (a time limit) is
not terminal: its last transition still bootstraps.

Conventions
-----------
* ``choose_action`` is ε-greedy and breaks ties among the best actions at random, so
  a table of zeros does not always pick action 0 (the source text's ``np.argmax`` does).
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

import gymnasium as gym
import numpy as np

from rlbook._validate import (
    check_bool,
    check_choice,
    check_discrete,
    check_index,
    check_int,
    check_seed,
    check_unit,
)
from rlbook.exploration import (
    ConstantSchedule,
    ExponentialSchedule,
    LinearSchedule,
    UniformStream,
    epsilon_greedy,
    epsilon_greedy_probs,
    select_epsilon_greedy,
)
from rlbook.rollout import PolicyAgent, TrainingRun, make_history

__all__ = [
    "ConstantSchedule",
    "DoubleQLearningAgent",
    "ExpectedSarsaAgent",
    "ExponentialSchedule",
    "FastToyTextEnv",
    "LinearSchedule",
    "RANDOM_WALK_VALUES",
    "PolicyAgent",
    "QLearningAgent",
    "SarsaAgent",
    "epsilon_greedy",
    "epsilon_greedy_probs",
    "maximization_bias",
    "random_walk_prediction",
    "train",
]


# ------------------------------------------------------------------ agents
def _unit_property(name: str, doc: str, open_low: bool = False) -> property:
    """A property stored in ``_<name>`` whose setter accepts only a number in
    [0, 1] (``(0, 1]`` with ``open_low``), with an error naming ``name``."""
    attr = "_" + name

    def get(self: Any) -> float:
        return getattr(self, attr)

    def set_(self: Any, value: float) -> None:
        setattr(self, attr, check_unit(value, name, open_low=open_low))

    return property(get, set_, doc=doc)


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
    alpha = _unit_property("alpha", "Step size α in (0, 1].", open_low=True)
    gamma = _unit_property("gamma", "Discount factor γ in [0, 1].")
    epsilon = _unit_property("epsilon", "Exploration probability ε in [0, 1].")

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

    def update(
        self,
        state: int,
        action: int,
        reward: float,
        next_state: int,
        done: bool = False,
    ) -> float:
        """Apply the agent's update (its class docstring gives the target) for one
        transition; returns the TD error :math:`y - Q(s, a)` before the step.

        ``done`` is Gymnasium's ``terminated`` (not ``truncated``): when True the
        target is ``reward`` alone.
        """
        s, a, r, s2 = self._check_transition(state, action, reward, next_state)
        return self._learn(s, a, r, s2, check_bool(done, "done"))

    def _learn(self, s: int, a: int, r: float, s2: int, done: bool) -> float:
        """The update itself, on checked arguments; returns the TD error."""
        raise NotImplementedError

    def _apply(self, s: int, a: int, target: float) -> float:
        """``Q[s, a] += alpha * (target - Q[s, a])``; returns the TD error."""
        q = self.q_table
        if q.dtype != np.float64:  # arithmetic in the table's own precision
            delta = target - q[s, a]
            q[s, a] += self._alpha * delta
            return float(delta)
        # on Python floats: the same float64 operations, without numpy scalars
        old = q.item(s, a)
        delta = target - old
        q[s, a] = old + self._alpha * delta
        return delta


class QLearningAgent(_TabularAgent):
    """Tabular Q-learning (Watkins, 1989), the source text's agent corrected.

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
    The source text's example: 5 states, 2 actions, one transition ``(0, 1, 10, 3)``.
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

    def _learn(self, s: int, a: int, r: float, s2: int, done: bool) -> float:
        if done:
            return self._apply(s, a, r)
        row = self.q_table[s2].tolist()
        eps = self._epsilon
        # the tied maxima share 1 - eps equally; their mean is the max itself
        expected = (eps / len(row)) * sum(row) + (1.0 - eps) * max(row)
        return self._apply(s, a, r + self._gamma * expected)


class DoubleQLearningAgent(_TabularAgent):
    """Tabular Double Q-learning (van Hasselt, 2010; Sutton & Barto §6.7).

    Two tables ``q1`` and ``q2`` learn from the same transitions. Each update
    flips a fair coin and changes one of them, the other one valuing the action
    the first one finds best:

    .. math:: Q_1(s, a) \\leftarrow Q_1(s, a) + \\alpha \\bigl[ r + \\gamma (1 - d)
              Q_2\\bigl(s', \\arg\\max_{a'} Q_1(s', a')\\bigr) - Q_1(s, a) \\bigr]

    (and the same with 1 and 2 swapped). Choosing the action with one table and
    valuing it with an independent one removes the *maximization bias* of
    ``max_a' Q(s', a')``, which is an overestimate whenever the estimates are
    noisy. The agent acts ε-greedily on ``q_table``, kept equal to
    ``(q1 + q2) / 2`` (the argmax ties to the lowest index, as in
    :meth:`greedy_action`). Parameters as :class:`QLearningAgent`; to start from
    other values than 0, set ``q1`` and ``q2`` (and ``q_table`` to their mean).

    Examples
    --------
    The coin of seed 0 picks ``q1``: it moves towards
    ``r + Q2(1, argmax Q1(1, .)) = 1 + 0 = 1``; ``q2`` is unchanged.

    >>> agent = DoubleQLearningAgent(2, 2, alpha=0.5, gamma=1.0, seed=0)
    >>> agent.update(0, 1, 1.0, 1)
    1.0
    >>> agent.q2[0].tolist(), agent.q1[0].tolist(), agent.q_table[0].tolist()
    ([0.0, 0.0], [0.0, 0.5], [0.0, 0.25])
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.q1 = np.zeros_like(self.q_table)
        self.q2 = np.zeros_like(self.q_table)

    def _learn(self, s: int, a: int, r: float, s2: int, done: bool) -> float:
        # a coin flip from the agent's generator picks the table to change; the
        # TD error returned is that table's
        learner, critic = (self.q1, self.q2)
        if self._uniform() < 0.5:
            learner, critic = critic, learner
        target = r
        if not done:
            row = learner[s2].tolist()
            target = r + self._gamma * float(critic[s2, row.index(max(row))])
        delta = target - learner[s, a]
        learner[s, a] += self._alpha * delta
        self.q_table[s, a] = 0.5 * (self.q1[s, a] + self.q2[s, a])
        return float(delta)


# ------------------------------------------------- a faster toy-text env
class FastToyTextEnv(gym.Env):
    """A toy-text Gymnasium environment (CliffWalking, FrozenLake, Taxi ...) that
    steps about five times faster and gives the same trajectories.

    ``gym.make`` wraps an environment in checkers and a time limit, and the
    toy-text ``step`` samples its next state through numpy (``cumsum``, ``argmax``
    on a list of one to three probabilities): together most of the time of a
    tabular learner. This class reads the environment's model ``P[s][a]`` once and
    samples it in plain Python, drawing exactly the random numbers the original
    draws (one ``np_random.random()`` per reset and per step) from a generator
    seeded the same way, so for one seed and one sequence of actions it visits the
    same states, earns the same rewards and stops at the same time (the
    registered time limit, 100 steps on FrozenLake, is applied as a truncation).
    The ``info`` dict is empty. The draws are taken from ``np_random`` in blocks
    (the same numbers in the same order, :class:`rlbook.exploration.UniformStream`),
    so ``np_random`` itself runs ahead of them; a new generator (``reset(seed=...)``
    or one assigned to ``np_random``) is picked up at the next reset.

    Parameters
    ----------
    env : gymnasium.Env
        A toy-text environment (anything whose ``unwrapped`` has ``P`` and
        ``initial_state_distrib``).

    Examples
    --------
    >>> lake = gym.make("FrozenLake-v1")
    >>> fast = FastToyTextEnv(lake)
    >>> lake.reset(seed=3)[0] == fast.reset(seed=3)[0]
    True
    >>> [lake.step(1)[:4] == fast.step(1)[:4] for _ in range(5)]
    [True, True, True, True, True]
    """

    def __init__(self, env: Any) -> None:
        base = getattr(env, "unwrapped", env)
        if not hasattr(base, "P") or not hasattr(base, "initial_state_distrib"):
            raise ValueError(
                "env must be a toy-text environment with a model P[s][a] and an "
                f"initial_state_distrib, got {type(base).__name__}"
            )
        self.observation_space = base.observation_space
        self.action_space = base.action_space
        self.P = base.P  # the model, so that TabularMDP.from_gymnasium(fast) works
        self.initial_state_distrib = base.initial_state_distrib
        n_s, n_a = int(base.observation_space.n), int(base.action_space.n)
        # model[s][a] = (cumulative probabilities, outcomes); the probabilities
        # are None for a transition with one outcome (its draw picks nothing)
        self._model = [
            [self._transition(base.P[s][a]) for a in range(n_a)] for s in range(n_s)
        ]
        self._start = np.cumsum(base.initial_state_distrib).tolist()
        spec = getattr(env, "spec", None)
        limit = getattr(spec, "max_episode_steps", None)
        self.max_episode_steps = limit
        self.s, self._t = 0, 0
        self._rng, self._uniform = None, self._not_reset

    @property
    def max_episode_steps(self) -> int | None:
        """The time limit: an episode is truncated after this many steps (None:
        never). The registered one by default; it may be changed."""
        return self._max_steps

    @max_episode_steps.setter
    def max_episode_steps(self, value: int | None) -> None:
        self._max_steps = (
            None if value is None else check_int(value, "max_episode_steps", low=1)
        )
        self._limit = math.inf if value is None else self._max_steps

    @staticmethod
    def _not_reset() -> float:
        raise gym.error.ResetNeeded("call reset() before step(), as in Gymnasium")

    @staticmethod
    def _transition(outcomes: list) -> tuple[list[float] | None, list[tuple]]:
        cum = np.cumsum([t[0] for t in outcomes]).tolist()
        out = [(int(t[1]), t[2], bool(t[3])) for t in outcomes]
        return (cum if len(out) > 1 else None), out

    @staticmethod
    def _pick(cum: list[float], u: float) -> int:
        for i, c in enumerate(cum):  # np.argmax(cum > u), 0 when none is
            if c > u:
                return i
        return 0

    def reset(
        self, *, seed: int | None = None, options: dict | None = None
    ) -> tuple[int, dict]:
        """Start an episode (``seed`` reseeds the generator, as in Gymnasium)."""
        super().reset(seed=seed)
        if self.np_random is not self._rng:
            self._rng = self.np_random
            self._uniform = UniformStream(self._rng)
        self.s = self._pick(self._start, self._uniform())
        self._t = 0
        return self.s, {}

    def step(self, action: int) -> tuple[int, float, bool, bool, dict]:
        """One transition: ``(next_state, reward, terminated, truncated, {})``."""
        cum, outcomes = self._model[self.s][action]
        u = self._uniform()  # drawn for every step, as the original does
        s2, r, terminated = outcomes[0] if cum is None else outcomes[self._pick(cum, u)]
        self.s = s2
        self._t += 1
        return s2, r, terminated, self._t >= self._limit, {}


# -------------------------------------------------------------- training
def _make_agent(env: Any, agent: Any, seed: int) -> _TabularAgent:
    """The agent to train: ``agent`` itself or ``agent(seed)``, checked against the
    environment's spaces."""
    if not isinstance(agent, _TabularAgent) and callable(agent):
        agent = agent(seed)
    if not isinstance(agent, _TabularAgent):
        raise ValueError(
            "agent must be a QLearningAgent, SarsaAgent, ExpectedSarsaAgent or "
            f"DoubleQLearningAgent (or a factory seed -> agent), "
            f"got {type(agent).__name__}"
        )
    n_states = check_discrete(env.observation_space, "env.observation_space")
    n_actions = check_discrete(env.action_space, "env.action_space")
    if (n_states, n_actions) != (agent.n_states, agent.n_actions):
        raise ValueError(
            f"env has {n_states} states and {n_actions} actions but the agent's "
            f"table is {agent.n_states} x {agent.n_actions}"
        )
    return agent


def train(
    env: Any,
    agent: _TabularAgent | Callable[[int], _TabularAgent],
    episodes: int,
    seed: int = 0,
    *,
    epsilon: Callable[[int], float] | None = None,
    max_steps: int | None = None,
) -> TrainingRun:
    """Run ``episodes`` learning episodes of a tabular agent in a Gymnasium env.

    The loop, written out below for every agent: choose ``a`` in ``s``
    (ε-greedy), step, learn from ``(s, a, r, s2)`` with ``done = terminated`` (a
    truncation still bootstraps), move on. SARSA chooses ``a2`` in ``s2`` *before*
    its update, bootstraps on ``Q(s2, a2)`` and then takes ``a2``; the others learn
    first and then choose. The TD targets are in the agents' ``_learn``.

    ``train`` calls the agent's unchecked ``_act``/``_learn`` (no per-step argument
    checks), so it runs at well over half the speed of a bare ``env.step`` loop
    (``benchmarks/bench_tabular.py``); the spaces are checked once, before the
    first episode. Its step cap defaults to *none*: an episode runs until the
    environment terminates or truncates it (a learner must not have its episodes
    cut silently), whereas :func:`rlbook.rollout.run_episode` stops a greedy
    evaluation at 10 000 steps.

    Parameters
    ----------
    env : gymnasium.Env
        Discrete observation and action spaces of the agent's sizes. For speed,
        pass ``env.unwrapped`` or :class:`FastToyTextEnv` (same trajectories).
    agent : a tabular agent, or a factory ``seed -> agent``
        The agent, trained in place; or ``agent(seed)`` is called to make a fresh
        one (what :func:`rlbook.rollout.train_seeds` needs:
        ``train_seeds(train, make_env, seeds, agent=factory, episodes=...)``).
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
        own time limit.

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
        ``agent`` not a tabular agent, or env spaces that are not ``Discrete``
        from 0 or do not match the agent's table.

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
    agent = _make_agent(env, agent, seed)
    limit = math.inf if max_steps is None else check_int(max_steps, "max_steps", low=1)
    step, act, learn = env.step, agent._act, agent._learn
    sarsa = agent.needs_next_action
    returns, lengths, ends, eps_used = [], [], [], []
    for episode in range(episodes):
        if epsilon is not None:
            agent.epsilon = epsilon(episode)
        s, _ = env.reset(seed=seed) if episode == 0 else env.reset()
        a = act(s)
        total, t = 0.0, 0
        while True:
            s2, r, terminated, truncated, _ = step(a)
            t += 1
            total += r
            stop = terminated or truncated or t >= limit
            if sarsa:  # choose a2 first, bootstrap on Q(s2, a2), then take a2
                a2 = 0 if terminated else act(s2)
                learn(s, a, r, s2, a2, terminated)
            else:  # learn, then choose
                learn(s, a, r, s2, terminated)
                a2 = 0 if stop else act(s2)
            if stop:
                break
            s, a = s2, a2
        returns.append(float(total))
        lengths.append(t)
        ends.append(bool(terminated))
        eps_used.append(agent.epsilon)
    history = make_history(returns, lengths, ends, epsilon=eps_used)
    return TrainingRun(agent, history)


# ------------------------------------------- small tasks, runs as one batch
#: true values of the five states A..E of the random walk (Sutton & Barto, Example 6.2)
RANDOM_WALK_VALUES = np.arange(1, 6) / 6


def random_walk_prediction(
    method: str, alpha: float, episodes: int, runs: int, seed: int = 0
) -> np.ndarray:
    """Estimate the random walk's state values with TD(0) or constant-α Monte Carlo,
    ``runs`` independent runs at once (Sutton & Barto, Example 6.2).

    Five states A..E (0..4) in a row; every episode starts in C, steps left or
    right with probability 1/2, and ends off the left end (reward 0) or off the
    right end (reward +1). Undiscounted, so :math:`v_\\pi(s) = (s + 1) / 6`
    (:data:`RANDOM_WALK_VALUES`). Estimates start at 0.5.

    * ``"td"``: after every step,
      :math:`V(s) \\leftarrow V(s) + \\alpha [r + V(s') - V(s)]`
      (``V`` of a terminal state is 0);
    * ``"mc"``: after the episode, every visit moves towards the return
      :math:`G` (the final reward): :math:`V(s) \\leftarrow V(s) + \\alpha [G - V(s)]`.

    Parameters
    ----------
    method : "td" or "mc"
    alpha : float in (0, 1]
    episodes, runs : int >= 1
    seed : int >= 0
        Seed of the one generator that draws every run's steps.

    Returns
    -------
    ndarray, shape (runs, episodes + 1, 5)
        ``V[run, k]`` is the estimate after ``k`` episodes (``k = 0``: all 0.5).

    Examples
    --------
    >>> V = random_walk_prediction("td", 0.1, episodes=100, runs=50, seed=0)
    >>> rms = np.sqrt(((V - RANDOM_WALK_VALUES) ** 2).mean(axis=2)).mean(axis=0)
    >>> bool(rms[0] > 0.23 and rms[-1] < 0.12)
    True
    """
    check_choice(method, "method", ("td", "mc"))
    alpha = check_unit(alpha, "alpha", open_low=True)
    episodes = check_int(episodes, "episodes", low=1)
    runs = check_int(runs, "runs", low=1)
    rng = np.random.default_rng(check_seed(seed))
    V = np.full((runs, 5), 0.5)
    out = np.empty((runs, episodes + 1, 5))
    out[:, 0] = V
    for k in range(episodes):
        s = np.full(runs, 2)
        live = np.arange(runs)
        visits = []  # (runs, states) of each step, for Monte Carlo
        while live.size:
            s2 = s[live] + 2 * rng.integers(0, 2, size=live.size) - 1
            ended = (s2 < 0) | (s2 > 4)
            if method == "td":
                v_next = np.where(ended, 0.0, V[live, np.clip(s2, 0, 4)])
                target = (s2 > 4) + v_next
                V[live, s[live]] += alpha * (target - V[live, s[live]])
            else:
                visits.append((live, s[live]))
            s[live] = s2
            live = live[~ended]
        if method == "mc":
            G = (s > 4).astype(float)  # the return is the final reward
            for who, where in visits:
                V[who, where] += alpha * (G[who] - V[who, where])
        out[:, k + 1] = V
    return out


def _batch_epsilon_greedy(
    Q: np.ndarray, epsilon: float, rng: np.random.Generator
) -> np.ndarray:
    """One ε-greedy action per row of ``Q`` (runs, A), ties broken at random: the
    rule of :func:`epsilon_greedy`, for many independent runs at once."""
    runs, n = Q.shape
    best = Q == Q.max(axis=1, keepdims=True)
    greedy = np.argmax(best * rng.random((runs, n)), axis=1)  # uniform among ties
    explore = rng.random(runs) < epsilon
    return np.where(explore, rng.integers(0, n, size=runs), greedy)


def maximization_bias(
    double: bool,
    episodes: int = 300,
    runs: int = 1000,
    *,
    n_b_actions: int = 10,
    alpha: float = 0.1,
    epsilon: float = 0.1,
    seed: int = 0,
) -> np.ndarray:
    """Sutton & Barto's Example 6.7 (Figure 6.5): how often Q-learning and Double
    Q-learning go LEFT from A, ``runs`` independent runs at once.

    From A, RIGHT ends the episode (reward 0) and LEFT leads to B (reward 0); from
    B each of ``n_b_actions`` actions ends it with a reward drawn from
    N(-0.1, 1). LEFT is worth -0.1, RIGHT 0: an optimal agent goes RIGHT, but
    ``max_b Q(B, b)`` over noisy estimates is positive early on, so Q-learning
    prefers LEFT for a while. γ = 1, ε-greedy, tables start at 0.

    Parameters
    ----------
    double : bool
        Double Q-learning (:class:`DoubleQLearningAgent`'s update, acting on
        ``Q1 + Q2``) instead of Q-learning.
    episodes, runs, n_b_actions : int >= 1
    alpha, epsilon : float
    seed : int >= 0

    Returns
    -------
    ndarray of bool, shape (runs, episodes)
        Whether each run went LEFT from A in each episode.

    Examples
    --------
    >>> q = maximization_bias(False, episodes=60, runs=500).mean(axis=0)
    >>> dq = maximization_bias(True, episodes=60, runs=500).mean(axis=0)
    >>> bool(q[10:30].mean() > 0.8 and dq[10:30].mean() < 0.5)
    True
    """
    check_bool(double, "double")
    episodes = check_int(episodes, "episodes", low=1)
    runs = check_int(runs, "runs", low=1)
    nb = check_int(n_b_actions, "n_b_actions", low=1)
    alpha, epsilon = (
        check_unit(alpha, "alpha", open_low=True),
        check_unit(epsilon, "epsilon"),
    )
    rng = np.random.default_rng(check_seed(seed))
    n_tables = 2 if double else 1
    qa, qb = np.zeros((n_tables, runs, 2)), np.zeros((n_tables, runs, nb))
    left = np.zeros((runs, episodes), dtype=bool)
    rows = np.arange(runs)
    for k in range(episodes):
        a = _batch_epsilon_greedy(qa.sum(axis=0), epsilon, rng)  # 1 = LEFT
        left[:, k] = a == 1
        b = _batch_epsilon_greedy(qb.sum(axis=0), epsilon, rng)
        r = rng.normal(-0.1, 1.0, size=runs)
        i = (rng.random(runs) < 0.5).astype(int) if double else np.zeros(runs, int)
        j = 1 - i if double else i  # the table that values the chosen action
        best_b = np.argmax(qb[i, rows], axis=1)
        boot = np.where(a == 1, qb[j, rows, best_b], 0.0)  # RIGHT: terminal
        qa[i, rows, a] += alpha * (boot - qa[i, rows, a])
        went = rows[a == 1]  # B's update, for the runs that went there: in
        # Double Q-learning it flips a coin of its own, as every update does
        ib = (rng.random(went.size) < 0.5).astype(int) if double else i[went]
        qb[ib, went, b[went]] += alpha * (r[went] - qb[ib, went, b[went]])
    return left
