"""Chapter 4's multi-seed runs: the cliff comparison (Sutton & Barto Figure 6.4) and
Q-learning on slippery FrozenLake, 20 seeds each.

``python -m rlbook.experiments tabular`` (seeds 0-19, all four variants) writes

* ``data/tabular_curves.csv``: per variant and seed, the mean online return of
  each block of episodes (10 episodes on the cliff, 100 on the lake): columns
  ``variant, seed, episode`` (first episode of the block), ``episodes``,
  ``mean_return``;
* ``data/tabular_runs.csv``: one row per variant and seed: the mean online return
  of the last 100 episodes, the greedy policy's path from the start (its length
  within 100 steps, and whether it reached the goal), and on the lake the exact
  success probability of the greedy policy within the 100-step limit and the
  number of live states where it differs from the optimal stationary policy.

Every run is :func:`rlbook.tabular.train` with the chapter's settings on a
:class:`rlbook.tabular.FastToyTextEnv` (the same trajectories as ``gym.make``),
the agent seeded with the run's seed.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
import pandas as pd

from rlbook.dp import expected_return_within, value_iteration
from rlbook.experiments import Experiment
from rlbook.mdp import TabularMDP
from rlbook.rollout import run_episode
from rlbook.tabular import (
    ExpectedSarsaAgent,
    ExponentialSchedule,
    FastToyTextEnv,
    QLearningAgent,
    SarsaAgent,
    train,
)

__all__ = ["CLIFF", "EXPERIMENT", "LAKE", "VARIANTS", "make_agent", "run"]

#: the cliff comparison's settings (Sutton & Barto Example 6.6; alpha as in common
#: reproductions of Figure 6.4)
CLIFF = {"alpha": 0.5, "gamma": 1.0, "epsilon": 0.1, "episodes": 500, "block": 10}
#: FrozenLake's settings: epsilon decays 1 -> 0.05 by 0.998 per episode
LAKE = {"alpha": 0.1, "gamma": 0.99, "episodes": 5000, "block": 100}

VARIANTS = {
    "cliff-q-learning": QLearningAgent,
    "cliff-sarsa": SarsaAgent,
    "cliff-expected-sarsa": ExpectedSarsaAgent,
    "lake-q-learning": QLearningAgent,
}


def make_agent(variant: str, seed: int) -> Any:
    """The untrained agent of ``variant`` for ``seed``."""
    cls = VARIANTS[variant]
    if variant.startswith("cliff"):
        return cls(48, 4, alpha=CLIFF["alpha"], gamma=CLIFF["gamma"],
                   epsilon=CLIFF["epsilon"], seed=seed)  # fmt: skip
    return cls(16, 4, alpha=LAKE["alpha"], gamma=LAKE["gamma"], seed=seed)


def _blocks(variant: str, seed: int, returns: np.ndarray, block: int) -> pd.DataFrame:
    n = returns.size // block
    means = returns[: n * block].reshape(n, block).mean(axis=1)
    return pd.DataFrame(
        {
            "variant": variant,
            "seed": seed,
            "episode": np.arange(n) * block,
            "episodes": block,
            "mean_return": np.round(means, 4),
        }
    )


def _lake_summary(agent: Any) -> dict[str, Any]:
    lake = gym.make("FrozenLake-v1")
    mdp = TabularMDP.from_gymnasium(lake, gamma=LAKE["gamma"])
    policy = agent.greedy_policy()
    live = ~mdp.terminal_mask
    differs = (policy != value_iteration(mdp).policy) & live
    return {
        "success_exact": round(expected_return_within(mdp, policy, 0, 100), 6),
        "differs_from_dp": int(differs.sum()),
    }


def run(seed: int, variant: str) -> dict[str, pd.DataFrame]:
    """One job: train ``variant`` with ``seed``; its blocks and its summary row."""
    agent = make_agent(variant, seed)
    cliff = variant.startswith("cliff")
    env_id = "CliffWalking-v1" if cliff else "FrozenLake-v1"
    env = FastToyTextEnv(gym.make(env_id))
    cfg = CLIFF if cliff else LAKE
    schedule = None if cliff else ExponentialSchedule(1.0, 0.05, decay=0.998)
    history = train(env, agent, cfg["episodes"], seed=seed, epsilon=schedule).history
    returns = history["return"].to_numpy()
    path = run_episode(agent, env, seed=seed, max_steps=100)
    row = {
        "variant": variant,
        "seed": seed,
        "last100": round(float(returns[-100:].mean()), 4),
        "greedy_length": path.length,
        "greedy_reaches_goal": bool(path.terminated),
        "success_exact": math.nan,
        "differs_from_dp": -1,
    }
    if not cliff:
        row.update(_lake_summary(agent))
    return {
        "curves": _blocks(variant, seed, returns, cfg["block"]),
        "runs": pd.DataFrame([row]),
    }


def _summary(frames: dict[str, pd.DataFrame]) -> str:
    runs = frames["runs"]
    lake = runs[runs["variant"] == "lake-q-learning"]["success_exact"]
    if lake.empty:
        return f"{len(runs)} runs"
    return f"lake success {lake.min():.4f} to {lake.max():.4f}"


EXPERIMENT = Experiment(
    name="tabular",
    help="chapter 4: cliff walking (Figure 6.4) and FrozenLake over 20 seeds",
    run=run,
    outputs={"curves": "tabular_curves.csv", "runs": "tabular_runs.csv"},
    default_seeds="0-19",
    variants=tuple(VARIANTS),
    summary=_summary,
)
