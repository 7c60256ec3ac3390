"""Finite Markov decision processes stored as numpy arrays (chapters 2-4, 8).

A finite MDP is the tuple :math:`(\\mathcal S, \\mathcal A, P, R, \\gamma)`. Here it is

* ``P[s, a, s_next]`` -- the probability of landing in ``s_next`` after action ``a``
  in state ``s`` (shape ``(S, A, S)``, each ``P[s, a]`` sums to 1);
* ``R[s, a]`` -- the expected immediate reward of action ``a`` in ``s`` (``(S, A)``);
* ``gamma`` -- the discount factor in ``[0, 1]``;
* ``terminal`` -- optional ``(S,)`` boolean mask of absorbing states whose value is 0:
  once the process enters one, the episode is over and no reward follows.

Policies are either ``(S, A)`` arrays of action probabilities ``pi[s, a]`` or ``(S,)``
arrays of action indices (a deterministic policy); :func:`as_policy_matrix` turns either
into the first form and checks it.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass
from typing import Any

import numpy as np

from rlbook._validate import check_index, check_int, check_number, check_rng

__all__ = [
    "TabularMDP",
    "Trajectory",
    "as_policy_matrix",
    "check_index",
    "sample_trajectory",
    "uniform_random_policy",
]

_ATOL = 1e-8


def _check_gamma(gamma: Any) -> float:
    return check_number(gamma, "gamma", low=0, high=1)


def _sum_text(total: float) -> str:
    """``total`` with just enough digits to show how far it is from 1
    (``0.9999999``, not ``1``)."""
    for digits in range(6, 18):
        text = f"{total:.{digits}g}"
        if float(text) != 1.0:
            return text
    return repr(total)


@dataclass(frozen=True, eq=False)
class TabularMDP:
    """A finite MDP as arrays, validated on construction.

    Parameters
    ----------
    P : array_like, shape (S, A, S)
        ``P[s, a, s_next]``, transition probabilities; each ``P[s, a]`` sums to 1.
    R : array_like, shape (S, A)
        ``R[s, a]``, expected immediate reward for taking ``a`` in ``s``.
    gamma : float
        Discount factor in ``[0, 1]``. ``gamma = 1`` needs at least one terminal state.
    terminal : array_like of bool, shape (S,), optional
        Absorbing states with value 0. Their rows of ``P`` and ``R`` are kept but the
        solvers in :mod:`rlbook.dp` never back up value out of them.

    Raises
    ------
    ValueError
        When a shape is wrong, a probability is negative or a row does not sum to 1
        (within 1e-8), a reward is not finite, ``gamma`` is outside ``[0, 1]``, the
        terminal mask has the wrong shape, or ``gamma = 1`` with no terminal state.

    Examples
    --------
    A two-state chain: action 0 stays, action 1 moves to the absorbing state 1.

    >>> P = [[[1, 0], [0, 1]], [[0, 1], [0, 1]]]
    >>> R = [[0.0, 1.0], [0.0, 0.0]]
    >>> mdp = TabularMDP(P, R, gamma=0.9, terminal=[False, True])
    >>> mdp.n_states, mdp.n_actions
    (2, 2)
    """

    P: np.ndarray
    R: np.ndarray
    gamma: float
    terminal: np.ndarray | None = None

    def __post_init__(self) -> None:
        P = _check_P(self.P)
        S, A = P.shape[0], P.shape[1]
        R = _as_real_array(self.R, "R")
        if R.shape != (S, A):
            raise ValueError(f"R must have shape (S, A) = {(S, A)}, got {R.shape}")
        if not np.all(np.isfinite(R)):
            s, a = np.argwhere(~np.isfinite(R))[0]
            raise ValueError(f"R[{s}, {a}] is {R[s, a]}; rewards must be finite")
        gamma = _check_gamma(self.gamma)
        terminal = _check_terminal(self.terminal, S)
        if gamma == 1.0 and (terminal is None or not terminal.any()):
            raise ValueError(
                "gamma = 1 needs terminal states (an episodic task): with no terminal "
                "state the discounted sums do not converge; use gamma < 1"
            )
        for arr in (P, R) + ((terminal,) if terminal is not None else ()):
            arr.flags.writeable = False
        object.__setattr__(self, "P", P)
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "gamma", gamma)
        object.__setattr__(self, "terminal", terminal)

    # ------------------------------------------------------------------ shape
    @property
    def n_states(self) -> int:
        """Number of states ``S``."""
        return self.P.shape[0]

    @property
    def n_actions(self) -> int:
        """Number of actions ``A``."""
        return self.P.shape[1]

    @property
    def terminal_mask(self) -> np.ndarray:
        """The terminal mask as a boolean ``(S,)`` array (all False when none given)."""
        if self.terminal is None:
            return np.zeros(self.n_states, dtype=bool)
        return self.terminal

    def with_gamma(self, gamma: float) -> TabularMDP:
        """The same dynamics and rewards with another discount factor."""
        return TabularMDP(self.P, self.R, gamma, self.terminal)

    def policy_model(
        self, policy: Any, *, zero_terminal: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        """The Markov chain a policy induces: ``(P_pi, r_pi)``.

        .. math:: P_\\pi(s, s') = \\sum_a \\pi(a \\mid s) P(s' \\mid s, a), \\qquad
                  r_\\pi(s) = \\sum_a \\pi(a \\mid s) R(s, a)

        ``P_pi`` has shape ``(S, S)`` (rows sum to 1), ``r_pi`` shape ``(S,)``. This
        is the one place rlbook computes them (chapter 2, and the evaluations of
        :mod:`rlbook.dp`).

        Parameters
        ----------
        policy : array_like, (S,) actions or (S, A) probabilities
        zero_terminal : bool
            ``False``: terminal rows as stored. ``True``: terminal rows of both are
            zero, so no reward and no probability flows out of a terminal state --
            the episode is over (what evaluation needs).

        Examples
        --------
        >>> mdp = TabularMDP([[[1.0, 0.0], [0.0, 1.0]], [[0.0, 1.0], [0.0, 1.0]]],
        ...                  [[0.0, 2.0], [0.0, 0.0]], 0.9)
        >>> P_pi, r_pi = mdp.policy_model([[0.5, 0.5], [1.0, 0.0]])
        >>> P_pi.tolist(), r_pi.tolist()
        ([[0.5, 0.5], [0.0, 1.0]], [1.0, 0.0])
        """
        pi = as_policy_matrix(self, policy)
        P_pi = np.einsum("sa,sat->st", pi, self.P)
        r_pi = np.einsum("sa,sa->s", pi, self.R)
        if zero_terminal:
            P_pi[self.terminal_mask] = 0.0
            r_pi[self.terminal_mask] = 0.0
        return P_pi, r_pi

    # --------------------------------------------------------------- checking
    def check_state(self, state: Any, name: str = "state") -> int:
        """Return ``state`` as an int, or raise ``ValueError`` if out of range."""
        return check_index(state, self.n_states, name)

    def check_action(self, action: Any, name: str = "action") -> int:
        """Return ``action`` as an int, or raise ``ValueError`` if out of range."""
        return check_index(action, self.n_actions, name)

    # --------------------------------------------------------------- sampling
    def sample_step(
        self, state: int, action: int, rng: np.random.Generator
    ) -> tuple[int, float, bool]:
        """Sample one transition from ``state`` under ``action``.

        Returns ``(next_state, reward, terminated)``: ``next_state`` drawn from
        ``P[state, action]``, the expected reward ``R[state, action]``, and whether
        ``next_state`` is terminal.

        Examples
        --------
        >>> mdp = TabularMDP([[[0.0, 1.0]], [[0.0, 1.0]]], [[2.0], [0.0]], 0.5,
        ...                  terminal=[False, True])
        >>> mdp.sample_step(0, 0, np.random.default_rng(0))
        (1, 2.0, True)
        """
        s = self.check_state(state)
        a = self.check_action(action)
        rng = check_rng(rng)
        s_next = int(rng.choice(self.n_states, p=self.P[s, a]))
        return s_next, float(self.R[s, a]), bool(self.terminal_mask[s_next])

    # ---------------------------------------------------------- construction
    @classmethod
    def from_gymnasium(cls, env: Any, gamma: float) -> TabularMDP:
        """Build the MDP of a toy-text Gymnasium environment from ``env.unwrapped.P``.

        ``env.unwrapped.P[s][a]`` is a list of ``(prob, next_state, reward,
        terminated)`` tuples (FrozenLake, CliffWalking, Taxi and the gridworlds of
        :mod:`rlbook.envs.gridworld` use this format). Probabilities of repeated
        next states are added; ``R[s, a]`` is the probability-weighted reward.

        A transition flagged ``terminated`` ends the episode: nothing is earned after
        it. Usually the state it lands in is only ever entered that way and is never
        a start state (the holes and goal of FrozenLake, CliffWalking's goal, Taxi's
        delivered passengers); it is then marked terminal and the numbering of
        states stays the environment's. Otherwise -- a terminating transition lands in
        a state that can also start an episode or be entered without ending it -- the
        model gets one extra absorbing terminal state, index ``S``, that every
        terminating transition enters instead, so ``n_states`` is ``S + 1``. Start
        states are read from ``env.unwrapped.initial_state_distrib`` when the
        environment has it (the toy-text ones do); without it every state counts as
        a possible start.

        Examples
        --------
        >>> import gymnasium as gym
        >>> mdp = TabularMDP.from_gymnasium(gym.make("FrozenLake-v1"), gamma=0.99)
        >>> mdp.n_states, mdp.n_actions, int(mdp.terminal.sum())
        (16, 4, 5)
        """
        unwrapped = getattr(env, "unwrapped", env)
        flat, S, A = _toy_text_transitions(unwrapped)
        P = np.zeros((S, A, S))
        R = np.zeros((S, A))
        into_terminal = np.zeros(S, dtype=bool)
        for s, a, prob, s_next, reward, terminated in flat:
            P[s, a, s_next] += prob
            R[s, a] += prob * reward
            if terminated and prob > 0:
                into_terminal[s_next] = True
        if not _needs_absorbing_state(unwrapped, flat, P, into_terminal):
            return cls(P, R, gamma, terminal=into_terminal)
        P = np.zeros((S + 1, A, S + 1))
        R = np.zeros((S + 1, A))
        for s, a, prob, s_next, reward, terminated in flat:
            P[s, a, S if terminated else s_next] += prob
            R[s, a] += prob * reward
        P[S, :, S] = 1.0
        return cls(P, R, gamma, terminal=np.arange(S + 1) == S)


_Transition = tuple[int, int, float, int, float, bool]


def _toy_text_transitions(unwrapped: Any) -> tuple[list[_Transition], int, int]:
    """``env.unwrapped.P`` checked and flattened to ``(s, a, prob, s_next, reward,
    terminated)`` tuples; also returns ``S`` and ``A``."""
    model = getattr(unwrapped, "P", None)
    if not isinstance(model, dict) or not model:
        raise ValueError(
            "env must expose a toy-text model env.unwrapped.P "
            "(dict: state -> action -> [(prob, next_state, reward, terminated)])"
        )
    S = len(model)
    if set(model) != set(range(S)):
        raise ValueError(f"env.unwrapped.P must be keyed by the states 0..{S - 1}")
    A = len(model[0])
    flat = []
    for s in range(S):
        if len(model[s]) != A or set(model[s]) != set(range(A)):
            raise ValueError(f"env.unwrapped.P[{s}] must list all {A} actions")
        for a in range(A):
            for prob, s_next, reward, terminated in model[s][a]:
                if not (isinstance(s_next, (int, np.integer)) and 0 <= s_next < S):
                    raise ValueError(
                        f"env.unwrapped.P[{s}][{a}] leads to state {s_next!r}, "
                        f"outside 0..{S - 1}"
                    )
                flat.append((s, a, prob, int(s_next), reward, bool(terminated)))
    return flat, S, A


def _needs_absorbing_state(
    unwrapped: Any, flat: list[_Transition], P: np.ndarray, into_terminal: np.ndarray
) -> bool:
    """Whether a terminating transition lands in a state that can also start an
    episode or be entered without ending it (see ``TabularMDP.from_gymnasium``)."""
    S = P.shape[0]
    start = getattr(unwrapped, "initial_state_distrib", None)
    if start is not None and np.shape(start) == (S,):
        starts = np.asarray(start) > 0
    else:
        start, starts = None, np.ones(S, dtype=bool)
    if np.any(into_terminal & starts):
        return True
    # Taxi's states with the passenger already delivered are reachable only
    # after an episode ends, so only states reachable from a start are checked.
    reachable = _reachable(P, into_terminal, start)
    return any(
        prob > 0 and into_terminal[s_next] and not terminated
        for s, _, prob, s_next, _, terminated in flat
        if reachable[s] and not into_terminal[s]
    )


def _check_P(value: Any) -> np.ndarray:
    """``P`` as a float ``(S, A, S)`` array of probabilities whose rows sum to 1."""
    P = _as_real_array(value, "P")
    if P.ndim != 3 or P.shape[0] != P.shape[2] or P.shape[0] == 0 or P.shape[1] == 0:
        raise ValueError(
            f"P must have shape (S, A, S) with S, A >= 1, got shape {P.shape}"
        )
    if not np.all(np.isfinite(P)):
        s, a, s2 = np.argwhere(~np.isfinite(P))[0]
        raise ValueError(f"P[{s}, {a}, {s2}] is {P[s, a, s2]}; P must be finite")
    if np.any(P < 0):
        s, a, s2 = np.argwhere(P < 0)[0]
        raise ValueError(
            f"P[{s}, {a}, {s2}] = {P[s, a, s2]:g} is negative; "
            "probabilities must be >= 0"
        )
    sums = P.sum(axis=2)
    bad = np.abs(sums - 1.0) > _ATOL
    if np.any(bad):
        s, a = np.argwhere(bad)[0]
        off = sums[s, a] - 1.0
        raise ValueError(
            f"P[{s}, {a}] sums to {_sum_text(sums[s, a])} (off by {off:.2g}); each "
            f"P[s, a] must sum to 1 within {_ATOL:g} (normalize in float64: "
            "P / P.sum(axis=2, keepdims=True))"
        )
    return P


def _check_terminal(terminal: Any, S: int) -> np.ndarray | None:
    """The terminal mask as a fresh boolean ``(S,)`` array (None stays None)."""
    if terminal is None:
        return None
    terminal = np.asarray(terminal)
    if terminal.shape != (S,):
        raise ValueError(
            f"terminal must be a boolean mask of shape (S,) = ({S},), "
            f"got shape {terminal.shape}"
        )
    if terminal.dtype != bool and not np.all(np.isin(terminal, (0, 1))):
        raise ValueError("terminal must hold booleans (True for terminal)")
    return terminal.astype(bool)  # a copy


def _as_real_array(value: Any, name: str) -> np.ndarray:
    try:
        arr = np.array(value)
    except ValueError as err:  # ragged nested lists
        raise ValueError(
            f"{name} must be a rectangular array of numbers: {err}"
        ) from None
    if arr.dtype == bool or not (
        np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)
    ):
        raise ValueError(f"{name} must hold real numbers, got dtype {arr.dtype}")
    return arr.astype(float)


def _reachable(P: np.ndarray, terminal: np.ndarray, start: Any) -> np.ndarray:
    """States reachable from ``start`` (all states when None) without leaving a
    terminal state."""
    S = P.shape[0]
    if start is None or np.shape(start) != (S,):
        return np.ones(S, dtype=bool)
    seen = np.asarray(start) > 0
    frontier = seen.copy()
    edges = P.sum(axis=1) > 0  # (S, S): s can reach s_next in one step
    while frontier.any():
        nxt = edges[frontier & ~terminal].any(axis=0) & ~seen
        seen |= nxt
        frontier = nxt
    return seen


# ---------------------------------------------------------------------- policies
def uniform_random_policy(mdp: TabularMDP) -> np.ndarray:
    """The equiprobable policy ``pi[s, a] = 1 / A`` as an ``(S, A)`` array."""
    return np.full((mdp.n_states, mdp.n_actions), 1.0 / mdp.n_actions)


def as_policy_matrix(mdp: TabularMDP, policy: Any) -> np.ndarray:
    """Check a policy and return it as ``(S, A)`` action probabilities.

    Parameters
    ----------
    mdp : TabularMDP
    policy : array_like
        Either ``(S,)`` integer actions (deterministic) or ``(S, A)`` probabilities
        ``pi[s, a]`` whose rows sum to 1.

    Raises
    ------
    ValueError
        Wrong shape, an action index out of range or not an integer, a negative
        probability, or a row not summing to 1.

    Examples
    --------
    >>> mdp = TabularMDP(np.full((2, 3, 2), 0.5), np.zeros((2, 3)), 0.9)
    >>> as_policy_matrix(mdp, [2, 0])
    array([[0., 0., 1.],
           [1., 0., 0.]])
    """
    S, A = mdp.n_states, mdp.n_actions
    pi = np.asarray(policy)
    if pi.shape == (S,):
        pi = _action_indices(pi, A)
        out = np.zeros((S, A))
        out[np.arange(S), pi] = 1.0
        return out
    if pi.shape == (S, A):
        pi = pi.astype(float)
        if not np.all(np.isfinite(pi)) or np.any(pi < 0):
            s, a = np.argwhere(~np.isfinite(pi) | (pi < 0))[0]
            raise ValueError(
                f"policy[{s}, {a}] = {pi[s, a]:g}; probabilities must be >= 0"
            )
        sums = pi.sum(axis=1)
        bad = np.abs(sums - 1.0) > _ATOL
        if np.any(bad):
            s = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"policy[{s}] sums to {_sum_text(sums[s])}; each row pi[s] must sum "
                "to 1"
            )
        return pi
    raise ValueError(
        f"policy must have shape (S,) = ({S},) of actions or (S, A) = ({S}, {A}) "
        f"of probabilities, got shape {pi.shape}"
    )


def _action_indices(pi: np.ndarray, A: int) -> np.ndarray:
    """A deterministic ``(S,)`` policy as int actions in ``[0, A)``, or a
    ``ValueError`` naming the first entry that is not an action."""
    if pi.dtype == bool:
        pi = pi.astype(int)
    elif not np.issubdtype(pi.dtype, np.integer):
        if not np.issubdtype(pi.dtype, np.floating):
            raise ValueError(
                f"policy of shape ({pi.shape[0]},) must hold integer actions, "
                f"got dtype {pi.dtype}"
            )
        whole = np.isfinite(pi) & (pi == np.round(np.where(np.isfinite(pi), pi, 0)))
        if not whole.all():
            s = int(np.flatnonzero(~whole)[0])
            raise ValueError(
                f"policy[{s}] = {float(pi[s])} is not an action (actions are the "
                f"integers 0 .. {A - 1})"
            )
    bad = (pi < 0) | (pi >= A)
    if np.any(bad):
        s = int(np.flatnonzero(bad)[0])
        raise ValueError(f"policy[{s}] = {pi[s]:g} is not an action in [0, {A - 1}]")
    return pi.astype(int)


# ------------------------------------------------------------------- simulation
@dataclass(frozen=True)
class Trajectory:
    """States, actions and rewards of one simulated episode.

    ``states`` has one more entry than ``actions`` and ``rewards``: ``states[t+1]`` is
    where action ``actions[t]`` led. ``rewards[t]`` is the *expected* reward
    ``R[states[t], actions[t]]`` of that step -- a :class:`TabularMDP` stores expected
    rewards only -- so a step whose reward depends on where it lands (the robot's
    fall from an edge cell) shows its average, not the reward of the outcome drawn.
    Expected returns are unaffected; use the environment itself for sampled rewards.
    """

    states: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminated: bool

    def discounted_return(self, gamma: float) -> float:
        """:math:`G_0 = \\sum_t \\gamma^t r_t` of this trajectory."""
        g = _check_gamma(gamma)
        return float(np.sum(self.rewards * g ** np.arange(len(self.rewards))))


def _choice_cdfs(p: np.ndarray) -> list:
    """The cumulative sums ``rng.choice(n, p=row)`` searches, for every row of
    ``p`` (its last axis), as nested lists: each row's ``cumsum`` divided by its
    last entry, as numpy's ``Generator.choice`` computes them."""
    cdf = np.cumsum(p, axis=-1)
    cdf /= cdf[..., -1:]
    return cdf.tolist()


