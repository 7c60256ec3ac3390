"""What every learner shares: the agent protocol, the episode loop, the result type
(chapters 1 and 4-9).

An *agent* is anything with ``greedy_action(state) -> action`` (and, to run it with
exploration, ``choose_action(state) -> action``): the :class:`Agent` protocol. The
tabular agents of :mod:`rlbook.tabular`, a fixed policy (:class:`PolicyAgent`), the
DQN agent of :mod:`rlbook.dqn` and the policy-gradient agents of :mod:`rlbook.pg`
all are. Nothing is learned here.

Every training function returns a :class:`TrainingRun` ``(agent, history)``, whose
``history`` is a DataFrame with one row per episode and at least the columns
:data:`HISTORY_COLUMNS` (``episode, step, return, length, terminated``; ``step`` is
the cumulative number of environment steps at the episode's end), so one plotting
helper and :func:`train_seeds` serve every learner.

Seeding: episode ``i`` of :func:`evaluate` starts from ``env.reset(seed=seed + i)``, so
two agents evaluated with the same ``seed`` meet the same start states and the same
environment randomness as long as they act alike.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any, NamedTuple, Protocol

import numpy as np
import pandas as pd

from rlbook._parallel import parallel_map
from rlbook._validate import check_index, check_int, check_seed

__all__ = [
    "HISTORY_COLUMNS",
    "Agent",
    "EpisodeResult",
    "FastStep",
    "PolicyAgent",
    "SeedRuns",
    "TrainingRun",
    "evaluate",
    "fast_step",
    "make_history",
    "run_episode",
    "train_seeds",
]

#: the columns every training history has, in this order (learners add their own)
HISTORY_COLUMNS = ("episode", "step", "return", "length", "terminated")


class Agent(Protocol):
    """What :func:`run_episode` and :func:`evaluate` need of an agent.

    ``greedy_action`` is the learned policy without exploration (deterministic: it
    draws no random numbers, so evaluating an agent never changes its training);
    ``choose_action`` is the behaviour policy used while learning.
    """

    def greedy_action(self, state: Any) -> Any: ...

    def choose_action(self, state: Any) -> Any: ...


class PolicyAgent:
    """A fixed deterministic tabular policy dressed as an :class:`Agent`, so
    :func:`run_episode` can run it (chapter 1's robot, chapter 4's DP optimum).

    Parameters
    ----------
    policy : array_like of int, shape (S,)
        ``policy[s]`` is the action in state ``s``.

    Raises
    ------
    ValueError
        ``policy`` not a 1-D array of ints, or any entry negative (actions are
        ``0 .. A-1``); :meth:`greedy_action` for a state out of range. An action
        too large for the environment is caught by :func:`run_episode`, which checks
        every action against ``env.action_space``.

    Examples
    --------
    >>> PolicyAgent([1, 0, 2]).greedy_action(2)
    2
    """

    def __init__(self, policy: Any) -> None:
        pi = np.asarray(policy)
        if pi.ndim != 1 or not np.issubdtype(pi.dtype, np.integer):
            raise ValueError(f"policy must be a 1-D array of int actions, got {pi!r}")
        if pi.size and pi.min() < 0:
            s = int(np.flatnonzero(pi < 0)[0])
            raise ValueError(f"policy[{s}] = {int(pi[s])} is not an action (< 0)")
        self.policy = pi.copy()
        self._list = pi.tolist()

    def greedy_action(self, state: int) -> int:
        """``policy[state]``."""
        return self._list[check_index(state, len(self._list), "state")]

    choose_action = greedy_action


#: step cap for environments without a time limit (CliffWalking has none)
DEFAULT_MAX_STEPS = 10_000


class EpisodeResult(NamedTuple):
    """What :func:`run_episode` returns.

    Attributes
    ----------
    episode_return : float
        Undiscounted sum of the rewards, :math:`\\sum_t r_{t+1}`.
    length : int
        Number of steps taken.
    terminated : bool
        The environment ended the episode (goal, hole...).
    truncated : bool
        A time limit ended it (the environment's or ``max_steps``).
    states : list or None
        The observations ``s_0, s_1, ..., s_T`` when asked for with
        ``record_states=True``.
    """

    episode_return: float
    length: int
    terminated: bool
    truncated: bool
    states: list | None = None


def _max_steps(env: Any, max_steps: int | None) -> int:
    if max_steps is not None:
        return check_int(max_steps, "max_steps", low=1)
    spec = getattr(env, "spec", None)
    limit = getattr(spec, "max_episode_steps", None)
    return DEFAULT_MAX_STEPS if limit is None else int(limit)


def _action_checker(env: Any) -> Any:
    """A function ``(a, s, t) -> a`` raising ValueError when action ``a`` (chosen
    in state ``s`` at step ``t``) is not in ``env.action_space``; a fast path for
    ``Discrete`` spaces and Python ints."""
    space = getattr(env, "action_space", None)
    if space is None:
        return lambda a, s, t: a
    n, start = getattr(space, "n", None), getattr(space, "start", None)
    lo = int(start) if start is not None else 0
    hi = lo + int(n) if n is not None else None

    def check(a: Any, s: Any, t: int) -> Any:
        if hi is not None and type(a) is int and lo <= a < hi:
            return a
        if not space.contains(a):
            raise ValueError(
                f"the agent's action {a!r} (state {s!r}, step {t}) is not in "
                f"env.action_space {space}"
            )
        return a

    return check


def _plain_stack(env: Any) -> tuple[Any, int | None] | None:
    """The base env and the time limit when ``env`` is the plain stack
    ``gym.make`` builds (at most one each of Gymnasium's own ``TimeLimit``,
    ``OrderEnforcing`` and ``PassiveEnvChecker``, exactly those classes, around
    the base env); None for anything else."""
    from gymnasium.wrappers import OrderEnforcing, PassiveEnvChecker, TimeLimit

    plain = (TimeLimit, OrderEnforcing, PassiveEnvChecker)
    seen: list[type] = []
    w, limit = env, None
    while type(w) in plain and type(w) not in seen:
        seen.append(type(w))
        if type(w) is TimeLimit:
            limit = int(w._max_episode_steps)
        w = w.env
    if hasattr(w, "env") or w is not getattr(env, "unwrapped", None):
        return None  # another wrapper, a repeated one, or no Gymnasium env
    return w, limit


def fast_step(env: Any) -> tuple[Callable[[Any], tuple], int | None]:
    """``(step, limit)``: the base env's ``step`` and the ``TimeLimit`` the caller
    must apply, when ``env`` is a plain ``gym.make`` stack (see :class:`FastStep`);
    else ``(env.step, None)``, the whole stack, which applies its own limit."""
    stack = _plain_stack(env)
    if stack is None:
        return env.step, None
    return stack[0].step, stack[1]


class FastStep:
    """``env`` stepped without the per-step work of the wrappers ``gym.make``
    adds, with exactly the same results.

    ``gym.make("CartPole-v1")`` is ``TimeLimit(OrderEnforcing(PassiveEnvChecker(
    CartPoleEnv)))``: the checker validates the first step only, the order
    check only guards against stepping before a reset, and the time limit counts
    steps. When ``env`` is that plain stack (Gymnasium's own wrapper classes, each
    at most once, nothing else), :meth:`step` calls the base env's ``step``
    directly and applies the time limit here exactly as ``TimeLimit`` does
    (``truncated = True`` once the episode's ``limit``-th step is taken, whether
    or not it also terminated). Any other env is stepped through ``env.step``.
    :meth:`reset` always goes through the whole stack.

    After stepping this way the ``TimeLimit`` wrapper's own counter has not
    moved: reset ``env`` before stepping it directly again.

    Attributes
    ----------
    env : gymnasium.Env
    fast : bool
        True when the wrappers are skipped.
    limit : int or None
        The time limit applied here (None when there is none or ``fast`` is
        False).
    elapsed : int
        Steps since the last :meth:`reset`.

    Examples
    --------
    >>> import gymnasium as gym
    >>> env = FastStep(gym.make("CartPole-v1", max_episode_steps=3))
    >>> _ = env.reset(seed=0)
    >>> [env.step(0)[3] for _ in range(3)], env.fast, env.limit
    ([False, False, True], True, 3)
    """

    def __init__(self, env: Any) -> None:
        self.env = env
        self.fast = _plain_stack(env) is not None
        self._step, self.limit = fast_step(env)
        self.elapsed = 0

    @property
    def spec(self) -> Any:
        """``env.spec``."""
        return getattr(self.env, "spec", None)

    @property
    def action_space(self) -> Any:
        """``env.action_space``."""
        return getattr(self.env, "action_space", None)

    def reset(self, **kwargs: Any) -> tuple:
        """``env.reset(**kwargs)`` through the whole stack; restarts the count."""
        self.elapsed = 0
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> tuple:
        """``(obs, reward, terminated, truncated, info)``, as ``env.step(action)``."""
        obs, reward, terminated, truncated, info = self._step(action)
        self.elapsed += 1
        if self.limit is not None and self.elapsed >= self.limit:
            truncated = True
        return obs, reward, terminated, truncated, info


def run_episode(
    agent: Any,
    env: Any,
    seed: int | None,
    greedy: bool = True,
    max_steps: int | None = None,
    *,
    record_states: bool = False,
) -> EpisodeResult:
    """Run one episode of ``agent`` in ``env`` without learning.

    Parameters
    ----------
    agent : object
        Has ``greedy_action(state)``; with ``greedy=False`` also ``choose_action``.
    env : gymnasium.Env
    seed : int or None
        Passed to ``env.reset(seed=seed)``; None continues the env's generator.
    greedy : bool
        Act with ``greedy_action`` (True) or ``choose_action`` (False).
    max_steps : int, optional
        Stop (as truncated) after this many steps. Default: the env's own
        ``spec.max_episode_steps``, or 10 000 when it has none, so a greedy policy
        that walks into a wall forever still returns.
    record_states : bool
        Also return the visited observations.

    Returns
    -------
    EpisodeResult
        ``(episode_return, length, terminated, truncated, states)``.

    Raises
    ------
    ValueError
        An agent without the needed method, a bad ``seed`` or ``max_steps``, or an
        action the agent returns that is not in ``env.action_space`` (named, with
        the state it was chosen in).

    Examples
    --------
    CliffWalking, always RIGHT: every step falls off the cliff (-100) and back to
    the start, so only the step cap ends the episode.

    >>> import gymnasium as gym
        >>> right = PolicyAgent([1] * 48)
    >>> res = run_episode(right, gym.make("CliffWalking-v1"), seed=0, max_steps=5)
    >>> res.episode_return, res.length, res.terminated, res.truncated
    (-500.0, 5, False, True)
    """
    name = "greedy_action" if greedy else "choose_action"
    act = getattr(agent, name, None)
    if not callable(act):
        raise ValueError(f"agent must have a {name}(state) method")
    if seed is not None:
        seed = check_seed(seed)
    limit = _max_steps(env, max_steps)
    check = _action_checker(env)
    s, _ = env.reset(seed=seed)
    states = [s] if record_states else None
    total, t = 0.0, 0
    terminated = truncated = False
    while not (terminated or truncated):
        a = check(act(s), s, t)
        s, r, terminated, truncated, _ = env.step(a)
        total += float(r)
        t += 1
        if record_states:
            states.append(s)
        if t >= limit and not terminated:
            truncated = True
    return EpisodeResult(float(total), t, bool(terminated), bool(truncated), states)


def evaluate(
    agent: Any,
    env: Any,
    episodes: int = 20,
    seed: int = 0,
    *,
    max_steps: int | None = None,
) -> float:
    """Mean undiscounted return of ``agent.greedy_action`` over ``episodes`` episodes.

    Episode ``i`` starts from ``env.reset(seed=seed + i)``.

    Parameters
    ----------
    agent : object with ``greedy_action(state)``
    env : gymnasium.Env
    episodes : int
        Number of episodes (>= 1).
    seed : int
        Seed of the first episode.
    max_steps : int, optional
        Per-episode cap, as in :func:`run_episode`.

    Returns
    -------
    float

    Examples
    --------
    >>> import gymnasium as gym
        >>> env = gym.make("FrozenLake-v1", is_slippery=False)
    >>> path = PolicyAgent([2, 2, 1, 0, 1, 0, 1, 0, 2, 2, 1, 0, 0, 2, 2, 0])
    >>> evaluate(path, env, episodes=3)       # RIGHT, RIGHT, DOWN ... to the goal
    1.0
    """
    episodes = check_int(episodes, "episodes", low=1)
    seed = check_seed(seed)
    total = 0.0
    for i in range(episodes):
        total += run_episode(agent, env, seed + i, True, max_steps).episode_return
    return total / episodes


# ------------------------------------------------------------ training results
def make_history(
    returns: Sequence[float],
    lengths: Sequence[int],
    terminated: Sequence[bool],
    **extra: Sequence[Any],
) -> pd.DataFrame:
    """The per-episode history every training function returns.

    Parameters
    ----------
    returns, lengths, terminated : sequences, one entry per episode
        Undiscounted return, number of steps, and whether the environment ended the
        episode (False: truncated by a time limit or a step cap).
    **extra : sequences of the same length
        Learner-specific columns (``epsilon``, ``loss`` ...), appended in order.

    Returns
    -------
    pandas.DataFrame
        Columns :data:`HISTORY_COLUMNS` then ``extra``: ``episode`` counts from 0 and
        ``step`` is the cumulative number of environment steps at each episode's end.

    Raises
    ------
    ValueError
        Columns of different lengths, a negative length, or an extra column that
        reuses a shared name.

    Examples
    --------
    >>> h = make_history([1.0, 3.0], [1, 3], [True, False], epsilon=[0.5, 0.25])
    >>> h.columns.tolist(), h["step"].tolist()
    (['episode', 'step', 'return', 'length', 'terminated', 'epsilon'], [1, 4])
    """
    lengths_arr = np.asarray(lengths, dtype=np.int64)
    n = lengths_arr.size
    for name in extra:
        if name in HISTORY_COLUMNS:
            raise ValueError(f"extra column {name!r} clashes with a shared column")
    for name, col in {"returns": returns, "terminated": terminated, **extra}.items():
        if len(col) != n:
            raise ValueError(
                f"{name} has {len(col)} entries but lengths has {n}: one per episode"
            )
    if n and lengths_arr.min() < 0:
        raise ValueError(f"lengths must be >= 0, got {int(lengths_arr.min())}")
    frame = {
        "episode": np.arange(n, dtype=np.int64),
        "step": np.cumsum(lengths_arr),
        "return": np.asarray(returns, dtype=float),
        "length": lengths_arr,
        "terminated": np.asarray(terminated, dtype=bool),
    }
    frame.update({k: np.asarray(v) for k, v in extra.items()})
    return pd.DataFrame(frame)


def _check_history(history: Any) -> pd.DataFrame:
    if not isinstance(history, pd.DataFrame):
        raise ValueError(
            f"history must be a pandas DataFrame, got {type(history).__name__}"
        )
    missing = [c for c in HISTORY_COLUMNS if c not in history.columns]
    if missing:
        raise ValueError(
            f"history lacks the column(s) {', '.join(missing)}; every history has "
            f"{', '.join(HISTORY_COLUMNS)} (use rlbook.rollout.make_history)"
        )
    return history


@dataclass(frozen=True)
class TrainingRun:
    """What every training function returns (chapters 4-9).

    Attributes
    ----------
    agent : Agent
        The trained agent (``greedy_action`` / ``choose_action``).
    history : pandas.DataFrame
        One row per episode: ``episode, step, return, length, terminated`` and the
        learner's own columns (:func:`make_history`).

    Examples
    --------
    >>> run = TrainingRun(PolicyAgent([0]), make_history([1.0], [1], [True]))
    >>> run.episodes, run.total_steps
    (1, 1)
    """

    agent: Any
    history: pd.DataFrame

    def __post_init__(self) -> None:
        _check_history(self.history)

    @property
    def episodes(self) -> int:
        """Number of training episodes."""
        return len(self.history)

    @property
    def total_steps(self) -> int:
        """Environment steps taken in training."""
        return int(self.history["step"].iloc[-1]) if len(self.history) else 0


@dataclass(frozen=True)
class SeedRuns:
    """What :func:`train_seeds` returns: one :class:`TrainingRun` per seed.

    Attributes
    ----------
    seeds : tuple of int
    runs : tuple of TrainingRun
        ``runs[i]`` was trained with ``seeds[i]``.
    """

    seeds: tuple[int, ...]
    runs: tuple[TrainingRun, ...]

    @property
    def agents(self) -> list[Any]:
        """The trained agents, in seed order."""
        return [run.agent for run in self.runs]

    @property
    def history(self) -> pd.DataFrame:
        """All histories stacked, with a leading ``seed`` column."""
        frames = [
            run.history.assign(seed=seed)[["seed", *run.history.columns]]
            for seed, run in zip(self.seeds, self.runs, strict=False)
        ]
        return pd.concat(frames, ignore_index=True)

    def curve(self, column: str = "return") -> np.ndarray:
        """Mean of ``column`` over the seeds, per episode, over the episodes every
        run has: shape ``(min episodes,)``."""
        n = min(run.episodes for run in self.runs)
        return np.mean([run.history[column].to_numpy()[:n] for run in self.runs], 0)


def _train_one(
    train_fn: Callable[..., TrainingRun],
    make_env: Callable[[], Any],
    seed: int,
    kwargs: dict[str, Any],
) -> TrainingRun:
    run = train_fn(make_env(), seed=seed, **kwargs)
    if not isinstance(run, TrainingRun):
        raise ValueError(
            f"train_fn must return a TrainingRun, got {type(run).__name__}"
        )
    return run


def train_seeds(
    train_fn: Callable[..., TrainingRun],
    make_env: Callable[[], Any],
    seeds: Iterable[int],
    *,
    workers: int = 1,
    **kwargs: Any,
) -> SeedRuns:
    """Independent training runs, one per seed, of any learner.

    Run ``i`` calls ``train_fn(make_env(), seed=seeds[i], **kwargs)``: a fresh
    environment per run, so runs share no state.

    Parameters
    ----------
    train_fn : callable
        A training function returning a :class:`TrainingRun`
        (:func:`rlbook.tabular.train`, :func:`rlbook.dqn.train_dqn`,
        :func:`rlbook.pg.train_reinforce` ...).
    make_env : callable
        ``make_env() -> gymnasium.Env``.
    seeds : iterable of int
        Distinct seeds >= 0.
    workers : int
        Processes to use (1: in this process). With more, ``train_fn``,
        ``make_env`` and ``kwargs`` must be picklable (module-level functions,
        ``functools.partial``); Ctrl-C stops the workers at once.
    **kwargs
        Passed to ``train_fn``.

    Returns
    -------
    SeedRuns

    Raises
    ------
    ValueError
        ``train_fn`` or ``make_env`` not callable, ``seeds`` not an iterable of
        ints (a bare int, None or a string), no seeds, repeated or negative seeds,
        ``workers`` < 1, or a ``train_fn`` that does not return a TrainingRun.

    Examples
    --------
    >>> import gymnasium as gym
    >>> from rlbook.tabular import SarsaAgent, train
    >>> res = train_seeds(train, lambda: gym.make("CliffWalking-v1"), [0, 1],
    ...                   agent=lambda s: SarsaAgent(48, 4, alpha=0.5, seed=s),
    ...                   episodes=5)
    >>> res.history.shape[0], len(res.agents), res.curve().shape
    (10, 2, (5,))
    """
    if isinstance(seeds, (str, bytes, Mapping)) or not isinstance(seeds, Iterable):
        raise ValueError(
            f"seeds must be a list (or range) of ints >= 0, got {seeds!r}; for one "
            "seed s pass [s]"
        )
    seeds = [check_seed(s, f"seeds[{i}]") for i, s in enumerate(seeds)]
    if not seeds:
        raise ValueError("seeds must hold at least one seed")
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must be distinct, got {seeds}")
    for name, fn in (("train_fn", train_fn), ("make_env", make_env)):
        if not callable(fn):
            raise ValueError(f"{name} must be callable, got {fn!r}")
    one = partial(_train_one, train_fn, make_env, kwargs=kwargs)
    runs = parallel_map(one, [{"seed": s} for s in seeds], workers=workers)
    return SeedRuns(tuple(seeds), tuple(runs))
