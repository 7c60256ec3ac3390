"""Speed of rlbook.tabular.train against a bare Gymnasium loop (chapter 4).

Prints, for CliffWalking-v1 and FrozenLake-v1, the environment steps per second of

* a bare loop of ``env.step`` with random actions (drawn in advance, so the loop does
  nothing but step and reset), and
* ``train()`` for each tabular agent (ε-greedy action, TD update, episode logging),

both on the environment of ``gym.make`` and on :class:`rlbook.tabular.FastToyTextEnv`
(the same trajectories without wrappers or numpy sampling; the chapter uses it), as
medians of several repeats in the same process, with the ratio train / bare (goal:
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
    FastToyTextEnv,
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


def make(env_id: str, fast: bool) -> gym.Env:
    env = gym.make(env_id)
    return FastToyTextEnv(env) if fast else env


def bare_loop(env_id: str, n_steps: int, seed: int, fast: bool = False) -> float:
    """Steps per second of ``env.step`` with pre-drawn random actions."""
    env = make(env_id, fast)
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


def train_rate(env_id: str, cls: type, seed: int, fast: bool = False) -> float:
    """Steps per second of ``train`` (all env steps of all episodes)."""
    cfg = ENVS[env_id]
    env = make(env_id, fast)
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
            lambda: FastToyTextEnv(gym.make("CliffWalking-v1")),
            range(20),
            agent=lambda s, cls=cls: cls(
                48, 4, alpha=0.5, gamma=1.0, epsilon=0.1, seed=s
            ),
            episodes=500,
        )
    return time.perf_counter() - start


def main() -> None:
    from rlbook.timing import calibration_line

    print(calibration_line())
    for env_id in ENVS:
        for fast in (False, True):
            kind = "FastToyTextEnv" if fast else "gym.make"
            bare = statistics.median(
                bare_loop(env_id, BARE_STEPS, r, fast) for r in range(REPEATS)
            )
            print(f"{env_id} ({kind}): bare env.step loop {bare:10,.0f} steps/s")
            for name, cls in AGENTS.items():
                rate = statistics.median(
                    train_rate(env_id, cls, r, fast) for r in range(REPEATS)
                )
                print(
                    f"  train {name:15s} {rate:10,.0f} steps/s  ratio {rate / bare:.2f}"
                )
    seconds = statistics.median(cliff_experiment() for _ in range(3))
    print(f"cliff experiment (3 x 20 runs x 500 episodes, fast env): {seconds:.1f} s")
    print(calibration_line())


if __name__ == "__main__":
    main()
