"""Chapter 7's PPO over many seeds: ``data/ppo_summary.csv``, ``data/ppo_curves.csv``
and ``data/ppo_updates.csv``.

``python -m rlbook.experiments ppo`` trains every variant once per seed (default
0-9) and evaluates the greedy policy on 100 episodes of
:func:`rlbook.evaluation.eval_seeds`, disjoint from training and from the
early-stop checks. The variants:

* CartPole-v1, the ablations of :class:`rlbook.ppo.PPOConfig` (the defaults, then
  one field changed each): ``default``; ``no_clip`` (``clip=None``, unconstrained
  multi-epoch policy gradient), ``no_clip_epochs_10`` (the same with 10
  epochs per batch); ``epochs_1`` / ``epochs_10`` (the default has
  4); ``entropy`` (``ent_coef=0.01``: the default has the bonus off);
  ``episode_norm`` (advantages standardised per episode segment instead of over
  the whole batch); ``lr_x10`` (the learning rate ×10). Each with the greedy
  early stop and a budget of 100 000 training steps.
* ``lqr``: a linear Gaussian policy on :class:`rlbook.envs.LinearQuadraticEnv`
  (:data:`LQR_CONFIG`), its gain ``K = -W^T`` against ``optimal_gain()``.
* ``pendulum``: an MLP Gaussian policy on Pendulum-v1 (:data:`PENDULUM_CONFIG`),
  200 000 steps, no early stop.
"""

from __future__ import annotations

import time
from typing import Any

import gymnasium as gym
import numpy as np
import pandas as pd

from rlbook.envs import LinearQuadraticEnv
from rlbook.evaluation import eval_seeds, evaluate_greedy
from rlbook.experiments import Experiment, solved_per_variant
from rlbook.ppo import PPOConfig, train_ppo
from rlbook.timing import calibration_ms

__all__ = [
    "EXPERIMENT",
    "LQR_CONFIG",
    "PENDULUM_CONFIG",
    "SUMMARY_COLUMNS",
    "VARIANTS",
    "lqr_gain",
    "run",
    "run_variant",
]

#: PPO on the LQR: a linear mean, a fixed exploration sigma = 0.5 (the optimal
#: mean gain does not depend on it), Monte Carlo advantages (lam = 1: no bias from
#: the critic), the env's discount, the KL early stop (an update on the large
#: states of an uncontrolled episode can otherwise jump to a destabilising gain),
#: no greedy early stop
LQR_CONFIG = PPOConfig(
    policy="linear",
    critic_hidden=(64,),
    n_envs=4,
    n_steps=200,
    total_steps=200_000,
    lr=3e-3,
    gamma=0.9,
    lam=1.0,
    epochs=10,
    minibatches=4,
    init_log_std=float(np.log(0.5)),
    learn_std=False,
    target_kl=0.02,
    early_stop_return=None,
)

#: PPO on Pendulum-v1: an MLP mean and a learned log sigma
PENDULUM_CONFIG = PPOConfig(
    n_envs=4,
    n_steps=1024,
    total_steps=200_000,
    lr=1e-3,
    gamma=0.9,
    lam=0.95,
    epochs=10,
    minibatches=32,
    early_stop_return=None,
)

#: variant -> (env id or "lqr", config)
VARIANTS: dict[str, tuple[str, PPOConfig]] = {
    "default": ("CartPole-v1", PPOConfig()),
    "no_clip": ("CartPole-v1", PPOConfig(clip=None)),
    "no_clip_epochs_10": ("CartPole-v1", PPOConfig(clip=None, epochs=10)),
    "epochs_1": ("CartPole-v1", PPOConfig(epochs=1)),
    "epochs_10": ("CartPole-v1", PPOConfig(epochs=10)),
    "entropy": ("CartPole-v1", PPOConfig(ent_coef=0.01)),
    "episode_norm": ("CartPole-v1", PPOConfig(normalize="episode")),
    "lr_x10": ("CartPole-v1", PPOConfig(lr=PPOConfig().lr * 10)),
    "lqr": ("lqr", LQR_CONFIG),
    "pendulum": ("Pendulum-v1", PENDULUM_CONFIG),
}

