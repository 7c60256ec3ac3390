"""Chapter 6's learners on CartPole-v1 over many seeds: ``data/pg_summary.csv`` and
``data/pg_curves.csv``.

``python -m rlbook.experiments pg --seeds 0-9`` trains every variant once per seed,
evaluates the greedy policy on 20 unseen episodes and writes one summary row per run
and every training episode of every run.
"""

from __future__ import annotations

import time
from typing import Any

import gymnasium as gym
import pandas as pd

from rlbook.experiments import SUMMARY_COLUMNS, Experiment, solved_per_variant
from rlbook.pg import EVAL_SEED, train_actor_critic, train_reinforce
from rlbook.rollout import evaluate
from rlbook.timing import calibration_ms

__all__ = ["EXPERIMENT", "SUMMARY_COLUMNS", "VARIANTS", "run", "run_variant"]

#: named settings: the tuned defaults of both learners, and REINFORCE with a learned
#: value baseline
VARIANTS: dict[str, tuple[Any, dict[str, Any]]] = {
    "reinforce": (train_reinforce, {}),
    "actor_critic": (train_actor_critic, {}),
    "reinforce_value": (train_reinforce, {"baseline": "value"}),
}

SOLVED = 475.0


def run_variant(
    variant: str,
    seed: int,
    *,
    env_id: str = "CartPole-v1",
    eval_episodes: int = 20,
) -> tuple[dict[str, Any], pd.DataFrame]:
    """Train one :data:`VARIANTS` entry on ``env_id`` and evaluate it greedily.

    Returns the summary row (:data:`SUMMARY_COLUMNS` without ``calibration_ms``;
    ``env_steps`` are training steps until the learner's stopping rule fired,
    ``eval_return`` the mean greedy return over ``eval_episodes`` episodes from seeds
    ``EVAL_SEED + i``, never seen in training) and the training history with
    ``variant`` and ``seed`` columns in front.
    """
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {sorted(VARIANTS)}, got {variant!r}")
    train, kw = VARIANTS[variant]
    start = time.perf_counter()
    run = train(gym.make(env_id), seed=seed, **kw)
    wall = time.perf_counter() - start
    score = evaluate(
        run.agent, gym.make(env_id), episodes=eval_episodes, seed=EVAL_SEED
    )
    h = run.history
    row = {
        "variant": variant,
        "seed": seed,
        "env_steps": run.total_steps,
        "episodes": run.episodes,
        "wall_s": round(wall, 3),
        "eval_return": round(score, 2),
        "solved": bool(score >= SOLVED),
    }
    curve = h.copy()
    curve["time_s"] = curve["time_s"].round(4)
    curve.insert(0, "seed", seed)
    curve.insert(0, "variant", variant)
    return row, curve


def run(*, seed: int, variant: str) -> dict[str, pd.DataFrame]:
    """One job of the runner: a summary row and the curve of one run."""
    cal = calibration_ms(repeat=3)
    row, curve = run_variant(variant, seed)
    row["calibration_ms"] = round(cal, 1)
    return {"summary": pd.DataFrame([row], columns=SUMMARY_COLUMNS), "curves": curve}


EXPERIMENT = Experiment(
    name="pg",
    help="REINFORCE and actor-critic on CartPole-v1 over many seeds (chapter 6)",
    run=run,
    outputs={"summary": "pg_summary.csv", "curves": "pg_curves.csv"},
    default_seeds="0-9",
    variants=tuple(VARIANTS),
    summary=solved_per_variant,
)
