"""A linear-quadratic regulator: the continuous task with an exact answer (chapter 7).

The state ``x`` (n numbers) moves linearly under the action ``u`` (m numbers),

.. math:: x_{t+1} = A x_t + B u_t + w_t, \\qquad w_t \\sim N(0, \\sigma_w^2 I),

and each step costs the quadratic :math:`x_t^\\top Q x_t + u_t^\\top R u_t` (the
reward is its negative). The policy that maximises the expected discounted return
:math:`E[\\sum_t \\gamma^t r_t]` is linear, :math:`u = -K x`, with the gain from the
*discounted* Riccati equation

.. math:: P = Q + \\gamma A^\\top P A - \\gamma^2 A^\\top P B\\,
          (R + \\gamma B^\\top P B)^{-1} B^\\top P A, \\qquad
          K = \\gamma (R + \\gamma B^\\top P B)^{-1} B^\\top P A,

which is the ordinary (undiscounted) Riccati equation of the scaled system
:math:`(\\sqrt\\gamma A, \\sqrt\\gamma B)`. The noise changes neither P nor K
(certainty equivalence), and neither does Gaussian exploration added to ``u``:
a Gaussian policy with mean ``-K x`` and any fixed σ has its best mean gain at
``K``. That is what makes the environment a check of a policy-gradient learner,
as chapter 3's exact dynamic programming was of the tabular ones.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rlbook._validate import check_int, check_number, check_unit

__all__ = ["LinearQuadraticEnv"]

#: the default system: two coupled states, the first marginally stable on its own
#: (eigenvalue 1: it drifts and never returns), the control acting on the second
_DEFAULT_A = ((1.0, 0.3), (0.0, 0.9))
_DEFAULT_B = ((0.0,), (1.0,))


def _matrix(value: Any, name: str, shape: tuple[int | None, int | None]) -> np.ndarray:
    arr = np.array(value, dtype=float)
    wrong = [s is not None and d != s for d, s in zip(arr.shape, shape, strict=False)]
    if arr.ndim != 2 or any(wrong):
        want = tuple("n" if s is None else s for s in shape)
        raise ValueError(f"{name} must be a 2-D array of shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr!r}")
    return arr


def _check_psd(M: np.ndarray, name: str, strict: bool) -> np.ndarray:
    if M.shape[0] != M.shape[1] or not np.allclose(M, M.T):
        raise ValueError(f"{name} must be a symmetric square matrix, got {M!r}")
    low = np.linalg.eigvalsh(M).min()
    if low < -1e-12 or (strict and low <= 0):
        kind = "positive definite" if strict else "positive semi-definite"
        raise ValueError(f"{name} must be {kind}; its smallest eigenvalue is {low:g}")
    return M


class LinearQuadraticEnv(gym.Env):
    """A discounted linear-quadratic regulator with Gymnasium's API.

    ## Description
    The state ``x`` follows ``x' = A x + B u + w`` with Gaussian noise ``w`` of
    standard deviation ``noise_std`` per component. The default system has two
    states, the first marginally stable on its own (it drifts and never comes
    back) and driven only through the second, which the control pushes:
    ``A = [[1, 0.3], [0, 0.9]]``, ``B = [[0], [1]]``,
    ``Q = I``, ``R = [[0.5]]``, ``gamma = 0.9``. :meth:`optimal_gain` returns the
    gain ``K`` of the best policy ``u = -K x``; :meth:`gain_matrix` the value of
    any gain.

    ## Action Space
    ``Box(-action_bound, action_bound, (m,), float64)``: the control ``u``. Actions
    outside the box are clipped to it before they act and are costed as clipped.

    ## Observation Space
    ``Box(-inf, inf, (n,), float64)``: the state ``x``.

    ## Rewards
    ``-(x'Qx + u'Ru)`` for the state ``x`` the step starts from and the (clipped)
    control ``u``.

    ## Starting State
    Each component of ``x`` uniform in ``[-init_range, init_range]``.

    ## Episode End
    No termination. Truncation after ``max_episode_steps`` steps (its value
    bootstraps: the task is the infinite-horizon discounted one).

    ## Arguments
    ``A`` (n, n), ``B`` (n, m), ``Q`` (n, n, symmetric positive semi-definite),
    ``R`` (m, m, symmetric positive definite; default 0.5 I), ``gamma`` in (0, 1)
    (default 0.9), ``noise_std`` >= 0 (default 0.01), ``init_range`` > 0 (default
    1), ``action_bound`` > 0 (default inf: no clipping, so a Gaussian policy's
    mean gain has the same optimum K as the noise-free policy),
    ``max_episode_steps`` (default 200).

    Examples
    --------
    >>> env = LinearQuadraticEnv()
    >>> env.optimal_gain().round(3).tolist()
    [[0.527, 0.841]]
    >>> x, _ = env.reset(seed=0)
    >>> x.shape, env.action_space.shape
    ((2,), (1,))
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        A: Any = _DEFAULT_A,
        B: Any = _DEFAULT_B,
        Q: Any = None,
        R: Any = None,
        *,
        gamma: float = 0.9,
        noise_std: float = 0.01,
        init_range: float = 1.0,
        action_bound: float = np.inf,
        max_episode_steps: int = 200,
    ) -> None:
        self.A = _matrix(A, "A", (None, None))
        n = self.A.shape[0]
        if self.A.shape != (n, n):
            raise ValueError(f"A must be square (n, n), got {self.A.shape}")
        self.B = _matrix(B, "B", (n, None))
        m = self.B.shape[1]
        self.Q = _check_psd(
            _matrix(np.eye(n) if Q is None else Q, "Q", (n, n)), "Q", False
        )
        R = 0.5 * np.eye(m) if R is None else R
        self.R = _check_psd(_matrix(R, "R", (m, m)), "R", True)
        self.gamma = check_unit(gamma, "gamma", open_low=True)
        if self.gamma >= 1:
            raise ValueError(f"gamma must be below 1 (a discounted task), got {gamma}")
        self.noise_std = check_number(noise_std, "noise_std", low=0.0)
        self.init_range = check_number(init_range, "init_range", low=0.0, open_low=True)
        bound = check_number(
            action_bound, "action_bound", low=0.0, open_low=True, finite=False
        )
        self.action_bound = bound
        self.max_episode_steps = check_int(
            max_episode_steps, "max_episode_steps", low=1
        )
        self.observation_space = spaces.Box(-np.inf, np.inf, (n,), np.float64)
        self.action_space = spaces.Box(-bound, bound, (m,), np.float64)
        self.state = np.zeros(n)
        self._t = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        r = self.init_range
        self.state = self.np_random.uniform(-r, r, self.A.shape[0])
        self._t = 0
        return self.state.copy(), {}

    def step(self, action: Any):
        u = np.asarray(action, dtype=float).reshape(-1)
        if u.shape != self.action_space.shape or not np.all(np.isfinite(u)):
            raise ValueError(
                f"action must be {self.action_space.shape[0]} finite number(s), "
                f"got {action!r}"
            )
        u = np.clip(u, -self.action_bound, self.action_bound)
        x = self.state
        reward = -float(x @ self.Q @ x + u @ self.R @ u)
        noise = self.noise_std * self.np_random.standard_normal(x.shape)
        self.state = self.A @ x + self.B @ u + noise
        self._t += 1
        truncated = self._t >= self.max_episode_steps
        return self.state.copy(), reward, False, truncated, {}

    def optimal_gain(self, tol: float = 1e-12, max_iter: int = 100_000) -> np.ndarray:
        """The gain ``K`` (shape (m, n)) of the optimal policy ``u = -K x``, by
        iterating the discounted Riccati equation from ``P = Q`` to a fixed point.

        Raises
        ------
        ValueError
            When the iteration does not converge (the system cannot be stabilised
            under this discount).
        """
        A, B, Q, R, g = self.A, self.B, self.Q, self.R, self.gamma
        P = Q.copy()
        for _ in range(max_iter):
            K = g * np.linalg.solve(R + g * B.T @ P @ B, B.T @ P @ A)
            Acl = A - B @ K
            P_new = Q + K.T @ R @ K + g * Acl.T @ P @ Acl
            if np.max(np.abs(P_new - P)) <= tol * max(1.0, np.max(np.abs(P_new))):
                return g * np.linalg.solve(R + g * B.T @ P_new @ B, B.T @ P_new @ A)
            P = P_new
        raise ValueError("the Riccati iteration did not converge (not stabilisable?)")

    def gain_matrix(self, K: Any) -> np.ndarray:
        """``P_K`` (n, n): the policy ``u = -K x`` has expected discounted return
        ``-(x'P_K x + c_K)`` from ``x``, where ``P_K = Q + K'RK + gamma
        (A - BK)' P_K (A - BK)`` (a linear solve) and ``c_K`` is the noise's share,
        ``gamma sigma_w^2 tr(P_K) / (1 - gamma)``. Ignores the action clipping.

        Raises
        ------
        ValueError
            ``K`` of the wrong shape, or a gain under which the discounted cost is
            infinite (``sqrt(gamma) (A - BK)`` has spectral radius >= 1).
        """
        n, m = self.B.shape
        K = _matrix(K, "K", (m, n))
        Acl = self.A - self.B @ K
        if np.max(np.abs(np.linalg.eigvals(np.sqrt(self.gamma) * Acl))) >= 1:
            raise ValueError(
                "K does not stabilise the discounted system: infinite cost"
            )
        lhs = np.eye(n * n) - self.gamma * np.kron(Acl.T, Acl.T)
        vecP = np.linalg.solve(lhs, (self.Q + K.T @ self.R @ K).reshape(-1))
        P = vecP.reshape(n, n)
        return 0.5 * (P + P.T)

    def expected_return(self, K: Any) -> float:
        """Expected discounted return of ``u = -K x`` from the start distribution
        (uniform in ``[-init_range, init_range]^n``: ``E[x x'] = init_range^2 / 3
        I``), with the noise, without the time limit or clipping."""
        P = self.gain_matrix(K)
        start = self.init_range**2 / 3.0 * np.trace(P)
        noise = self.gamma * self.noise_std**2 * np.trace(P) / (1.0 - self.gamma)
        return -float(start + noise)
