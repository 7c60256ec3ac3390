"""Policy gradients and actor-critic (chapter 6).

A *softmax policy* turns a score per action into probabilities,

.. math:: \\pi_\\theta(a \\mid s) = \\frac{e^{z_a(s)}}{\\sum_b e^{z_b(s)}},

with the scores (*logits*) ``z(s)`` linear in features of the state
(:class:`LinearSoftmaxPolicy`) or the output of a small network
(:class:`MLPSoftmaxPolicy`). Its log-probability has an exact gradient: for the
linear policy ``z = x @ W + b``,

.. math:: \\nabla_W \\log \\pi(a \\mid s) = x \\,(e_a - \\pi(\\cdot \\mid s))^\\top,

the outer product of the features with "one-hot of the action taken minus the
probabilities".

The policy-gradient theorem in REINFORCE form says the gradient of the expected
discounted return :math:`J(\\theta) = E[\\sum_t \\gamma^t r_{t+1}]` is

.. math:: \\nabla J(\\theta) = E\\Big[\\sum_t \\gamma^t\\,
          \\nabla \\log \\pi(a_t \\mid s_t)\\,(G_t - b(s_t))\\Big],\\qquad
          G_t = \\sum_{k \\ge t} \\gamma^{k-t} r_{k+1},

every action weighted by the return *from its step on* (the source text, the
original course text this book corrects, weights it by the reward of its own step
only, :math:`\\gamma^t r_t \\log \\pi(a_t \\mid s_t)`, which ignores every reward the
action causes later; :class:`rlbook.envs.TwoStepMDP` measures what that does), minus
any baseline ``b`` that does not depend on the action. The learners here drop the
factor :math:`\\gamma^t`, as almost every implementation does: the update they take
is then not the gradient of any objective (Nota & Thomas, 2020), though it works
well in practice. Actor-critic methods replace ``G_t - b(s_t)`` by an advantage
estimated with a learned value function (the critic): the TD error, or its
exponentially weighted sum GAE(λ) (:func:`gae`).

Learners: :func:`train_reinforce` and :func:`train_actor_critic`, both returning a
:class:`rlbook.rollout.TrainingRun` whose agent (:class:`PolicyGradientAgent`) has
``choose_action`` (samples from π) and ``greedy_action`` (the most probable action).
Conventions: a step that *terminates* the episode has no value after it; a step cut
by a time limit (*truncated*) or by the end of a rollout segment bootstraps from the
critic's value of the state it reached.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from rlbook._validate import (
    check_array,
    check_choice,
    check_config,
    check_feature_env,
    check_int,
    check_number,
    check_rng,
    check_seed,
    check_unit,
    check_widths,
)
from rlbook.evaluation import (
    MAX_RUN_SEED,
    SEEDS_PER_CHECK,
    SOLVED_EPISODES,
    SOLVED_RETURN,
    check_seeds,
    return_bound,
    solved_check,
)
from rlbook.nn import MLP, Adam, bounded_forward, mse_loss, sure_argmax
from rlbook.rollout import FastStep, TrainingRun, make_history

__all__ = [
    "ActorCriticConfig",
    "GaussianPolicy",
    "LinearSoftmaxPolicy",
    "PolicyGradientAgent",
    "ReinforceConfig",
    "gae",
    "returns_to_go",
    "softmax",
    "td_errors",
    "train_actor_critic",
    "train_reinforce",
]


# ------------------------------------------------------------------ validation
def _as_vector(value: Any, name: str, length: int | None = None) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {arr.shape}")
    if length is not None and arr.size != length:
        raise ValueError(
            f"{name} has {arr.size} entries; it must have one per step ({length})"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr!r}")
    return arr


# ------------------------------------------------------------------ the math
def softmax(logits: Any) -> np.ndarray:
    """Probabilities :math:`e^{z_a} / \\sum_b e^{z_b}` along the last axis.

    Computed as ``exp(z - max z)`` so large logits do not overflow.

    Examples
    --------
    >>> softmax([0.0, np.log(3.0)]).round(3).tolist()
    [0.25, 0.75]
    >>> softmax([[1000.0, 1000.0]]).tolist()
    [[0.5, 0.5]]
    """
    z = np.asarray(logits, dtype=float)
    z = z - z.max(axis=-1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


def returns_to_go(rewards: Any, gamma: float) -> np.ndarray:
    """:math:`G_t = r_{t+1} + \\gamma G_{t+1}` for every step of one episode.

    ``rewards[t]`` is the reward of step ``t``; the result has the same length, with
    ``G[T-1] = rewards[T-1]`` (nothing after the last step). Chapter 1 derives it
    (Exercise 1.2); chapter 6 weights every action by it.

    Examples
    --------
    >>> returns_to_go([1.0, 1.0, 1.0], 0.5).tolist()
    [1.75, 1.5, 1.0]
    """
    r = _as_vector(rewards, "rewards")
    g = check_unit(gamma, "gamma")
    G = np.empty_like(r)
    running = 0.0
    for t in range(r.size - 1, -1, -1):
        running = r[t] + g * running
        G[t] = running
    return G


def _step_arrays(rewards, values, next_values, terminated, gamma):
    r = _as_vector(rewards, "rewards")
    T = r.size
    v = _as_vector(values, "values", T)
    v_next = _as_vector(next_values, "next_values", T)
    done = np.asarray(terminated)
    if done.ndim == 0:
        if not isinstance(terminated, (bool, np.bool_)):
            raise ValueError(f"terminated must be a bool or bools, got {terminated!r}")
        done = np.zeros(T, dtype=bool)
        if T:
            done[-1] = bool(terminated)
    elif done.dtype != bool or done.shape != (T,):
        raise ValueError(
            f"terminated must be one bool per step (shape ({T},)), got "
            f"{done.dtype} of shape {done.shape}"
        )
    return r, v, v_next, done, check_unit(gamma, "gamma")


def td_errors(
    rewards: Any, values: Any, next_values: Any, terminated: Any, gamma: float
) -> np.ndarray:
    """One-step TD errors, :math:`\\delta_t = r_{t+1} + \\gamma (1 - d_t)\\, V(s_{t+1})
    - V(s_t)`.

    Parameters
    ----------
    rewards, values, next_values : array_like, shape (T,)
        ``r_{t+1}``, ``V(s_t)`` and ``V(s_{t+1})`` for steps ``t = 0..T-1``.
    terminated : bool or array of T bools
        ``d_t``: step ``t`` ended the episode, so nothing is bootstrapped after it.
        A single bool applies to the last step (one episode or segment).
    gamma : float in [0, 1]

    Examples
    --------
    >>> td_errors([1.0, 1.0], [0.5, 0.5], [0.5, 9.0], True, 0.9).tolist()
    [0.95, 0.5]
    """
    r, v, v_next, done, g = _step_arrays(
        rewards, values, next_values, terminated, gamma
    )
    return r + g * (1.0 - done) * v_next - v


def gae(
    rewards: Any,
    values: Any,
    next_values: Any,
    terminated: Any,
    gamma: float,
    lam: float,
    *,
    truncated: Any = None,
) -> np.ndarray:
    """Generalized advantage estimates GAE(λ) (Schulman et al., 2016).

    .. math:: \\hat A_t = \\delta_t + \\gamma\\lambda (1 - d_t)\\, \\hat A_{t+1},
              \\qquad \\hat A_T = 0,

    with :math:`\\delta_t` the TD errors of :func:`td_errors`. ``lam = 0`` gives the
    TD error itself (one-step actor-critic); ``lam = 1`` gives
    :math:`G_t - V(s_t)`, the Monte Carlo advantage (plus the discounted value of
    the last state when the segment was cut rather than terminated).

    Parameters are those of :func:`td_errors`, plus ``lam`` in [0, 1] and
    ``truncated``: None, or one bool per step, True where a time limit (not the
    environment) ended the episode after step ``t``. A truncated step still
    bootstraps from ``next_values[t]`` (the value of the true last observation) but,
    like a terminated one, stops the sum: in a batch of concatenated episodes no
    advantage leaks from one episode into the one before it,

    .. math:: \\hat A_t = \\delta_t + \\gamma\\lambda (1 - d_t)(1 - c_t)\\,
              \\hat A_{t+1}, \\qquad c_t = \\text{truncated}_t .

    Examples
    --------
    >>> r, v = [1.0, 1.0, 1.0], [0.0, 0.0, 0.0]
    >>> gae(r, v, v, True, 0.5, 1.0).tolist()       # = returns to go
    [1.75, 1.5, 1.0]
    >>> cut = np.array([False, True, False])         # an episode ends after step 1
    >>> gae(r, v, [0.0, 2.0, 0.0], False, 0.5, 1.0, truncated=cut).tolist()
    [2.0, 2.0, 1.0]
    """
    lam = check_unit(lam, "lam")
    r, v, v_next, done, g = _step_arrays(
        rewards, values, next_values, terminated, gamma
    )
    if truncated is None:
        cut = done
    else:
        trunc = np.asarray(truncated)
        if trunc.dtype != bool or trunc.shape != done.shape:
            raise ValueError(
                f"truncated must be None or one bool per step (shape {done.shape}), "
                f"got {trunc.dtype} of shape {trunc.shape}"
            )
        cut = done | trunc
    delta = r + g * (1.0 - done) * v_next - v
    A = np.empty_like(delta)
    running = 0.0
    for t in range(delta.size - 1, -1, -1):
        running = delta[t] + g * lam * (1.0 - cut[t]) * running
        A[t] = running
    return A


# ------------------------------------------------------------------ policies
def _as_batch(x: Any, n_features: int, name: str = "x") -> tuple[np.ndarray, bool]:
    """``x`` as a finite (batch, n_features) float array, and whether it was one
    state; numbers only (no bools, strings or complex numbers)."""
    arr = check_array(x, name)
    single = arr.ndim == 1
    if single:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != n_features:
        raise ValueError(
            f"{name} must have shape ({n_features},) or (batch, {n_features}), "
            f"got {arr.shape}"
        )
    if arr.shape[0] == 0:
        raise ValueError(f"{name} is an empty batch, shape {arr.shape}")
    return arr, single


def _as_actions(actions: Any, n: int, n_actions: int) -> np.ndarray:
    a = np.asarray(actions)
    if a.ndim == 0:
        a = a[None]
    if a.shape != (n,) or not np.issubdtype(a.dtype, np.integer):
        raise ValueError(
            f"actions must be {n} integer(s), one per row of x, got {actions!r}"
        )
    if np.any((a < 0) | (a >= n_actions)):
        bad = int(a[(a < 0) | (a >= n_actions)][0])
        raise ValueError(f"action {bad} is out of range for {n_actions} actions")
    return a.astype(np.intp)


def _score_weights(probs: np.ndarray, actions: np.ndarray, weights: Any) -> np.ndarray:
    """``w_n (e_{a_n} - pi(.|x_n))``: the gradient of ``sum_n w_n log pi(a_n|x_n)``
    with respect to the logits, one row per example."""
    n = probs.shape[0]
    if weights is None:
        w = np.ones(n)
    else:
        w = np.asarray(weights, dtype=float).reshape(-1)
        if w.shape != (n,) or not np.all(np.isfinite(w)):
            raise ValueError(
                f"weights must be {n} finite number(s), one per row of x, got "
                f"shape {np.shape(weights)}"
            )
    dz = -probs
    dz[np.arange(n), actions] += 1.0
    return dz * w[:, None]


class _SoftmaxPolicy:
    """What both softmax policies share: ``pi(a | x) = softmax(z(x))_a``.

    A subclass sets ``n_features``, ``n_actions`` and ``params`` and defines the
    logits' forward pass, ``_forward(X) -> (Z, cache)`` for a batch ``X``, and
    its backward pass, ``_backward(dZ, cache) -> grads`` keyed like ``params``.
    """

    n_features: int
    n_actions: int
    params: dict[str, np.ndarray]

    def _forward(self, X: np.ndarray) -> tuple[np.ndarray, Any]:
        raise NotImplementedError

    def _backward(self, dz: np.ndarray, cache: Any) -> dict[str, np.ndarray]:
        raise NotImplementedError

    def _batch_logits(self, X: np.ndarray) -> np.ndarray:
        """The logits of a batch when no backward pass follows."""
        return self._forward(X)[0]

    def logits(self, x: Any) -> np.ndarray:
        """The logits ``z(x)``: shape (n_actions,) for one state, (batch,
        n_actions) for a batch."""
        X, single = _as_batch(x, self.n_features)
        z = self._batch_logits(X)
        return z[0] if single else z

    def probs(self, x: Any) -> np.ndarray:
        """``pi(. | x)``, the softmax of the logits."""
        return softmax(self.logits(x))

    def log_prob(self, x: Any, actions: Any) -> np.ndarray | float:
        """``log pi(a | x)`` (a float for one state, an array for a batch)."""
        X, single = _as_batch(x, self.n_features)
        a = _as_actions(actions, X.shape[0], self.n_actions)
        z = self._batch_logits(X)
        z = z - z.max(axis=1, keepdims=True)
        lp = z[np.arange(len(a)), a] - np.log(np.exp(z).sum(axis=1))
        return float(lp[0]) if single else lp

    def grad_log_prob(
        self, x: Any, actions: Any, weights: Any = None
    ) -> dict[str, np.ndarray]:
        """Gradient of :math:`\\sum_n w_n \\log \\pi(a_n \\mid x_n)` (``w = 1`` by
        default), keyed like :attr:`params`: the logits' gradient is
        ``w (E - Pi)``, with ``E`` the one-hot actions and ``Pi`` the
        probabilities; the backward pass carries it to the parameters."""
        X, _ = _as_batch(x, self.n_features)
        a = _as_actions(actions, X.shape[0], self.n_actions)
        z, cache = self._forward(X)
        return self._backward(_score_weights(softmax(z), a, weights), cache)


class LinearSoftmaxPolicy(_SoftmaxPolicy):
    """Softmax policy with logits linear in the features: ``z = x @ W + b``.

    Parameters
    ----------
    n_features : int
        Length of a feature vector ``x`` (for CartPole, the 4 state variables).
    n_actions : int
    init_scale : float
        Standard deviation of the initial ``W`` (0 starts from the uniform policy).
    rng : numpy.random.Generator, optional
        Draws the initial weights when ``init_scale > 0``.

    Attributes
    ----------
    params : dict
        ``{"W": (n_features, n_actions), "b": (n_actions,)}``, updated in place by an
        optimiser (:class:`rlbook.nn.Adam`).

    Examples
    --------
    >>> pi = LinearSoftmaxPolicy(2, 3)
    >>> pi.probs([1.0, -1.0]).round(3).tolist()       # W = 0: uniform
    [0.333, 0.333, 0.333]
    >>> g = pi.grad_log_prob([1.0, -1.0], 2)         # x (e_2 - pi)
    >>> g["W"].round(3).tolist()
    [[-0.333, -0.333, 0.667], [0.333, 0.333, -0.667]]
    """

    def __init__(
        self,
        n_features: int,
        n_actions: int,
        *,
        init_scale: float = 0.0,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.n_features = check_int(n_features, "n_features", low=1)
        self.n_actions = check_int(n_actions, "n_actions", low=2)
        scale = check_number(init_scale, "init_scale", low=0.0)
        W = np.zeros((self.n_features, self.n_actions))
        if scale > 0:
            W = check_rng(rng).normal(0.0, scale, W.shape)
        self.params = {"W": W, "b": np.zeros(self.n_actions)}

    def logits(self, x: Any) -> np.ndarray:
        """``x @ W + b``: shape (n_actions,) for one state, (batch, n_actions) for
        a batch."""
        if (
            type(x) is np.ndarray
            and x.shape == (self.n_features,)
            and x.dtype.kind == "f"
            and all(map(math.isfinite, x.tolist()))  # cheapest for a few entries
        ):
            return x @ self.params["W"] + self.params["b"]  # the acting fast path
        return super().logits(x)

    def _forward(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return X @ self.params["W"] + self.params["b"], X

    def _backward(self, dz: np.ndarray, cache: np.ndarray) -> dict[str, np.ndarray]:
        # dW = X^T [w (E - Pi)], db = sum_n w_n (e_{a_n} - pi_n)
        return {"W": cache.T @ dz, "b": dz.sum(axis=0)}


class MLPSoftmaxPolicy(_SoftmaxPolicy):
    """Softmax policy whose logits are the output of an :class:`rlbook.nn.MLP`.

    Parameters
    ----------
    n_features, n_actions : int
    hidden : sequence of int
        Hidden layer widths.
    rng : numpy.random.Generator
        Draws the initial weights.
    activation : {"tanh", "relu"}
    out_init_scale : float
        Shrinks the output layer so the first policy is close to uniform.

    Attributes
    ----------
    params : dict
        The network's ``W1, b1, ...`` (see :class:`rlbook.nn.MLP`).

    Examples
    --------
    >>> pi = MLPSoftmaxPolicy(4, 2, hidden=(8,), rng=np.random.default_rng(0))
    >>> float(pi.probs(np.zeros(4)).sum())
    1.0
    """

    def __init__(
        self,
        n_features: int,
        n_actions: int,
        *,
        hidden: tuple[int, ...] = (32,),
        rng: np.random.Generator,
        activation: str = "tanh",
        out_init_scale: float = 0.01,
    ) -> None:
        self.n_features = check_int(n_features, "n_features", low=1)
        self.n_actions = check_int(n_actions, "n_actions", low=2)
        sizes = [self.n_features, *hidden, self.n_actions]
        self.net = MLP(
            sizes, rng=rng, activation=activation, out_init_scale=out_init_scale
        )
        self.params = self.net.params

    def _forward(self, X: np.ndarray) -> tuple[np.ndarray, list]:
        return self.net.forward(X)

    def _batch_logits(self, X: np.ndarray) -> np.ndarray:
        return self.net.predict(X)  # no cache: acting and log-probabilities

    def _backward(self, dz: np.ndarray, cache: list) -> dict[str, np.ndarray]:
        return self.net.backward(dz, cache)[1]


class PolicyGradientAgent:
    """An agent acting with a softmax policy.

    ``choose_action(state)`` samples from :math:`\\pi(\\cdot \\mid s)` with the agent's
    generator; ``greedy_action(state)`` returns the most probable action (ties to
    the lowest index) and draws nothing, so evaluating never changes training;
    ``greedy_actions(states)`` answers a batch exactly as ``greedy_action`` would
    (the lockstep evaluation of :mod:`rlbook.evaluation` uses it).

    Parameters
    ----------
    policy : LinearSoftmaxPolicy or MLPSoftmaxPolicy
    seed : int or numpy.random.Generator
        The sampling generator (or the seed of a new ``default_rng``).

    Examples
    --------
    >>> agent = PolicyGradientAgent(LinearSoftmaxPolicy(4, 2), seed=0)
    >>> agent.greedy_action([0.1, 0.0, 0.2, 0.0])     # W = 0: a tie, action 0
    0
    >>> agent.choose_action([0.0] * 4) in (0, 1)
    True
    """

    def __init__(self, policy: Any, seed: Any = 0) -> None:
        if not hasattr(policy, "probs") or not hasattr(policy, "grad_log_prob"):
            raise ValueError(
                f"policy must be a LinearSoftmaxPolicy or MLPSoftmaxPolicy, got "
                f"{type(policy).__name__}"
            )
        self.policy = policy
        if isinstance(seed, np.random.Generator):
            self.rng = seed
        else:
            self.rng = np.random.default_rng(check_seed(seed))

    def action_probs(self, state: Any) -> np.ndarray:
        """``pi(. | state)``, shape (n_actions,)."""
        return self.policy.probs(state)

    def choose_action(self, state: Any) -> int:
        """An action drawn from ``pi(. | state)`` (inverse CDF of one uniform).

        Written in plain Python over the few logits: for two actions this is
        several times faster than the numpy softmax, and acting is most of a
        training step's cost besides the environment's.
        """
        z = self.policy.logits(state).tolist()
        top = max(z)
        e = [math.exp(v - top) for v in z]
        u = self.rng.random() * sum(e)
        acc = 0.0
        for a, v in enumerate(e):
            acc += v
            if u < acc:
                return a
        return len(e) - 1

    def greedy_action(self, state: Any) -> int:
        """The most probable action (the largest logit; ties to the lowest index)."""
        z = self.policy.logits(state).tolist()
        return z.index(max(z))

    def greedy_actions(self, states: Any) -> list[int]:
        """``[greedy_action(s) for s in states]``, exactly, from one batched pass
        of the logits where it is sure (:func:`_greedy_batch`)."""
        return _greedy_batch(self.policy, list(states), self.greedy_action)


def _greedy_batch(policy: Any, states: list, one: Any) -> list[int]:
    """``[one(s) for s in states]`` for ``one(s)`` = the largest logit of
    ``policy`` at ``s`` (ties to the lowest index), exactly, from one batched pass
    for a linear or MLP softmax policy.

    The batch may round differently from one state's pass, but both are within
    an eighth of :func:`rlbook.nn.bounded_forward`'s bound of the exact logits,
    so where :func:`rlbook.nn.sure_argmax` finds the batch's argmax sure, one
    state's pass has the same argmax, strictly. Any other state (a near tie, a
    non-finite logit, not a float vector of ``n_features`` numbers), and every
    state of another policy, is decided by ``one``.

    Examples
    --------
    >>> pi = LinearSoftmaxPolicy(2, 2, init_scale=1.0, rng=np.random.default_rng(0))
    >>> agent = PolicyGradientAgent(pi)
    >>> states = [np.array([1.0, 2.0]), np.array([-3.0, 0.5])]
    >>> _greedy_batch(pi, states, agent.greedy_action) == [
    ...     agent.greedy_action(s) for s in states
    ... ]
    True
    """
    d = getattr(policy, "n_features", 0)
    if isinstance(policy, LinearSoftmaxPolicy):
        layers, act = [(policy.params["W"], policy.params["b"])], None
    elif isinstance(policy, MLPSoftmaxPolicy) and policy.net.dtype == np.float64:
        layers, act = policy.net._layer_weights(), policy.net.activation
    else:
        layers = None
    if (
        not states
        or layers is None
        or not all(
            type(s) is np.ndarray and s.shape == (d,) and s.dtype.kind == "f"
            for s in states
        )
    ):
        return [one(s) for s in states]
    Z, bound = bounded_forward(layers, act, np.array(states, dtype=float))
    actions, sure = sure_argmax(Z, bound)
    for i in np.flatnonzero(~sure).tolist():
        actions[i] = one(states[i])
    return actions


# ------------------------------------------------------------------ training
class _EpisodeLog:
    """The per-episode record of a training run, turned into the shared history
    (:func:`rlbook.rollout.make_history`) with this chapter's extra columns, and
    the early-stop checks that may end the run (on a copy of the env, so they do not
    advance the training env's generator), with every step they play counted."""

    def __init__(self, cfg: Any, env: Any, seed: int, on_solved: Any = None) -> None:
        self.cfg, self.seed, self.on_solved = cfg, seed, on_solved
        self.check_env = copy.deepcopy(env) if cfg.solve_score is not None else None
        self.bound = return_bound(env)
        self.last_check = -cfg.check_every
        self.n_checks, self.steps, self.eval_steps = 0, 0, 0
        self.stop_steps: int | None = None
        self.stop_eval_steps: int | None = None
        self.start = time.perf_counter()
        self.returns: list[float] = []
        self.lengths: list[int] = []
        self.terminated: list[bool] = []
        self.truncated: list[bool] = []
        self.check_return: list[float] = []
        self.time_s: list[float] = []

    def end_episode(self, agent, episode, ret, length, terminated, truncated) -> bool:
        """Record a finished training episode; True when the run should stop: the
        check it triggered passed (and no ``on_solved`` asks to go on) or the
        budget is spent."""
        cfg, check = self.cfg, math.nan
        self.steps += int(length)
        if (
            self.check_env is not None
            and self.stop_steps is None
            and ret >= cfg.solve_score
            and episode - self.last_check >= cfg.check_every
        ):
            self.last_check = episode
            check = self._check(agent)
        self._add(ret, length, terminated, truncated, check)
        passed_now = self.stop_steps == self.steps and not math.isnan(check)
        if passed_now and self.on_solved is None:
            return True
        if passed_now:
            self.on_solved(agent)
        return self.steps >= cfg.max_steps

    def _check(self, agent: Any) -> float:
        """One early-stop check (:func:`rlbook.evaluation.solved_check`); returns
        the mean return of the episodes it played."""
        cfg = self.cfg
        seeds = check_seeds(self.seed, self.n_checks, cfg.check_episodes)
        self.n_checks += 1
        ev = solved_check(
            agent, self.check_env, seeds, cfg.solve_score, max_return=self.bound
        )
        self.eval_steps += ev.steps
        if ev.solved(cfg.solve_score, cfg.check_episodes):
            self.stop_steps, self.stop_eval_steps = self.steps, self.eval_steps
        return ev.mean_return

    def _add(self, ret, length, terminated, truncated, check) -> None:
        self.returns.append(float(ret))
        self.lengths.append(int(length))
        self.terminated.append(bool(terminated))
        self.truncated.append(bool(truncated))
        self.check_return.append(float(check))
        self.time_s.append(time.perf_counter() - self.start)

    def history(self, steps: int | None = None) -> pd.DataFrame:
        """The history, its ``attrs`` holding the run's counts: ``env_steps``
        (training, ``steps`` when a budget cut an unfinished episode),
        ``eval_steps`` (checks), ``total_env_steps``, ``stopped_early``,
        ``stop_env_steps`` / ``stop_eval_steps`` (at the passing check; None
        when none passed) and ``early_stop_checks``."""
        h = make_history(
            self.returns,
            self.lengths,
            self.terminated,
            truncated=self.truncated,
            check_return=self.check_return,
            time_s=self.time_s,
        )
        env_steps = self.steps if steps is None else int(steps)
        h.attrs.update(
            stopped_early=self.stop_steps is not None,
            env_steps=env_steps,
            eval_steps=self.eval_steps,
            total_env_steps=env_steps + self.eval_steps,
            stop_env_steps=self.stop_steps,
            stop_eval_steps=self.stop_eval_steps,
            early_stop_checks=self.n_checks,
        )
        return h


@dataclass(frozen=True)
class _PGConfig:
    """The fields both training functions share (documented in
    :class:`ReinforceConfig`), checked once."""

    gamma: float = 0.99
    lr: float = 0.01
    policy: str = "linear"
    hidden: tuple[int, ...] = (32,)
    normalize: str = "none"
    critic_hidden: tuple[int, ...] = (32,)
    critic_lr: float = 0.01
    max_episodes: int = 3000
    max_steps: int = 100_000
    solve_score: float | None = SOLVED_RETURN
    check_episodes: int = SOLVED_EPISODES
    check_every: int = 10

    def __post_init__(self) -> None:
        check_unit(self.gamma, "gamma")
        check_number(self.lr, "lr", low=0.0, open_low=True)
        check_choice(self.policy, "policy", ("linear", "mlp"))
        check_choice(self.normalize, "normalize", ("none", "episode"))
        check_widths(self.hidden, "hidden", allow_empty=True)
        check_widths(self.critic_hidden, "critic_hidden", allow_empty=True)
        check_number(self.critic_lr, "critic_lr", low=0.0, open_low=True)
        check_int(self.max_episodes, "max_episodes", low=1)
        check_int(self.max_steps, "max_steps", low=1)
        if self.solve_score is not None:
            check_number(self.solve_score, "solve_score")
        check_int(self.check_episodes, "check_episodes", low=1, high=SEEDS_PER_CHECK)
        check_int(self.check_every, "check_every", low=1)


@dataclass(frozen=True)
class ReinforceConfig(_PGConfig):
    """Settings of :func:`train_reinforce`; the defaults were tuned on CartPole-v1
    seeds 0-4 (seeds 5-9 of ``data/pg_summary.csv`` are held out).

    Attributes
    ----------
    gamma : float
        Discount of the returns to go.
    lr : float
        Adam step size of the policy (gradient *ascent* on J).
    policy : {"linear", "mlp"}
        Logits linear in the observation, or an MLP with ``hidden`` layers (tanh).
    hidden : tuple of int
        Hidden widths of the MLP policy.
    baseline : {"mean", "none", "value"}
        Subtracted from the returns to go: a running mean of the returns to go of
        the *earlier* episodes (the default; it does not depend on this episode's
        actions, so the update stays unbiased), nothing, or a learned value
        function ``V(s)`` (an MLP critic with ``critic_hidden`` layers fitted to
        the returns by Adam at ``critic_lr``; it also bootstraps the returns of a
        truncated episode).
    normalize : {"none", "episode"}
        ``"episode"`` standardises each episode's weights by their own mean and
        standard deviation before the update. That is a baseline computed from the
        episode's own actions: the update is biased (on
        :class:`rlbook.envs.TwoStepMDP` it points the wrong way, chapter 6), so the
        default is ``"none"``; Adam already makes the step size independent of the
        returns' scale.
    mean_decay : float
        Decay of the running-mean baseline, ``b <- d b + (1 - d) mean(G)``.
    max_episodes, max_steps : int
        Training budget (episodes; environment steps). The last episode may end
        past ``max_steps``.
    solve_score : float or None
        Stop once a check passes: ``check_episodes`` greedy episodes on the
        check seeds of :func:`rlbook.evaluation.check_seeds` with a mean return of
        at least ``solve_score`` (475 over 100: the protocol's "solved"); None: no
        checks, use the whole budget. A check runs after a training episode whose
        return reaches ``solve_score``, at most once every ``check_every``
        episodes, and gives up once the mean is out of reach. Its steps are
        evaluation, not training: counted in ``history.attrs["eval_steps"]``, not
        in ``step``.

    Notes
    -----
    Without a critic, an episode cut by the 500-step time limit is treated as if
    it had terminated: its returns to go stop at the cut, which undervalues the
    late states (time-limit bias, Pardo et al. 2018). ``baseline="value"``
    bootstraps the cut from the critic instead.
    """

    baseline: str = "mean"
    mean_decay: float = 0.9

    def __post_init__(self) -> None:
        super().__post_init__()
        check_choice(self.baseline, "baseline", ("none", "mean", "value"))
        check_unit(self.mean_decay, "mean_decay")


@dataclass(frozen=True)
class ActorCriticConfig(_PGConfig):
    """Settings of :func:`train_actor_critic`; the defaults were tuned on
    CartPole-v1 seeds 0-4.

    Attributes
    ----------
    gamma, lr, policy, hidden, max_episodes, max_steps, solve_score,
    check_episodes, check_every
        As in :class:`ReinforceConfig`.
    normalize : {"none", "episode"}
        ``"episode"`` standardises the advantages of each update (one episode, or
        one ``n_steps`` segment) by their own mean and standard deviation: biased,
        as for REINFORCE, and with ``n_steps=2`` every weight becomes +-1. Default
        ``"none"``.
    lam : float
        GAE's λ: 0 weights each action by the one-step TD error, 1 by the Monte
        Carlo advantage ``G_t - V(s_t)``.
    n_steps : int or None
        Update after every ``n_steps`` environment steps (and at the end of each
        episode); None (the default): once per episode. ``n_steps=1, lam=0`` is
        the classic one-step actor-critic.
    critic_hidden : tuple of int
        Hidden widths of the critic ``V(s)``, an :class:`rlbook.nn.MLP` (tanh).
    critic_lr : float
        Its Adam step size; it takes one step on the mean squared error to the
        targets ``A_t + V(s_t)`` per update.
    """

    lam: float = 0.95
    n_steps: int | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        check_unit(self.lam, "lam")
        if self.n_steps is not None:
            check_int(self.n_steps, "n_steps", low=1)


def _start(cfg: Any, env: Any, seed: Any) -> tuple:
    """What both training functions start from: the checked ``seed``, the
    generator ``rng`` it seeds, the number of features, the policy (its initial
    weights drawn from ``rng``), the agent acting with it (its draws continue
    ``rng``) and the policy's Adam optimiser."""
    seed = check_seed(seed)
    if seed >= MAX_RUN_SEED:
        raise ValueError(
            f"seed must be below {MAX_RUN_SEED} (disjoint check seeds), got {seed}"
        )
    n_features, n_actions = check_feature_env(env)
    rng = np.random.default_rng(seed)
    if cfg.policy == "linear":
        policy = LinearSoftmaxPolicy(n_features, n_actions)
    else:
        policy = MLPSoftmaxPolicy(n_features, n_actions, hidden=cfg.hidden, rng=rng)
    agent = PolicyGradientAgent(policy, seed=rng)
    return seed, rng, n_features, policy, agent, Adam(policy.params, lr=cfg.lr)


def _make_critic(cfg: Any, n_features: int, rng) -> Any:
    critic = MLP(
        [n_features, *cfg.critic_hidden, 1],
        rng=rng,
        activation="tanh",
        out_init_scale=0.1,
    )
    return critic, Adam(critic.params, lr=cfg.critic_lr)


def _fit_critic(critic: Any, opt: Any, X: np.ndarray, targets: np.ndarray) -> float:
    """One Adam step on the mean squared error ``mean((V(x) - target)^2)``."""
    pred, cache = critic.forward(X)
    loss, dpred = mse_loss(pred[:, 0], targets)
    _, grads = critic.backward(dpred[:, None], cache)
    opt.step(grads)
    return loss


def _ascent_step(opt: Any, grads: dict[str, np.ndarray]) -> None:
    """Gradient *ascent* with an optimiser that minimises: step on ``-grad``."""
    opt.step({k: -g for k, g in grads.items()})


def _play(agent: Any, env: Any, obs: Any, max_steps: float = math.inf) -> tuple:
    """Act with ``a ~ pi(.|s)`` from ``obs`` until the episode ends or after
    ``max_steps`` steps; returns ``states, actions, rewards`` (lists), the
    last observation and the episode's ``terminated, truncated`` flags."""
    states, actions, rewards = [], [], []
    terminated = truncated = False
    while not (terminated or truncated) and len(rewards) < max_steps:
        a = agent.choose_action(obs)
        states.append(obs)
        actions.append(a)
        obs, r, terminated, truncated, _ = env.step(a)
        rewards.append(float(r))
    return states, actions, rewards, obs, terminated, truncated


def _standardize(w: np.ndarray) -> np.ndarray:
    if w.size < 2:
        return w
    return (w - w.mean()) / (w.std() + 1e-8)


def train_reinforce(
    env: Any,
    config: ReinforceConfig | None = None,
    *,
    seed: int = 0,
    on_solved: Any = None,
    **overrides: Any,
) -> TrainingRun:
    """REINFORCE: after each episode, one gradient-ascent step on
    :math:`\\sum_t \\nabla \\log \\pi(a_t \\mid s_t)\\,(G_t - b(s_t))`.

    The loop, top to bottom::

        play one episode with a ~ pi(.|s)             # states, actions, rewards
        G = returns_to_go(rewards, gamma)               # G_t, the return from t on
        weights = G - baseline                          # (and standardised)
        theta += Adam step along sum_t weights_t * grad log pi(a_t|s_t)

    The whole episode's update is one batched product (``X^T [w (E - Pi)]`` for the
    linear policy), not a loop over its steps. The factor :math:`\\gamma^t` of the
    exact gradient is dropped, as almost every implementation does (at
    :math:`\\gamma = 0.99`, :math:`\\gamma^{500} \\approx 0.007` would silence late
    steps); the update is then not the gradient of any objective (Nota & Thomas,
    2020), neither the discounted nor the undiscounted return.

    Parameters
    ----------
    env : gymnasium.Env
        A 1-D Box observation space and a Discrete action space (CartPole-v1).
        A plain ``gym.make`` stack is stepped past its wrappers
        (:class:`rlbook.rollout.FastStep`: the same steps and time limit; its
        ``TimeLimit`` counter does not move, so reset it before stepping it).
    config : ReinforceConfig, optional
        Default: ``ReinforceConfig()``, the tuned settings.
    seed : int
        Seeds the agent's generator, the initial weights and the first
        ``env.reset(seed=seed)``; later episodes continue the env's generator
        (the checks play a copy of the env on their own seeds). At most 999.
    on_solved : callable, optional
        None: the first passing check ends the run. Otherwise ``on_solved(agent)``
        is called then and training goes on, without more checks, to the budget
        (see :func:`rlbook.evaluation.two_views`).
    **overrides
        Fields of :class:`ReinforceConfig` to change, e.g. ``baseline="value"``.

    Returns
    -------
    TrainingRun
        ``agent`` (a :class:`PolicyGradientAgent`) and ``history``, one row per
        episode: ``episode``, ``step`` (cumulative training env steps), ``return``,
        ``length``, ``terminated``, ``truncated``, ``check_return`` (mean greedy
        return of the episodes of a check after that episode, NaN if none ran) and
        ``time_s`` (wall-clock seconds since the start). ``history.attrs`` holds
        the counts: ``env_steps``, ``eval_steps`` (checks), ``total_env_steps``,
        ``stopped_early``, ``stop_env_steps``, ``stop_eval_steps``,
        ``early_stop_checks``.

    Raises
    ------
    ValueError
        A bad ``seed``, an unknown or invalid config field, or env spaces of the
        wrong kind.

    Examples
    --------
    >>> import gymnasium as gym
    >>> run = train_reinforce(gym.make("CartPole-v1"), seed=0, max_episodes=3)
    >>> list(run.history.columns)  # doctest: +NORMALIZE_WHITESPACE
    ['episode', 'step', 'return', 'length', 'terminated', 'truncated',
     'check_return', 'time_s']
    >>> run.history[["episode", "step", "length"]].values.tolist()
    [[0, 14, 14], [1, 38, 24], [2, 64, 26]]
    """
    cfg = check_config(config, ReinforceConfig, overrides)
    seed, rng, n_features, policy, agent, opt = _start(cfg, env, seed)
    if cfg.baseline == "value":
        critic, critic_opt = _make_critic(cfg, n_features, rng)
    mean_baseline = 0.0
    log = _EpisodeLog(cfg, env, seed, on_solved)
    env = FastStep(env)  # the same steps without the wrappers' per-step work

    obs, _ = env.reset(seed=seed)
    for episode in range(cfg.max_episodes):
        if episode > 0:
            obs, _ = env.reset()
        states, actions, rewards, obs, terminated, truncated = _play(agent, env, obs)
        X = np.asarray(states, dtype=float)
        G = returns_to_go(rewards, cfg.gamma)
        if cfg.baseline == "value":
            V = critic.predict(X)[:, 0]
            if truncated:  # the return goes on after a time limit: bootstrap it
                v_last = critic.predict(np.asarray(obs, dtype=float)[None])[0, 0]
                G = G + cfg.gamma ** np.arange(len(G), 0, -1) * v_last
            weights = G - V
            _fit_critic(critic, critic_opt, X, G)
        elif cfg.baseline == "mean":
            weights = G - mean_baseline
            d = cfg.mean_decay
            mean_baseline = d * mean_baseline + (1 - d) * G.mean()
        else:
            weights = G
        if cfg.normalize == "episode":  # biased: a baseline from this episode
            weights = _standardize(weights)
        _ascent_step(opt, policy.grad_log_prob(X, actions, weights))

        ret = float(sum(rewards))
        if log.end_episode(agent, episode, ret, len(rewards), terminated, truncated):
            break
    return TrainingRun(agent, log.history())


def train_actor_critic(
    env: Any,
    config: ActorCriticConfig | None = None,
    *,
    seed: int = 0,
    on_solved: Any = None,
    **overrides: Any,
) -> TrainingRun:
    """Advantage actor-critic with GAE(λ): a softmax actor and an MLP critic.

    The loop, top to bottom::

        play up to n_steps steps (or to the episode's end) with a ~ pi(.|s)
        V = critic(s_0 .. s_T)                          # one batched forward pass
        V_next = V[1:], set to 0 after a terminating step     # truncation bootstraps
        A = gae(rewards, V[:-1], V_next, terminated, gamma, lam)
        critic: one Adam step on mean((V(s_t) - (A_t + V(s_t)))^2)
        actor:  one Adam ascent step along sum_t A_t * grad log pi(a_t|s_t)

    ``lam = 0`` weights each action by the TD error
    :math:`\\delta_t = r_{t+1} + \\gamma V(s_{t+1}) - V(s_t)`; ``n_steps=1, lam=0``
    updates after every step (one-step actor-critic).

    Parameters, returns and errors are those of :func:`train_reinforce`, with an
    :class:`ActorCriticConfig`.

    Examples
    --------
    >>> import gymnasium as gym
    >>> run = train_actor_critic(gym.make("CartPole-v1"), seed=0, max_episodes=3)
    >>> run.history["step"].tolist() == run.history["length"].cumsum().tolist()
    True
    """
    cfg = check_config(config, ActorCriticConfig, overrides)
    seed, rng, n_features, policy, agent, opt = _start(cfg, env, seed)
    critic, critic_opt = _make_critic(cfg, n_features, rng)
    segment = math.inf if cfg.n_steps is None else cfg.n_steps
    log = _EpisodeLog(cfg, env, seed, on_solved)
    env = FastStep(env)  # the same steps without the wrappers' per-step work
    steps = 0

    obs, _ = env.reset(seed=seed)
    episode, ep_return, ep_length = 0, 0.0, 0
    while episode < cfg.max_episodes:
        states, actions, rewards, obs, terminated, truncated = _play(
            agent, env, obs, segment
        )
        X = np.asarray(states + [obs], dtype=float)
        V = critic.predict(X)[:, 0]
        V_next = V[1:].copy()
        if terminated:  # nothing follows a terminal state; a cut segment bootstraps
            V_next[-1] = 0.0
        A = gae(rewards, V[:-1], V_next, terminated, cfg.gamma, cfg.lam)
        _fit_critic(critic, critic_opt, X[:-1], A + V[:-1])
        weights = _standardize(A) if cfg.normalize == "episode" else A
        _ascent_step(opt, policy.grad_log_prob(X[:-1], actions, weights))

        steps += len(rewards)
        ep_return += sum(rewards)
        ep_length += len(rewards)
        if not (terminated or truncated):
            if steps >= cfg.max_steps:
                break
            continue
        if log.end_episode(agent, episode, ep_return, ep_length, terminated, truncated):
            break
        episode += 1
        ep_return, ep_length = 0.0, 0
        obs, _ = env.reset()
    return TrainingRun(agent, log.history(steps))


# ------------------------------------------------------------------ Gaussian policies
_LOG_2PI = math.log(2.0 * math.pi)


def _as_box_actions(actions: Any, n: int, m: int) -> np.ndarray:
    """``actions`` as a finite (n, m) float array (one row per state)."""
    a = np.asarray(actions, dtype=float)
    if a.ndim < 2:
        a = a.reshape(n, m) if a.size == n * m else a
    if a.shape != (n, m):
        raise ValueError(
            f"actions must have shape ({n}, {m}) (one action of {m} number(s) per "
            f"row of x), got {np.shape(actions)}"
        )
    if not np.all(np.isfinite(a)):
        raise ValueError(f"actions must be finite, got {actions!r}")
    return a


class GaussianPolicy:
    """A Gaussian policy for continuous (Box) actions (chapter 7).

    .. math:: \\pi_\\theta(a \\mid x) = \\prod_{j=1}^m \\frac{1}{\\sqrt{2\\pi}
              \\sigma_j} \\exp\\Big(-\\frac{(a_j - \\mu_j(x))^2}{2\\sigma_j^2}\\Big),
              \\qquad \\sigma_j = e^{s_j},

    with the mean ``mu(x)`` linear (``x @ W + b``, ``hidden=()``) or an
    :class:`rlbook.nn.MLP` (tanh) of ``x``, and a learned log standard deviation
    ``s`` that does not depend on the state. Its score has a closed form,

    .. math:: \\frac{\\partial \\log \\pi}{\\partial \\mu_j} =
              \\frac{a_j - \\mu_j}{\\sigma_j^2}, \\qquad
              \\frac{\\partial \\log \\pi}{\\partial s_j} =
              \\frac{(a_j - \\mu_j)^2}{\\sigma_j^2} - 1,

    carried to the mean's parameters by the mean's backward pass. Sampled actions
    are *not* clipped here (their log-probability is the Gaussian's); the env
    step clips them to the bounds, and :meth:`greedy_action` is the mean clipped.

    Parameters
    ----------
    n_features : int
    action_low, action_high : array_like, shape (m,)
        The action bounds (``env.action_space.low / .high``; may be infinite).
    hidden : tuple of int
        ``()``: a linear mean; else the MLP's hidden widths.
    rng : numpy.random.Generator, optional
        Draws the initial MLP weights (required when ``hidden`` is not empty).
    init_log_std : float
        Initial ``s`` (every component).
    out_init_scale : float
        Shrinks the MLP's output layer so the first mean is close to 0.

    Attributes
    ----------
    params : dict
        Linear: ``{"W": (n_features, m), "b": (m,), "log_std": (m,)}``; MLP: the
        network's ``W1, b1, ...`` and ``log_std``.

    Examples
    --------
    >>> pi = GaussianPolicy(2, [-1.0], [1.0])
    >>> float(pi.log_prob([0.5, 0.5], [0.0]))     # mean 0, sigma 1
    -0.9189385332046727
    >>> g = pi.grad_log_prob([1.0, 2.0], [0.5])    # x (a - mu) / sigma^2
    >>> g["W"].tolist(), g["log_std"].tolist()
    ([[0.5], [1.0]], [-0.75])
    >>> pi.greedy_action([3.0, 0.0]).tolist()
    [0.0]
    """

    def __init__(
        self,
        n_features: int,
        action_low: Any,
        action_high: Any,
        *,
        hidden: tuple[int, ...] = (),
        rng: np.random.Generator | None = None,
        init_log_std: float = 0.0,
        out_init_scale: float = 0.01,
    ) -> None:
        self.n_features = check_int(n_features, "n_features", low=1)
        low = np.asarray(action_low, dtype=float).reshape(-1)
        high = np.asarray(action_high, dtype=float).reshape(-1)
        if low.shape != high.shape or low.size == 0 or np.any(~(low < high)):
            raise ValueError(
                f"action_low and action_high must be bounds of the same shape with "
                f"low < high, got {action_low!r} and {action_high!r}"
            )
        self.low, self.high, self.n_actions = low, high, int(low.size)
        hidden = check_widths(hidden, "hidden", allow_empty=True)
        s = check_number(init_log_std, "init_log_std")
        m = self.n_actions
        if hidden:
            sizes = [self.n_features, *hidden, m]
            self.net = MLP(
                sizes,
                rng=check_rng(rng),
                activation="tanh",
                out_init_scale=out_init_scale,
            )
            self.params = dict(self.net.params)
        else:
            self.net = None
            self.params = {"W": np.zeros((self.n_features, m)), "b": np.zeros(m)}
        self.params["log_std"] = np.full(m, s)

    @property
    def std(self) -> np.ndarray:
        """``sigma = exp(log_std)``, shape (m,)."""
        return np.exp(self.params["log_std"])

    def _forward(self, X: np.ndarray) -> tuple[np.ndarray, Any]:
        if self.net is not None:
            return self.net.forward(X)
        return X @ self.params["W"] + self.params["b"], X

    def _backward(self, dmu: np.ndarray, cache: Any) -> dict[str, np.ndarray]:
        """The mean's parameters' gradients from ``dmu = dL/dmu`` (batch, m)."""
        if self.net is not None:
            return dict(self.net.backward(dmu, cache)[1])
        return {"W": cache.T @ dmu, "b": dmu.sum(axis=0)}

    def mean(self, x: Any) -> np.ndarray:
        """``mu(x)``: shape (m,) for one state, (batch, m) for a batch."""
        X, single = _as_batch(x, self.n_features)
        if self.net is not None:
            mu = self.net.predict(X)
        else:
            mu = X @ self.params["W"] + self.params["b"]
        return mu[0] if single else mu

    def log_prob(self, x: Any, actions: Any) -> np.ndarray | float:
        """``log pi(a | x)`` (a float for one state, an array for a batch)."""
        X, single = _as_batch(x, self.n_features)
        a = _as_box_actions(actions, X.shape[0], self.n_actions)
        s = self.params["log_std"]
        z = (a - self.mean(X)) / np.exp(s)
        lp = -0.5 * (z**2).sum(axis=1) - s.sum() - 0.5 * self.n_actions * _LOG_2PI
        return float(lp[0]) if single else lp

    def grad_log_prob(
        self, x: Any, actions: Any, weights: Any = None
    ) -> dict[str, np.ndarray]:
        """Gradient of :math:`\\sum_n w_n \\log \\pi(a_n \\mid x_n)` (``w = 1`` by
        default), keyed like :attr:`params`: ``dmu = w (a - mu) / sigma^2``
        through the mean's backward pass, and ``d log_std = sum_n w_n ((a - mu)^2
        / sigma^2 - 1)``."""
        X, _ = _as_batch(x, self.n_features)
        n = X.shape[0]
        a = _as_box_actions(actions, n, self.n_actions)
        w = np.ones(n) if weights is None else np.asarray(weights, dtype=float)
        if w.shape != (n,) or not np.all(np.isfinite(w)):
            raise ValueError(
                f"weights must be {n} finite number(s), one per row of x, got "
                f"shape {np.shape(weights)}"
            )
        mu, cache = self._forward(X)
        var = np.exp(2.0 * self.params["log_std"])
        diff = a - mu
        grads = self._backward(w[:, None] * diff / var, cache)
        grads["log_std"] = (w[:, None] * (diff**2 / var - 1.0)).sum(axis=0)
        return grads

    def entropy(self) -> float:
        """:math:`\\sum_j (s_j + \\tfrac12 \\log(2\\pi e))`, the same in every state
        (its gradient in ``log_std`` is 1 per component)."""
        return float(
            self.params["log_std"].sum() + 0.5 * self.n_actions * (_LOG_2PI + 1)
        )

    def sample(self, x: Any, rng: np.random.Generator) -> np.ndarray:
        """``a = mu(x) + sigma * eps``, ``eps ~ N(0, I)``: shape of :meth:`mean`,
        not clipped."""
        mu = self.mean(x)
        return mu + self.std * check_rng(rng).standard_normal(mu.shape)

    def greedy_action(self, x: Any) -> np.ndarray:
        """The mean clipped to the action bounds (draws nothing)."""
        return np.clip(self.mean(x), self.low, self.high)
