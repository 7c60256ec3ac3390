"""The CS229 learner over many seeds (chapter 7): ``data/cs229_seeds.csv``.

``python -m rlbook.experiments cs229 --seeds 0-31`` runs
:func:`rlbook.model_based.run_cs229` once per seed and writes one row per seed.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from rlbook.experiments import Experiment
from rlbook.model_based import flattened_at, run_cs229
from rlbook.stats import moving_average

__all__ = ["CS229_COLUMNS", "EXPERIMENT", "cs229_row", "run"]

#: Columns of ``data/cs229_seeds.csv``.
CS229_COLUMNS = (
    "seed",
    "failures",
    "converged",
    "total_steps",
    "final_smoothed_log_steps",
    "max_smoothed_log_steps",
    "flattened_at",
    "failures_after_flat",
    "vi_sweeps_total",
)
WINDOW = 30


def cs229_row(seed: int) -> dict[str, object]:
    """One CSV row: the summary of ``run_cs229(seed)``.

    ``final_smoothed_log_steps`` is the mean log(steps to failure) of the last 30
    trials; ``flattened_at`` is :func:`rlbook.model_based.flattened_at` (30-trial
    window, band 0.5) and ``failures_after_flat`` the falls after it.
    """
    res = run_cs229(seed=seed)
    m = moving_average(res.log_steps, min(WINDOW, res.num_failures))
    flat = flattened_at(res.steps_to_failure, min(WINDOW, res.num_failures))
    return {
        "seed": seed,
        "failures": res.num_failures,
        "converged": bool(res.converged),
        "total_steps": res.total_steps,
        "final_smoothed_log_steps": f"{m[-1]:.4f}",
        "max_smoothed_log_steps": f"{np.max(m):.4f}",
        "flattened_at": flat,
        "failures_after_flat": res.num_failures - flat,
        "vi_sweeps_total": int(res.vi_sweeps.sum()),
    }


def run(seed: int) -> dict[str, pd.DataFrame]:
    """One job of the experiment: :func:`cs229_row` as a one-row frame."""
    return {"seeds": pd.DataFrame([cs229_row(seed)], columns=list(CS229_COLUMNS))}


def _summary(frames: dict[str, pd.DataFrame]) -> str:
    return f"{int(frames['seeds']['converged'].sum())} converged"


EXPERIMENT = Experiment(
    name="cs229",
    help="CS229 inverted pendulum over many seeds (chapter 7)",
    run=run,
    outputs={"seeds": "cs229_seeds.csv"},
    default_seeds="0-31",
    summary=_summary,
)
