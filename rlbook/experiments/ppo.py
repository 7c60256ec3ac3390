"""Chapter 7's PPO over many seeds: ``data/ppo_summary.csv``, ``data/ppo_curves.csv``
and ``data/ppo_updates.csv``.

``python -m rlbook.experiments ppo --workers 1`` trains every variant once per seed
(default 0-9; the defaults were tuned on seeds 0-4, 5-9 are held out) and writes one
summary row per run with the columns of :data:`rlbook.evaluation.RUN_COLUMNS`: the
two views of :func:`rlbook.evaluation.two_views`, at the early stop (a check of up to
100 greedy episodes with mean return >= 475, :func:`rlbook.evaluation.solved_check`)
and after the fixed budget, each evaluated on 100 greedy episodes of
:func:`rlbook.evaluation.eval_seeds`, every check and evaluation step counted. No
wall-clock seconds are stored (``benchmarks/bench_learners.py`` times PPO beside the
other learners). The variants:

* CartPole-v1, the ablations of :class:`rlbook.ppo.PPOConfig` (the defaults, then
  one field changed each): ``default``; ``no_clip`` (``clip=None``, unconstrained
  multi-epoch policy gradient), ``no_clip_epochs_10`` (the same with 10
  epochs per batch); ``epochs_1`` / ``epochs_10`` (the default has
  4); ``entropy`` (``ent_coef=0.01``: the default has the bonus off);
  ``episode_norm`` (advantages standardised per episode segment instead of over
  the whole batch); ``lr_x10`` (the learning rate ×10). Budget: 100 000 training
  steps.
* ``ac_lr_x1`` / ``ac_lr_x10``: §7.1's collapse, chapter 6's actor-critic
  (:func:`rlbook.pg.train_actor_critic` with its defaults) and the same with the
  actor's learning rate ×10.
* ``lqr``: a linear Gaussian policy on :class:`rlbook.envs.LinearQuadraticEnv`
  (:data:`LQR_CONFIG`), its gain ``K = -W^T`` against ``optimal_gain()``
  (``gain_error``, ``k1``, ``k2``).
* ``pendulum``: an MLP Gaussian policy on Pendulum-v1 (:data:`PENDULUM_CONFIG`),
  200 000 steps, no early stop.

The LQR and Pendulum-v1 runs make no checks (their ``solved_*`` are False: 475 is
CartPole's bar); their result is ``final_eval_return``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pandas as pd

from rlbook.envs import LinearQuadraticEnv
from rlbook.evaluation import RUN_COLUMNS, two_views, views_line
from rlbook.experiments import Experiment
from rlbook.pg import ActorCriticConfig, train_actor_critic
from rlbook.ppo import PPOConfig, train_ppo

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

#: variant -> (env id or "lqr", config): a PPOConfig, or an ActorCriticConfig
#: for chapter 6's actor-critic
VARIANTS: dict[str, tuple[str, Any]] = {
    "default": ("CartPole-v1", PPOConfig()),
    "no_clip": ("CartPole-v1", PPOConfig(clip=None)),
    "no_clip_epochs_10": ("CartPole-v1", PPOConfig(clip=None, epochs=10)),
    "epochs_1": ("CartPole-v1", PPOConfig(epochs=1)),
    "epochs_10": ("CartPole-v1", PPOConfig(epochs=10)),
    "entropy": ("CartPole-v1", PPOConfig(ent_coef=0.01)),
    "episode_norm": ("CartPole-v1", PPOConfig(normalize="episode")),
    "lr_x10": ("CartPole-v1", PPOConfig(lr=PPOConfig().lr * 10)),
    "ac_lr_x1": ("CartPole-v1", ActorCriticConfig()),
    "ac_lr_x10": ("CartPole-v1", ActorCriticConfig(lr=ActorCriticConfig().lr * 10)),
    "lqr": ("lqr", LQR_CONFIG),
    "pendulum": ("Pendulum-v1", PENDULUM_CONFIG),
}

#: one row per variant and seed: the two views, then the LQR's gain
SUMMARY_COLUMNS = (*RUN_COLUMNS, "gain_error", "k1", "k2")


def lqr_gain(run: Any) -> np.ndarray:
    """The gain ``K`` (u = -K x) of a linear Gaussian PPO policy: ``-W^T``."""
    return -run.agent.policy.params["W"].T


def _make(env_id: str) -> Any:
    return LinearQuadraticEnv() if env_id == "lqr" else gym.make(env_id)


def run_variant(variant: str, seed: int) -> dict[str, Any]:
    """Train one :data:`VARIANTS` entry with ``seed`` and report both views
    (:func:`rlbook.evaluation.two_views`): the summary row
    (:data:`SUMMARY_COLUMNS`), the per-episode curve and the per-update
    diagnostics (none for the actor-critic)."""
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {sorted(VARIANTS)}, got {variant!r}")
    env_id, cfg = VARIANTS[variant]
    train = train_ppo if isinstance(cfg, PPOConfig) else train_actor_critic

    def fit(on_solved):
        return train(_make(env_id), cfg, seed=seed, on_solved=on_solved)

    row, result = two_views(fit, lambda: _make(env_id), seed)
    row = {"variant": variant, **row}
    if env_id == "lqr":
        K, Kp = LinearQuadraticEnv().optimal_gain(), lqr_gain(result)
        err = float(np.linalg.norm(Kp - K) / np.linalg.norm(K))
        row.update(gain_error=round(err, 6), k1=round(float(Kp[0, 0]), 5))
        row.update(k2=round(float(Kp[0, 1]), 5))
    curve = result.history.drop(columns="time_s", errors="ignore")
    curve.insert(0, "seed", seed)
    curve.insert(0, "variant", variant)
    ups = getattr(result.agent, "updates", pd.DataFrame()).round(6)
    ups.insert(0, "seed", seed)
    ups.insert(0, "variant", variant)
    return {"summary": row, "curves": curve.round(6), "updates": ups}


def run(*, seed: int, variant: str) -> dict[str, pd.DataFrame]:
    """One job of the runner: a summary row, the curve and the updates of one run."""
    frames = run_variant(variant, seed)
    frames["summary"] = pd.DataFrame([frames["summary"]]).reindex(
        columns=SUMMARY_COLUMNS
    )
    return frames


def _summary(frames: dict[str, pd.DataFrame]) -> str:
    return views_line(frames["summary"])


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
    summary=_summary,
)
