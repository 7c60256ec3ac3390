"""Sensitivity of the CS229 learner to its boxes (chapter 8): ``data/cs229_bins.csv``.

``python -m rlbook.experiments cs229-bins --seeds 0-31`` runs
:func:`rlbook.model_based.run_cs229` once per seed with each of two sets of cart
position edges: CS229's (-1.5, 1.5) m and the (-0.8, 0.8) m of Barto, Sutton &
Anderson's ``pole.c`` (the 1983 "boxes" code that CS229's discretization follows);
every other edge and parameter is CS229's.
"""

from __future__ import annotations

import pandas as pd

from rlbook.envs.cartpole import StateBins
from rlbook.experiments import Experiment
from rlbook.experiments.cs229 import VARIANT_COLUMNS, variant_row
from rlbook.model_based import run_cs229

__all__ = ["BINS", "COLUMNS", "EXPERIMENT", "run"]

#: The variants: cart-position edges, m.
BINS = {"cs229": StateBins(x=(-1.5, 1.5)), "pole_c": StateBins(x=(-0.8, 0.8))}
COLUMNS = VARIANT_COLUMNS


def run(seed: int, variant: str) -> dict[str, pd.DataFrame]:
    """One seed with one set of edges: failures to stop and the final level."""
    res = run_cs229(seed=seed, bins=BINS[variant])
    return {"bins": variant_row(res, seed, variant)}


def _summary(frames: dict[str, pd.DataFrame]) -> str:
    df = frames["bins"]
    level = df["final_smoothed_log_steps"].astype(float).groupby(df["variant"]).median()
    return ", ".join(f"{v}: median final level {x:.2f}" for v, x in level.items())


EXPERIMENT = Experiment(
    name="cs229-bins",
    help="CS229 learner with CS229's and pole.c's cart-position edges (chapter 8)",
    run=run,
    outputs={"bins": "cs229_bins.csv"},
    default_seeds="0-31",
    variants=tuple(BINS),
    summary=_summary,
)
