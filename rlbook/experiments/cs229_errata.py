"""The source text's and a common shortcut's variants of the CS229 learner (chapter 8,
section 8.7): ``data/cs229_errata.csv``.

``python -m rlbook.experiments cs229-errata --seeds 0-7`` runs
:func:`rlbook.model_based.cs229_main_loop` with one function replaced per variant:

* ``in_place``: value iteration updating ``V`` state by state (Gauss-Seidel), as the
  source text's solution does;
* ``exact_ties``: ``choose_action`` with the solution's exact ``pi0 == pi1`` tie test
  and its ``np.sum(P * V)``;
* ``argmax``: ``choose_action`` as ``np.argmax`` (action 0 on every tie).

The chapter shows the same functions; they are here so that worker processes can
import them.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from rlbook.experiments import Experiment
from rlbook.experiments.cs229 import VARIANT_COLUMNS, variant_row
from rlbook.model_based import cs229_main_loop

__all__ = [
    "COLUMNS",
    "EXPERIMENT",
    "choose_argmax",
    "choose_exact_ties",
    "run",
    "value_in_place",
]

COLUMNS = VARIANT_COLUMNS


def value_in_place(mdp_data, tolerance, gamma):
    """The source text's value iteration (Gauss-Seidel): True iff one sweep."""
    P, R, V = mdp_data["transition_probs"], mdp_data["reward"], mdp_data["value"]
    sweeps = 0
    while True:
        sweeps += 1
        delta = 0.0
        for s in range(V.size):  # V[s] overwritten immediately
            new = R[s] + gamma * max(P[s, :, 0] @ V, P[s, :, 1] @ V)
            delta, V[s] = max(delta, abs(new - V[s])), new
        if delta < tolerance:
            return sweeps == 1


def choose_exact_ties(state, mdp_data, rng):
    """The source text's choose_action: exact ``==`` ties, ``np.sum(P * V)``."""
    P, V = mdp_data["transition_probs"], mdp_data["value"]
    pi0, pi1 = np.sum(P[state, :, 0] * V), np.sum(P[state, :, 1] * V)
    if pi0 == pi1:
        return 0 if rng.random() < 0.5 else 1
    return 0 if pi0 > pi1 else 1


def choose_argmax(state, mdp_data, rng):
    """The common shortcut: ``np.argmax``, action 0 on every tie."""
    P, V = mdp_data["transition_probs"], mdp_data["value"]
    return int(np.argmax([P[state, :, 0] @ V, P[state, :, 1] @ V]))


VARIANTS = {
    "in_place": {"update_value": value_in_place},
    "exact_ties": {"choose": choose_exact_ties},
    "argmax": {"choose": choose_argmax},
}


def run(seed: int, variant: str) -> dict[str, pd.DataFrame]:
    """One seed of one variant: failures to stop and the final level."""
    res = cs229_main_loop(seed, **VARIANTS[variant])
    return {"errata": variant_row(res, seed, variant)}


EXPERIMENT = Experiment(
    name="cs229-errata",
    help="the CS229 learner with the source text's variants (chapter 8)",
    run=run,
    outputs={"errata": "cs229_errata.csv"},
    default_seeds="0-7",
    variants=tuple(VARIANTS),
)
