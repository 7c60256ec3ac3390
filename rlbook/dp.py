"""Dynamic programming on a :class:`~rlbook.mdp.TabularMDP` (chapter 3; used in 4, 7).

Every function here is vectorized numpy: one Bellman backup of all states is a single
tensor contraction ``R + gamma * P @ V``. Terminal states (``mdp.terminal``) have value
0 and are never backed up.

There is one backup primitive, :class:`BellmanModel` (built once per model, with the
discount, the array layout and the terminal states folded in), and one sweep loop,
:func:`optimality_sweeps`. :func:`q_from_v`, the Bellman operators and
:func:`value_iteration` use them, and so does the model-based learner of chapter 8
(``BellmanModel.from_arrays(P, R, gamma, p_layout="ss'a")`` for the CS229 handout's
``transition_probs[s, s', a]`` and state rewards ``R(s)``). The Markov chain of a
policy, ``(P_pi, r_pi)``, comes from :meth:`rlbook.mdp.TabularMDP.policy_model`.

Readers who meet QuantEcon's ``DiscreteDP``: its ``R`` is our ``R``, its ``Q`` is our
``P``, its ``beta`` is our ``gamma`` and its ``sigma`` is our ``policy``.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rlbook._validate import check_array, check_bool, check_int, check_number
from rlbook.mdp import TabularMDP, as_policy_matrix, uniform_random_policy

__all__ = [
    "BellmanModel",
    "EvaluationResult",
    "SolveResult",
    "bellman_expectation",
    "bellman_optimality",
    "expected_return_within",
    "greedy_policy",
    "iterative_policy_evaluation",
    "optimal_actions",
    "optimality_sweeps",
    "policy_evaluation",
    "policy_iteration",
    "q_from_v",
    "value_iteration",
]


@dataclass(frozen=True)
class EvaluationResult:
    """Result of :func:`iterative_policy_evaluation`.

    Attributes
    ----------
    V : ndarray, shape (S,)
        The last value estimate.
    iterations : int
        Number of sweeps made.
    converged : bool
        Whether the last sweep changed no value by ``tol`` or more.
    deltas : ndarray, shape (iterations,)
        ``max_s |V_k(s) - V_{k-1}(s)|`` of each sweep.
    history : ndarray, shape (iterations + 1, S) or None
        ``V_0, V_1, ...`` when asked for with ``record=True``.
    """

    V: np.ndarray
    iterations: int
    converged: bool
    deltas: np.ndarray
    history: np.ndarray | None = field(default=None, repr=False)


@dataclass(frozen=True)
class SolveResult:
    """Result of :func:`value_iteration` and :func:`policy_iteration`.

    Attributes
    ----------
    V : ndarray, shape (S,)
        State values (``v*`` once converged).
    policy : ndarray of int, shape (S,)
        A greedy policy with respect to ``V``. Value iteration: lowest action index
        on ties (with ``gamma = 1``, a tied action that reaches a terminal state).
        Policy iteration: the current action is kept on ties.
    Q : ndarray, shape (S, A)
        Action values ``q_from_v(mdp, V)``.
    iterations : int
        Value iteration: sweeps. Policy iteration: evaluate-and-improve steps of
        deterministic policies (a stochastic start is first made greedy, uncounted).
    converged : bool
        Whether the stopping test was met before ``max_iter``.
    deltas : ndarray
        Value iteration: ``max_s |V_k - V_{k-1}|`` per sweep. Policy iteration: the
        number of states whose action changed at each improvement.
    history : ndarray or None
        Value iteration with ``record=True``: ``V_0, V_1, ...`` as rows.
    """

    V: np.ndarray
    policy: np.ndarray
    Q: np.ndarray
    iterations: int
    converged: bool
    deltas: np.ndarray
    history: np.ndarray | None = field(default=None, repr=False)


@dataclass(frozen=True, eq=False)
class BellmanModel:
    """An MDP laid out once for fast Bellman backups: ``Q = R + gamma * P V``.

    Build it with :meth:`from_mdp` or :meth:`from_arrays`; every backup in this module
    (:func:`q_from_v`, the operators, :func:`value_iteration`) and the CS229 learner
    of chapter 8 go through :meth:`q` and :meth:`optimality_backup`. The discount and
    the terminal states are folded into the arrays on construction: ``gP`` is
    ``gamma * P`` as one ``(S*A, S)`` matrix whose terminal rows are zero, and ``R``
    is flat with zero terminal entries, so a backup is one matrix-vector product, an
    addition and a max over actions, and a terminal state's action values are 0.

    Attributes
    ----------
    gP : ndarray, shape (S * A, S)
        Row ``s * A + a`` is ``gamma * P(. | s, a)`` (zero for terminal ``s``).
    R : ndarray, shape (S * A,)
        ``R(s, a)`` in the same order (zero for terminal ``s``).
    gamma : float
    terminal : ndarray of bool, shape (S,)
    n_states, n_actions : int
    """

    gP: np.ndarray
    R: np.ndarray
    gamma: float
    terminal: np.ndarray
    n_states: int
    n_actions: int

    @classmethod
    def from_mdp(cls, mdp: TabularMDP) -> BellmanModel:
        """The model of a validated :class:`~rlbook.mdp.TabularMDP`."""
        mdp = _check_mdp(mdp)
        return cls._build(mdp.P, mdp.R, mdp.gamma, mdp.terminal_mask)

    @classmethod
    def from_arrays(
        cls,
        P: Any,
        R: Any,
        gamma: float,
        *,
        terminal: Any = None,
        p_layout: str = "sas'",
    ) -> BellmanModel:
        """A model from raw arrays, in either common layout.

        Parameters
        ----------
        P : array_like
            ``P[s, a, s']`` (``p_layout="sas'"``, this package's layout) or
            ``P[s, s', a]`` (``p_layout="ss'a"``, the CS229 handout's
            ``transition_probs``).
        R : array_like, shape (S, A) or (S,)
            Rewards ``R(s, a)``, or state rewards ``R(s)`` (the same for every action).
        gamma : float
            Discount factor in ``[0, 1]``.
        terminal : array_like of bool, shape (S,), optional
            States whose value is held at 0.
        p_layout : {"sas'", "ss'a"}

        The arrays are not checked to be probabilities (a learned model may have
        all-zero rows for untried pairs); shapes, finiteness and ``gamma`` are.

        Examples
        --------
        Two states, two actions; action 1 moves to state 1, which pays 1 per step.

        >>> P = np.zeros((2, 2, 2)); P[:, 0, 0] = 1; P[:, 1, 1] = 1   # [s, a, s']
        >>> model = BellmanModel.from_arrays(P.transpose(0, 2, 1), [0.0, 1.0], 0.5,
        ...                                  p_layout="ss'a")
        >>> model.q(np.array([0.0, 2.0]))
        array([[0., 1.],
               [1., 2.]])
        """
        P = check_array(P, "P", ndim=3)
        if p_layout == "ss'a":
            P = P.transpose(0, 2, 1)
        elif p_layout != "sas'":
            raise ValueError(f'p_layout must be "sas\'" or "ss\'a", got {p_layout!r}')
        S, A = P.shape[0], P.shape[1]
        if P.shape[2] != S or S == 0 or A == 0:
            raise ValueError(
                f"P must hold S x A x S probabilities in layout {p_layout!r}, "
                f"got shape {P.shape}"
            )
        R = check_array(R, "R")
        if R.shape == (S,):
            R = np.broadcast_to(R[:, None], (S, A))
        elif R.shape != (S, A):
            raise ValueError(
                f"R must have shape (S, A) = ({S}, {A}) or (S,) = ({S},), got {R.shape}"
            )
        gamma = check_number(gamma, "gamma", low=0, high=1)
        if terminal is None:
            terminal = np.zeros(S, dtype=bool)
        else:
            terminal = check_array(terminal, "terminal", dtype=bool)
            if terminal.shape != (S,):
                raise ValueError(
                    f"terminal must have shape (S,) = ({S},), got {terminal.shape}"
                )
        return cls._build(P, R, gamma, terminal)

    @classmethod
    def _build(cls, P, R, gamma, terminal) -> BellmanModel:
        S, A = P.shape[0], P.shape[1]
        gP = np.multiply(gamma, P, dtype=float).reshape(S * A, S)  # a fresh C array
        R = np.array(R, dtype=float).reshape(S * A)
        terminal = np.array(terminal, dtype=bool)
        if terminal.any():
            rows = np.repeat(terminal, A)
            gP[rows] = 0.0
            R[rows] = 0.0
        for arr in (gP, R, terminal):
            arr.flags.writeable = False
        return cls(gP, R, float(gamma), terminal, S, A)

    def q(self, V: np.ndarray) -> np.ndarray:
        """Action values ``Q[s, a] = R(s, a) + gamma * sum_s' P(s'|s, a) V(s')``,
        an ``(S, A)`` array (0 for terminal ``s``). ``V`` is not checked."""
        Q = self.gP @ V
        Q += self.R
        return Q.reshape(self.n_states, self.n_actions)

    def optimality_backup(
        self, V: np.ndarray, Q: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """One Bellman optimality backup: ``(max_a Q[s, a], Q)`` with ``Q = q(V)``.

        ``Q``, if given, is an ``(S*A,)`` float buffer to write into (saves an
        allocation per sweep). The max over the few actions is taken column by column,
        which is much cheaper than ``Q.max(axis=1)`` for small ``A``.
        """
        if Q is None:
            Q = np.empty(self.n_states * self.n_actions)
        np.dot(self.gP, V, out=Q)
        Q += self.R
        Q2 = Q.reshape(self.n_states, self.n_actions)
        new = Q2[:, 0].copy()
        for a in range(1, self.n_actions):
            np.maximum(new, Q2[:, a], out=new)
        return new, Q2


def optimality_sweeps(
    model: BellmanModel,
    V0: Any,
    tol: float,
    max_iter: int,
    *,
    record: bool = False,
) -> tuple[np.ndarray, int, bool, np.ndarray, np.ndarray | None]:
    """Synchronous value-iteration sweeps ``V <- max_a [R + gamma P V]``.

    Every state is backed up from the previous sweep's values until a sweep changes
    no value by ``tol`` or more, or ``max_iter`` sweeps have been made.

    Parameters
    ----------
    model : BellmanModel
    V0 : array_like, shape (S,)
        Starting values (not modified; terminal entries are taken as 0).
    tol : float
        Stop when ``max_s |V_k(s) - V_{k-1}(s)| < tol``.
    max_iter : int
        Give up after this many sweeps.
    record : bool
        Also return every sweep's values.

    Returns
    -------
    (V, sweeps, converged, deltas, history)
        ``sweeps`` counts every sweep made, including the last one whose change was
        below ``tol`` (1 means ``V0`` was already a fixed point within ``tol``);
        ``deltas[k]`` is sweep ``k``'s largest change; ``history`` holds
        ``V_0, V_1, ...`` as rows when ``record`` is true, else ``None``.

    Examples
    --------
    >>> model = BellmanModel.from_arrays([[[0.0, 1.0]], [[0.0, 1.0]]],
    ...                                  [[1.0], [0.0]], 0.9, terminal=[False, True])
    >>> V, sweeps, converged, deltas, _ = optimality_sweeps(model, [0.0, 0.0], 1e-8, 10)
    >>> V, sweeps, converged, deltas
    (array([1., 0.]), 2, True, array([1., 0.]))
    """
    if not isinstance(model, BellmanModel):
        raise ValueError(f"model must be a BellmanModel, got {type(model).__name__}")
    tol = check_number(tol, "tol", low=0, open_low=True)
    max_iter = check_int(max_iter, "max_iter", low=1)
    V = check_array(V0, "V0", shape=(model.n_states,)).copy()
    V[model.terminal] = 0.0
    Q = np.empty(model.n_states * model.n_actions)
    history = [V.copy()] if record else None
    deltas = np.empty(max_iter)
    sweeps, converged = 0, False
    while sweeps < max_iter:
        new, _ = model.optimality_backup(V, Q)
        deltas[sweeps] = delta = np.abs(new - V).max()
        V = new
        sweeps += 1
        if record:
            history.append(V.copy())
        if delta < tol:
            converged = True
            break
    hist = np.array(history) if record else None
    return V, sweeps, converged, deltas[:sweeps].copy(), hist


# ----------------------------------------------------------------- helpers
def _check_mdp(mdp: Any) -> TabularMDP:
    if not isinstance(mdp, TabularMDP):
        raise ValueError(f"mdp must be a TabularMDP, got {type(mdp).__name__}")
    return mdp


_MODELS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _model(mdp: TabularMDP) -> BellmanModel:
    """The :class:`BellmanModel` of ``mdp``, built once per (immutable) MDP."""
    model = _MODELS.get(mdp)
    if model is None:
        model = _MODELS[mdp] = BellmanModel.from_mdp(mdp)
    return model


def _check_V(mdp: TabularMDP, V: Any, name: str = "V") -> np.ndarray:
    V = np.asarray(V, dtype=float)
    if V.shape != (mdp.n_states,):
        raise ValueError(
            f"{name} must have shape (S,) = ({mdp.n_states},), got {V.shape}"
        )
    if not np.all(np.isfinite(V)):
        raise ValueError(f"{name} must be finite")
    return V


def _check_tol(tol: Any, max_iter: Any) -> tuple[float, int]:
    tol = check_number(tol, "tol", low=0, open_low=True)
    return tol, check_int(max_iter, "max_iter", low=1)


def _successors(P: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The edges of ``P[s, a, s']`` (or of an ``(S, S)`` chain) with positive
    probability, as ``(s, a, s')`` index arrays sorted by ``s`` then ``a``."""
    if P.ndim == 2:
        s, t = np.nonzero(P > 0)
        return s, np.zeros_like(s), t
    return np.nonzero(P > 0)


def _paths_to_terminal(
    edges: tuple[np.ndarray, np.ndarray, np.ndarray],
    terminal: np.ndarray,
    allowed: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Breadth-first search backwards from the terminal states.

    ``edges`` are :func:`_successors`' ``(s, a, s')`` arrays. Layer by layer, every
    state not yet settled that has an ``allowed`` action leading with positive
    probability into the last layer is settled, with the lowest such action. Each
    layer costs one pass over the edges, O(S * A) for the course's sparse models,
    and there are at most ``S`` layers.

    Returns
    -------
    (settled, action)
        ``settled[s]``: a terminal state is reachable from ``s`` using allowed
        actions only (terminal states themselves are settled); ``action[s]``: the
        first action of such a shortest path (-1 where none).
    """
    s, a, t = edges
    if allowed is not None:
        keep = allowed[s, a]
        s, a, t = s[keep], a[keep], t[keep]
    settled = terminal.copy()
    action = np.full(terminal.shape[0], -1)
    frontier = terminal.copy()
    while True:
        hit = frontier[t] & ~settled[s]
        if not hit.any():
            return settled, action
        states, first = np.unique(s[hit], return_index=True)  # lowest a per state
        action[states] = a[hit][first]
        settled[states] = True
        frontier = np.zeros_like(settled)
        frontier[states] = True


def _never_ending(mdp: TabularMDP, P: np.ndarray) -> np.ndarray:
    """Live states from which ``P`` (``(S, A, S)`` or a policy's ``(S, S)``) never
    reaches a terminal state."""
    settled, _ = _paths_to_terminal(_successors(P), mdp.terminal_mask)
    return np.flatnonzero(~settled)


def _shown(states: np.ndarray) -> str:
    more = " ..." if states.size > 8 else ""
    return "[" + ", ".join(str(s) for s in states[:8]) + more + "]"


def _check_proper(mdp: TabularMDP, P_pi: np.ndarray) -> None:
    if mdp.gamma < 1.0:
        return
    bad = _never_ending(mdp, P_pi)
    if bad.size:
        raise ValueError(
            f"with gamma = 1 the policy must reach a terminal state from every state, "
            f"but from states {_shown(bad)} it never does (their values are unbounded)"
        )


def _check_can_end(mdp: TabularMDP) -> None:
    """With ``gamma = 1``, every state must be able to reach a terminal state."""
    if mdp.gamma < 1.0:
        return
    bad = _never_ending(mdp, mdp.P)
    if bad.size:
        raise ValueError(
            f"with gamma = 1 value iteration needs a terminal state reachable from "
            f"every state, but from states {_shown(bad)} no action sequence reaches "
            "one: their values are sums of endlessly many rewards, which need not "
            "converge (use gamma < 1, or make a terminal state reachable)"
        )


def _greedy(mdp: TabularMDP, Q: np.ndarray, atol: float = 1e-9) -> np.ndarray:
    """A deterministic policy greedy with respect to ``Q``.

    For ``gamma < 1``: the lowest-index best action. For ``gamma = 1`` a greedy policy
    can loop forever through zero-reward states while a tied action would end the
    episode, so among the actions within ``atol`` of the best each state takes one
    that reaches a terminal state: a breadth-first search backwards from the terminal
    states gives every state, in order of its distance to the end, the first tied
    action that leads (with positive probability) into a state already settled.
    """
    best = np.argmax(Q, axis=1)
    if mdp.gamma < 1.0:
        return best
    settled, action = _paths_to_terminal(
        _successors(mdp.P), mdp.terminal_mask, optimal_actions(Q, atol=atol)
    )
    live = settled & ~mdp.terminal_mask
    best[live] = action[live]
    return best


# ---------------------------------------------------------- Bellman operators
def q_from_v(mdp: TabularMDP, V: Any) -> np.ndarray:
    """Action values from state values.

    .. math:: Q(s, a) = R(s, a) + \\gamma \\sum_{s'} P(s' \\mid s, a) V(s')

    with ``Q(s, a) = 0`` for terminal ``s``. Returns an ``(S, A)`` array.

    Examples
    --------
    >>> mdp = TabularMDP([[[1.0, 0.0], [0.0, 1.0]], [[0.0, 1.0], [0.0, 1.0]]],
    ...                  [[0.0, 1.0], [0.0, 0.0]], 0.5, terminal=[False, True])
    >>> q_from_v(mdp, [2.0, 0.0])
    array([[1., 1.],
           [0., 0.]])
    """
    mdp = _check_mdp(mdp)
    return _model(mdp).q(_check_V(mdp, V))


def bellman_optimality(mdp: TabularMDP, V: Any) -> np.ndarray:
    """One application of the Bellman optimality operator,
    :math:`(T V)(s) = \\max_a [R(s,a) + \\gamma \\sum_{s'} P(s'|s,a) V(s')]`."""
    return q_from_v(mdp, V).max(axis=1)


def bellman_expectation(mdp: TabularMDP, policy: Any, V: Any) -> np.ndarray:
    """One application of the Bellman expectation operator of ``policy``,
    :math:`(T_\\pi V)(s) = \\sum_a \\pi(a|s) [R(s,a) + \\gamma \\sum_{s'} P(s'|s,a)
    V(s')]`."""
    pi = as_policy_matrix(_check_mdp(mdp), policy)
    return np.einsum("sa,sa->s", pi, q_from_v(mdp, V))


def greedy_policy(mdp: TabularMDP, V: Any) -> np.ndarray:
    """The deterministic policy greedy with respect to ``V``: ``argmax_a Q(s, a)``.

    Ties go to the lowest action index, except with ``gamma = 1``, where among tied
    actions each state takes one that leads to a terminal state (so the policy ends
    its episodes); see :func:`optimal_actions` for all tied actions. Returns an
    ``(S,)`` int array.
    """
    return _greedy(mdp, q_from_v(mdp, V))


def optimal_actions(Q: Any, atol: float = 1e-6) -> np.ndarray:
    """Boolean ``(S, A)`` mask of the actions within ``atol`` of ``max_a Q(s, a)``.

    Used to draw every tied optimal action (Sutton & Barto Figure 3.5). ``Q`` must
    be finite and non-empty (a NaN row has no maximum) and ``atol`` a finite
    number >= 0.

    >>> optimal_actions([[1.0, 1.0 - 1e-9, 0.0]]).tolist()
    [[True, True, False]]
    """
    Q = check_array(Q, "Q", allow_empty=False)
    if Q.ndim != 2:
        raise ValueError(f"Q must have shape (S, A), got {Q.shape}")
    atol = check_number(atol, "atol", low=0)
    return Q >= Q.max(axis=1, keepdims=True) - atol


# ---------------------------------------------------------- policy evaluation
def policy_evaluation(mdp: TabularMDP, policy: Any) -> np.ndarray:
    """Exact state values of ``policy`` by one linear solve.

    Solves the Bellman expectation equation :math:`V = r_\\pi + \\gamma P_\\pi V` as
    :math:`V = (I - \\gamma P_\\pi)^{-1} r_\\pi` over the non-terminal states
    (terminal states have value 0).

    Parameters
    ----------
    mdp : TabularMDP
    policy : array_like, shape (S,) of actions or (S, A) of probabilities

    Returns
    -------
    V : ndarray, shape (S,)

    Raises
    ------
    ValueError
        For a malformed policy, or with ``gamma = 1`` a policy that from some state
        never reaches a terminal state.

    Examples
    --------
    Always take action 0 in a chain that pays 1 per step and ends with probability
    1/2 each step: the expected return is 2.

    >>> mdp = TabularMDP([[[0.5, 0.5]], [[0.0, 1.0]]], [[1.0], [0.0]], 1.0,
    ...                  terminal=[False, True])
    >>> policy_evaluation(mdp, [0, 0])
    array([2., 0.])
    """
    mdp = _check_mdp(mdp)
    pi = as_policy_matrix(mdp, policy)
    P_pi, r_pi = mdp.policy_model(pi, zero_terminal=True)
    _check_proper(mdp, P_pi)
    live = ~mdp.terminal_mask
    V = np.zeros(mdp.n_states)
    A = np.eye(int(live.sum())) - mdp.gamma * P_pi[np.ix_(live, live)]
    V[live] = np.linalg.solve(A, r_pi[live])
    return V


def iterative_policy_evaluation(
    mdp: TabularMDP,
    policy: Any,
    *,
    in_place: bool = False,
    tol: float = 1e-8,
    max_iter: int = 100_000,
    V0: Any = None,
    record: bool = False,
) -> EvaluationResult:
    """Evaluate ``policy`` by repeated Bellman expectation backups.

    Each sweep applies :math:`V(s) \\leftarrow \\sum_a \\pi(a|s)[R(s,a) + \\gamma
    \\sum_{s'} P(s'|s,a) V(s')]` to every state; the loop stops once a sweep changes
    no value by ``tol`` or more, or after ``max_iter`` sweeps.

    Parameters
    ----------
    in_place : bool
        ``False`` (synchronous, "two arrays"): each sweep uses only the previous
        sweep's values -- the version of Sutton & Barto Figure 4.1. ``True``
        (Gauss-Seidel, "one array"): states are updated in index order and later
        states already see the new values of earlier ones; usually fewer sweeps.
    tol, max_iter : float, int
        Stopping rule.
    V0 : array_like, shape (S,), optional
        Starting values (zeros by default; terminal entries are set to 0).
    record : bool
        Keep every sweep's values in ``history``.

    Returns
    -------
    EvaluationResult
    """
    mdp = _check_mdp(mdp)
    pi = as_policy_matrix(mdp, policy)
    in_place = check_bool(in_place, "in_place")  # 'no' is truthy: not a bool
    tol, max_iter = _check_tol(tol, max_iter)
    P_pi, r_pi = mdp.policy_model(pi, zero_terminal=True)
    _check_proper(mdp, P_pi)
    V = np.zeros(mdp.n_states) if V0 is None else _check_V(mdp, V0, "V0").copy()
    V[mdp.terminal_mask] = 0.0
    gamma = mdp.gamma
    history = [V.copy()] if record else None
    deltas = []
    converged = False
    for _ in range(max_iter):
        if in_place:
            old = V.copy()
            for s in range(mdp.n_states):
                V[s] = r_pi[s] + gamma * (P_pi[s] @ V)
            delta = float(np.max(np.abs(V - old)))
        else:
            new = r_pi + gamma * (P_pi @ V)
            delta = float(np.max(np.abs(new - V)))
            V = new
        deltas.append(delta)
        if record:
            history.append(V.copy())
        if delta < tol:
            converged = True
            break
    return EvaluationResult(
        V=V,
        iterations=len(deltas),
        converged=converged,
        deltas=np.array(deltas),
        history=np.array(history) if record else None,
    )


# ------------------------------------------------------------------- control
def value_iteration(
    mdp: TabularMDP,
    tol: float = 1e-8,
    max_iter: int = 100_000,
    *,
    V0: Any = None,
    record: bool = False,
) -> SolveResult:
    """Value iteration: repeat :math:`V \\leftarrow \\max_a [R + \\gamma P V]`.

    Synchronous sweeps (every state backed up from the previous sweep's values) until
    ``max_s |V_{k+1}(s) - V_k(s)| < tol`` or ``max_iter`` sweeps. For ``gamma < 1``
    the error to ``v*`` after stopping is at most ``tol * gamma / (1 - gamma)``.

    Parameters
    ----------
    mdp : TabularMDP
    tol : float
        Stop when a sweep changes no value by ``tol`` or more.
    max_iter : int
        Give up (``converged=False``) after this many sweeps.
    V0 : array_like, shape (S,), optional
        Warm start (zeros by default). Terminal entries are set to 0.
    record : bool
        Keep every sweep's values in ``history``.

    Returns
    -------
    SolveResult
        ``iterations`` counts the sweeps made, including the last one whose change was
        below ``tol`` (so a warm start that is already a fixed point gives 1).

    Examples
    --------
    >>> mdp = TabularMDP([[[1.0, 0.0], [0.0, 1.0]], [[0.0, 1.0], [0.0, 1.0]]],
    ...                  [[0.0, 1.0], [0.0, 0.0]], 0.9, terminal=[False, True])
    >>> res = value_iteration(mdp)
    >>> res.V, res.policy, res.converged
    (array([1., 0.]), array([1, 0]), True)
    """
    mdp = _check_mdp(mdp)
    _check_can_end(mdp)
    model = _model(mdp)
    V0 = np.zeros(mdp.n_states) if V0 is None else _check_V(mdp, V0, "V0")
    V, sweeps, converged, deltas, history = optimality_sweeps(
        model, V0, tol, max_iter, record=record
    )
    Q = model.q(V)
    return SolveResult(
        V=V,
        policy=_greedy(mdp, Q),
        Q=Q,
        iterations=sweeps,
        converged=converged,
        deltas=deltas,
        history=history,
    )


def policy_iteration(
    mdp: TabularMDP,
    policy0: Any = None,
    max_iter: int = 1_000,
    *,
    atol: float = 1e-9,
) -> SolveResult:
    """Policy iteration: exact evaluation, then greedy improvement, until stable.

    Starts from ``policy0`` (the equiprobable random policy by default, which is
    proper in the episodic gridworlds; a stochastic start is first replaced by its
    greedy policy). At each step the current policy's values come from
    :func:`policy_evaluation`; every state then switches to an action with
    :math:`Q^\\pi(s, a) > Q^\\pi(s, \\pi(s)) + atol`, keeping its current action on
    ties so the loop cannot cycle between equally good policies (and, with
    ``gamma = 1``, cannot close a zero-reward loop). Stops when no state changes
    (``converged=True``) or after ``max_iter`` improvements.

    Returns
    -------
    SolveResult
        ``iterations`` counts evaluate-and-improve steps; ``deltas`` the number of
        states whose action changed at each one (0 at the last).
    """
    mdp = _check_mdp(mdp)
    max_iter = check_int(max_iter, "max_iter", low=1)
    atol = check_number(atol, "atol", low=0)
    if policy0 is None:
        policy0 = uniform_random_policy(mdp)
    pi = as_policy_matrix(mdp, policy0)
    if np.all((pi == 0) | (pi == 1)):
        current = np.argmax(pi, axis=1)
    else:  # a stochastic start: act greedily on its values first
        current = _greedy(mdp, q_from_v(mdp, policy_evaluation(mdp, pi)), atol)
    S = np.arange(mdp.n_states)
    changes = []
    converged = False
    for _ in range(max_iter):
        V = policy_evaluation(mdp, current)
        Q = q_from_v(mdp, V)
        best = np.argmax(Q, axis=1)
        improve = Q[S, best] > Q[S, current] + atol
        new = np.where(improve, best, current)
        changes.append(int(np.sum(new != current)))
        current = new
        if changes[-1] == 0:
            converged = True
            break
    return SolveResult(
        V=V,
        policy=current,
        Q=Q,
        iterations=len(changes),
        converged=converged,
        deltas=np.array(changes),
    )


# ------------------------------------------------------ finite-horizon evaluation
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
    mdp = _check_mdp(mdp)
    P_pi, r_pi = mdp.policy_model(policy, zero_terminal=True)
    horizon = check_int(horizon, "horizon", low=1)
    S = mdp.n_states
    if isinstance(start, (int, np.integer)) and not isinstance(start, bool):
        d = np.zeros(S)
        d[mdp.check_state(start, "start")] = 1.0
    else:
        d = check_array(start, "start", shape=(S,))
        if np.any(d < 0) or abs(d.sum() - 1.0) > 1e-8:
            raise ValueError(
                f"start must be a state or a distribution of shape ({S},) summing to 1"
            )
    total = 0.0
    for _ in range(horizon):
        total += float(d @ r_pi)
        d = d @ P_pi
    return total
