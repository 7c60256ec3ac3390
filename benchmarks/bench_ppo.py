"""Speed and reliability of rlbook.ppo.train_ppo (chapter 7).

CartPole-v1: for each seed (default 0-4) trains ``PPOConfig()`` (the tuned
defaults, greedy early stop) and prints the wall time, the training env steps,
the env steps of the early-stop checks, their sum (the *counted* steps), and the
final greedy evaluation: 100 episodes on :func:`rlbook.evaluation.eval_seeds`,
disjoint from training and from the checks. A seed *solves* CartPole-v1 when
their mean return is >= 475.

The bar: 5 of 5 seeds solve it within 100 000 counted env steps with a median
wall time <= 20 s on a machine where ``python -m timeit "sum(range(1000000))"``
takes about 25 ms (printed before and after; the median is also printed scaled
to that figure). The goal: median <= 5 s and <= 50 000 steps.

``--lqr`` also trains :data:`rlbook.experiments.ppo.LQR_CONFIG` on
:class:`rlbook.envs.LinearQuadraticEnv` and prints each seed's gain against
``optimal_gain()`` (bar: within 5 % on 5 of 5 seeds; goal 1 %).

``--peer sb3`` also trains Stable-Baselines3's PPO with the rl-baselines3-zoo
settings (``hyperparams/ppo.yml``) on the same seeds, one torch thread, evaluated
the same way (greedy: the deterministic action, on the 100 episodes of
``eval_seeds``): CartPole-v1 with the zoo's 100 000-step budget and no early stop,
and Pendulum-v1 with the zoo's settings on the step budget rlbook trains
:data:`rlbook.experiments.ppo.PENDULUM_CONFIG` for (196 608 steps: 48 rollouts of
4 x 1024). ``--peer-envs`` picks them; ``--no-rlbook`` skips rlbook's CartPole
runs. SB3 is not a dependency of the course (``pip install stable-baselines3``,
which pulls in PyTorch).

The matrices are small, so BLAS threads only cost time on a busy machine; run
with ``OPENBLAS_NUM_THREADS=1`` to measure one thread (the script prints the
setting).

Run from the repository root::

    python benchmarks/bench_ppo.py [--seeds 0-4] [--lqr] [--peer sb3]
                                   [--peer-envs cartpole,pendulum] [--no-rlbook]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import gymnasium as gym
import numpy as np

from rlbook.envs import LinearQuadraticEnv
from rlbook.evaluation import SOLVED_EPISODES, eval_seeds, evaluate_greedy
from rlbook.experiments import parse_seeds
from rlbook.experiments.ppo import LQR_CONFIG, PENDULUM_CONFIG, lqr_gain
from rlbook.ppo import PPOConfig, train_ppo
from rlbook.timing import REFERENCE_MS, calibration_ms

#: rl-baselines3-zoo hyperparams/ppo.yml, CartPole-v1 (1e5 steps)
SB3_ZOO = dict(
    n_steps=32,
    batch_size=256,
    gae_lambda=0.8,
    gamma=0.98,
    n_epochs=20,
    ent_coef=0.0,
    learning_rate=1e-3,  # the zoo anneals it linearly: lin_0.001
    clip_range=0.2,  # lin_0.2
)
SB3_ENVS, SB3_STEPS = 8, 100_000
#: rl-baselines3-zoo hyperparams/ppo.yml, Pendulum-v1 (its budget there is 1e5)
SB3_ZOO_PENDULUM = dict(
    n_steps=1024,
    gae_lambda=0.95,
    gamma=0.9,
    n_epochs=10,
    ent_coef=0.0,
    learning_rate=1e-3,
    clip_range=0.2,
    use_sde=True,
    sde_sample_freq=4,
)
SB3_PENDULUM_ENVS = 4
#: rlbook's Pendulum-v1 budget: whole rollouts of PENDULUM_CONFIG
PENDULUM_STEPS = (
    PENDULUM_CONFIG.total_steps
    // (PENDULUM_CONFIG.n_envs * PENDULUM_CONFIG.n_steps)
    * (PENDULUM_CONFIG.n_envs * PENDULUM_CONFIG.n_steps)
)


def cartpole(seeds: list[int]) -> list[float]:
    print("PPO, CartPole-v1, PPOConfig() defaults")
    print("seed  train  checks  counted  eval(100)  solved  wall_s")
    walls, solved = [], 0
    for s in seeds:
        start = time.perf_counter()
        run = train_ppo(gym.make("CartPole-v1"), PPOConfig(), seed=s)
        wall = time.perf_counter() - start
        ev = evaluate_greedy(run.agent, gym.make("CartPole-v1"), eval_seeds(s))
        a = run.history.attrs
        walls.append(wall)
        solved += ev.solved()
        print(
            f"{s:4d} {a['env_steps']:6d} {a['eval_steps']:7d} "
            f"{a['total_env_steps']:8d} {ev.mean_return:10.1f}  {ev.solved()!s:6} "
            f"{wall:7.2f}"
        )
    print(f"solved {solved}/{len(seeds)} (mean of {SOLVED_EPISODES} greedy >= 475)")
    return walls


def lqr(seeds: list[int]) -> None:
    K = LinearQuadraticEnv().optimal_gain()
    print(f"\nPPO, LinearQuadraticEnv, LQR_CONFIG; optimal_gain() = {K.round(4)}")
    for s in seeds:
        start = time.perf_counter()
        run = train_ppo(LinearQuadraticEnv(), LQR_CONFIG, seed=s)
        wall = time.perf_counter() - start
        Kp = lqr_gain(run)
        err = np.linalg.norm(Kp - K) / np.linalg.norm(K)
        print(f"seed {s}: K = {Kp.round(4)}, error {err:.2%}, {wall:.1f} s")


class _Greedy:
    """An SB3 model's deterministic action, as an rlbook agent."""

    def __init__(self, model, discrete: bool):
        self.model, self.discrete = model, discrete

    def greedy_action(self, obs):
        a = self.model.predict(obs, deterministic=True)[0]
        return int(a) if self.discrete else a


