"""Proximal policy optimisation, PPO-clip (Schulman et al., 2017), in numpy (chapter 7).

PPO collects a batch with the current policy :math:`\\pi_{old}`, then takes several
epochs of minibatch gradient steps on the *clipped surrogate*

.. math:: L(\\theta) = \\frac1n \\sum_t \\min\\big(\\rho_t \\hat A_t,\\;
          \\mathrm{clip}(\\rho_t, 1 - \\epsilon, 1 + \\epsilon)\\, \\hat A_t\\big),
          \\qquad \\rho_t = \\frac{\\pi_\\theta(a_t \\mid s_t)}
          {\\pi_{old}(a_t \\mid s_t)},

whose gradient is that of the plain importance-weighted policy gradient,
:math:`\\rho_t \\hat A_t \\nabla \\log \\pi_\\theta(a_t|s_t)`, except for the samples
whose ratio has already moved past :math:`1 \\pm \\epsilon` in the direction their
advantage pushes: those contribute nothing (:func:`clipped_surrogate`). At the
first minibatch of the first epoch every ratio is 1 and the step is the ordinary
policy gradient of chapter 6; without the clip (``clip=None``) the loop is
unconstrained multi-epoch policy gradient.

The loop of :func:`train_ppo`, read top to bottom like CleanRL's ``ppo.py``::

    for each update:
        anneal the learning rate linearly to 0 (optional)
        roll out T steps in each of N environments            # _rollout
        A = GAE(lambda) per env column, truncation bootstrapped # gae_batch
        returns = A + V(s)
        normalise A over the whole batch (or not, or per episode)
        for each epoch, for each minibatch:                   # _update
            ratio = exp(log pi(a|s) - log pi_old(a|s))
            actor:  ascend the clipped surrogate + entropy bonus
            critic: descend 0.5 mean (V(s) - returns)^2
        stop the epochs early when the approximate KL exceeds target_kl
        greedy early-stop check (CartPole)                    # rlbook.evaluation

Discrete actions use chapter 6's softmax policies (:mod:`rlbook.pg`), Box actions
the :class:`rlbook.pg.GaussianPolicy`.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import pandas as pd

from rlbook._validate import (
    check_bool,
    check_choice,
    check_config,
    check_int,
    check_number,
    check_seed,
    check_unit,
    check_widths,
)
from rlbook.dqn import _fast_step
from rlbook.evaluation import (
    SOLVED_EPISODES,
    _lane_copy,
    check_seeds,
    return_bound,
    solved_check,
)
from rlbook.nn import MLP, Adam, clip_grad_norm
from rlbook.pg import (
    GaussianPolicy,
    LinearSoftmaxPolicy,
    MLPSoftmaxPolicy,
    _greedy_batch,
    softmax,
)
from rlbook.rollout import TrainingRun, make_history

__all__ = [
    "EXTRA_COLUMNS",
    "PPOAgent",
    "PPOConfig",
    "clipped_surrogate",
    "gae_batch",
    "train_ppo",
]

#: the history's columns after rlbook.rollout.HISTORY_COLUMNS
EXTRA_COLUMNS = ("truncated", "update", "approx_kl", "clip_frac", "check_return")


# ------------------------------------------------------------------ settings
@dataclass(frozen=True)
class PPOConfig:
    """Settings of :func:`train_ppo`; the defaults are tuned on CartPole-v1, seeds
    0-4 (``benchmarks/bench_ppo.py``).

    Attributes
    ----------
    policy : {"mlp", "linear"}
        The policy's logits (Discrete actions) or mean (Box actions): an MLP with
        ``hidden`` tanh layers, or linear in the observation.
    action_dist : {"auto", "softmax", "gaussian"}
        The policy's distribution; "auto": softmax for a Discrete action space,
        Gaussian for a Box. Asking for one the action space cannot take is a
        ValueError.
    hidden, critic_hidden : tuple of int
        Hidden widths of the policy's MLP and of the critic ``V(s)`` (tanh).
    n_envs, n_steps : int
        N environments stepped together, T steps each per rollout: a batch of
        ``N T`` transitions per update.
    total_steps : int
        Training budget in env steps (``total_steps // (N T)`` updates).
    lr, critic_lr : float
        Adam step sizes of the policy and the critic (``critic_lr=None``: ``lr``).
    anneal_lr : bool
        Decay both linearly to 0 over the updates.
    gamma, lam : float
        Discount and GAE's λ.
    epochs, minibatches : int
        Passes over each batch, and minibatches per pass.
    clip : float or None
        The clip range ε; None: no clipping (multi-epoch policy gradient).
    ent_coef : float
        Weight of the mean policy entropy added to the surrogate.
    normalize : {"batch", "minibatch", "episode", "none"}
        Standardise the advantages over the whole batch, per minibatch (CleanRL),
        per episode segment (chapter 6's choice), or not at all.
    max_grad_norm : float or None
        Clip each network's gradient to this global norm.
    target_kl : float or None
        Stop an update's epochs once the approximate KL exceeds it.
    init_log_std : float
        Initial log σ of a Gaussian policy.
    learn_std : bool
        Learn log σ (False: keep the initial σ, a fixed exploration noise).
    early_stop_return, early_stop_episodes, early_stop_every
        The early-stop check (:func:`rlbook.evaluation.solved_check`): the greedy
        policy plays up to ``early_stop_episodes`` episodes on the seeds of
        :func:`rlbook.evaluation.check_seeds` and passes when their mean return
        is at least ``early_stop_return`` (475 over 100: the protocol's
        "solved"); it gives up as soon as that mean is out of reach. A check runs
        after an update whose rollout finished an episode reaching
        ``early_stop_return``, at most once every ``early_stop_every`` env steps;
        every step it plays is counted. None: no checks, use the whole budget.
    """

    policy: str = "mlp"
    action_dist: str = "auto"
    hidden: tuple[int, ...] = (64, 64)
    critic_hidden: tuple[int, ...] = (64, 64)
    n_envs: int = 4
    n_steps: int = 128
    total_steps: int = 100_000
    lr: float = 2.5e-3
    critic_lr: float | None = None
    anneal_lr: bool = True
    gamma: float = 0.99
    lam: float = 0.95
    epochs: int = 4
    minibatches: int = 4
    clip: float | None = 0.2
    ent_coef: float = 0.0
    normalize: str = "batch"
    max_grad_norm: float | None = 0.5
    target_kl: float | None = None
    init_log_std: float = 0.0
    learn_std: bool = True
    early_stop_return: float | None = 475.0
    early_stop_episodes: int = SOLVED_EPISODES
    early_stop_every: int = 4_096

    def __post_init__(self) -> None:
        check_choice(self.policy, "policy", ("mlp", "linear"))
        check_choice(self.action_dist, "action_dist", ("auto", "softmax", "gaussian"))
        check_widths(self.hidden, "hidden")
        check_widths(self.critic_hidden, "critic_hidden", allow_empty=True)
        for name in ("n_envs", "n_steps", "total_steps", "epochs", "minibatches"):
            check_int(getattr(self, name), name, low=1)
        check_int(self.early_stop_episodes, "early_stop_episodes", low=1, high=1000)
        check_int(self.early_stop_every, "early_stop_every", low=1)
        if self.n_envs * self.n_steps < self.minibatches:
            raise ValueError(
                f"minibatches ({self.minibatches}) must be at most the batch size "
                f"n_envs * n_steps ({self.n_envs * self.n_steps})"
            )
        for name in ("lr", "critic_lr", "max_grad_norm", "target_kl", "clip"):
            if name in ("lr",) or getattr(self, name) is not None:
                check_number(getattr(self, name), name, low=0.0, open_low=True)
        check_bool(self.anneal_lr, "anneal_lr")
        check_unit(self.gamma, "gamma")
        check_unit(self.lam, "lam")
        check_number(self.ent_coef, "ent_coef", low=0.0)
        check_choice(
            self.normalize, "normalize", ("batch", "minibatch", "episode", "none")
        )
        check_number(self.init_log_std, "init_log_std")
        check_bool(self.learn_std, "learn_std")
        if self.early_stop_return is not None:
            check_number(self.early_stop_return, "early_stop_return")


# ------------------------------------------------------------------ the math
def clipped_surrogate(
    ratio: Any, advantages: Any, clip: float | None
) -> tuple[float, np.ndarray]:
    """PPO's clipped surrogate and its derivative in each ratio.

    .. math:: L = \\frac1n \\sum_t \\min(\\rho_t A_t,\\;
              \\mathrm{clip}(\\rho_t, 1-\\epsilon, 1+\\epsilon) A_t),\\qquad
              \\frac{\\partial L}{\\partial \\rho_t} = \\frac{A_t}{n}\\,
              1[\\text{not } (A_t > 0, \\rho_t > 1+\\epsilon) \\text{ and not }
              (A_t < 0, \\rho_t < 1-\\epsilon)].

    Parameters
    ----------
    ratio, advantages : array_like, shape (n,)
        :math:`\\rho_t = \\pi_\\theta(a_t|s_t) / \\pi_{old}(a_t|s_t)` and
        :math:`\\hat A_t`.
    clip : float or None
        ε; None gives the unclipped surrogate :math:`\\frac1n \\sum \\rho_t A_t`.

    Returns
    -------
    (float, ndarray of shape (n,))
        ``L`` and ``dL/d ratio``. Multiplying the latter by ``ratio`` gives the
        weights of :math:`\\nabla \\log \\pi` in :math:`\\nabla_\\theta L`, since
        :math:`\\nabla \\rho = \\rho \\nabla \\log \\pi`.

    Examples
    --------
    >>> L, d = clipped_surrogate([1.5, 1.5, 0.5], [1.0, -1.0, -1.0], 0.2)
    >>> round(L, 4), d.round(4).tolist()      # (1.2 - 1.5 - 0.8) / 3
    (-0.3667, [0.0, -0.3333, 0.0])
    """
    r = np.asarray(ratio, dtype=float)
    A = np.asarray(advantages, dtype=float)
    if r.ndim != 1 or A.shape != r.shape:
        raise ValueError(
            f"ratio and advantages must be 1-D of the same length, got shapes "
            f"{r.shape} and {A.shape}"
        )
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(A))) or np.any(r < 0):
        raise ValueError("ratio must be finite and >= 0 and advantages finite")
    n = r.size
    if clip is None:
        return float((r * A).mean()), A / n
    eps = check_number(clip, "clip", low=0.0, open_low=True)
    value = np.minimum(r * A, np.clip(r, 1.0 - eps, 1.0 + eps) * A).mean()
    flat = ((A > 0) & (r > 1.0 + eps)) | ((A < 0) & (r < 1.0 - eps))
    return float(value), np.where(flat, 0.0, A / n)


def gae_batch(
    rewards: np.ndarray,
    values: np.ndarray,
    next_values: np.ndarray,
    terminated: np.ndarray,
    truncated: np.ndarray,
    gamma: float,
    lam: float,
) -> np.ndarray:
    """GAE(λ) of a (T, N) rollout, every env column at once: the recursion of
    :func:`rlbook.pg.gae` (which the tests compare it with, column by column),

    .. math:: \\hat A_t = \\delta_t + \\gamma\\lambda (1 - d_t)(1 - c_t)
              \\hat A_{t+1}, \\qquad \\delta_t = r_t + \\gamma (1 - d_t)
              V(s'_t) - V(s_t),

    where ``next_values[t]`` is the value of the observation step ``t`` reached
    (the real final observation when a time limit cut the episode there; ignored
    after a terminating step) and the sum stops at the end of the rollout.

    Examples
    --------
    >>> z = np.zeros((3, 1)); cut = np.array([[False], [True], [False]])
    >>> r = np.ones((3, 1)); nv = np.array([[0.0], [2.0], [0.0]])
    >>> gae_batch(r, z, nv, z.astype(bool), cut, 0.5, 1.0)[:, 0].tolist()
    [2.0, 2.0, 1.0]
    """
    shape = np.shape(rewards)
    arrays = [np.asarray(a) for a in (values, next_values, terminated, truncated)]
    if len(shape) != 2 or any(a.shape != shape for a in arrays):
        raise ValueError(
            f"every input must have the rewards' shape (T, N), got {shape}"
        )
    g, lam = check_unit(gamma, "gamma"), check_unit(lam, "lam")
    done = arrays[2].astype(bool)
    keep = 1.0 - (done | arrays[3].astype(bool))
    delta = rewards + g * (1.0 - done) * arrays[1] - arrays[0]
    A = np.empty_like(delta, dtype=float)
    running = np.zeros(shape[1])
    for t in range(shape[0] - 1, -1, -1):
        running = delta[t] + g * lam * keep[t] * running
        A[t] = running
    return A


def _standardize(x: np.ndarray) -> np.ndarray:
    return (x - x.mean()) / (x.std() + 1e-8) if x.size > 1 else x - x.mean()


def _per_episode(adv: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Standardise a (T, N) advantage array within each episode segment (the
    steps of one env between episode ends and the rollout's edges)."""
    out = np.empty_like(adv)
    for j in range(adv.shape[1]):
        start = 0
        for stop in [*(np.flatnonzero(ends[:, j]) + 1), adv.shape[0]]:
            if stop > start:
                out[start:stop, j] = _standardize(adv[start:stop, j])
            start = stop
    return out


# ------------------------------------------------------------------ policies
def _policy_terms(policy: Any, X: np.ndarray, A: np.ndarray) -> tuple:
    """``(log pi(a|x), mean entropy, grad)`` of a batch, ``grad(w, c)`` giving the
    ascent gradient of ``sum_n w_n log pi(a_n|x_n) + c * mean_n H(pi(.|x_n))``
    from one forward pass."""
    n = X.shape[0]
    if isinstance(policy, GaussianPolicy):
        mu, cache = policy._forward(X)
        s = policy.params["log_std"]
        var = np.exp(2.0 * s)
        diff = A - mu
        logp = -0.5 * (diff**2 / var).sum(axis=1) - s.sum()
        logp -= 0.5 * policy.n_actions * np.log(2.0 * np.pi)

        def grad_gauss(w: np.ndarray, c: float) -> dict[str, np.ndarray]:
            grads = policy._backward(w[:, None] * diff / var, cache)
            grads["log_std"] = (w[:, None] * (diff**2 / var - 1.0)).sum(axis=0) + c
            return grads

        return logp, policy.entropy(), grad_gauss
    z, cache = policy._forward(X)
    p = softmax(z)
    logp_all = np.log(np.maximum(p, 1e-300))
    H = -(p * logp_all).sum(axis=1)
    rows = np.arange(n)

    def grad_softmax(w: np.ndarray, c: float) -> dict[str, np.ndarray]:
        dz = -p * w[:, None]  # w (e_a - pi): the score through the logits
        dz[rows, A] += w
        dz -= (c / n) * p * (logp_all + H[:, None])  # dH/dz = -p (log p + H)
        return policy._backward(dz, cache)

    return logp_all[rows, A], float(H.mean()), grad_softmax


class PPOAgent:
    """A PPO policy and its critic.

    ``choose_action(state)`` samples from :math:`\\pi(\\cdot|s)` with the agent's
    generator; ``greedy_action(state)`` is the most probable action (softmax) or
    the mean clipped to the bounds (Gaussian) and draws nothing;
    ``greedy_actions(states)`` answers a batch exactly as ``greedy_action``.

    Attributes
    ----------
    policy : LinearSoftmaxPolicy, MLPSoftmaxPolicy or GaussianPolicy
    critic : rlbook.nn.MLP
        ``V(s)``, shape (batch, 1).
    rng : numpy.random.Generator
    updates : pandas.DataFrame
        One row per update (set by :func:`train_ppo`): ``update, step, lr,
        epochs, approx_kl, clip_frac, entropy, value_loss, std``.
    """

    def __init__(
        self,
        policy: Any,
        critic: Any,
        rng: np.random.Generator,
        action_dtype: Any = np.float64,
    ) -> None:
        self.policy, self.critic, self.rng = policy, critic, rng
        self.action_dtype = np.dtype(action_dtype)
        self.continuous = isinstance(policy, GaussianPolicy)
        self.updates = pd.DataFrame()

    def act(self, X: np.ndarray) -> np.ndarray:
        """Sampled actions for a batch of states, (N,) ints or (N, m) floats."""
        if self.continuous:
            a = self.policy.sample(X, self.rng)
        else:
            p = softmax(self.policy._batch_logits(X))
            u = self.rng.random((X.shape[0], 1))
            a = np.minimum((u > np.cumsum(p, axis=1)).sum(axis=1), p.shape[1] - 1)
        if not np.all(np.isfinite(a)) or (not self.continuous and np.isnan(p).any()):
            raise ValueError(
                "the policy produced a non-finite action (NaN or inf): its parameters "
                "diverged; lower lr or clip the gradients (max_grad_norm)"
            )
        return a

    def choose_action(self, state: Any) -> Any:
        """One sampled action (clipped to the bounds when continuous)."""
        a = self.act(np.asarray(state, dtype=float)[None])[0]
        if not self.continuous:
            return int(a)
        return np.clip(a, self.policy.low, self.policy.high).astype(self.action_dtype)

    def greedy_action(self, state: Any) -> Any:
        """The most probable action, or the mean clipped to the bounds."""
        if self.continuous:
            a = self.policy.greedy_action(np.asarray(state, dtype=float))
            return a.astype(self.action_dtype)
        z = self.policy.logits(np.asarray(state, dtype=float)).tolist()
        return z.index(max(z))

    def greedy_actions(self, states: Any) -> list:
        """``[greedy_action(s) for s in states]``, exactly: for a softmax policy
        from one batched pass of the logits where it is sure
        (:func:`rlbook.pg._greedy_batch`; the lockstep evaluation of
        :mod:`rlbook.evaluation` uses it)."""
        states = list(states)
        if self.continuous:
            return [self.greedy_action(s) for s in states]
        return _greedy_batch(self.policy, states, self.greedy_action)


# ------------------------------------------------------------------ environments
def _make_envs(env_or_vector_env: Any, n_envs: int) -> list:
    """The N environments to step: a SyncVectorEnv's own, or one env and copies
    of it."""
    if isinstance(env_or_vector_env, gym.vector.VectorEnv):
        envs = getattr(env_or_vector_env, "envs", None)
        if envs is None:
            raise ValueError(
                "env_or_vector_env: only a gymnasium.vector.SyncVectorEnv (whose "
                f"envs train_ppo steps itself) is accepted, got {env_or_vector_env}"
            )
        return list(envs)
    if not isinstance(env_or_vector_env, gym.Env):
        raise ValueError(
            "env_or_vector_env must be a gymnasium.Env or SyncVectorEnv, got "
            f"{type(env_or_vector_env).__name__}"
        )
    # private copies check a Python int action in one comparison (_lane_copy)
    return [env_or_vector_env] + [
        _lane_copy(env_or_vector_env) for _ in range(n_envs - 1)
    ]


def _make_agent(env: Any, cfg: PPOConfig, rng: np.random.Generator) -> PPOAgent:
    """The policy for the env's action space (softmax for Discrete, Gaussian for
    Box) and the critic; ValueError for spaces PPO here cannot act in."""
    obs, act = env.observation_space, env.action_space
    if not isinstance(obs, gym.spaces.Box) or len(obs.shape) != 1:
        raise ValueError(f"env.observation_space must be a 1-D Box, got {obs!r}")
    d = obs.shape[0]
    want = cfg.action_dist
    if want == "gaussian" and not isinstance(act, gym.spaces.Box):
        raise ValueError(
            f"action_dist='gaussian' needs a Box action space; env.action_space is "
            f"{act!r} (use action_dist='softmax' or 'auto' for Discrete actions)"
        )
    if want == "softmax" and not isinstance(act, gym.spaces.Discrete):
        raise ValueError(
            f"action_dist='softmax' needs a Discrete action space; env.action_space "
            f"is {act!r} (use action_dist='gaussian' or 'auto' for Box actions)"
        )
    if isinstance(act, gym.spaces.Discrete):
        if int(act.start) != 0:
            raise ValueError(f"env.action_space must start at 0, got {act!r}")
        if cfg.policy == "linear":
            policy = LinearSoftmaxPolicy(d, int(act.n))
        else:
            policy = MLPSoftmaxPolicy(d, int(act.n), hidden=cfg.hidden, rng=rng)
    elif isinstance(act, gym.spaces.Box) and len(act.shape) == 1:
        hidden = () if cfg.policy == "linear" else cfg.hidden
        policy = GaussianPolicy(
            d, act.low, act.high, hidden=hidden, rng=rng, init_log_std=cfg.init_log_std
        )
    else:
        raise ValueError(
            "env.action_space must be Discrete (softmax policy) or a 1-D Box "
            f"(Gaussian policy), got {act!r}"
        )
    critic = MLP([d, *cfg.critic_hidden, 1], rng=rng, activation="tanh")
    return PPOAgent(policy, critic, rng, action_dtype=act.dtype)


class _VecEnvs:
    """N environments stepped together with :func:`rlbook.dqn._fast_step` (the
    wrapper stack's checks skipped, the time limit applied here), each reset by
    hand when its episode ends. Env ``i`` of run ``seed`` starts from
    ``reset(seed=N * seed + i)`` (below ``rlbook.evaluation.CHECK_SEED``); later
    episodes continue its generator."""

    def __init__(self, envs: list, seed: int, finished: list) -> None:
        self.envs, self.finished = envs, finished
        self.fast = [_fast_step(e) for e in envs]
        n = len(envs)
        self.obs = np.array([e.reset(seed=n * seed + i)[0] for i, e in enumerate(envs)])
        self.obs = self.obs.astype(float)
        self.ep_return, self.ep_length = np.zeros(n), np.zeros(n, dtype=np.int64)
        space = envs[0].action_space
        self.box = isinstance(space, gym.spaces.Box)
        self.low, self.high = (space.low, space.high) if self.box else (None, None)

    def step(self, actions: np.ndarray, update: int) -> tuple:
        """Step every env; returns the observations reached (the real final one
        where an episode ended), rewards, terminated and truncated flags, and
        moves on to the reset observation where an episode ended."""
        n = len(self.envs)
        reached = np.empty_like(self.obs)
        rewards, term, trunc = np.empty(n), np.zeros(n, bool), np.zeros(n, bool)
        for i, (step, limit) in enumerate(self.fast):
            a = actions[i]
            a = np.clip(a, self.low, self.high) if self.box else int(a)
            o, r, te, tr, _ = step(a)
            self.ep_return[i] += r
            self.ep_length[i] += 1
            if limit is not None and self.ep_length[i] >= limit and not te:
                tr = True
            reached[i], rewards[i], term[i], trunc[i] = o, r, te, tr
            if te or tr:
                self.finished.append(
                    (self.ep_return[i], self.ep_length[i], bool(te), bool(tr), update)
                )
                self.ep_return[i], self.ep_length[i] = 0.0, 0
                o, _ = self.envs[i].reset()
            self.obs[i] = o
        return reached, rewards, term, trunc


def _rollout(agent: PPOAgent, venv: _VecEnvs, cfg: PPOConfig, update: int) -> dict:
    """T steps in each of the N envs with a ~ pi_old, then the batch: advantages
    (GAE, truncation bootstrapped from V of the real final observation),
    returns ``A + V(s)`` and the old log-probabilities, flattened to (T N, ...)."""
    T, (N, d) = cfg.n_steps, venv.obs.shape
    obs, reached = np.empty((T, N, d)), np.empty((T, N, d))
    rewards, term, trunc = (
        np.empty((T, N)),
        np.empty((T, N), bool),
        np.empty((T, N), bool),
    )
    actions = []
    for t in range(T):
        obs[t] = venv.obs
        actions.append(agent.act(venv.obs))
        reached[t], rewards[t], term[t], trunc[t] = venv.step(actions[-1], update)
    if not np.all(np.isfinite(rewards)):
        raise ValueError("the environment returned a non-finite reward")
    X = obs.reshape(T * N, d)
    V = agent.critic.predict(X)[:, 0].reshape(T, N)
    V_next = agent.critic.predict(reached.reshape(T * N, d))[:, 0].reshape(T, N)
    adv = gae_batch(rewards, V, V_next, term, trunc, cfg.gamma, cfg.lam)
    returns = adv + V
    if cfg.normalize == "batch":
        adv = _standardize(adv)
    elif cfg.normalize == "episode":
        adv = _per_episode(adv, term | trunc)
    A = np.asarray(actions)
    A = A.reshape(T * N, -1) if agent.continuous else A.reshape(T * N)
    old_logp = _policy_terms(agent.policy, X, A)[0]
    return {
        "X": X,
        "A": A,
        "adv": adv.reshape(-1),
        "ret": returns.reshape(-1),
        "old_logp": old_logp,
    }


def _descend(opt: Adam, grads: dict, max_norm: float | None, sign: float) -> None:
    grads = {k: sign * g for k, g in grads.items()}
    if max_norm is not None:
        clip_grad_norm(grads, max_norm)
    opt.step(grads)


def _minibatch_step(agent, opts, batch, idx, cfg) -> tuple[float, float, float, float]:
    """One actor step on the clipped surrogate (+ entropy) and one critic step on
    ``0.5 mean (V - returns)^2``; returns approx KL, clip fraction, entropy and
    value loss measured before the step."""
    X, A = batch["X"][idx], batch["A"][idx]
    logp, H, grad = _policy_terms(agent.policy, X, A)
    logratio = logp - batch["old_logp"][idx]
    ratio = np.exp(logratio)
    adv = batch["adv"][idx]
    if cfg.normalize == "minibatch":
        adv = _standardize(adv)
    _, d_ratio = clipped_surrogate(ratio, adv, cfg.clip)
    g = grad(d_ratio * ratio, cfg.ent_coef)
    if agent.continuous and not cfg.learn_std:
        g["log_std"] = np.zeros_like(g["log_std"])
    _descend(opts[0], g, cfg.max_grad_norm, -1.0)
    pred, cache = agent.critic.forward(X)
    err = pred[:, 0] - batch["ret"][idx]
    _, grads = agent.critic.backward((err / err.size)[:, None], cache)
    _descend(opts[1], grads, cfg.max_grad_norm, 1.0)
    kl = float(np.mean((ratio - 1.0) - logratio))  # >= 0, unbiased (Schulman)
    eps = np.inf if cfg.clip is None else cfg.clip
    return (
        kl,
        float(np.mean(np.abs(ratio - 1.0) > eps)),
        H,
        float(0.5 * err @ err / err.size),
    )


def _update(agent: PPOAgent, opts: tuple, batch: dict, cfg: PPOConfig) -> dict:
    """``epochs`` passes of shuffled minibatches over the batch; stops after an
    epoch whose mean approximate KL exceeds ``target_kl``."""
    n = batch["X"].shape[0]
    bounds = np.linspace(0, n, cfg.minibatches + 1).astype(int)
    clip_fracs, stats, epochs = [], [], 0
    while epochs < cfg.epochs:
        epochs += 1
        perm = agent.rng.permutation(n)
        stats = [
            _minibatch_step(agent, opts, batch, perm[lo:hi], cfg)
            for lo, hi in zip(bounds[:-1], bounds[1:], strict=True)
        ]
        clip_fracs += [s[1] for s in stats]
        if cfg.target_kl is not None and np.mean([s[0] for s in stats]) > cfg.target_kl:
            break
    kl, _, H, vloss = np.mean(stats, axis=0)
    std = float(agent.policy.std.mean()) if agent.continuous else float("nan")
    return {
        "epochs": epochs,
        "approx_kl": float(kl),
        "clip_frac": float(np.mean(clip_fracs)),
        "entropy": float(H),
        "value_loss": float(vloss),
        "std": std,
    }


class _Log:
    """The finished episodes, the per-update diagnostics and the early-stop
    checks (:func:`rlbook.evaluation.solved_check` on a copy of the env, so they
    change nothing in training; every step they play counted)."""

    def __init__(self, cfg: PPOConfig, seed: int, env: Any, on_solved: Any) -> None:
        self.cfg, self.seed, self.on_solved = cfg, seed, on_solved
        self.check_env = copy.deepcopy(env)
        self.bound = return_bound(env)
        self.episodes: list[tuple] = []
        self.updates: list[dict] = []
        self.checks: dict[int, float] = {}  # episode index -> mean check return
        self.eval_steps, self.last_check = 0, -np.inf
        self.stop_steps: int | None = None
        self.stop_eval_steps: int | None = None

    def end_update(self, agent, update: int, steps: int, diag: dict, lr: float) -> bool:
        """Record an update; True when the run should end: its early-stop check
        passed and no ``on_solved`` asks to go on (which is then called once, and
        no further checks run)."""
        self.updates.append({"update": update, "step": steps, "lr": lr, **diag})
        cfg = self.cfg
        new = [e for e in self.episodes if e[4] == update]
        if (
            cfg.early_stop_return is None
            or self.stop_steps is not None
            or not new
            or max(e[0] for e in new) < cfg.early_stop_return
            or steps - self.last_check < cfg.early_stop_every
        ):
            return False
        self.last_check = steps
        seeds = check_seeds(self.seed, len(self.checks), cfg.early_stop_episodes)
        ev = solved_check(
            agent, self.check_env, seeds, cfg.early_stop_return, max_return=self.bound
        )
        self.eval_steps += ev.steps
        self.checks[len(self.episodes) - 1] = ev.mean_return
        if not ev.solved(cfg.early_stop_return, cfg.early_stop_episodes):
            return False
        self.stop_steps, self.stop_eval_steps = steps, self.eval_steps
        if self.on_solved is None:
            return True
        self.on_solved(agent)
        return False

    def history(self, agent: PPOAgent, steps: int) -> pd.DataFrame:
        ups = pd.DataFrame(self.updates)
        agent.updates = ups
        cols = list(zip(*self.episodes, strict=True)) if self.episodes else [()] * 5
        u = np.asarray(cols[4], dtype=np.int64)
        h = make_history(
            cols[0],
            cols[1],
            cols[2],
            truncated=np.asarray(cols[3], dtype=bool),
            update=u,
            approx_kl=ups["approx_kl"].to_numpy()[u] if len(ups) else [],
            clip_frac=ups["clip_frac"].to_numpy()[u] if len(ups) else [],
            check_return=[self.checks.get(i, np.nan) for i in range(len(u))],
        )
        h.attrs.update(
            env_steps=int(steps),
            eval_steps=int(self.eval_steps),
            total_env_steps=int(steps + self.eval_steps),
            stopped_early=self.stop_steps is not None,
            stop_env_steps=self.stop_steps,
            stop_eval_steps=self.stop_eval_steps,
            early_stop_checks=len(self.checks),
        )
        return h


# ------------------------------------------------------------------ the loop
def train_ppo(
    env_or_vector_env: Any,
    config: PPOConfig | None = None,
    seed: int = 0,
    *,
    on_solved: Any = None,
    **overrides: Any,
) -> TrainingRun:
    """Train a PPO-clip agent (the loop of the module docstring).

    Parameters
    ----------
    env_or_vector_env : gymnasium.Env or gymnasium.vector.SyncVectorEnv
        A 1-D Box observation space; a Discrete action space (softmax policy)
        or a 1-D Box (Gaussian policy). One env is copied ``n_envs`` times; a
        SyncVectorEnv's own environments are used as they are (its ``n_envs``
        wins over the config's).
    config : PPOConfig, optional
        Default: ``PPOConfig()``, tuned for CartPole-v1.
    seed : int
        Seeds the initial weights, the actions' sampling and minibatch shuffles
        (one ``default_rng(seed)``) and the first reset of each env.
    on_solved : callable, optional
        None: the first passing early-stop check ends the run. Otherwise
        ``on_solved(agent)`` is called at that check and training goes on to the
        budget with no further checks (:func:`rlbook.evaluation.two_views`).
    **overrides
        Fields of :class:`PPOConfig` to change, e.g. ``clip=None``.

    Returns
    -------
    TrainingRun
        ``agent`` (:class:`PPOAgent`, with ``agent.updates``) and ``history``: one
        row per finished training episode, in the order they finished, with
        :data:`rlbook.rollout.HISTORY_COLUMNS` then :data:`EXTRA_COLUMNS`
        (``update``: the update whose rollout finished it; ``approx_kl``,
        ``clip_frac``: that update's diagnostics; ``check_return``: the mean of an
        early-stop check run after it, NaN if none). ``history.attrs`` holds
        ``env_steps`` (training), ``eval_steps`` (check episodes),
        ``total_env_steps``, ``stopped_early``, ``stop_env_steps`` /
        ``stop_eval_steps`` (at the passing check; None when none passed) and
        ``early_stop_checks``.

    Raises
    ------
    ValueError
        A bad seed or config field, spaces PPO cannot act in (a Discrete env with
        ``action_dist='gaussian'`` ...), or a policy whose actions became NaN.

    Examples
    --------
    >>> run = train_ppo(gym.make("CartPole-v1"), seed=0, total_steps=1024)
    >>> run.history.attrs["env_steps"], len(run.agent.updates)
    (1024, 2)
    """
    cfg = check_config(config, PPOConfig, overrides)
    seed = check_seed(seed)
    envs = _make_envs(env_or_vector_env, cfg.n_envs)
    rng = np.random.default_rng(seed)
    agent = _make_agent(envs[0], cfg, rng)
    critic_lr = cfg.lr if cfg.critic_lr is None else cfg.critic_lr
    opts = (
        Adam(agent.policy.params, lr=cfg.lr),
        Adam(agent.critic.params, lr=critic_lr),
    )
    log = _Log(cfg, seed, envs[0], on_solved)
    venv = _VecEnvs(envs, seed, log.episodes)
    per_update = len(envs) * cfg.n_steps
    n_updates = max(1, cfg.total_steps // per_update)
    steps = 0
    for update in range(n_updates):
        frac = 1.0 - update / n_updates if cfg.anneal_lr else 1.0
        opts[0].lr, opts[1].lr = cfg.lr * frac, critic_lr * frac
        batch = _rollout(agent, venv, cfg, update)
        steps += per_update
        diag = _update(agent, opts, batch, cfg)
        if log.end_update(agent, update, steps, diag, opts[0].lr):
            break
    return TrainingRun(agent, log.history(agent, steps))
