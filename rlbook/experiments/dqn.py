"""DQN on CartPole-v1 over seeds, with ablations (chapter 5; read by chapter 9).

``python -m rlbook.experiments dqn --workers 1`` trains every variant on seeds 0-9
(the defaults were tuned on seeds 0-4; 5-9 are held out) with a budget of 50 000
training env steps per run and writes

* ``data/dqn_curves.csv``: one row per training episode, columns :data:`CURVE_COLUMNS`;
* ``data/dqn_summary.csv``: one row per run, columns
  :data:`rlbook.evaluation.RUN_COLUMNS`.

The variants change one thing each in :class:`rlbook.dqn.DQNConfig` (the tuned
defaults, Double DQN with a 50 000-step replay buffer, a target network and the
Huber loss):

================  ============================================================
``double_dqn``    the defaults
``dqn``           ``double_dqn=False``: the max over the target network's values
``small_buffer``  ``buffer_size=256``: uniform batches from the last 256 steps only
``no_replay``     ``replay=False``: the same batches' transitions (the last 256
                  steps) taken in order, consecutive slices, not shuffled
``no_target``     ``target_network=False``: bootstrap from the online network
``mse``           ``loss="mse"`` instead of Huber
================  ============================================================

``small_buffer`` and ``no_replay`` train on the same transitions with the same
number of gradient steps; only the correlation within a batch differs. The defaults
against ``small_buffer`` is what a large buffer's diversity adds.

Every run reports the two views of :func:`rlbook.evaluation.two_views`: at its early
stop (a check of 100 greedy episodes with mean >= 475) and at the full budget with no
early stop, each evaluated on 100 greedy episodes of
:func:`rlbook.evaluation.eval_seeds`; every check and evaluation step is counted.
No wall-clock seconds are stored: compare learners' times with
``benchmarks/bench_learners.py``, which interleaves them.
"""

from __future__ import annotations

import argparse
import dataclasses

import gymnasium as gym
import pandas as pd

from rlbook.dqn import EXTRA_COLUMNS, DQNConfig, train_dqn
from rlbook.evaluation import RUN_COLUMNS, two_views, views_line
from rlbook.experiments import Experiment, positive_int
from rlbook.rollout import HISTORY_COLUMNS

__all__ = [
    "CURVE_COLUMNS",
    "EXPERIMENT",
    "RUN_COLUMNS",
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
    "small_buffer": {"buffer_size": 256},
    "no_replay": {"replay": False},
    "no_target": {"target_network": False},
    "mse": {"loss": "mse"},
}
#: env-step budget per run of the committed files (DQNConfig's own)
TOTAL_STEPS = DQNConfig().total_steps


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
    """One job: train ``variant`` with ``seed`` for the whole budget, report both
    views (:func:`rlbook.evaluation.two_views`), return its rows."""
    cfg = variant_config(variant, total_steps)

    def train(on_solved):
        return train_dqn(gym.make("CartPole-v1"), cfg, seed=seed, on_solved=on_solved)

    row, result = two_views(train, lambda: gym.make("CartPole-v1"), seed)
    h = result.history
    curves = h.assign(variant=variant, seed=seed)[list(CURVE_COLUMNS)].copy()
    curves["return"] = curves["return"].map(lambda v: f"{v:.1f}")
    curves["epsilon"] = curves["epsilon"].map(lambda v: f"{v:.4f}")
    curves["loss"] = curves["loss"].map(lambda v: "" if v != v else f"{v:.5g}")
    summary = pd.DataFrame([{"variant": variant, **row}], columns=list(RUN_COLUMNS))
    return {"curves": curves, "summary": summary}


def _total_steps(text: str) -> int:
    """``--total-steps``: a positive integer long enough to reach the first gradient
    step of the defaults (checked while parsing, not in a worker after the seeds
    started)."""
    steps = positive_int(text)
    try:
        DQNConfig(total_steps=steps)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return steps


def _add_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--total-steps",
        dest="total_steps",
        type=_total_steps,
        default=TOTAL_STEPS,
        help=f"env-step budget per run (default {TOTAL_STEPS})",
    )


def _summary(frames: dict[str, pd.DataFrame]) -> str:
    return views_line(frames["summary"])


EXPERIMENT = Experiment(
    name="dqn",
    help="DQN on CartPole-v1 over seeds, with ablations (chapter 5)",
    run=run,
    outputs={"curves": "dqn_curves.csv", "summary": "dqn_summary.csv"},
    default_seeds="0-9",
    variants=tuple(VARIANTS),
    add_options=_add_options,
    summary=_summary,
    option_names=("total_steps",),
)
