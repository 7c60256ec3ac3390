"""A two-step episodic problem whose policy gradient is known in closed form
(chapter 6): the test bed for every policy-gradient estimator."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from rlbook._validate import (
    check_choice,
    check_int,
    check_number,
    check_rng,
    check_unit,
)
from rlbook.pg import _as_vector, softmax

__all__ = ["NORMALIZE_CHOICES", "TwoStepMDP"]


@dataclass(frozen=True)
class TwoStepMDP:
    """A two-step episodic problem whose policy gradient is known in closed form.

    From the start state 0 the agent takes action ``a0`` (reward ``r0[a0]``) and
    moves to state ``1 + a0``, takes action ``a1`` there (reward ``r1[a0, a1]``) and
    the episode ends. The policy is tabular softmax: ``theta`` has shape
    ``(1 + A, A)`` and ``pi(. | s) = softmax(theta[s])``.

    The defaults are a delayed-reward trap: action 0 pays 1 at once, action 1 pays
    nothing at once but leads to the state where 3 is available. At the uniform
    policy the true gradient favours action 1 in the start state; the source text's
    same-step weighting :math:`\\gamma^t r_t \\nabla \\log \\pi(a_t|s_t)` favours
    action 0 (chapter 6).

    Parameters
    ----------
    r0 : array_like, shape (A,)
        Mean reward of each first action.
    r1 : array_like, shape (A, A)
        ``r1[a0, a1]``: mean reward of the second action ``a1`` after ``a0``.
    gamma : float in [0, 1]
    reward_noise : float
        Standard deviation of Gaussian noise added to every sampled reward.

    Examples
    --------
    >>> mdp = TwoStepMDP()
    >>> theta = np.zeros((3, 2))
    >>> float(mdp.objective(theta))
    1.375
    >>> mdp.exact_gradient(theta)[0].tolist()
    [-0.0625, 0.0625]
    """

    r0: Any = (1.0, 0.0)
    r1: Any = ((0.0, 0.5), (3.0, 0.0))
    gamma: float = 1.0
    reward_noise: float = 0.0

    def __post_init__(self) -> None:
        r0 = _as_vector(self.r0, "r0")
        r1 = np.asarray(self.r1, dtype=float)
        if r0.size < 2:
            raise ValueError(f"r0 needs one reward per action (>= 2), got {r0.size}")
        if r1.shape != (r0.size, r0.size) or not np.all(np.isfinite(r1)):
            raise ValueError(
                f"r1 must be a finite ({r0.size}, {r0.size}) array (one row per "
                f"first action), got shape {r1.shape}"
            )
        object.__setattr__(self, "r0", r0)
        object.__setattr__(self, "r1", r1)
        object.__setattr__(self, "gamma", check_unit(self.gamma, "gamma"))
        noise = check_number(self.reward_noise, "reward_noise", low=0.0)
        object.__setattr__(self, "reward_noise", noise)

    @property
    def n_actions(self) -> int:
        return int(self.r0.size)

    @property
    def n_states(self) -> int:
        return 1 + self.n_actions

    def _theta(self, theta: Any) -> np.ndarray:
        th = np.asarray(theta, dtype=float)
        if th.shape != (self.n_states, self.n_actions):
            raise ValueError(
                f"theta must have shape (n_states, n_actions) = ({self.n_states}, "
                f"{self.n_actions}), got {th.shape}"
            )
        return th

    def policy(self, theta: Any) -> np.ndarray:
        """``pi[s, a] = softmax(theta[s])[a]``, shape (n_states, n_actions)."""
        return softmax(self._theta(theta))

    def values(self, theta: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(V, Q0)``: state values ``V[s]`` under ``pi_theta`` (shape
        (n_states,)) and the start state's action values ``Q0[a0] = r0[a0] +
        gamma V[1 + a0]``."""
        pi = self.policy(theta)
        V1 = (pi[1:] * self.r1).sum(axis=1)
        Q0 = self.r0 + self.gamma * V1
        return np.concatenate([[pi[0] @ Q0], V1]), Q0

    def objective(self, theta: Any) -> float:
        """:math:`J(\\theta) = V^{\\pi_\\theta}(0)`, the expected discounted return."""
        return float(self.values(theta)[0][0])

    def exact_gradient(self, theta: Any) -> np.ndarray:
        """:math:`\\nabla_\\theta J` in closed form, shape of ``theta``.

        With softmax's :math:`\\partial \\pi(b|s) / \\partial \\theta_{s,a} =
        \\pi(b|s)(1[a = b] - \\pi(a|s))`: the start row is ``pi0 * (Q0 - V[0])``, row
        ``1 + a0`` is ``gamma * pi0[a0] * pi[1 + a0] * (r1[a0] - V[1 + a0])``.
        """
        pi = self.policy(theta)
        V, Q0 = self.values(theta)
        grad = np.empty_like(pi)
        grad[0] = pi[0] * (Q0 - V[0])
        grad[1:] = self.gamma * pi[0][:, None] * pi[1:] * (self.r1 - V[1:, None])
        return grad

    def sample(
        self, theta: Any, n: int, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``n`` episodes: ``(states, actions, rewards)``, each of shape (n, 2)."""
        n = check_int(n, "n", low=1)
        rng = check_rng(rng)
        pi = self.policy(theta)
        c = np.cumsum(pi, axis=1)
        A = self.n_actions
        a0 = np.minimum((rng.random(n)[:, None] >= c[0]).sum(axis=1), A - 1)
        s1 = 1 + a0
        a1 = np.minimum((rng.random(n)[:, None] >= c[s1]).sum(axis=1), A - 1)
        rewards = np.stack([self.r0[a0], self.r1[a0, a1]], axis=1)
        if self.reward_noise > 0:
            rewards = rewards + self.reward_noise * rng.normal(size=rewards.shape)
        states = np.stack([np.zeros(n, dtype=np.intp), s1], axis=1)
        return states, np.stack([a0, a1], axis=1), rewards

    def gradient_estimates(
        self,
        theta: Any,
        n: int,
        rng: np.random.Generator,
        estimator: str = "reward_to_go",
        baseline: str | None = None,
        normalize: str = "none",
        mean_decay: float = 0.9,
    ) -> np.ndarray:
        """One policy-gradient estimate per sampled episode, shape (n, *theta.shape).

        Episode ``i`` gives :math:`\\sum_t \\nabla \\log \\pi(a_t|s_t)\\, w_t`
        with :math:`w_t = W_t - \\gamma^t b_t`, then normalised. The weight ``W_t``:

        * ``"reward_to_go"``: :math:`\\gamma^t G_t = \\sum_{k \\ge t} \\gamma^k r_k`
          (REINFORCE),
        * ``"full_return"``: :math:`G_0 = \\sum_k \\gamma^k r_k`, the whole
          episode's return, for every t,
        * ``"same_step"``: :math:`\\gamma^t r_t`, the reward of step t only (the
          source text's formula; biased).

        The baseline ``b_t``: None (0), ``"value"`` (the exact :math:`V^\\pi(s_t)`),
        ``"mean"`` (the exact :math:`J(\\theta)`, one constant) or ``"running"``
        (what ``ReinforceConfig(baseline="mean")`` uses: the running mean of the
        earlier episodes' weights, ``b <- d b + (1 - d) mean(W)`` with
        ``d = mean_decay``, starting at 0). None of them depends on the episode's
        own actions, so the first two estimators stay unbiased with any of them.

        ``normalize`` (the choices of ``ReinforceConfig.normalize``, and one more):
        ``"none"``; ``"episode"``: standardise each episode's weights by their own
        mean and standard deviation (a baseline that depends on the episode's
        actions: biased, here even of the wrong sign); ``"batch"``: standardise
        by the mean and standard deviation of all ``n`` episodes' weights (still
        dependent on each episode, but less as ``n`` grows).
        """
        check_choice(
            estimator, "estimator", ("reward_to_go", "full_return", "same_step")
        )
        check_choice(baseline, "baseline", (None, "value", "mean", "running"))
        check_choice(normalize, "normalize", NORMALIZE_CHOICES)
        d = check_unit(mean_decay, "mean_decay")
        theta = self._theta(theta)
        states, actions, rewards = self.sample(theta, n, rng)
        pi = self.policy(theta)
        g = self.gamma
        disc = rewards * np.array([1.0, g])  # gamma^t r_t: rewards seen from time 0
        if estimator == "reward_to_go":  # gamma^t G_t = sum_{k >= t} gamma^k r_k
            W = np.stack([disc[:, 0] + disc[:, 1], disc[:, 1]], axis=1)
        elif estimator == "full_return":  # G_0 for every step
            W = np.repeat(disc.sum(axis=1, keepdims=True), 2, axis=1)
        else:  # the source text's gamma^t r_t
            W = disc
        W = W - np.array([1.0, g]) * self._baseline(theta, states, W, baseline, d)
        W = _normalized(W, normalize)
        out = np.zeros((n, *theta.shape))
        rows = np.arange(n)
        for t in range(2):
            s, a = states[:, t], actions[:, t]
            score = -pi[s]
            score[rows, a] += 1.0
            out[rows, s] += W[:, t, None] * score
        return out

    def _baseline(self, theta, states, W, baseline, decay) -> np.ndarray | float:
        if baseline == "value":
            return self.values(theta)[0][states]
        if baseline == "mean":
            return self.objective(theta)
        if baseline == "running":  # b_i from episodes 0 .. i-1 only
            means = W.mean(axis=1)
            b = np.empty_like(means)
            run = 0.0
            for i, m in enumerate(means.tolist()):
                b[i] = run
                run = decay * run + (1.0 - decay) * m
            return b[:, None]
        return 0.0


#: the choices of ``ReinforceConfig.normalize`` ("none", "episode") and of
#: :meth:`TwoStepMDP.gradient_estimates` (also "batch")
NORMALIZE_CHOICES = ("none", "episode", "batch")


def _normalized(W: np.ndarray, how: str) -> np.ndarray:
    """``W`` (one row per episode) standardised per episode, over the batch, or not."""
    if how == "episode":
        sd = W.std(axis=1, keepdims=True)
        return (W - W.mean(axis=1, keepdims=True)) / (sd + 1e-8)
    if how == "batch":
        return (W - W.mean()) / (W.std() + 1e-8)
    return W
