"""DQN on CartPole-v1 over seeds, with ablations (chapter 5; read by chapters 6, 8).

``python -m rlbook.experiments dqn`` trains every variant on seeds 0-2 with a budget
of 50 000 env steps per run (in parallel processes) and writes

* ``data/dqn_curves.csv``: one row per training episode, columns :data:`CURVE_COLUMNS`;
* ``data/dqn_summary.csv``: one row per run, columns :data:`SUMMARY_COLUMNS`.

The variants change one thing each in :class:`rlbook.dqn.DQNConfig` (the tuned
defaults, Double DQN with replay, a target network and the Huber loss):

=============  ===============================================================
``double_dqn``  the defaults
``dqn``         ``double_dqn=False``: the max over the target network's values
``no_replay``   ``replay=False``: each gradient step on the latest batch_size steps
``no_target``   ``target_network=False``: bootstrap from the online network
``mse``         ``loss="mse"`` instead of Huber
=============  ===============================================================

Every run has the same early-stop rule (the config's); ``eval_return`` is the mean
return of 20 greedy episodes on seeds ``EVAL_SEED + 100 * seed + i``, played by no
training run, and ``solved`` is ``eval_return >= 475``.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import gymnasium as gym
import pandas as pd

from rlbook.dqn import EVAL_SEED, EXTRA_COLUMNS, DQNConfig, train_dqn
from rlbook.experiments import SUMMARY_COLUMNS, Experiment, solved_per_variant
from rlbook.rollout import HISTORY_COLUMNS, evaluate
from rlbook.timing import calibration_ms

__all__ = [
    "CURVE_COLUMNS",
    "EXPERIMENT",
    "SUMMARY_COLUMNS",
    "VARIANTS",
    "run",
    "variant_config",
]

#: columns of ``data/dqn_curves.csv``
CURVE_COLUMNS = ("variant", "seed", *HISTORY_COLUMNS, *EXTRA_COLUMNS)
#: variant -> the DQNConfig fields it changes
VARIANTS: dict[str, dict] = {
    "double_dqn": {},
    "dqn": {"double_dqn": False},
    "no_replay": {"replay": False},
    "no_target": {"target_network": False},
    "mse": {"loss": "mse"},
}
EVAL_EPISODES = 20
SOLVED = 475.0
#: env-step budget per run of the committed files (DQNConfig's own)
TOTAL_STEPS = 50_000


def variant_config(variant: str, total_steps: int | None = None) -> DQNConfig:
    """The :class:`DQNConfig` of ``variant`` (a key of :data:`VARIANTS`)."""
    if variant not in VARIANTS:
        raise ValueError(
            f"variant must be one of {', '.join(VARIANTS)}, got {variant!r}"
        )
    cfg = dataclasses.replace(DQNConfig(), **VARIANTS[variant])
    if total_steps is not None:
        cfg = dataclasses.replace(cfg, total_steps=total_steps)
    return cfg


def run(
    seed: int, variant: str, total_steps: int | None = None
) -> dict[str, pd.DataFrame]:
    """One job: train ``variant`` with ``seed``, evaluate it, return its rows."""
    cfg = variant_config(variant, total_steps)
    calib = calibration_ms()
    start = time.perf_counter()
    result = train_dqn(gym.make("CartPole-v1"), cfg, seed=seed)
    wall = time.perf_counter() - start
    score = evaluate(
        result.agent,
        gym.make("CartPole-v1"),
        EVAL_EPISODES,
        seed=EVAL_SEED + 100 * seed,
    )
    h = result.history
    curves = h.assign(variant=variant, seed=seed)[list(CURVE_COLUMNS)].copy()
    curves["return"] = curves["return"].map(lambda v: f"{v:.1f}")
    curves["epsilon"] = curves["epsilon"].map(lambda v: f"{v:.4f}")
    curves["loss"] = curves["loss"].map(lambda v: "" if v != v else f"{v:.5g}")
    summary = pd.DataFrame(
        [
            {
                "variant": variant,
                "seed": seed,
                "env_steps": h.attrs["env_steps"],
                "episodes": len(h),
                "wall_s": f"{wall:.1f}",
                "eval_return": f"{score:.1f}",
                "solved": bool(score >= SOLVED),
                "calibration_ms": f"{calib:.1f}",
            }
        ],
        columns=list(SUMMARY_COLUMNS),
    )
    return {"curves": curves, "summary": summary}


def _add_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--total-steps",
        dest="total_steps",
        type=int,
        default=TOTAL_STEPS,
        help=f"env-step budget per run (default {TOTAL_STEPS})",
    )


EXPERIMENT = Experiment(
    name="dqn",
    help="DQN on CartPole-v1 over seeds, with ablations (chapter 5)",
    run=run,
    outputs={"curves": "dqn_curves.csv", "summary": "dqn_summary.csv"},
    default_seeds="0-2",
    variants=tuple(VARIANTS),
    add_options=_add_options,
    summary=solved_per_variant,
    option_names=("total_steps",),
)