#: one row per variant and seed
SUMMARY_COLUMNS = (
    "variant",
    "seed",
    "env_steps",
    "check_steps",
    "counted_steps",
    "episodes",
    "stopped_early",
    "wall_s",
    "eval_return",
    "eval_steps",
    "solved",
    "gain_error",
    "calibration_ms",
)

EVAL_EPISODES = 100
SOLVED = 475.0


def lqr_gain(run: Any) -> np.ndarray:
    """The gain ``K`` (u = -K x) of a linear Gaussian PPO policy: ``-W^T``."""
    return -run.agent.policy.params["W"].T


def _make(env_id: str) -> Any:
    return LinearQuadraticEnv() if env_id == "lqr" else gym.make(env_id)


def run_variant(variant: str, seed: int) -> dict[str, pd.DataFrame]:
    """Train one :data:`VARIANTS` entry, evaluate it on 100 greedy episodes of
    ``eval_seeds(seed)``; the summary row, the per-episode curve and the
    per-update diagnostics."""
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {sorted(VARIANTS)}, got {variant!r}")
    env_id, cfg = VARIANTS[variant]
    start = time.perf_counter()
    run = train_ppo(_make(env_id), cfg, seed=seed)
    wall = time.perf_counter() - start
    ev = evaluate_greedy(run.agent, _make(env_id), eval_seeds(seed, EVAL_EPISODES))
    a = run.history.attrs
    err = np.nan
    if env_id == "lqr":
        K = LinearQuadraticEnv().optimal_gain()
        err = float(np.linalg.norm(lqr_gain(run) - K) / np.linalg.norm(K))
    row = {
        "variant": variant,
        "seed": seed,
        "env_steps": a["env_steps"],
        "check_steps": a["eval_steps"],
        "counted_steps": a["total_env_steps"],
        "episodes": len(run.history),
        "stopped_early": a["stopped_early"],
        "wall_s": round(wall, 3),
        "eval_return": round(ev.mean_return, 3),
        "eval_steps": ev.steps,
        "solved": bool(env_id == "CartPole-v1" and ev.solved()),
        "gain_error": round(err, 6) if env_id == "lqr" else np.nan,
    }
    if env_id == "lqr":
        K = lqr_gain(run)[0]
        row.update(k1=round(float(K[0]), 5), k2=round(float(K[1]), 5))
    curve = run.history.copy()
    curve.insert(0, "seed", seed)
    curve.insert(0, "variant", variant)
    ups = run.agent.updates.round(6)
    ups.insert(0, "seed", seed)
    ups.insert(0, "variant", variant)
    return {"summary": row, "curves": curve.round(6), "updates": ups}


def run(*, seed: int, variant: str) -> dict[str, pd.DataFrame]:
    """One job of the runner (BLAS limited to one thread when threadpoolctl is
    installed: the matrices are small and the workers run side by side)."""
    cal = calibration_ms(repeat=3)
    frames = run_variant(variant, seed)
    row = frames["summary"]
    row["calibration_ms"] = round(cal, 1)
    cols = list(SUMMARY_COLUMNS) + ["k1", "k2"]
    frames["summary"] = pd.DataFrame([row]).reindex(columns=cols)
    return frames


EXPERIMENT = Experiment(
    name="ppo",
    help="PPO on CartPole-v1 (ablations), the LQR and Pendulum-v1 (chapter 7)",
    run=run,
    outputs={
        "summary": "ppo_summary.csv",
        "curves": "ppo_curves.csv",
        "updates": "ppo_updates.csv",
    },
    default_seeds="0-9",
    variants=tuple(VARIANTS),
    summary=solved_per_variant,
)