def sb3(seeds: list[int], envs: list[str]) -> None:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    torch.set_num_threads(1)
    runs = {
        "cartpole": ("CartPole-v1", SB3_ENVS, SB3_STEPS, SB3_ZOO, True),
        "pendulum": (
            "Pendulum-v1",
            SB3_PENDULUM_ENVS,
            PENDULUM_STEPS,
            SB3_ZOO_PENDULUM,
            False,
        ),
    }
    for key in envs:
        env_id, n_envs, steps, zoo, discrete = runs[key]
        print(f"\nStable-Baselines3 PPO, {env_id}, rl-zoo settings, {steps} steps")
        print("seed  eval(100)  solved  trained  wall_s")
        for s in seeds:
            start = time.perf_counter()
            venv = make_vec_env(env_id, n_envs=n_envs, seed=s)
            kw = dict(zoo)
            if discrete:  # the zoo anneals both linearly: lin_0.001, lin_0.2
                kw["learning_rate"] = lambda p, lr=zoo["learning_rate"]: lr * p
                kw["clip_range"] = lambda p, c=zoo["clip_range"]: c * p
            model = PPO("MlpPolicy", venv, seed=s, device="cpu", verbose=0, **kw)
            model.learn(steps)
            wall = time.perf_counter() - start
            ev = evaluate_greedy(
                _Greedy(model, discrete), gym.make(env_id), eval_seeds(s)
            )
            solved = ev.solved() if discrete else float("nan")
            print(
                f"{s:4d} {ev.mean_return:10.1f}  {solved!s:6} "
                f"{model.num_timesteps:7d} {wall:7.1f}",
                flush=True,
            )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", default="0-4")
    p.add_argument("--lqr", action="store_true")
    p.add_argument("--peer", choices=["sb3"])
    p.add_argument("--peer-envs", default="cartpole,pendulum")
    p.add_argument("--no-rlbook", action="store_true")
    args = p.parse_args()
    peer_envs = [e.strip() for e in args.peer_envs.split(",") if e.strip()]
    if not peer_envs or set(peer_envs) - {"cartpole", "pendulum"}:
        p.error(f"--peer-envs must name cartpole and/or pendulum, got {peer_envs}")
    seeds = parse_seeds(args.seeds)
    print(f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}")
    before = calibration_ms()
    print(f"calibration before: sum(range(1000000)) = {before:.1f} ms")
    walls = [] if args.no_rlbook else cartpole(seeds)
    if args.lqr:
        lqr(seeds)
    if args.peer == "sb3":
        sb3(seeds, peer_envs)
    after = calibration_ms()
    print(f"calibration after: {after:.1f} ms (reference machine ~{REFERENCE_MS:.0f})")
    scale = REFERENCE_MS / min(before, after)
    if walls:
        med = statistics.median(walls)
        print(
            f"median CartPole wall {med:.2f} s here, ~{med * scale:.2f} s on the "
            "reference"
        )


if __name__ == "__main__":
    main()
