"""Deep Q-networks in numpy: replay buffer, agent with a target network, training
loop (chapter 5).

The loop of :func:`train_dqn` reads top to bottom like cleanrl's ``dqn.py``:
seeding -> network -> buffer -> for each env step: act ε-greedily, store the
transition, every few steps take a gradient step on a sampled batch towards

.. math::

    y = r + \\gamma \\, (1 - \\text{terminated}) \\, \\max_{a'} \\bar Q(s', a'),

and now and then copy the online network into the target network :math:`\\bar Q`.
*Termination* (the pole fell) has no future value, so it is masked; *truncation*
(the 500-step time limit) is not an end of the task, so it bootstraps like any other
step. With Double DQN the maximising action comes from the online network and its
value from the target network, :math:`\\bar Q(s', \\arg\\max_{a'} Q(s', a'))`.

Everything the loop needs is a plain numpy array or an :class:`rlbook.nn.MLP`; the
gradients of the loss are the ones written in :mod:`rlbook.nn`.
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any, NamedTuple

import numpy as np
import pandas as pd

from rlbook._validate import (
    check_array,
    check_bool,
    check_choice,
    check_config,
    check_feature_env,
    check_index,
    check_int,
    check_number,
    check_rng,
    check_seed,
    check_unit,
    check_widths,
)
from rlbook.evaluation import SOLVED_EPISODES, check_seeds, return_bound, solved_check
from rlbook.exploration import LinearSchedule, UniformStream, select_epsilon_greedy
from rlbook.nn import (
    MLP,
    Adam,
    _clip_norm,
    _huber,
    _mse,
    bounded_forward,
    huber_loss,
    mse_loss,
    sure_argmax,
)
from rlbook.rollout import TrainingRun, make_history

__all__ = [
    "EXTRA_COLUMNS",
    "Batch",
    "DQNAgent",
    "DQNConfig",
    "ReplayBuffer",
    "train_dqn",
]

#: columns of ``train_dqn(...).history`` after the shared ones (episode, step,
#: return, length, terminated)
EXTRA_COLUMNS = ("epsilon", "loss")

# --------------------------------------------------------------------------- buffer


class Batch(NamedTuple):
    """A sample of transitions, one row each (arrays of the buffer's dtype, actions
    int64, ``terminated``/``truncated`` as 0.0/1.0 floats ready to mask with)."""

    obs: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    next_obs: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray


class ReplayBuffer:
    """Fixed-size ring buffer of transitions ``(s, a, r, s', terminated, truncated)``.

    Every array is allocated once; when ``capacity`` transitions are stored, each
    new one overwrites the oldest. :meth:`sample` draws indices uniformly *with
    replacement* from the stored transitions with the buffer's own generator.

    Parameters
    ----------
    capacity : int
    obs_dim : int
        Length of an observation vector.
    rng : numpy.random.Generator
        Draws the samples.
    dtype : float32 or float64
        Of observations and rewards.
    n_actions : int, optional
        When given, :meth:`add` checks each action is in ``[0, n_actions)``.

    Every transition is checked as it is stored (each observation of shape
    ``(obs_dim,)``, finite; the action an integer >= 0; the reward a finite
    number; ``terminated``/``truncated`` bools), so a NaN from the environment
    stops training at the step it appears instead of spreading into the weights.

    Examples
    --------
    >>> buf = ReplayBuffer(3, obs_dim=2, rng=np.random.default_rng(0))
    >>> for t in range(5):
    ...     buf.add([t, t], 0, 1.0, [t + 1, t + 1], False, t == 4)
    >>> len(buf), buf.obs[:, 0].tolist()     # 3 and 4 overwrote 0 and 1
    (3, [3.0, 4.0, 2.0])
    >>> buf.sample(4).obs.shape
    (4, 2)
    """

    def __init__(
        self,
        capacity: int,
        obs_dim: int,
        *,
        rng: np.random.Generator,
        dtype: Any = np.float32,
        n_actions: int | None = None,
    ) -> None:
        self.capacity = check_int(capacity, "capacity", low=1)
        self.obs_dim = check_int(obs_dim, "obs_dim", low=1)
        self.rng = check_rng(rng)
        self.dtype = _float_dtype(dtype)
        self.n_actions = (
            None if n_actions is None else check_int(n_actions, "n_actions", low=1)
        )
        n = self.capacity
        self.obs = np.zeros((n, self.obs_dim), dtype=self.dtype)
        self.next_obs = np.zeros((n, self.obs_dim), dtype=self.dtype)
        self.action = np.zeros(n, dtype=np.int64)
        self.reward = np.zeros(n, dtype=self.dtype)
        self.terminated = np.zeros(n, dtype=self.dtype)
        self.truncated = np.zeros(n, dtype=self.dtype)
        self.pos = 0  # where the next transition goes
        self.size = 0  # how many are stored

    def __len__(self) -> int:
        return self.size

    def add(
        self,
        obs: Any,
        action: int,
        reward: float,
        next_obs: Any,
        terminated: bool,
        truncated: bool,
    ) -> None:
        """Store one transition, overwriting the oldest when full.

        Raises ValueError naming the argument for an observation that is not a
        finite ``(obs_dim,)`` vector, an action that is not an integer >= 0 (or not
        below ``n_actions``), a reward that is not a finite number, or a
        ``terminated``/``truncated`` that is not a bool.
        """
        obs, next_obs = (
            self._check_obs(obs, "obs"),
            self._check_obs(next_obs, "next_obs"),
        )
        if type(action) is not int or action < 0 or self.n_actions is not None:
            if self.n_actions is None:
                action = check_int(action, "action", low=0)
            else:
                action = check_index(action, self.n_actions, "action")
        if type(reward) is not float or not math.isfinite(reward):
            reward = check_number(reward, "reward")
        if type(terminated) is not bool:
            terminated = check_bool(terminated, "terminated")
        if type(truncated) is not bool:
            truncated = check_bool(truncated, "truncated")
        i = self.pos
        self.obs[i] = obs
        self.next_obs[i] = next_obs
        self.action[i] = action
        self.reward[i] = reward
        self.terminated[i] = terminated
        self.truncated[i] = truncated
        self.pos = i + 1 if i + 1 < self.capacity else 0
        if self.size < self.capacity:
            self.size += 1

    def _check_obs(self, x: Any, name: str) -> Any:
        """``x`` if it is a finite observation vector, else a ValueError."""
        if (
            type(x) is np.ndarray
            and x.shape == (self.obs_dim,)
            and x.dtype.kind == "f"
            and all(map(math.isfinite, x.tolist()))  # cheapest for a few entries
        ):
            return x
        return check_array(x, name, shape=(self.obs_dim,), dtype=self.dtype)

    def _take(self, idx: np.ndarray) -> Batch:
        return Batch(
            self.obs[idx],
            self.action[idx],
            self.reward[idx],
            self.next_obs[idx],
            self.terminated[idx],
            self.truncated[idx],
        )

    def sample(self, batch_size: int) -> Batch:
        """``batch_size`` transitions drawn uniformly with replacement."""
        if type(batch_size) is not int or batch_size < 1:
            batch_size = check_int(batch_size, "batch_size", low=1)
        if self.size == 0:
            raise ValueError("cannot sample from an empty ReplayBuffer")
        return self._take(self.rng.integers(0, self.size, size=batch_size))

    def latest(self, batch_size: int) -> Batch:
        """The ``batch_size`` most recent transitions, oldest first (what learning
        *without* replay sees: consecutive, correlated steps)."""
        if type(batch_size) is not int or batch_size < 1:
            batch_size = check_int(batch_size, "batch_size", low=1)
        if self.size == 0:
            raise ValueError("cannot take from an empty ReplayBuffer")
        k = min(batch_size, self.size)
        return self._take((self.pos - k + np.arange(k)) % self.capacity)


def _float_dtype(dtype: Any) -> np.dtype:
    """float32 or float64 (an integer or bool buffer would truncate observations)."""
    try:
        dt = np.dtype(dtype)
    except TypeError:
        dt = None
    if dt is None or dt.type not in (np.float32, np.float64):
        raise ValueError(f"dtype must be float32 or float64, got {dtype!r}")
    return dt


# --------------------------------------------------------------------------- config


@dataclass(frozen=True)
class DQNConfig:
    """Hyperparameters of :func:`train_dqn`; the defaults solve CartPole-v1.

    The defaults train in bursts, as rl-baselines3-zoo's CartPole settings do:
    every 256 env steps, 128 gradient steps on batches of 64, with the target
    network copied before each burst (``target_update_every`` is shorter than the
    burst period) and held fixed during it.

    Every field's comment says what it does. ``total_steps`` counts training env
    steps; the greedy episodes of the early-stop checks are counted apart, in
    ``eval_steps`` (``run.history.attrs`` has ``env_steps``, ``eval_steps`` and
    their sum ``total_env_steps``).

    Clocks: ``target_update_every``, ``train_every``, ``learning_starts`` and
    ``early_stop_every`` count env steps; ``gradient_steps`` counts gradient
    steps. With the defaults the target is copied every 10 env steps, but the
    network only changes in the bursts (every 256 env steps), so in effect the
    target is one copy per burst: each burst's 128 gradient steps chase a fixed
    target.
    """

    # -- budget
    total_steps: int = 50_000  # env steps of training at most
    # -- network and optimiser
    hidden: tuple[int, ...] = (64, 64)  # widths of the hidden ReLU layers
    dtype: str = "float32"  # of the networks and the buffer ("float64" for checks)
    lr: float = 2.3e-3  # Adam step size
    max_grad_norm: float | None = 10.0  # clip the gradient's global norm (None: off)
    loss: str = "huber"  # "huber" (delta below) or "mse"
    huber_delta: float = 1.0  # where the Huber loss turns from quadratic to linear
    # -- the TD target
    gamma: float = 0.99  # discount
    double_dqn: bool = True  # argmax from the online net, value from the target net
    target_network: bool = True  # False: bootstrap from the online net itself
    target_update_every: int = 10  # env steps between target updates
    tau: float = 1.0  # 1: hard copy; < 1: soft update target <- tau online + (1-tau)
    # -- replay
    replay: bool = True  # False: each burst steps through its fresh steps in order
    buffer_size: int = 50_000  # transitions kept
    batch_size: int = 64  # transitions per gradient step
    learning_starts: int = 1_000  # env steps of pure acting before the first update
    train_every: int = 256  # env steps between bursts of gradient steps
    gradient_steps: int = 128  # gradient steps in each burst (target fixed)
    # -- exploration: epsilon falls linearly from start to end over decay_steps
    epsilon_start: float = 1.0
    epsilon_end: float = 0.04
    epsilon_decay_steps: int = 8_000
    # -- early stop: at the end of the first episode after every early_stop_every
    # env steps, a check (rlbook.evaluation.solved_check) plays early_stop_episodes
    # greedy episodes on seeds of its own (rlbook.evaluation.check_seeds) and stops
    # training when their mean return is >= early_stop_return: 475 over 100, the
    # protocol's "solved". It gives up once that mean is out of reach; its steps
    # count as eval_steps. None: never check, never stop early.
    early_stop_return: float | None = 475.0
    early_stop_every: int = 2_000
    early_stop_episodes: int = SOLVED_EPISODES

    def __post_init__(self) -> None:
        check_int(self.total_steps, "total_steps", low=1)
        check_widths(self.hidden, "hidden")
        check_choice(self.dtype, "dtype", ("float32", "float64"))
        check_number(self.lr, "lr", low=0, open_low=True)
        if self.max_grad_norm is not None:
            check_number(self.max_grad_norm, "max_grad_norm", low=0, open_low=True)
        check_choice(self.loss, "loss", ("huber", "mse"))
        check_number(self.huber_delta, "huber_delta", low=0, open_low=True)
        check_unit(self.gamma, "gamma")
        for name in ("double_dqn", "target_network", "replay"):
            check_bool(getattr(self, name), name)
        check_int(self.target_update_every, "target_update_every", low=1)
        check_unit(self.tau, "tau", open_low=True)
        check_int(self.buffer_size, "buffer_size", low=1)
        check_int(self.batch_size, "batch_size", low=1)
        check_int(self.learning_starts, "learning_starts", low=0)
        check_int(self.train_every, "train_every", low=1)
        check_int(self.gradient_steps, "gradient_steps", low=1)
        check_unit(self.epsilon_start, "epsilon_start")
        check_unit(self.epsilon_end, "epsilon_end")
        check_int(self.epsilon_decay_steps, "epsilon_decay_steps", low=1)
        if self.early_stop_return is not None:
            check_number(self.early_stop_return, "early_stop_return")
        check_int(self.early_stop_every, "early_stop_every", low=1)
        check_int(self.early_stop_episodes, "early_stop_episodes", low=1)
        first = (self.learning_starts // self.train_every + 1) * self.train_every
        if first > self.total_steps:
            raise ValueError(
                f"total_steps = {self.total_steps} ends before the first gradient "
                f"step, at env step {first} (the first multiple of train_every = "
                f"{self.train_every} after learning_starts = {self.learning_starts}): "
                "the run would never learn"
            )

    def to_dict(self) -> dict[str, Any]:
        """The fields as a plain dict (for tables and CSV headers)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


# --------------------------------------------------------------------------- agent


class DQNAgent:
    """Online and target Q-networks, ε-greedy acting and one gradient step.

    Parameters
    ----------
    obs_dim, n_actions : int
    config : DQNConfig
    rng : numpy.random.Generator
        Initialises the online network and draws the exploration.

    Attributes
    ----------
    q : rlbook.nn.MLP
        The online network ``Q(s, .)``: ``obs_dim -> hidden... -> n_actions``.
    q_target : rlbook.nn.MLP
        The target network (``q`` itself when ``config.target_network`` is False).
    steps : int
        Env steps taken with :meth:`choose_action` (drives the ε schedule).
    eval_steps : int
        Env steps spent in early-stop checks.
    """

    def __init__(
        self,
        obs_dim: int,
        n_actions: int,
        config: DQNConfig | None = None,
        *,
        rng: np.random.Generator,
    ) -> None:
        self.config = config = check_config(config, DQNConfig)
        self.obs_dim = check_int(obs_dim, "obs_dim", low=1)
        self.n_actions = check_int(n_actions, "n_actions", low=1)
        self.rng = check_rng(rng)
        self._uniform = UniformStream(rng)
        self.dtype = np.dtype(config.dtype)
        sizes = [self.obs_dim, *config.hidden, self.n_actions]
        self.q = MLP(sizes, rng=rng, dtype=self.dtype)
        self.q_target = self.q.copy() if config.target_network else self.q
        self.optimizer = Adam(self.q.params, lr=config.lr)
        self._grad = np.zeros_like(self.q.flat)
        self._dq = np.zeros((0, self.n_actions), dtype=self.dtype)  # see fit
        self.epsilon_schedule = LinearSchedule(
            config.epsilon_start, config.epsilon_end, config.epsilon_decay_steps
        )
        self._loss = huber_loss if config.loss == "huber" else mse_loss
        self._loss_args = (config.huber_delta,) if config.loss == "huber" else ()
        self.steps = 0
        self.eval_steps = 0

    @property
    def epsilon(self) -> float:
        """ε at the current step, from the linear schedule."""
        return self.epsilon_schedule(self.steps)

    def q_values(self, state: Any) -> np.ndarray:
        """``Q(state, .)`` of the online network, shape (n_actions,); a ValueError
        for a state that is not a finite ``(obs_dim,)`` vector."""
        if (
            type(state) is np.ndarray
            and state.shape == (self.obs_dim,)
            and state.dtype.kind == "f"
            and all(map(math.isfinite, state.tolist()))
        ):  # checked: what predict would check again
            return self.q._predict(state.astype(self.dtype, copy=False))
        state = check_array(state, "state", shape=(self.obs_dim,), dtype=self.dtype)
        return self.q.predict(state)

    def greedy_action(self, state: Any) -> int:
        """``argmax_a Q(state, a)`` (the first maximiser; exact ties between
        float Q-values do not occur once training has started)."""
        return int(self.q_values(state).argmax())

    def greedy_actions(self, states: Any) -> list[int]:
        """``[greedy_action(s) for s in states]``, exactly, from one batched pass
        of the online network where :func:`rlbook.nn.sure_argmax` finds its
        argmax sure (the lockstep evaluation of :mod:`rlbook.evaluation` uses it);
        any other state (a near tie, not a float vector of ``obs_dim`` numbers) is
        decided by :meth:`greedy_action`."""
        states = list(states)
        if not states or not all(
            type(s) is np.ndarray and s.shape == (self.obs_dim,) and s.dtype.kind == "f"
            for s in states
        ):
            return [self.greedy_action(s) for s in states]
        X = np.array(states, dtype=self.dtype)
        Z, bound = bounded_forward(self.q._layer_weights(), self.q.activation, X)
        actions, sure = sure_argmax(Z, bound)
        for i in np.flatnonzero(~sure).tolist():
            actions[i] = self.greedy_action(states[i])
        return actions

    def choose_action(self, state: Any) -> int:
        """ε-greedy action (:func:`rlbook.exploration.select_epsilon_greedy`, ties
        at random); advances the ε schedule by one step."""
        row = self.q_values(state).tolist()
        a = select_epsilon_greedy(row, self.epsilon_schedule(self.steps), self._uniform)
        self.steps += 1
        return a

    def next_q(self, next_obs: np.ndarray) -> np.ndarray:
        """The bootstrap value of each ``s'``: ``max_a' Qbar(s', a')``, or with
        Double DQN ``Qbar(s', argmax_a' Q(s', a'))``; shape (batch,)."""
        if not (
            type(next_obs) is np.ndarray
            and next_obs.dtype == self.dtype
            and next_obs.ndim == 2
            and next_obs.shape[1] == self.obs_dim
        ):
            next_obs = self.q._check_input(next_obs)
        # no finiteness pass here: a NaN s' gives a NaN target, which fit rejects
        q_bar = self.q_target._predict(next_obs)
        if self.config.double_dqn and self.q_target is not self.q:
            a_star = self.q._predict(next_obs).argmax(axis=1)
        else:
            a_star = q_bar.argmax(axis=1)
        # q_bar[rows, a_star], read from the flat (C-ordered) array
        return q_bar.reshape(-1)[a_star + self.n_actions * np.arange(len(a_star))]

    def fit(self, obs: np.ndarray, action: np.ndarray, target: np.ndarray) -> float:
        """One Adam step on ``loss(Q(obs, action), target)``; returns the loss.

        Only the chosen action's output receives a gradient: ``dL/dQ(s, a)`` is the
        loss's derivative for ``a = action`` and 0 for the other actions.
        """
        obs, action, target = self._check_batch(obs, action, target)
        q, cache = self.q._forward(obs)  # obs checked just above
        flat = action + self.n_actions * np.arange(len(action))  # q[rows, action]
        pred = q.reshape(-1)[flat]
        loss, dq_sa = self._loss_and_grad(pred, target)
        dq = self._dq
        if dq.shape != q.shape:
            dq = self._dq = np.zeros_like(q)
        dq.fill(0)
        dq.reshape(-1)[flat] = dq_sa
        # every gradient into one vector; nothing needs dL/dobs
        self.q.backward(dq, cache, out=self._grad, input_grad=False)
        if self.config.max_grad_norm is None:
            self.optimizer.step(self._grad)  # checks the gradient is finite
        else:  # the norm is computed anyway: it rejects a NaN or inf
            _clip_norm([self._grad], self.config.max_grad_norm)
            self.optimizer._step_flat(self._grad)
        return loss

    def _loss_and_grad(self, pred: np.ndarray, target: np.ndarray) -> tuple:
        """``self._loss(pred, target)`` for a checked target: the same arithmetic
        without the input checks; a loss that is not finite goes through the
        checked function, which names a NaN or infinite ``pred``."""
        if self.config.loss == "huber":
            loss, d = _huber(pred - target, self.config.huber_delta)
        else:
            loss, d = _mse(pred - target)
        if not math.isfinite(loss):
            loss, d = self._loss(pred, target, *self._loss_args)
        return loss, d

    def _check_batch(self, obs: Any, action: Any, target: Any) -> tuple:
        """:meth:`fit`'s arguments checked, one ``isfinite`` pass each: obs a
        finite (batch, obs_dim) array, action integers in [0, n_actions), target a
        finite (batch,) array."""
        if not (
            type(obs) is np.ndarray
            and obs.dtype == self.dtype
            and obs.ndim == 2
            and obs.shape[1] == self.obs_dim
            and np.isfinite(obs).all()
        ):
            obs = check_array(obs, "obs", shape=(None, self.obs_dim), dtype=self.dtype)
        n = obs.shape[0]
        if n == 0:
            raise ValueError("obs must hold at least one transition, got 0")
        a = np.asarray(action)
        if a.shape != (n,) or a.dtype.kind not in "iu":
            raise ValueError(
                f"action must be {n} integers (one per row of obs), got "
                f"{a.dtype} of shape {a.shape}"
            )
        # one reduction: a negative int64 viewed as uint64 is larger than any n
        top = a.view(np.uint64).max() if a.dtype == np.int64 else None
        if (top is not None and top >= self.n_actions) or (
            top is None and (a.min() < 0 or a.max() >= self.n_actions)
        ):
            bad = int(a[(a < 0) | (a >= self.n_actions)][0])
            raise ValueError(f"action {bad} is out of range [0, {self.n_actions - 1}]")
        if not (
            type(target) is np.ndarray
            and target.dtype == self.dtype
            and target.shape == (n,)
            and np.isfinite(target).all()
        ):
            target = check_array(target, "target", shape=(n,), dtype=self.dtype)
        return obs, a, target

    def update_target(self) -> None:
        """Hard copy (``tau = 1``) or soft update of the target network."""
        if self.q_target is not self.q:
            self.q_target.load_state(self.q, tau=self.config.tau)


# --------------------------------------------------------------------------- loop

_PASS_THROUGH = ("TimeLimit", "OrderEnforcing", "PassiveEnvChecker")


def _fast_step(env: Any) -> tuple[Any, int | None]:
    """``env.unwrapped.step`` when every wrapper only checks or counts (then the
    time limit is applied by the caller), else ``env.step``; and the time limit."""
    spec = getattr(env, "spec", None)
    limit = getattr(spec, "max_episode_steps", None)
    w = env
    while hasattr(w, "env") and type(w).__name__ in _PASS_THROUGH:
        w = w.env
    if w is getattr(env, "unwrapped", None) and not hasattr(w, "env"):
        return w.step, limit
    return env.step, None


def train_dqn(
    env: Any,
    config: DQNConfig | None = None,
    seed: int = 0,
    *,
    on_solved: Callable[[DQNAgent], Any] | None = None,
) -> TrainingRun:
    """Train a DQN agent on ``env`` for at most ``config.total_steps`` env steps.

    Parameters
    ----------
    env : gymnasium.Env
        Flat Box observations, Discrete actions (CartPole-v1). Its time limit
        truncates episodes; truncated steps bootstrap.
    config : DQNConfig, optional
        Default: ``DQNConfig()``, the tuned settings for CartPole-v1.
    seed : int
        Seeds the network, the exploration, the replay sampling
        (``np.random.default_rng(seed)``) and the first ``env.reset(seed=seed)``;
        later training episodes continue the env's generator. The checks play a
        copy of ``env`` on :func:`rlbook.evaluation.check_seeds` ``(seed, k)``, so
        they never touch a training episode nor change the run. Same seed, same
        run. At most 999 (the protocol's disjoint seed ranges).
    on_solved : callable, optional
        None (default): the first passing check ends the run. Otherwise
        ``on_solved(agent)`` is called at the first passing check and training goes
        on, with no more checks, to ``total_steps``: one run gives both the
        early-stop view and the fixed-budget view (the checks do not change
        training, so the rest is exactly the run without an early stop).

    Returns
    -------
    rlbook.rollout.TrainingRun
        ``run.agent`` (a :class:`DQNAgent`) and ``run.history``: one row per
        training episode with the shared columns (episode, step, return, length,
        terminated) and :data:`EXTRA_COLUMNS`; ``step`` is
        the cumulative env steps at the episode's end, ``epsilon`` the ε at its
        end, ``loss`` the mean loss of its gradient steps (NaN before learning
        starts). ``run.history.attrs`` holds ``stopped_early`` (bool: a check
        passed), ``env_steps`` (training), ``eval_steps`` (check episodes),
        ``total_env_steps`` (both), ``stop_env_steps`` and ``stop_eval_steps``
        (the counts at the passing check; None if none passed),
        ``early_stop_checks`` and ``wall_s``.

    Examples
    --------
    >>> import gymnasium as gym
    >>> cfg = DQNConfig(total_steps=300, learning_starts=100, early_stop_return=None)
    >>> run = train_dqn(gym.make("CartPole-v1"), cfg, seed=0)
    >>> run.history.columns.tolist()
    ['episode', 'step', 'return', 'length', 'terminated', 'epsilon', 'loss']
    >>> int(run.history["step"].iloc[-1]) <= 300
    True
    """
    # -- seeding, sizes, networks, buffer
    config, seed = check_config(config, DQNConfig), check_seed(seed)
    start = time.perf_counter()
    rng = np.random.default_rng(seed)
    obs_dim, n_actions = check_feature_env(env)
    agent = DQNAgent(obs_dim, n_actions, config, rng=rng)
    buffer = ReplayBuffer(config.buffer_size, obs_dim, rng=rng, dtype=agent.dtype)
    stop = _EarlyStop(config, env, seed)
    step, time_limit = _fast_step(env)
    gamma = config.gamma

    rows: list[tuple] = []
    ep_return, ep_len, ep_losses = 0.0, 0, []
    s, _ = env.reset(seed=seed)
    for t in range(1, config.total_steps + 1):
        # -- act and store the transition
        a = agent.choose_action(s)
        s2, r, terminated, truncated, _ = step(a)
        ep_return += float(r)
        ep_len += 1
        if time_limit is not None and ep_len >= time_limit and not terminated:
            truncated = True
        buffer.add(s, a, r, s2, terminated, truncated)
        s = s2

        # -- learn: a gradient step towards the TD target
        if t > config.learning_starts and t % config.train_every == 0:
            for b in _batches(buffer, config):
                q_next = agent.next_q(b.next_obs)  # max_a' Qbar(s', a') (or Double)
                target = b.reward + gamma * (1.0 - b.terminated) * q_next
                ep_losses.append(agent.fit(b.obs, b.action, target))
        if t % config.target_update_every == 0:
            agent.update_target()

        # -- end of an episode: log it, maybe check and stop, reset
        if terminated or truncated:
            loss = float(np.mean(ep_losses)) if ep_losses else float("nan")
            rows.append((ep_return, ep_len, bool(terminated), agent.epsilon, loss))
            if stop.passed(agent, t) and on_solved is None:
                break
            if stop.stop_t == t and on_solved is not None:
                on_solved(agent)
            ep_return, ep_len, ep_losses = 0.0, 0, []
            s, _ = env.reset()

    history = _history(rows)
    history.attrs.update(stop.counts(t), wall_s=time.perf_counter() - start)
    return TrainingRun(agent, history)


def _batches(buffer: ReplayBuffer, config: DQNConfig):
    """The ``gradient_steps`` batches of one burst.

    With replay: ``batch_size`` transitions drawn uniformly from the buffer for
    each. Without: the burst's fresh transitions (the last ``train_every``) in
    the order they happened, one consecutive slice of ``batch_size`` per gradient
    step, pass after pass (256 fresh, 64 a batch: slices 0-63, 64-127, ..., then
    0-63 again). Both make the same gradient steps on batches of the same size, and
    both train on every transition ``gradient_steps * batch_size / train_every``
    times on average (32); what differs is which transitions share a batch."""
    n, k = config.gradient_steps, config.batch_size
    if config.replay:
        for _ in range(n):
            yield buffer.sample(k)
        return
    fresh = min(config.train_every, len(buffer))
    first = buffer.pos - fresh
    width = np.arange(min(k, fresh))
    for j in range(n):
        yield buffer._take((first + (j * k + width) % fresh) % buffer.capacity)


def _history(rows: list[tuple]) -> pd.DataFrame:
    """The shared history from ``(return, length, terminated, epsilon, loss)``
    rows, one per episode."""
    returns, lengths, ended, epsilons, losses = (
        (list(c) for c in zip(*rows, strict=True)) if rows else ([],) * 5
    )
    return make_history(returns, lengths, ended, epsilon=epsilons, loss=losses)


class _EarlyStop:
    """The early-stop checks of one run: when they are due, what they cost, the
    step of the first that passed."""

    def __init__(self, config: DQNConfig, env: Any, seed: int) -> None:
        self.config, self.seed = config, seed
        on = config.early_stop_return is not None
        self.env = copy.deepcopy(env) if on else None
        self.bound = return_bound(env)
        self.n_checks, self.last, self.eval_steps = 0, 0, 0
        self.stop_t: int | None = None
        self.stop_eval_steps: int | None = None

    def passed(self, agent: DQNAgent, t: int) -> bool:
        """At the end of an episode at env step ``t``: run the check if one is due
        (learning started, ``early_stop_every`` steps since the last, none passed
        yet); True when it passes."""
        cfg = self.config
        if (
            self.env is None
            or self.stop_t is not None
            or t <= cfg.learning_starts
            or t - self.last < cfg.early_stop_every
        ):
            return False
        seeds = check_seeds(self.seed, self.n_checks, cfg.early_stop_episodes)
        self.n_checks, self.last = self.n_checks + 1, t
        ev = solved_check(
            agent, self.env, seeds, cfg.early_stop_return, max_return=self.bound
        )
        self.eval_steps += ev.steps
        agent.eval_steps += ev.steps
        if not ev.solved(cfg.early_stop_return, cfg.early_stop_episodes):
            return False
        self.stop_t, self.stop_eval_steps = t, self.eval_steps
        return True

    def counts(self, t: int) -> dict[str, Any]:
        """The step counts of a run that ended at env step ``t``."""
        return {
            "stopped_early": self.stop_t is not None,
            "env_steps": int(t),
            "eval_steps": int(self.eval_steps),
            "total_env_steps": int(t) + int(self.eval_steps),
            "stop_env_steps": self.stop_t,
            "stop_eval_steps": self.stop_eval_steps,
            "early_stop_checks": self.n_checks,
        }
