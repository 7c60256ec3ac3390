"""The CS229 learner over many seeds (chapter 8): ``data/cs229_seeds.csv``.

``python -m rlbook.experiments cs229 --seeds 0-31`` runs
:func:`rlbook.model_based.run_cs229` once per seed and writes one row per seed, and
every trial's steps to failure to ``data/cs229_steps.csv`` (``seed, trial, steps``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from rlbook.experiments import Experiment
from rlbook.model_based import flattened_at, run_cs229
from rlbook.stats import moving_average

__all__ = [
    "CS229_COLUMNS",
    "EXPERIMENT",
    "VARIANT_COLUMNS",
    "cs229_row",
    "run",
    "variant_row",
]

#: Columns of ``data/cs229_seeds.csv``.
CS229_COLUMNS = (
    "seed",
    "failures",
    "converged",
    "total_steps",
    "final_smoothed_log_steps",
    "max_smoothed_log_steps",
    "peak_at",
    "flattened_at",
    "failures_after_flat",
    "vi_sweeps_total",
)
WINDOW = 30


def cs229_row(seed: int) -> dict[str, object]:
    """One CSV row: the summary of ``run_cs229(seed)``.

    ``final_smoothed_log_steps`` is the mean log(steps to failure) of the last 30
    trials; ``flattened_at`` is :func:`rlbook.model_based.flattened_at` (30-trial
    window, band 0.5) and ``failures_after_flat`` the falls after it; ``peak_at``
    is the trial at which the 30-trial mean was highest.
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
        "peak_at": int(np.argmax(m)) + min(WINDOW, res.num_failures),
        "flattened_at": flat,
        "failures_after_flat": res.num_failures - flat,
        "vi_sweeps_total": int(res.vi_sweeps.sum()),
    }


#: columns of the variant experiments' files (``cs229_bins``, ``cs229_errata``)
VARIANT_COLUMNS = (
    "variant",
    "seed",
    "failures",
    "converged",
    "final_smoothed_log_steps",
)


def variant_row(res: Any, seed: int, variant: str) -> pd.DataFrame:
    """One row of a variant experiment: failures to stop and the final level (the
    mean log(steps to failure) of the last 30 trials) of the run ``res``."""
    m = moving_average(res.log_steps, min(WINDOW, res.num_failures))
    row = {
        "variant": variant,
        "seed": seed,
        "failures": res.num_failures,
        "converged": bool(res.converged),
        "final_smoothed_log_steps": f"{m[-1]:.4f}",
    }
    return pd.DataFrame([row], columns=list(VARIANT_COLUMNS))


def run(seed: int) -> dict[str, pd.DataFrame]:
    """One job of the experiment: :func:`cs229_row` as a one-row frame, and the
    run's steps to failure, one row per trial."""
    steps = run_cs229(seed=seed).steps_to_failure
    trials = pd.DataFrame(
        {"seed": seed, "trial": np.arange(1, steps.size + 1), "steps": steps}
    )
    return {
        "seeds": pd.DataFrame([cs229_row(seed)], columns=list(CS229_COLUMNS)),
        "steps": trials,
    }


def _summary(frames: dict[str, pd.DataFrame]) -> str:
    return f"{int(frames['seeds']['converged'].sum())} converged"


EXPERIMENT = Experiment(
    name="cs229",
    help="CS229 inverted pendulum over many seeds (chapter 8)",
    run=run,
    outputs={"seeds": "cs229_seeds.csv", "steps": "cs229_steps.csv"},
    default_seeds="0-31",
    summary=_summary,
)
