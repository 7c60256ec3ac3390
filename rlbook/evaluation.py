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
- **Every step counts.** An :class:`Evaluation` carries the number of environment
  steps its episodes took, so a run reports ``env_steps`` (training),
  ``eval_steps`` (every check and evaluation episode) and ``total_env_steps``
  (both).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from rlbook._validate import check_int, check_seed
from rlbook.rollout import run_episode

__all__ = [
    "CHECK_SEED",
    "EVAL_SEED",
    "MAX_CHECKS",
    "MAX_RUN_SEED",
    "SEEDS_PER_CHECK",
    "SOLVED_EPISODES",
    "SOLVED_RETURN",
    "Evaluation",
    "check_seeds",
    "eval_seeds",
    "evaluate_greedy",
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
_SEEDS_PER_RUN = SEEDS_PER_CHECK * MAX_CHECKS
#: first seed of the final evaluations (after every check seed of every run)
EVAL_SEED = CHECK_SEED + MAX_RUN_SEED * _SEEDS_PER_RUN
_EVALS_PER_RUN = 10_000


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
    returns = np.empty(len(seeds))
    lengths = np.empty(len(seeds), dtype=np.int64)
    for i, s in enumerate(seeds):
        res = run_episode(agent, env, s, True, max_steps)
        returns[i], lengths[i] = res.episode_return, res.length
    return Evaluation(returns, lengths)