def sample_trajectory(
    mdp: TabularMDP,
    policy: Any,
    start: int,
    max_steps: int,
    rng: np.random.Generator,
) -> Trajectory:
    """Simulate ``policy`` in ``mdp`` from ``start`` for at most ``max_steps`` steps.

    Stops early when a terminal state is entered. Rewards are the expected rewards
    ``R[s, a]``. Used in chapter 2.

    Examples
    --------
    >>> P = [[[0.0, 1.0]], [[0.0, 1.0]]]
    >>> mdp = TabularMDP(P, [[-1.0], [0.0]], 1.0, terminal=[False, True])
    >>> traj = sample_trajectory(mdp, [0, 0], 0, 10, np.random.default_rng(0))
    >>> traj.states.tolist(), traj.rewards.tolist(), traj.terminated
    ([0, 1], [-1.0], True)
    """
    pi = as_policy_matrix(mdp, policy)
    s = mdp.check_state(start, "start")
    rng = check_rng(rng)
    max_steps = check_int(max_steps, "max_steps", low=0)
    states, actions, rewards = [s], [], []
    ends = mdp.terminal_mask.tolist()
    terminated = ends[s]
    if not terminated:
        # the draws of rng.choice(n, p=row), one uniform each, made directly: choice
        # divides the row's cumulative sums by their last one and returns the first
        # index whose sum exceeds rng.random() (the same numbers, far faster)
        action_cdf, next_cdf = _choice_cdfs(pi), _choice_cdfs(mdp.P)
        R, draw = mdp.R.tolist(), rng.random
        for _ in range(max_steps):
            a = bisect.bisect_right(action_cdf[s], draw())
            rewards.append(R[s][a])
            s = bisect.bisect_right(next_cdf[s][a], draw())
            states.append(s)
            actions.append(a)
            if ends[s]:
                terminated = True
                break
    return Trajectory(
        np.array(states, dtype=int),
        np.array(actions, dtype=int),
        np.array(rewards, dtype=float),
        terminated,
    )
