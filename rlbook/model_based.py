"""Model-based RL from counts: the CS229 inverted-pendulum learner (chapter 8).

The agent never sees the physics. It counts what happens in the 163 boxes of
:func:`rlbook.envs.cartpole.discretize` and, every time the pole falls,

1. re-estimates the model by maximum likelihood,
   ``P(s'|s,a) = N(s,a,s') / N(s,a)`` (pairs never tried stay uniform, ``1/163``) and
   ``R(s)`` = the mean reward on entering ``s``, ``-(number of -1 rewards) / visits``
   (unvisited states keep ``R = 0``);
2. runs value iteration ``V(s) = R(s) + gamma max_a sum_s' P(s'|s,a) V(s')`` to a
   maximum change below ``tolerance``, warm-started from the previous ``V``;
3. acts greedily, ``a = argmax_a sum_s' P(s'|s,a) V(s')``, breaking ties at random.

The run stops after ``no_learning_threshold`` consecutive value iterations that
converged in a single sweep (nothing left to learn), or after ``max_failures`` falls.

Two layers:

* the assignment's interface, on a ``dict`` of arrays laid out as the assignment lays
  them out (``transition_probs[s, s_next, a]``): :func:`initialize_mdp_data`,
  :func:`choose_action`, :func:`update_mdp_transition_counts_reward_counts`,
  :func:`update_mdp_transition_probs_reward`, :func:`update_mdp_value`, and the
  assignment's main loop :func:`cs229_main_loop` that runs any five such functions
  (the chapter's exercises plug into it);
* :func:`run_cs229`, the same loop run on faster versions of this module's own
  functions (counts batched per trial, the greedy action of every box tabulated once
  per fall). The loop itself is written once, in :func:`_learn`; with the same seed
  both make exactly the same random draws and decisions (a test checks it).

Value iteration here is *synchronous* (every state backed up from the previous sweep),
as in :func:`rlbook.dp.value_iteration`; the assignment's sample solution updates ``V``
in place (Gauss-Seidel). See :func:`update_mdp_value` for why that matters for the
stopping rule.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rlbook._validate import (
    check_array,
    check_config,
    check_index,
    check_int,
    check_number,
    check_rng,
    check_seed,
)
from rlbook.dp import BellmanModel, optimality_sweeps
from rlbook.envs.cartpole import (
    CS229_BINS,
    CartPolePhysics,
    StateBins,
    discretize,
)
from rlbook.stats import moving_average

__all__ = [
    "CS229Config",
    "CS229Result",
    "TIE_TOLERANCE",
    "action_table",
    "choose_action",
    "cs229_main_loop",
    "flattened_at",
    "greedy_rollout",
    "initialize_mdp_data",
    "plateau_stop",
    "run_cs229",
    "sample_random_action",
    "update_mdp_transition_counts_reward_counts",
    "update_mdp_transition_probs_reward",
    "update_mdp_value",
]

#: Expected next values closer than this count as a tie: values that are equal in
#: exact arithmetic (two unexplored states, say) can differ by rounding (~1e-16).
TIE_TOLERANCE = 1e-9

_KEYS = (
    "transition_counts",
    "transition_probs",
    "reward_counts",
    "reward",
    "value",
    "num_states",
)


# ------------------------------------------------------------------ config
@dataclass(frozen=True)
class CS229Config:
    """The CS229 simulation parameters (the assignment's defaults).

    Attributes
    ----------
    gamma : float
        Discount factor (``GAMMA``).
    tolerance : float
        Value iteration stops when a sweep changes no value by this much
        (``TOLERANCE``).
    no_learning_threshold : int
        Stop after this many consecutive value iterations that converged in one
        sweep (``NO_LEARNING_THRESHOLD``).
    max_failures : int
        Stop after this many falls at the latest.
    reset_x_range : float
        After a fall the cart restarts at ``x ~ U(-reset_x_range, reset_x_range)`` m,
        at rest and upright. The first trial starts at ``(0, 0, 0, 0)``.
    initial_value_scale : float
        Initial values are ``U(0, initial_value_scale)``.
    max_vi_iter : int
        Sweeps allowed per value iteration.
    max_steps : int
        Safety cap on the total number of simulated steps (CS229 has none; a
        controller that never fails would otherwise run forever).
    physics : CartPolePhysics
        The simulated system.
    bins : StateBins
        The boxes the learner sees (CS229's 163 by default); the model has
        ``bins.num_states`` states.
    """

    gamma: float = 0.995
    tolerance: float = 0.01
    no_learning_threshold: int = 20
    max_failures: int = 500
    reset_x_range: float = 1.1
    initial_value_scale: float = 0.1
    max_vi_iter: int = 100_000
    max_steps: int = 5_000_000
    physics: CartPolePhysics = field(default_factory=CartPolePhysics)

    bins: StateBins = CS229_BINS

    def __post_init__(self) -> None:
        gamma = check_number(self.gamma, "gamma", low=0, high=1)
        if gamma == 1.0:
            raise ValueError("gamma must be < 1 (no state is terminal here), got 1")
        numbers = {
            "gamma": gamma,
            "tolerance": check_number(
                self.tolerance, "tolerance", low=0, open_low=True
            ),
            "reset_x_range": check_number(
                self.reset_x_range, "reset_x_range", low=0, high=2.4
            ),
            "initial_value_scale": check_number(
                self.initial_value_scale, "initial_value_scale", low=0
            ),
        }
        for name in ("no_learning_threshold", "max_failures", "max_vi_iter"):
            numbers[name] = check_int(getattr(self, name), name, low=1)
        numbers["max_steps"] = check_int(self.max_steps, "max_steps", low=1)
        for name, value in numbers.items():
            object.__setattr__(self, name, value)
        for name, kind in [("physics", CartPolePhysics), ("bins", StateBins)]:
            if not isinstance(getattr(self, name), kind):
                raise ValueError(
                    f"{name} must be a {kind.__name__}, got "
                    f"{type(getattr(self, name)).__name__}"
                )


@dataclass(frozen=True, eq=False)
class CS229Result:
    """Outcome of one CS229 learning run.

    Attributes
    ----------
    seed : int
    config : CS229Config
    steps_to_failure : ndarray of int, shape (F,)
        Steps the pole stayed up in each trial, one entry per fall.
    converged : bool
        True when the stopping rule fired (``no_learning_threshold`` consecutive
        one-sweep value iterations); False when ``max_failures`` or ``max_steps``
        ended the run.
    one_sweep : ndarray of bool, shape (F,)
        Whether the value iteration after each fall converged in one sweep.
    vi_sweeps : ndarray of int, shape (F,), or None
        Sweeps of each value iteration (None when :func:`cs229_main_loop` runs a
        value function other than :func:`update_mdp_value`, which cannot report
        them).
    vi_converged : ndarray of bool, shape (F,), or None
        Whether each value iteration reached ``tolerance`` within ``max_vi_iter``
        sweeps (None as for ``vi_sweeps``). A False entry means the values after
        that fall are not a converged solution of the model; see
        :attr:`vi_unconverged`.
    total_steps : int
        Simulated time steps in the whole run.
    transition_counts, transition_probs : ndarray, shape (163, 163, 2)
        Final counts ``N[s, s_next, a]`` and estimates ``P[s, s_next, a]`` (the
        assignment's layout).
    reward_counts : ndarray, shape (163, 2)
        Column 0: -1 rewards seen on entering each state; column 1: visits.
    reward, value : ndarray, shape (163,)
        Final ``R(s)`` and ``V(s)``.
    """

    seed: int
    config: CS229Config
    steps_to_failure: np.ndarray
    converged: bool
    one_sweep: np.ndarray
    vi_sweeps: np.ndarray | None
    vi_converged: np.ndarray | None
    total_steps: int
    transition_counts: np.ndarray = field(repr=False)
    transition_probs: np.ndarray = field(repr=False)
    reward_counts: np.ndarray = field(repr=False)
    reward: np.ndarray = field(repr=False)
    value: np.ndarray = field(repr=False)

    @property
    def num_failures(self) -> int:
        """Number of falls (trials) in the run."""
        return int(self.steps_to_failure.size)

    @property
    def vi_unconverged(self) -> int | None:
        """Value iterations that ran out of sweeps (``max_vi_iter``) before
        reaching ``tolerance``; 0 in every run with CS229's defaults, None when not
        recorded."""
        if self.vi_converged is None:
            return None
        return int(np.count_nonzero(~self.vi_converged))

    @property
    def log_steps(self) -> np.ndarray:
        """``log(steps_to_failure)``, the quantity CS229 plots."""
        return np.log(self.steps_to_failure)

    def mdp_data(self) -> dict[str, Any]:
        """The final model as an assignment-style ``mdp_data`` dict (copies)."""
        return {
            "transition_counts": self.transition_counts.copy(),
            "transition_probs": self.transition_probs.copy(),
            "reward_counts": self.reward_counts.copy(),
            "reward": self.reward.copy(),
            "value": self.value.copy(),
            "num_states": int(self.value.size),
        }


# ---------------------------------------------------------------- validation
def _check_mdp_data(mdp_data: Any) -> int:
    if not isinstance(mdp_data, dict):
        raise ValueError(f"mdp_data must be a dict, got {type(mdp_data).__name__}")
    missing = [k for k in _KEYS if k not in mdp_data]
    if missing:
        raise ValueError(f"mdp_data is missing key(s) {', '.join(missing)}")
    return int(mdp_data["num_states"])


# -------------------------------------------------- the assignment interface
def initialize_mdp_data(
    num_states: int, rng: np.random.Generator, *, value_scale: float = 0.1
) -> dict[str, Any]:
    """A fresh model: nothing observed yet.

    Parameters
    ----------
    num_states : int
        Number of states ``S`` (163 for the cart-pole).
    rng : numpy.random.Generator
        Source of the initial values.
    value_scale : float
        Initial values are drawn from ``U(0, value_scale)``.

    Returns
    -------
    dict
        ``transition_counts`` (S, S, 2) zeros; ``transition_probs`` (S, S, 2) all
        ``1/S``; ``reward_counts`` (S, 2) zeros (column 0: -1 rewards, column 1:
        visits); ``reward`` (S,) zeros; ``value`` (S,) ``U(0, value_scale)``;
        ``num_states``.

    Examples
    --------
    >>> d = initialize_mdp_data(3, np.random.default_rng(0))
    >>> d["transition_probs"][0, :, 1], d["value"].round(3)
    (array([0.33333333, 0.33333333, 0.33333333]), array([0.064, 0.027, 0.004]))
    """
    n = check_int(num_states, "num_states", low=1)
    rng = check_rng(rng)
    value_scale = check_number(value_scale, "value_scale", low=0)
    return {
        "transition_counts": np.zeros((n, n, 2)),
        "transition_probs": np.full((n, n, 2), 1.0 / n),
        "reward_counts": np.zeros((n, 2)),
        "reward": np.zeros(n),
        "value": rng.random(n) * value_scale,
        "num_states": n,
    }


def sample_random_action(rng: np.random.Generator) -> int:
    """0 or 1 with probability 1/2 each (one ``rng.random()`` draw)."""
    return 0 if rng.random() < 0.5 else 1


def choose_action(
    state: int, mdp_data: dict[str, Any], rng: np.random.Generator
) -> int:
    """The greedy action ``argmax_a sum_s' P(s'|state, a) V(s')``, ties at random.

    ``R(state)`` and ``gamma`` are the same for both actions, so comparing the
    expected next values is enough. When the two are equal (at the start, every
    state: both rows of ``P`` are uniform) the action comes from
    :func:`sample_random_action`; ``np.argmax`` would always return 0 there and the
    cart would only ever be pushed one way until the first fall. "Equal" means within
    :data:`TIE_TOLERANCE`, so that values equal in exact arithmetic stay a tie
    whatever order the floating-point sums were taken in.

    With NaN in ``value`` every comparison is false and the function returns 1
    (push towards +x) in every state, like the assignment's code: a NaN model does
    not make the agent act at random.

    Parameters
    ----------
    state : int
        The current box, ``0 .. num_states - 1``.
    mdp_data : dict
        The model (see :func:`initialize_mdp_data`); only ``transition_probs``
        (S, S, 2) and ``value`` (S,) are read.
    rng : numpy.random.Generator
        Draws the tie-breaking action (one ``rng.random()`` per tie, none
        otherwise).

    Returns
    -------
    int
        0 (push towards -x) or 1 (push towards +x).

    Raises
    ------
    ValueError
        If ``mdp_data`` is not a complete model dict, ``state`` is not an integer
        in range, or ``rng`` is not a numpy Generator.

    See Also
    --------
    action_table : the same choice for every state at once.

    Examples
    --------
    >>> d = initialize_mdp_data(3, np.random.default_rng(0))
    >>> d["transition_probs"][0, :, 1] = [0.0, 0.0, 1.0]  # action 1 -> state 2
    >>> d["value"][:] = [0.0, 0.0, 1.0]
    >>> choose_action(0, d, np.random.default_rng(0))
    1
    """
    n = _check_mdp_data(mdp_data)
    state = check_index(state, n, "state")
    rng = check_rng(rng)
    P, V = mdp_data["transition_probs"], mdp_data["value"]
    q0 = P[state, :, 0] @ V
    q1 = P[state, :, 1] @ V
    if abs(q0 - q1) <= TIE_TOLERANCE:
        return sample_random_action(rng)
    return 0 if q0 > q1 else 1


def update_mdp_transition_counts_reward_counts(
    mdp_data: dict[str, Any], state: int, action: int, new_state: int, reward: float
) -> None:
    """Record one transition ``(state, action) -> new_state`` and its reward.

    Adds 1 to ``transition_counts[state, new_state, action]`` and to the visits of
    ``new_state`` (``reward_counts[new_state, 1]``), and, when ``reward == -1``, to its
    count of -1 rewards (``reward_counts[new_state, 0]``). The estimates
    (``transition_probs``, ``reward``, ``value``) are left alone: they change only
    when the pole falls.

    Examples
    --------
    >>> d = initialize_mdp_data(3, np.random.default_rng(0))
    >>> update_mdp_transition_counts_reward_counts(d, 0, 1, 2, -1)
    >>> d["transition_counts"][0, 2, 1], d["reward_counts"][2].tolist()
    (np.float64(1.0), [1.0, 1.0])
    """
    n = _check_mdp_data(mdp_data)
    state = check_index(state, n, "state")
    new_state = check_index(new_state, n, "new_state")
    action = check_index(action, 2, "action")
    if isinstance(reward, (bool, np.bool_)) or reward not in (-1, 0):
        raise ValueError(f"reward must be -1 or 0, got {reward!r}")
    mdp_data["transition_counts"][state, new_state, action] += 1
    mdp_data["reward_counts"][new_state, 1] += 1
    if reward == -1:
        mdp_data["reward_counts"][new_state, 0] += 1


def update_mdp_transition_probs_reward(mdp_data: dict[str, Any]) -> None:
    """Maximum-likelihood model from the counts, in place.

    ``P(s'|s,a) = N(s,a,s') / N(s,a)`` for every pair with ``N(s,a) > 0``; pairs never
    tried keep their current row (uniform ``1/S`` until first tried).
    ``R(s) = -(-1 rewards on entering s) / (visits to s)``, the mean reward on entering
    ``s``, for visited states; unvisited states keep ``R(s)`` (0). The assignment's
    sample solution tests ``visits == 0`` where it means ``> 0`` (it then divides 0
    by 0 and the NaN spreads through every value) and drops the minus sign (failure
    then looks like a reward of +1).

    Examples
    --------
    >>> d = initialize_mdp_data(3, np.random.default_rng(0))
    >>> for s, a, s2, r in [(0, 1, 1, 0), (0, 1, 2, -1), (0, 1, 2, -1)]:
    ...     update_mdp_transition_counts_reward_counts(d, s, a, s2, r)
    >>> update_mdp_transition_probs_reward(d)
    >>> d["transition_probs"][0, :, 1].round(3), d["transition_probs"][0, :, 0].round(3)
    (array([0.   , 0.333, 0.667]), array([0.333, 0.333, 0.333]))
    >>> d["reward"]
    array([ 0.,  0., -1.])
    """
    _check_mdp_data(mdp_data)
    counts = mdp_data["transition_counts"]
    # N(s, a) = sum_s' N(s, s', a), shape (S, A); a product with ones is the fast
    # way to sum over the middle axis (and exact: the counts are integers).
    totals = np.ones(counts.shape[1]) @ counts
    s, a = np.nonzero(totals)  # the tried pairs
    mdp_data["transition_probs"][s, :, a] = counts[s, :, a] / totals[s, a, None]
    reward_counts = mdp_data["reward_counts"]
    visited = reward_counts[:, 1] > 0
    # Column 0 counts -1 rewards, so the mean reward is minus their fraction.
    mdp_data["reward"][visited] = -reward_counts[visited, 0] / reward_counts[visited, 1]


def _check_finite(mdp_data: dict[str, Any]) -> None:
    """Reject NaN or infinite model arrays, naming the key and the first states."""
    for key in ("reward", "transition_probs", "value"):
        array = np.asarray(mdp_data[key], dtype=float)
        bad = ~np.isfinite(array)
        if bad.any():
            where = np.argwhere(bad)
            states = sorted({int(i) for i in where[:, 0]})
            shown = ", ".join(str(i) for i in states[:5])
            more = ", ..." if len(states) > 5 else ""
            kind = "NaN" if np.isnan(array).any() else "inf"
            raise ValueError(
                f"mdp_data[{key!r}] contains {kind} (state(s) {shown}{more}); "
                "value iteration on it can never converge (every value becomes NaN "
                "after one sweep). Estimate R(s) only for visited states "
                "(reward_counts[s, 1] > 0) and P only for tried pairs"
            )


def _value_iteration_on(
    mdp_data: dict[str, Any], tolerance: float, gamma: float, max_iter: int
) -> tuple[int, bool]:
    """Validate, then run synchronous value iteration in place: one
    :class:`rlbook.dp.BellmanModel` of the estimated MDP (gamma and the assignment's
    ``[s, s', a]`` layout folded in once) and :func:`rlbook.dp.optimality_sweeps`.
    Returns ``(sweeps, converged)``."""
    n = _check_mdp_data(mdp_data)
    tolerance = check_number(tolerance, "tolerance", low=0, open_low=True)
    gamma = check_number(gamma, "gamma", low=0, high=1)
    if gamma == 1.0:
        raise ValueError(
            "gamma must be < 1: with no terminal state the values need not converge"
        )
    max_iter = check_int(max_iter, "max_iter", low=1)
    if np.shape(mdp_data["transition_probs"]) != (n, n, 2):
        raise ValueError(
            f"transition_probs must have shape ({n}, {n}, 2), "
            f"got {np.shape(mdp_data['transition_probs'])}"
        )
    _check_finite(mdp_data)
    model = BellmanModel.from_arrays(
        mdp_data["transition_probs"], mdp_data["reward"], gamma, p_layout="ss'a"
    )
    V, sweeps, converged, _, _ = optimality_sweeps(
        model, mdp_data["value"], tolerance, max_iter
    )
    mdp_data["value"][:] = V
    return sweeps, converged


def update_mdp_value(
    mdp_data: dict[str, Any],
    tolerance: float,
    gamma: float,
    *,
    max_iter: int = 100_000,
) -> bool:
    """Value iteration on the estimated model, warm-started from ``mdp_data["value"]``.

    Synchronous sweeps ``V_{k+1}(s) = R(s) + gamma max_a sum_s' P(s'|s,a) V_k(s')``
    until ``max_s |V_{k+1}(s) - V_k(s)| < tolerance``. ``mdp_data["value"]`` is
    overwritten with the result.

    Parameters
    ----------
    mdp_data : dict
        The model (see :func:`initialize_mdp_data`): ``transition_probs`` (S, S, 2),
        ``reward`` (S,) and the warm start ``value`` (S,), all finite.
    tolerance : float
        Stop when a sweep changes no value by this much (> 0).
    gamma : float
        Discount factor in ``[0, 1)``.
    max_iter : int
        Sweeps allowed. If they run out the values are stored anyway and the
        function returns False; :func:`run_cs229` records such value iterations in
        ``CS229Result.vi_converged``.

    Returns
    -------
    bool
        True iff the very first sweep already changed no value by ``tolerance``
        ("converged in one iteration"): the new data did not move ``V``. The
        stopping rule counts consecutive such falls.

    Raises
    ------
    ValueError
        If ``mdp_data`` is incomplete, ``transition_probs`` has the wrong shape,
        ``reward``, ``transition_probs`` or ``value`` contain NaN or inf (the
        assignment's ``== 0`` bug makes ``R`` NaN, after which value iteration would
        spend all ``max_iter`` sweeps on NaN and return False), or ``tolerance``,
        ``gamma`` or ``max_iter`` is out of range.

    Notes
    -----
    The assignment's sample solution updates ``V[s]`` in place, state by state, so
    later states in a sweep already see this sweep's new values (Gauss-Seidel). It
    converges in fewer sweeps, but its first-sweep change is a different number: a
    change made early in the sweep is propagated (and can be damped or amplified)
    within the same sweep, and the result depends on the state numbering. The
    one-sweep test, and so when the run stops, is therefore not the same under the
    two variants; synchronous sweeps make the test a property of the model and the
    current ``V`` (``max |T V - V| < tolerance`` for the Bellman operator ``T``), not
    of the state numbering. A one-sweep change below ``tolerance`` does not put
    ``V`` within ``tolerance`` of the fixed point: it only bounds the distance by
    ``tolerance / (1 - gamma)`` (2 for CS229's 0.01 and 0.995).

    Examples
    --------
    >>> d = initialize_mdp_data(2, np.random.default_rng(0))
    >>> d["value"][:] = 0.0
    >>> update_mdp_value(d, 0.01, 0.9)  # R = 0 and V = 0: already a fixed point
    True
    """
    sweeps, converged = _value_iteration_on(mdp_data, tolerance, gamma, max_iter)
    return converged and sweeps == 1


# ------------------------------------------------------------ the main loop
#: What re-planning after a fall reports: (converged in one sweep, sweeps made or
#: None when unknown, reached the tolerance or None when unknown).
_Plan = tuple[bool, "int | None", "bool | None"]


def _learn(
    seed: int,
    cfg: CS229Config,
    rng: np.random.Generator,
    mdp_data: dict[str, Any],
    choose: Callable[..., int],
    update_counts: Callable[..., None],
    update_model: Callable[..., None],
    replan: Callable[[dict[str, Any]], _Plan],
) -> CS229Result:
    """The CS229 simulation loop, written once for :func:`cs229_main_loop` and
    :func:`run_cs229` (which differ only in the functions they pass).

    Per step: choose an action, simulate, discretize, reward -1 iff the new box is
    the failure box, count. On a fall: re-estimate the model, re-plan (value
    iteration), count one-sweep convergences, record the trial's length and restart
    the cart at ``x ~ U(-reset_x_range, reset_x_range)``.
    """
    step, bins = cfg.physics.step, cfg.bins
    failure = bins.failure_state
    log: dict[str, list] = {"steps": [], "one_sweep": [], "sweeps": [], "vi_ok": []}
    state_tuple = (0.0, 0.0, 0.0, 0.0)
    state = discretize(state_tuple, bins)
    time = start = consecutive = 0
    while consecutive < cfg.no_learning_threshold and time < cfg.max_steps:
        action = choose(state, mdp_data, rng)
        state_tuple = step(state_tuple, action)
        time += 1
        new_state = discretize(state_tuple, bins)
        reward = -1 if new_state == failure else 0
        update_counts(mdp_data, state, action, new_state, reward)
        if new_state != failure:
            state = new_state
            continue
        # The pole fell: re-estimate the model and re-plan.
        update_model(mdp_data)
        one_sweep, sweeps, vi_ok = replan(mdp_data)
        consecutive = consecutive + 1 if one_sweep else 0
        for key, value in zip(
            log, (time - start, one_sweep, sweeps, vi_ok), strict=True
        ):
            log[key].append(value)
        start = time
        if len(log["steps"]) >= cfg.max_failures:
            break
        x = -cfg.reset_x_range + rng.random() * 2 * cfg.reset_x_range
        state_tuple = (x, 0.0, 0.0, 0.0)
        state = discretize(state_tuple, bins)
    return _result(seed, cfg, mdp_data, log, time, consecutive)


def _result(seed, cfg, mdp_data, log, time, consecutive) -> CS229Result:
    recorded = all(v is not None for v in log["sweeps"])
    return CS229Result(
        seed=int(seed),
        config=cfg,
        steps_to_failure=np.array(log["steps"], dtype=np.int64),
        converged=consecutive >= cfg.no_learning_threshold,
        one_sweep=np.array(log["one_sweep"], dtype=bool),
        vi_sweeps=np.array(log["sweeps"], dtype=np.int64) if recorded else None,
        vi_converged=np.array(log["vi_ok"], dtype=bool) if recorded else None,
        total_steps=int(time),
        transition_counts=mdp_data["transition_counts"],
        transition_probs=mdp_data["transition_probs"],
        reward_counts=mdp_data["reward_counts"],
        reward=mdp_data["reward"],
        value=mdp_data["value"],
    )


def cs229_main_loop(
    seed: int = 0,
    *,
    initialize: Callable[..., dict] = initialize_mdp_data,
    choose: Callable[..., int] = choose_action,
    update_counts: Callable[..., None] = update_mdp_transition_counts_reward_counts,
    update_model: Callable[..., None] = update_mdp_transition_probs_reward,
    update_value: Callable[..., bool] = update_mdp_value,
    **params: Any,
) -> CS229Result:
    """The assignment's simulation loop, calling the five interface functions.

    Per step: ``choose`` an action, simulate, discretize, reward -1 iff the new
    state is the failure state, ``update_counts``. On a fall: ``update_model``,
    ``update_value`` (count consecutive one-sweep convergences), record the trial
    length and restart the cart at ``x ~ U(-reset_x_range, reset_x_range)``.
    Keyword ``params`` override :class:`CS229Config` fields.

    ``initial_value_scale`` is passed to :func:`initialize_mdp_data` and
    ``max_vi_iter`` to :func:`update_mdp_value` (as ``value_scale`` and
    ``max_iter``). The exercise interface has no such arguments, so with a custom
    ``initialize`` or ``update_value`` these two must keep their defaults. With
    the default ``update_value`` the result records ``vi_sweeps`` and
    ``vi_converged``, as :func:`run_cs229` does.

    Unlike the assignment, the length of the trial that hits ``max_failures`` is
    recorded too, so ``steps_to_failure`` has one entry per fall.

    Raises
    ------
    ValueError
        For an invalid ``seed``, an unknown or invalid parameter, or
        ``initial_value_scale`` / ``max_vi_iter`` changed together with a custom
        function that cannot take them.
    """
    seed = check_seed(seed)
    cfg = check_config(None, CS229Config, params, what="parameter")
    default = CS229Config()
    for name, fn, ours in [
        ("initial_value_scale", initialize, initialize_mdp_data),
        ("max_vi_iter", update_value, update_mdp_value),
    ]:
        if fn is not ours and getattr(cfg, name) != getattr(default, name):
            raise ValueError(
                f"{name} is passed only to rlbook's own {ours.__name__}; with a "
                f"custom function leave it at {getattr(default, name)!r}"
            )
    rng = np.random.default_rng(seed)
    n = cfg.bins.num_states
    if initialize is initialize_mdp_data:
        mdp_data = initialize(n, rng, value_scale=cfg.initial_value_scale)
    else:
        mdp_data = initialize(n, rng)

    def replan(data: dict[str, Any]) -> _Plan:
        if update_value is not update_mdp_value:  # a student's: only the flag
            return bool(update_value(data, cfg.tolerance, cfg.gamma)), None, None
        sweeps, ok = _value_iteration_on(
            data, cfg.tolerance, cfg.gamma, cfg.max_vi_iter
        )
        return ok and sweeps == 1, sweeps, ok

    return _learn(seed, cfg, rng, mdp_data, choose, update_counts, update_model, replan)


def action_table(transition_probs: Any, value: Any) -> tuple[np.ndarray, np.ndarray]:
    """The greedy action of every state at once, as :func:`choose_action` picks it.

    Parameters
    ----------
    transition_probs : array_like, shape (S, S, 2)
        ``P[s, s_next, a]`` (the assignment's layout).
    value : array_like, shape (S,)

    Returns
    -------
    (greedy, tie)
        ``greedy[s]`` is 0 if ``sum_s' P(s'|s,0) V(s')`` is the larger, else 1;
        ``tie[s]`` is True where the two are within :data:`TIE_TOLERANCE` (there
        :func:`choose_action` draws the action at random).

    Examples
    --------
    >>> d = initialize_mdp_data(3, np.random.default_rng(0))
    >>> d["transition_probs"][0, :, 1] = [0.0, 0.0, 1.0]
    >>> greedy, tie = action_table(d["transition_probs"], [0.0, 0.0, 1.0])
    >>> greedy.tolist(), tie.tolist()
    ([1, 1, 1], [False, True, True])
    """
    P = check_array(transition_probs, "transition_probs", ndim=3)
    n = P.shape[0]
    if P.shape != (n, n, 2):
        raise ValueError(f"transition_probs must have shape (S, S, 2), got {P.shape}")
    V = check_array(value, "value", shape=(n,))
    q = np.ascontiguousarray(P.transpose(2, 0, 1)) @ V  # (A, S): q[a, s]
    greedy = np.where(q[0] > q[1], 0, 1)  # choose_action's `0 if q0 > q1 else 1`
    tie = np.abs(q[0] - q[1]) <= TIE_TOLERANCE
    return greedy, tie


class _Fast:
    """This module's five functions specialised for one long run.

    They keep the same draws and decisions: ``choose`` reads the greedy action of
    every box, tabulated once per fall (a tie draws with :func:`sample_random_action`
    as :func:`choose_action` does); ``update_counts`` only notes the transition; the
    fall folds a whole trial's notes into the counts with one ``bincount`` before the
    usual :func:`update_mdp_transition_probs_reward`.
    """

    def __init__(self, cfg: CS229Config, rng: np.random.Generator) -> None:
        n = cfg.bins.num_states
        self.cfg, self.n = cfg, n
        self.mdp_data = initialize_mdp_data(n, rng, value_scale=cfg.initial_value_scale)
        greedy, tie = action_table(
            self.mdp_data["transition_probs"], self.mdp_data["value"]
        )
        self.greedy, self.tie = greedy.tolist(), tie.tolist()
        self.flat: list[int] = []  # (s * S + s_next) * 2 + a per transition
        self.failed: list[int] = []  # new states of the -1 rewards

    def choose(self, state: int, mdp_data: dict, rng: np.random.Generator) -> int:
        return sample_random_action(rng) if self.tie[state] else self.greedy[state]

    def update_counts(self, mdp_data, state, action, new_state, reward) -> None:
        self.flat.append((state * self.n + new_state) * 2 + action)
        if reward == -1:
            self.failed.append(new_state)

    def update_model(self, mdp_data: dict[str, Any]) -> None:
        n, idx = self.n, np.array(self.flat, dtype=np.int64)
        mdp_data["transition_counts"] += np.bincount(idx, minlength=n * n * 2).reshape(
            n, n, 2
        )
        reward_counts = mdp_data["reward_counts"]
        reward_counts[:, 1] += np.bincount((idx // 2) % n, minlength=n)
        reward_counts[:, 0] += np.bincount(self.failed, minlength=n)
        self.flat, self.failed = [], []
        update_mdp_transition_probs_reward(mdp_data)

    def replan(self, mdp_data: dict[str, Any]) -> _Plan:
        cfg = self.cfg
        sweeps, ok = _value_iteration_on(
            mdp_data, cfg.tolerance, cfg.gamma, cfg.max_vi_iter
        )
        greedy, tie = action_table(mdp_data["transition_probs"], mdp_data["value"])
        self.greedy, self.tie = greedy.tolist(), tie.tolist()
        return ok and sweeps == 1, sweeps, ok


def run_cs229(seed: int = 0, **params: Any) -> CS229Result:
    """Run the CS229 learner to its stopping rule (fast version).

    The loop of :func:`cs229_main_loop` with this module's functions, specialised
    for speed; the result is the same, draw for draw.

    Parameters
    ----------
    seed : int
        Seeds the one ``np.random.default_rng`` that draws the initial values, the
        tie-breaking actions and the restart positions (an int >= 0).
    **params
        Override :class:`CS229Config` fields, e.g. ``tolerance=0.001`` or
        ``bins=StateBins(x=(-0.8, 0.8))``.

    Returns
    -------
    CS229Result
        ``vi_converged`` / ``vi_unconverged`` report any value iteration that ran
        out of ``max_vi_iter`` sweeps (none with the defaults).

    Raises
    ------
    ValueError
        For an invalid ``seed`` or an unknown or invalid parameter.

    Examples
    --------
    >>> res = run_cs229(seed=0)
    >>> res.converged, res.num_failures < 500, res.vi_unconverged
    (True, True, 0)
    """
    seed = check_seed(seed)
    cfg = check_config(None, CS229Config, params, what="parameter")
    rng = np.random.default_rng(seed)
    fast = _Fast(cfg, rng)
    return _learn(
        seed,
        cfg,
        rng,
        fast.mdp_data,
        fast.choose,
        fast.update_counts,
        fast.update_model,
        fast.replan,
    )


# --------------------------------------------------------------- analysis
def flattened_at(steps_to_failure: Any, window: int = 30, band: float = 0.5) -> int:
    """The failure number from which the learning curve counts as flat.

    With ``m_k`` the mean of ``log(steps)`` over trials ``k - window + 1 .. k``
    (defined from ``k = window``) and ``m_F`` its value at the last trial, this is the
    smallest ``k >= window`` such that ``|m_j - m_F| <= band`` for every ``j >= k``.
    ``band = 0.5`` in log units is a factor ``e^0.5 = 1.65`` in steps.

    Parameters
    ----------
    steps_to_failure : array_like of int, shape (F,)
        Steps of each trial, every one >= 1 (a trial lasts at least one step).
    window : int
        Trials in the moving average (>= 1, <= F).
    band : float
        Half-width of the band around the final level, in log units (>= 0).

    Returns
    -------
    int
        A 1-based trial number in ``window .. F``.

    Raises
    ------
    ValueError
        If a step count is below 1 (its log is not a number of steps), or
        ``window`` or ``band`` is out of range.

    Examples
    --------
    >>> flattened_at([1] * 10 + [1000] * 40, window=5)
    15
    """
    steps = check_array(steps_to_failure, "steps_to_failure", ndim=1)
    window = check_int(window, "window", low=1)
    band = check_number(band, "band", low=0)
    if steps.size and steps.min() < 1:
        bad = int(np.argmax(steps < 1))
        raise ValueError(
            f"steps_to_failure must be >= 1 (every trial lasts a step), got "
            f"steps_to_failure[{bad}] = {steps[bad]:g}"
        )
    if steps.size < window:
        raise ValueError(f"need at least window = {window} trials, got {steps.size}")
    m = moving_average(np.log(steps), window)
    outside = np.flatnonzero(np.abs(m - m[-1]) > band)
    first_inside = 0 if outside.size == 0 else int(outside[-1]) + 1
    return first_inside + window


def plateau_stop(
    steps_to_failure: Any, window: int = 30, rise: float = 0.1
) -> int | None:
    """Where a performance-based stopping rule would stop (chapter 8, Exercise 8.10).

    With ``m_k`` the mean of ``log(steps)`` over trials ``k - window + 1 .. k``, the
    first trial ``k >= 2 window`` with ``m_k - m_{k - window} <= rise`` (the average
    has risen by at most ``rise`` over the last ``window`` trials), or None if the
    rule never fires within the trials given.

    Examples
    --------
    >>> plateau_stop([100] * 90), plateau_stop([100] * 59)
    (60, None)
    """
    steps = check_array(steps_to_failure, "steps_to_failure", ndim=1)
    window = check_int(window, "window", low=1)
    rise = check_number(rise, "rise")
    if steps.size and steps.min() < 1:
        raise ValueError("steps_to_failure must be >= 1 (every trial lasts a step)")
    if steps.size < 2 * window:
        return None
    m = moving_average(np.log(steps), window)  # m[k - window] is m_k
    gains = m[window:] - m[:-window]  # gains[j] = m_{j + 2 window} - m_{j + window}
    hits = np.flatnonzero(gains <= rise)
    return None if hits.size == 0 else int(hits[0]) + 2 * window


def greedy_rollout(
    transition_probs: np.ndarray,
    value: np.ndarray,
    *,
    physics: CartPolePhysics | None = None,
    start: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
    max_steps: int = 500,
    seed: int = 0,
    bins: StateBins = CS229_BINS,
) -> tuple[np.ndarray, np.ndarray]:
    """Run the greedy controller of a learned model from ``start`` (chapter 8's
    animation).

    In every box the action is ``argmax_a sum_s' P(s'|s,a) V(s')``, as in
    :func:`choose_action`; ties (within :data:`TIE_TOLERANCE`) are broken with
    ``np.random.default_rng(seed)``.

    Parameters
    ----------
    transition_probs : ndarray, shape (163, 163, 2)
        A learned model ``P[s, s_next, a]`` (the assignment's layout), e.g.
        ``run_cs229(...).transition_probs``.
    value : ndarray, shape (163,)
        The values to act greedily on.
    physics : CartPolePhysics, optional
        The simulated system (CS229's by default).
    start : tuple of 4 floats
        Initial ``(x, x_dot, theta, theta_dot)``.
    max_steps : int
        Steps at most (>= 0).
    seed : int
        Seed of the tie-breaking generator.
    bins : StateBins
        The boxes the model was learned on (CS229's by default).

    Returns
    -------
    (states, actions)
        ``states`` has shape ``(T + 1, 4)`` (start included), ``actions`` shape
        ``(T,)``; ``T <= max_steps``, shorter if the pole falls or the cart leaves
        the track (the last state is then in box 162).

    Raises
    ------
    ValueError
        If ``transition_probs`` or ``value`` has the wrong shape or ``max_steps``
        is not a non-negative integer.
    """
    physics = CartPolePhysics() if physics is None else physics
    n = bins.num_states
    P = check_array(transition_probs, "transition_probs", shape=(n, n, 2))
    V = check_array(value, "value", shape=(n,))
    max_steps = check_int(max_steps, "max_steps", low=0)
    seed = check_seed(seed)
    greedy, tie = action_table(P, V)
    rng = np.random.default_rng(seed)
    state_tuple = tuple(float(v) for v in start)
    states, actions = [state_tuple], []
    state = discretize(state_tuple, bins)
    for _ in range(max_steps):
        if state == bins.failure_state:
            break
        action = sample_random_action(rng) if tie[state] else int(greedy[state])
        state_tuple = physics.step(state_tuple, action)
        states.append(state_tuple)
        actions.append(action)
        state = discretize(state_tuple, bins)
    return np.array(states), np.array(actions, dtype=np.int64)
