"""Speed and reliability of rlbook.dqn.train_dqn on CartPole-v1 (chapter 5).

For each seed (default 0-4) trains ``DQNConfig()`` (the tuned defaults) and prints
the wall time, the training env steps, the env steps of the early-stop checks, the
episodes, and the greedy evaluation of the protocol (:mod:`rlbook.evaluation`): 100
episodes on ``eval_seeds(seed)``, used by no training run and no early-stop check.
A seed *solves* CartPole-v1 when their mean return is >= 475. To compare wall times
between learners, use ``benchmarks/bench_learners.py`` (interleaved runs).

The bar: at least 4 of 5 seeds solve it within 100 000 env steps with a median wall
time <= 60 s on a 2-core machine where ``python -m timeit "sum(range(1000000))"``
takes about 25 ms (the script prints that figure; scale by it elsewhere). The goal:
5 of 5, within 50 000 steps, median <= 20 s.

``--peer sb3`` also trains Stable-Baselines3's DQN with the rl-baselines3-zoo
settings for CartPole-v1 on the same seeds, in the same run, evaluated the same
way, and prints the ratios. It is not a dependency of the course; install it with
``pip install stable-baselines3`` (it pulls in PyTorch: on a machine without a
GPU, install a CPU build of torch first). ``--threads`` needs ``threadpoolctl``.

Run from the repository root::

    python benchmarks/bench_dqn.py [--seeds 0-4] [--threads 1] [--peer sb3]
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np

from rlbook.dqn import DQNConfig, train_dqn
from rlbook.evaluation import SOLVED_RETURN, eval_seeds, evaluate_greedy
from rlbook.timing import calibration_line

SOLVED = SOLVED_RETURN

#: rl-baselines3-zoo hyperparams/dqn.yml, CartPole-v1
SB3_ZOO = dict(
    learning_rate=2.3e-3,
    batch_size=64,
    buffer_size=100_000,
    learning_starts=1000,
    gamma=0.99,
    target_update_interval=10,
    train_freq=256,
    gradient_steps=128,
    exploration_fraction=0.16,
    exploration_final_eps=0.04,
    policy_kwargs=dict(net_arch=[256, 256]),
)
SB3_STEPS = 50_000


def parse_seeds(text: str) -> list[int]:
    if "-" in text:
        lo, hi = (int(v) for v in text.split("-"))
        return list(range(lo, hi + 1))
    return [int(v) for v in text.split(",")]


def final_eval(agent, seed: int) -> float:
    env = gym.make("CartPole-v1")
    return evaluate_greedy(agent, env, eval_seeds(seed)).mean_return


def run_rlbook(seed: int, config: DQNConfig) -> dict:
    start = time.perf_counter()
    run = train_dqn(gym.make("CartPole-v1"), config, seed=seed)
    wall = time.perf_counter() - start
    h = run.history
    return dict(
        wall=wall,
        steps=h.attrs["env_steps"],
        eval_steps=h.attrs["eval_steps"],
        episodes=len(h),
        eval=final_eval(run.agent, seed),
    )


class _SB3Agent:
    """``greedy_action`` for a trained Stable-Baselines3 model."""

    def __init__(self, model) -> None:
        self.model = model

    def greedy_action(self, state) -> int:
        action, _ = self.model.predict(np.asarray(state), deterministic=True)
        return int(action)


def run_sb3(seed: int, threads: int | None = None) -> dict:
    import torch
    from stable_baselines3 import DQN

    if threads is not None:  # threadpoolctl bounds BLAS, not torch's own threads
        torch.set_num_threads(threads)

    env = gym.make("CartPole-v1")
    start = time.perf_counter()
    model = DQN("MlpPolicy", env, seed=seed, verbose=0, device="cpu", **SB3_ZOO)
    model.learn(total_timesteps=SB3_STEPS)
    wall = time.perf_counter() - start
    episodes = len(model.ep_info_buffer) if model.ep_info_buffer is not None else 0
    return dict(
        wall=wall,
        steps=SB3_STEPS,
        eval_steps=0,
        episodes=episodes,  # SB3 keeps the last 100 only
        eval=final_eval(_SB3Agent(model), seed),
    )


def report(name: str, rows: dict[int, dict]) -> None:
    print(f"\n{name}")
    print(
        f"{'seed':>4} {'wall s':>7} {'env steps':>9} {'eval steps':>10} "
        f"{'episodes':>8} {'eval':>6} solved"
    )
    for seed, r in rows.items():
        print(
            f"{seed:>4} {r['wall']:7.1f} {r['steps']:9d} {r['eval_steps']:10d} "
            f"{r['episodes']:8d} {r['eval']:6.1f} {r['eval'] >= SOLVED}"
        )
    walls = [r["wall"] for r in rows.values()]
    solved = sum(r["eval"] >= SOLVED for r in rows.values())
    print(
        f"solved {solved}/{len(rows)}, median wall {statistics.median(walls):.1f} s, "
        f"max env steps {max(r['steps'] for r in rows.values())}"
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", default="0-4")
    p.add_argument(
        "--threads",
        type=int,
        default=None,
        help="limit BLAS threads (threadpoolctl) and the peer's torch threads",
    )
    p.add_argument("--peer", choices=["sb3"], default=None)
    args = p.parse_args()
    seeds = parse_seeds(args.seeds)

    limiter = None
    if args.threads is not None:
        try:
            from threadpoolctl import threadpool_limits
        except ImportError:
            p.error("--threads needs threadpoolctl (pip install threadpoolctl)")
        limiter = threadpool_limits(args.threads)
    print(calibration_line())
    print(f"BLAS threads: {'default' if args.threads is None else args.threads}")
    ours = {s: run_rlbook(s, DQNConfig()) for s in seeds}
    report("rlbook.dqn.train_dqn, DQNConfig()", ours)
    if args.peer == "sb3":
        try:
            import stable_baselines3  # noqa: F401
        except ImportError:
            print(
                "\n--peer sb3: stable-baselines3 is not installed (pip install "
                "stable-baselines3, after a CPU build of torch on a machine "
                "without a GPU)"
            )
        else:
            peer = {s: run_sb3(s, args.threads) for s in seeds}
            report(f"Stable-Baselines3 DQN, zoo settings, {SB3_STEPS} steps", peer)
            ratio = statistics.median(r["wall"] for r in peer.values()) / (
                statistics.median(r["wall"] for r in ours.values())
            )
            print(f"\nmedian wall time SB3 / rlbook: {ratio:.1f}x")
    print(f"\nafter the runs: {calibration_line()}")
    if limiter is not None:
        limiter.unregister()


if __name__ == "__main__":
    main()
