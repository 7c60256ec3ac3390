"""Speed of rlbook.tabular.train against a bare Gymnasium loop (chapter 4).

Prints, for CliffWalking-v1 and FrozenLake-v1, the environment steps per second of

* a bare loop of ``env.step`` with random actions (drawn in advance, so the loop does
  nothing but step and reset), and
* ``train()`` for each tabular agent (ε-greedy action, TD update, episode logging),

as medians of several repeats in the same process, with the ratio train / bare (goal:
at least 0.5). Then the time of chapter 4's cliff experiment (3 methods x 20 runs x
500 episodes). Run with ``python benchmarks/bench_tabular.py``; not part of pytest.
"""

from __future__ import annotations

import statistics
import time

import gymnasium as gym
import numpy as np

from rlbook.rollout import train_seeds
from rlbook.tabular import (
    ExpectedSarsaAgent,
    QLearningAgent,
    SarsaAgent,
    train,
)

REPEATS = 5
BARE_STEPS = 100_000
AGENTS = {
    "Q-learning": QLearningAgent,
    "SARSA": SarsaAgent,
    "Expected SARSA": ExpectedSarsaAgent,
}
ENVS = {
    "CliffWalking-v1": {"episodes": 500, "alpha": 0.5, "gamma": 1.0},
    "FrozenLake-v1": {"episodes": 3000, "alpha": 0.1, "gamma": 0.99},
}


def bare_loop(env_id: str, n_steps: int, seed: int) -> float:
    """Steps per second of ``env.step`` with pre-drawn random actions."""
    env = gym.make(env_id)
    actions = np.random.default_rng(seed).integers(env.action_space.n, size=n_steps)
    actions = actions.tolist()
    step, reset = env.step, env.reset
    reset(seed=seed)
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = step(a)
        if terminated or truncated:
            reset()
    return n_steps / (time.perf_counter() - start)


def train_rate(env_id: str, cls: type, seed: int) -> float:
    """Steps per second of ``train`` (all env steps of all episodes)."""
    cfg = ENVS[env_id]
    env = gym.make(env_id)
    agent = cls(
        env.observation_space.n,
        env.action_space.n,
        alpha=cfg["alpha"],
        gamma=cfg["gamma"],
        epsilon=0.1,
        seed=seed,
    )
    start = time.perf_counter()
    log = train(env, agent, cfg["episodes"], seed=seed).history
    return int(log["length"].sum()) / (time.perf_counter() - start)


def cliff_experiment() -> float:
    """Seconds for chapter 4's comparison: 3 methods x 20 runs x 500 episodes."""
    start = time.perf_counter()
    for cls in AGENTS.values():
        train_seeds(
            train,
            lambda: gym.make("CliffWalking-v1"),
            range(20),
            agent=lambda s, cls=cls: cls(
                48, 4, alpha=0.5, gamma=1.0, epsilon=0.1, seed=s
            ),
            episodes=500,
        )
    return time.perf_counter() - start


def main() -> None:
    for env_id in ENVS:
        bare = statistics.median(
            bare_loop(env_id, BARE_STEPS, r) for r in range(REPEATS)
        )
        print(f"{env_id}: bare env.step loop {bare:10,.0f} steps/s")
        for name, cls in AGENTS.items():
            rate = statistics.median(train_rate(env_id, cls, r) for r in range(REPEATS))
            print(f"  train {name:15s} {rate:10,.0f} steps/s   ratio {rate / bare:.2f}")
    seconds = statistics.median(cliff_experiment() for _ in range(3))
    print(f"cliff experiment (3 x 20 runs x 500 episodes): {seconds:.1f} s")


if __name__ == "__main__":
    main()
