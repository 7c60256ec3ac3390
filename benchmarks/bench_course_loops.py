"""Two loops the chapters and the book build run many times, against the plain
code they replace, measured side by side in one run:

* ``rlbook.mdp.sample_trajectory`` (chapter 2 samples 8 000 robot episodes)
  against the same simulation written with ``rng.choice`` for every draw, which
  makes the same draws (``tests/test_mdp.py`` checks they agree);
* ``rlbook.widgets.figure_png`` (every explorer frame: 25 in each build of the
  book, one per slider move in JupyterLab) against ``Figure.savefig``, which gives
  the same bytes.

Each pair alternates, run after run; the figures are medians, and the calibration
is printed before and after. Run: ``python benchmarks/bench_course_loops.py``.
"""

import io
import statistics
import time

import gymnasium as gym
import numpy as np

import rlbook.envs  # noqa: F401  (registers the course's environments)
from rlbook.envs.gridworld import example_3_5
from rlbook.mdp import TabularMDP, as_policy_matrix, sample_trajectory
from rlbook.timing import calibration_line
from rlbook.widgets import figure_png, gridworld_gamma_explorer

EPISODES, STEPS = 500, 50


def robot() -> TabularMDP:
    """Chapter 2's walking robot (``rlbook/WalkingRobot-v0``) as a model."""
    return TabularMDP.from_gymnasium(gym.make("rlbook/WalkingRobot-v0"), gamma=0.9)


def by_choice(mdp, pi, s, max_steps, rng):
    """The simulation with ``rng.choice`` for every draw (what it replaces)."""
    states = [s]
    for _ in range(max_steps):
        if mdp.terminal_mask[s]:
            break
        a = int(rng.choice(mdp.n_actions, p=pi[s]))
        s, _, _ = mdp.sample_step(s, a, rng)
        states.append(s)
    return states


def episodes_fast(mdp, policy):
    rng = np.random.default_rng(0)
    for _ in range(EPISODES):
        sample_trajectory(mdp, policy, 2, STEPS, rng)


def episodes_choice(mdp, policy):
    rng, pi = np.random.default_rng(0), as_policy_matrix(mdp, policy)
    for _ in range(EPISODES):
        by_choice(mdp, pi, 2, STEPS, rng)


def savefig_png(fig, dpi=80):
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    return buf.getvalue()


def alternate(pairs, rounds):
    """``{name: [seconds, ...]}``: every function of ``pairs`` once per round."""
    times = {name: [] for name in pairs}
    for i in range(rounds):
        order = list(pairs) if i % 2 == 0 else list(pairs)[::-1]
        for name in order:
            start = time.perf_counter()
            pairs[name]()
            times[name].append(time.perf_counter() - start)
    return {name: statistics.median(t) for name, t in times.items()}


def main():
    print("before:", calibration_line())
    mdp = robot()
    policy = np.zeros(mdp.n_states, dtype=int)  # always step forward
    walk = alternate(
        {
            "rng.choice loop": lambda: episodes_choice(mdp, policy),
            "sample_trajectory": lambda: episodes_fast(mdp, policy),
        },
        rounds=9,
    )

    def frame():
        return gridworld_gamma_explorer(example_3_5(), gamma=0.9).figure

    assert figure_png(frame()) == savefig_png(frame())  # the same bytes
    fig = frame()
    png = alternate(
        {"savefig": lambda: savefig_png(fig), "figure_png": lambda: figure_png(fig)},
        rounds=15,
    )
    print("after: ", calibration_line())
    base, new = walk["rng.choice loop"], walk["sample_trajectory"]
    print(f"{EPISODES} episodes of at most {STEPS} steps (medians of 9, alternating):")
    print(f"  rng.choice loop     {base * 1e3:7.1f} ms   1.00")
    print(f"  sample_trajectory   {new * 1e3:7.1f} ms   {base / new:4.1f}x faster")
    base, new = png["savefig"], png["figure_png"]
    print("one gridworld explorer frame, same PNG bytes (medians of 15, alternating):")
    print(f"  savefig             {base * 1e3:7.1f} ms   1.00")
    print(f"  figure_png          {new * 1e3:7.1f} ms   {base / new:4.2f}x faster")


if __name__ == "__main__":
    main()
