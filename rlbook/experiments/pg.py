"""Chapter 6's learners on CartPole-v1 over seeds: ``data/pg_summary.csv`` and
``data/pg_curves.csv``.

``python -m rlbook.experiments pg --workers 1`` trains every variant once per seed
0-9 (the defaults were tuned on seeds 0-4; 5-9 are held out) with the learners'
budget of 100 000 training env steps, and writes one summary row per run (columns
:data:`rlbook.evaluation.RUN_COLUMNS`: the two views of
:func:`rlbook.evaluation.two_views`, at the early stop and at the full budget, each
evaluated on 100 greedy episodes, every check and evaluation step counted) and every
training episode of every run.

=========================  ==========================================================
``reinforce``              the default: running-mean baseline, no normalisation
``reinforce_value``        ``baseline="value"``: a learned value baseline
``reinforce_episode_norm`` ``baseline="none", normalize="episode"``: each episode's
                           weights standardised by their own mean and std (biased)
``actor_critic``           the default actor-critic: GAE(0.95), once per episode
=========================  ==========================================================

No wall-clock seconds are stored: compare learners' times with
``benchmarks/bench_learners.py``, which interleaves them.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import pandas as pd

from rlbook.evaluation import RUN_COLUMNS, two_views, views_line
from rlbook.experiments import Experiment
from rlbook.pg import train_actor_critic, train_reinforce

__all__ = ["EXPERIMENT", "RUN_COLUMNS", "VARIANTS", "run", "run_variant"]

#: named settings: the defaults of both learners, REINFORCE with a learned value
#: baseline, and REINFORCE with the biased per-episode standardisation
VARIANTS: dict[str, tuple[Any, dict[str, Any]]] = {
    "reinforce": (train_reinforce, {}),
    "reinforce_value": (train_reinforce, {"baseline": "value"}),
    "reinforce_episode_norm": (
        train_reinforce,
        {"baseline": "none", "normalize": "episode"},
    ),
    "actor_critic": (train_actor_critic, {}),
}


def run_variant(
    variant: str, seed: int, *, env_id: str = "CartPole-v1"
) -> tuple[dict[str, Any], pd.DataFrame]:
    """Train one :data:`VARIANTS` entry on ``env_id`` with ``seed`` and report both
    views (:func:`rlbook.evaluation.two_views`).

    Returns the summary row (:data:`rlbook.evaluation.RUN_COLUMNS`) and the
    training history with ``variant`` and ``seed`` columns in front.
    """
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {sorted(VARIANTS)}, got {variant!r}")
    train, kw = VARIANTS[variant]

    def fit(on_solved):
        return train(gym.make(env_id), seed=seed, on_solved=on_solved, **kw)

    row, result = two_views(fit, lambda: gym.make(env_id), seed)
    curve = result.history.drop(columns="time_s")
    curve.insert(0, "seed", seed)
    curve.insert(0, "variant", variant)
    return {"variant": variant, **row}, curve


def run(*, seed: int, variant: str) -> dict[str, pd.DataFrame]:
    """One job of the runner: a summary row and the curve of one run."""
    row, curve = run_variant(variant, seed)
    return {"summary": pd.DataFrame([row], columns=RUN_COLUMNS), "curves": curve}


def _summary(frames: dict[str, pd.DataFrame]) -> str:
    return views_line(frames["summary"])


EXPERIMENT = Experiment(
    name="pg",
    help="REINFORCE and actor-critic on CartPole-v1 over seeds (chapter 6)",
    run=run,
    outputs={"summary": "pg_summary.csv", "curves": "pg_curves.csv"},
    default_seeds="0-9",
    variants=tuple(VARIANTS),
    summary=_summary,
)
