"""The evaluation protocol every learning result uses (chapters 5-9).

One protocol, defined once:

- **Greedy episodes.** An agent is evaluated by its ``greedy_action``, with no
  exploration and no learning.
- **Disjoint seeds.** Training episodes use seeds below :data:`CHECK_SEED`; the
  early-stop checks of run seed ``s`` use :func:`check_seeds` (from
  :data:`CHECK_SEED`), its final evaluation :func:`eval_seeds` (from
  :data:`EVAL_SEED`). The three ranges never meet, so no evaluation replays an
  episode the agent trained on or was stopped on.
- **Solved.** CartPole-v1 counts as solved at a mean greedy return of at least
  :data:`SOLVED_RETURN` (475) over :data:`SOLVED_EPISODES` (100) episodes.
- **A check is the same test.** An early-stop check (:func:`solved_check`) plays
  up to 100 greedy episodes on its own seeds and passes when their mean is at least
  475; it gives up as soon as the mean can no longer reach 475, and every step it
  played is counted.
- **Intervals over seeds.** A result over runs is a median or interquartile mean
  (:func:`iqm`) with a 95% percentile-bootstrap interval
  (:func:`bootstrap_interval`, as rliable reports them).
- **Cheap, not different.** Episodes are played without the per-step work of
  ``gym.make``'s wrappers (:class:`rlbook.rollout.FastStep`) and, for an agent
  with a batched ``greedy_actions(states)``, side by side on copies of the env
  with one batched greedy decision per step (:data:`LANES` at a time); what is
  reported is exactly what the one-episode-after-another protocol gives: the same
  returns, lengths, verdicts and counted steps.
- **Every step counts.** An :class:`Evaluation` carries the number of environment
  steps its episodes took, so a run reports ``env_steps`` (training),
  ``eval_steps`` (every check and evaluation episode) and ``total_env_steps``
  (both).
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from rlbook._validate import check_int, check_seed
from rlbook.rollout import (
    FastStep,
    _action_checker,
    _max_steps,
    _plain_stack,
    fast_step,
    run_episode,
)

__all__ = [
    "CHECK_SEED",
    "EVAL_SEED",
    "LANES",
    "MAX_CHECKS",
    "MAX_RUN_SEED",
    "SEEDS_PER_CHECK",
    "SOLVED_EPISODES",
    "SOLVED_RETURN",
    "Evaluation",
    "check_seeds",
    "eval_seeds",
    "bootstrap_interval",
    "evaluate_greedy",
    "iqm",
    "return_bound",
    "solved_check",
]

#: CartPole-v1 is solved at a mean greedy return >= 475 ...
SOLVED_RETURN = 475.0
#: ... over 100 evaluation episodes
SOLVED_EPISODES = 100
#: first seed of the early-stop checks; training episodes use seeds below it
CHECK_SEED = 500_000
#: run seeds 0 .. MAX_RUN_SEED - 1 have disjoint check and evaluation seeds
MAX_RUN_SEED = 1_000
#: room for each check's episodes: check k of a run uses at most this many seeds
SEEDS_PER_CHECK = 1_000
#: checks one run may make
MAX_CHECKS = 10_000
#: episodes an evaluation plays side by side (agents with ``greedy_actions``);
#: it starts with 4 and runs at most 4 + twice the episodes already handed over
#: in seed order ahead, so a check that gives up early plays few episodes in vain
LANES = 32
_SEEDS_PER_RUN = SEEDS_PER_CHECK * MAX_CHECKS
#: first seed of the final evaluations (after every check seed of every run)
EVAL_SEED = CHECK_SEED + MAX_RUN_SEED * _SEEDS_PER_RUN
_EVALS_PER_RUN = 10_000
#: the run seeds the learners' defaults were tuned on; seeds from 5 on are held out
TUNING_SEEDS = range(5)
#: one row per run of a learner experiment (``data/dqn_summary.csv``,
#: ``data/pg_summary.csv``), the two views of :func:`two_views`
RUN_COLUMNS = (
    "variant",
    "seed",
    "held_out",
    "stopped",
    "env_steps",
    "check_steps",
    "eval_steps",
    "total_env_steps",
    "stop_eval_return",
    "solved_stop",
    "final_env_steps",
    "final_eval_steps",
    "final_total_env_steps",
    "final_eval_return",
    "solved_final",
)


def _run_seed(seed: Any) -> int:
    seed = check_seed(seed)
    if seed >= MAX_RUN_SEED:
        raise ValueError(
            f"seed must be below {MAX_RUN_SEED} (disjoint evaluation seeds), got {seed}"
        )
    return seed


def check_seeds(seed: int, k: int, episodes: int = SOLVED_EPISODES) -> range:
    """Episode seeds of the ``k``-th early-stop check (k = 0, 1, ...) of run ``seed``.

    Each check plays new episodes: checks of one run never share a seed, nor do
    two runs, nor do checks and final evaluations.

    Examples
    --------
    >>> check_seeds(0, 0, 3), check_seeds(0, 1, 3)
    (range(500000, 500003), range(501000, 501003))
    >>> check_seeds(1, 0, 2)[0] - CHECK_SEED
    10000000
    """
    seed = _run_seed(seed)
    episodes = check_int(episodes, "episodes", low=1, high=SEEDS_PER_CHECK)
    k = check_int(k, "k", low=0, high=MAX_CHECKS - 1)
    start = CHECK_SEED + _SEEDS_PER_RUN * seed + SEEDS_PER_CHECK * k
    return range(start, start + episodes)


def eval_seeds(seed: int, episodes: int = SOLVED_EPISODES) -> range:
    """Episode seeds of the final evaluation of run ``seed``: disjoint from every
    training episode, every check and every other run's evaluation.

    Examples
    --------
    >>> eval_seeds(0, 3)
    range(10000500000, 10000500003)
    >>> eval_seeds(2, 1)[0] - EVAL_SEED
    20000
    """
    seed = _run_seed(seed)
    episodes = check_int(episodes, "episodes", low=1, high=_EVALS_PER_RUN)
    start = EVAL_SEED + _EVALS_PER_RUN * seed
    return range(start, start + episodes)


@dataclass(frozen=True)
class Evaluation:
    """Greedy evaluation episodes: their returns and lengths.

    Attributes
    ----------
    returns : ndarray of float, one per episode (undiscounted)
    lengths : ndarray of int, one per episode (environment steps)
    """

    returns: np.ndarray
    lengths: np.ndarray

    @property
    def episodes(self) -> int:
        """Number of episodes played."""
        return int(self.returns.size)

    @property
    def mean_return(self) -> float:
        """Mean return over the episodes."""
        return float(self.returns.mean())

    @property
    def steps(self) -> int:
        """Environment steps the evaluation took (they count towards a run's cost)."""
        return int(self.lengths.sum())

    def solved(
        self, score: float = SOLVED_RETURN, episodes: int = SOLVED_EPISODES
    ) -> bool:
        """True when at least ``episodes`` episodes were played and their mean
        return is at least ``score`` (CartPole-v1: 475 over 100)."""
        return self.episodes >= episodes and self.mean_return >= score


def evaluate_greedy(agent: Any, env: Any, seeds: Any, *, max_steps: int | None = None):
    """Play one greedy episode of ``agent`` from ``env.reset(seed=s)`` for each ``s``
    in ``seeds`` (e.g. :func:`eval_seeds`), learning nothing.

    Returns
    -------
    Evaluation
        The returns and lengths; ``.steps`` is what the evaluation cost.

    Examples
    --------
    >>> import gymnasium as gym
    >>> from rlbook.rollout import PolicyAgent
    >>> env = gym.make("FrozenLake-v1", is_slippery=False)
    >>> path = PolicyAgent([2, 2, 1, 0, 1, 0, 1, 0, 2, 2, 1, 0, 0, 2, 2, 0])
    >>> ev = evaluate_greedy(path, env, eval_seeds(0, 3))
    >>> ev.mean_return, ev.steps
    (1.0, 18)
    """
    seeds = [check_seed(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds must hold at least one episode seed")
    returns, lengths = _play_episodes(agent, env, seeds, max_steps)
    return Evaluation(np.asarray(returns, dtype=float), np.asarray(lengths, np.int64))


def return_bound(env: Any) -> float | None:
    """An upper bound on one episode's return in ``env``, or None when unknown.

    CartPole pays 1 per step, so its return is at most its time limit
    (``spec.max_episode_steps``, 500 for CartPole-v1); for other environments no
    bound is assumed.
    """
    spec = getattr(env, "spec", None)
    limit = getattr(spec, "max_episode_steps", None)
    if limit is not None and "CartPole" in str(getattr(spec, "id", "")):
        return float(limit)
    return None


def solved_check(
    agent: Any,
    env: Any,
    seeds: Any,
    score: float = SOLVED_RETURN,
    *,
    max_return: float | None = None,
) -> Evaluation:
    """The early-stop check: greedy episodes on ``seeds`` (e.g. :func:`check_seeds`)
    until their mean return is certain to reach ``score`` or to miss it.

    With ``max_return`` (an upper bound on one episode's return,
    :func:`return_bound`) the check stops at the first episode after which even
    ``max_return`` on every remaining seed would leave the mean below ``score``: a
    failing policy costs a few episodes, not 100. The verdict is the same as playing
    every seed: ``.solved(score, len(seeds))`` is True exactly when the mean over
    all of them is at least ``score``.

    Returns
    -------
    Evaluation
        The episodes played (fewer than ``len(seeds)`` when it gave up).

    Examples
    --------
    >>> import gymnasium as gym
    >>> class Left:                       # always push left: falls in about 10 steps
    ...     def greedy_action(self, state):
    ...         return 0
    >>> env = gym.make("CartPole-v1")
    >>> ev = solved_check(Left(), env, check_seeds(0, 0), max_return=500)
    >>> ev.episodes, ev.solved()  # after 6 episodes a mean of 475 is out of reach
    (6, False)
    """
    seeds = [check_seed(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds must hold at least one episode seed")
    need, n = float(score) * len(seeds), len(seeds)

    def out_of_reach(returns: list[float]) -> bool:  # after episode len(returns)
        left = n - len(returns)
        return sum(returns) + left * max_return < need

    give_up = None if max_return is None else out_of_reach
    returns, lengths = _play_episodes(agent, env, seeds, None, give_up)
    return Evaluation(np.asarray(returns, dtype=float), np.asarray(lengths, np.int64))


# ------------------------------------------------------------ playing the episodes
def _play_episodes(
    agent: Any,
    env: Any,
    seeds: list[int],
    max_steps: int | None = None,
    give_up: Callable[[list[float]], bool] | None = None,
) -> tuple[list[float], list[int]]:
    """Returns and lengths of greedy episodes from ``env.reset(seed=s)``, one per
    seed in order, as :func:`rlbook.rollout.run_episode` plays them; after
    episode ``i`` stop when ``give_up(returns of episodes 0..i)`` is True.

    One after another on ``env`` (with :class:`rlbook.rollout.FastStep`), or in
    lockstep (:class:`_Lockstep`) when that cannot change anything: the agent
    decides a batch with ``greedy_actions`` and the env is a plain ``gym.make``
    stack around one of Gymnasium's classic-control or toy-text environments
    without rendering, whose episode from ``reset(seed=s)`` depends on ``s``
    only."""
    if _lockstep_ok(agent, env):
        return _Lockstep(agent, env, seeds, max_steps).play(give_up)
    stepper = FastStep(env)
    returns: list[float] = []
    lengths: list[int] = []
    for s in seeds:
        res = run_episode(agent, stepper, s, True, max_steps)
        returns.append(res.episode_return)
        lengths.append(res.length)
        if give_up is not None and give_up(returns):
            break
    return returns, lengths


def _lockstep_ok(agent: Any, env: Any) -> bool:
    if not callable(getattr(agent, "greedy_actions", None)):
        return False
    if not callable(getattr(agent, "greedy_action", None)):
        return False
    if _plain_stack(env) is None:
        return False
    base = env.unwrapped
    module = type(base).__module__
    known = module.startswith(_KNOWN_ENVS)
    return known and getattr(base, "render_mode", None) is None


#: where the environments live whose episode from ``reset(seed=s)`` depends on
#: ``s`` only and whose copies are cheap: Gymnasium's classic-control and toy-text
_KNOWN_ENVS = ("gymnasium.envs.classic_control.", "gymnasium.envs.toy_text.")


def _lane_copy(env: Any) -> Any:
    """A private copy of ``env`` whose base env checks a Python ``int`` action in
    its ``Discrete`` space in one comparison (the answer ``Discrete.contains``
    gives; anything else still goes to ``Discrete.contains``)."""
    import gymnasium as gym

    lane = copy.deepcopy(env)
    space = getattr(lane.unwrapped, "action_space", None)
    if type(space) is gym.spaces.Discrete and space.dtype == np.int64:
        lo, hi, full = int(space.start), int(space.start + space.n), space.contains
        space.contains = lambda x: (type(x) is int and lo <= x < hi) or full(x)
    return lane


class _Lockstep:
    """Greedy episodes played side by side on up to :data:`LANES` copies of the
    env, one ``agent.greedy_actions`` call per step for all of them, started in
    seed order as lanes free up.

    Each episode is exactly the one :func:`rlbook.rollout.run_episode` plays
    (same reset seed, the same greedy actions, the same checks, step cap and
    truncation); results are handed over in seed order, so ``give_up`` sees
    what the sequential loop sees and the episodes after the one it stops at,
    played ahead, are dropped uncounted. An error in an episode (a bad action,
    a failing step) is raised when its turn comes, as the sequential loop would
    raise it, and never for an episode that loop would not have played."""

    def __init__(self, agent: Any, env: Any, seeds: list[int], max_steps) -> None:
        self.agent, self.seeds = agent, seeds
        self.limit = _max_steps(env, max_steps)
        self.check = _action_checker(env)
        self.envs = [_lane_copy(env) for _ in range(min(len(seeds), LANES))]
        # each lane's base step and TimeLimit (an episode's steps count from 0
        # at its reset, so its length is the TimeLimit's count)
        self.steps = [fast_step(e) for e in self.envs]
        self.free = list(range(len(self.envs)))[::-1]
        self.running: dict[int, list] = {}  # lane -> [episode, obs, return, t]
        self.done: dict[int, Any] = {}  # episode -> (return, length) or error
        self.started = self.handed = 0

    def play(self, give_up) -> tuple[list[float], list[int]]:
        """Returns and lengths, as :func:`_play_episodes`."""
        returns: list[float] = []
        lengths: list[int] = []
        while len(returns) < len(self.seeds):
            self._start()
            if self.running:
                self._step_all()
            while len(returns) in self.done:  # the next episode in seed order
                res = self.done.pop(len(returns))
                if isinstance(res, Exception):
                    raise res
                returns.append(res[0])
                lengths.append(res[1])
                self.handed += 1
                if give_up is not None and give_up(returns):
                    return returns, lengths
        return returns, lengths

    def _start(self) -> None:
        ahead = min(len(self.seeds), 4 + 2 * self.handed)
        while self.free and self.started < ahead:
            i, lane = self.started, self.free.pop()
            self.started += 1
            try:
                obs, _ = self.envs[lane].reset(seed=self.seeds[i])
            except Exception as err:  # raised in its turn
                self._end(lane, i, err)
                continue
            self.running[lane] = [i, obs, 0.0, 0]

    def _end(self, lane: int, i: int, result: Any) -> None:
        self.done[i] = result
        self.running.pop(lane, None)
        self.free.append(lane)

    def _step_all(self) -> None:
        lanes = list(self.running)
        states = [self.running[k][1] for k in lanes]
        try:
            actions = self.agent.greedy_actions(states)
            if len(actions) != len(states):
                actions = None
        except Exception:  # each state then asks greedy_action (errors in turn)
            actions = None
        for j, lane in enumerate(lanes):
            ep = self.running[lane]
            i, s, total, t = ep
            step, time_limit = self.steps[lane]
            try:
                a = self.agent.greedy_action(s) if actions is None else actions[j]
                s, r, terminated, truncated, _ = step(self.check(a, s, t))
                total += float(r)
                t += 1
            except Exception as err:
                self._end(lane, i, err)
                continue
            if time_limit is not None and t >= time_limit:
                truncated = True  # as TimeLimit: the episode ends here
            if terminated or truncated or t >= self.limit:
                self._end(lane, i, (float(total), t))
            else:
                ep[1], ep[2], ep[3] = s, total, t


def iqm(values: Any) -> float:
    """Interquartile mean: the mean of ``values`` without their lowest and highest
    ``n // 4`` (the middle half when ``n`` is a multiple of 4), the robust
    average rliable recommends.

    Examples
    --------
    >>> iqm([1.0, 2.0, 3.0, 4.0, 100.0, 5.0, 6.0, 7.0])
    4.5
    """
    x = np.sort(np.asarray(values, dtype=float).ravel())
    if x.size == 0 or not np.all(np.isfinite(x)):
        raise ValueError("values must be a non-empty array of finite numbers")
    cut = x.size // 4
    return float(x[cut : x.size - cut].mean())


def bootstrap_interval(
    values: Any,
    statistic: str = "median",
    *,
    level: float = 0.95,
    resamples: int = 10_000,
    seed: int = 0,
) -> tuple[float, float, float]:
    """A statistic over runs with its percentile-bootstrap interval.

    The runs are resampled with replacement ``resamples`` times; the interval is the
    ``(1 - level) / 2`` and ``(1 + level) / 2`` quantiles of the statistic over the
    resamples (Efron's percentile bootstrap, as rliable reports).

    Parameters
    ----------
    values : array_like, one per run (seed)
    statistic : {"median", "iqm", "mean"}
    level : float in (0, 1)
    resamples : int
    seed : int
        Seeds the resampling, so the interval is reproducible.

    Returns
    -------
    (point, low, high) : floats

    Examples
    --------
    >>> point, low, high = bootstrap_interval([3.0, 1.0, 2.0, 5.0, 4.0])
    >>> point, low <= point <= high
    (3.0, True)
    """
    x = np.asarray(values, dtype=float).ravel()
    if x.size == 0 or not np.all(np.isfinite(x)):
        raise ValueError("values must be a non-empty array of finite numbers")
    if statistic not in ("median", "iqm", "mean"):
        raise ValueError(
            f"statistic must be 'median', 'iqm' or 'mean', got {statistic!r}"
        )
    if not 0.0 < float(level) < 1.0:
        raise ValueError(f"level must lie strictly between 0 and 1, got {level!r}")
    resamples = check_int(resamples, "resamples", low=1)
    rng = np.random.default_rng(check_seed(seed))
    samples = x[rng.integers(0, x.size, size=(resamples, x.size))]
    if statistic == "median":
        point, boot = np.median(x), np.median(samples, axis=1)
    elif statistic == "mean":
        point, boot = x.mean(), samples.mean(axis=1)
    else:
        point = iqm(x)
        s = np.sort(samples, axis=1)
        cut = x.size // 4
        boot = s[:, cut : x.size - cut].mean(axis=1)
    low, high = np.quantile(boot, [(1 - level) / 2, (1 + level) / 2])
    return float(point), float(low), float(high)


def two_views(train: Any, make_env: Any, seed: int) -> tuple[dict[str, Any], Any]:
    """Run ``train`` once and report both ends of it, counted and evaluated alike.

    ``train(on_solved)`` must train one run with seed ``seed`` for its fixed budget,
    calling ``on_solved(agent)`` at its first passing early-stop check and going on
    without further checks (``train_dqn(..., on_solved=...)``,
    ``train_reinforce(..., on_solved=...)``). As the checks do not change training,
    the run holds two:

    * **at the early stop** (what an early-stopping learner returns): ``env_steps``
      up to the passing check, ``check_steps`` of its checks, ``eval_steps`` = the
      checks plus the 100-episode evaluation, ``stop_eval_return`` = that
      evaluation's mean; a run whose checks never passed stops at the budget and is
      evaluated there;
    * **at the fixed budget** with no early stop: ``final_env_steps`` = the whole
      budget, ``final_eval_steps`` = its 100-episode evaluation (a run without an
      early stop makes no checks), ``final_eval_return``.

    Both evaluations play :func:`eval_seeds` ``(seed)`` greedily on ``make_env()``;
    ``solved_*`` is :meth:`Evaluation.solved` (475 over 100).

    Returns
    -------
    (row, run) : dict with the keys of :data:`RUN_COLUMNS` but ``variant``, and
        the :class:`rlbook.rollout.TrainingRun`.
    """
    seed = _run_seed(seed)
    at_stop: list[Evaluation] = []

    def on_solved(agent: Any) -> None:
        at_stop.append(evaluate_greedy(agent, make_env(), eval_seeds(seed)))

    run = train(on_solved)
    final = evaluate_greedy(run.agent, make_env(), eval_seeds(seed))
    a = run.history.attrs
    stopped = bool(at_stop)
    stop = at_stop[0] if stopped else final
    env_steps = a["stop_env_steps"] if stopped else a["env_steps"]
    checks = a["stop_eval_steps"] if stopped else a["eval_steps"]
    row = {
        "seed": seed,
        "held_out": seed not in TUNING_SEEDS,
        "stopped": stopped,
        "env_steps": int(env_steps),
        "check_steps": int(checks),
        "eval_steps": int(checks + stop.steps),
        "total_env_steps": int(env_steps + checks + stop.steps),
        "stop_eval_return": round(stop.mean_return, 2),
        "solved_stop": stop.solved(),
        "final_env_steps": int(a["env_steps"]),
        "final_eval_steps": final.steps,
        "final_total_env_steps": int(a["env_steps"]) + final.steps,
        "final_eval_return": round(final.mean_return, 2),
        "solved_final": final.solved(),
    }
    return row, run


def views_line(summary: Any) -> str:
    """Per variant of a :data:`RUN_COLUMNS` table: solved at the stop and at the
    budget, and the median ``total_env_steps`` with its 95% bootstrap interval."""
    parts = []
    for v, g in summary.groupby("variant", sort=False):
        med, lo, hi = bootstrap_interval(g["total_env_steps"])
        parts.append(
            f"{v}: solved {int(g['solved_stop'].sum())}/{len(g)} at the stop, "
            f"{int(g['solved_final'].sum())}/{len(g)} at the budget; median "
            f"total_env_steps {med:.0f} [{lo:.0f}, {hi:.0f}]"
        )
    return "; ".join(parts)
