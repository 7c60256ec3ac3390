"""Slider explorers for chapters 1, 3 and 4, built on :class:`FigureExplorer`."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import ipywidgets as widgets
import numpy as np

from rlbook.dp import optimal_actions, value_iteration
from rlbook.plots.curves import plot_learning_curve
from rlbook.plots.grid import plot_policy, plot_values
from rlbook.rollout import train_seeds
from rlbook.tabular import QLearningAgent, SarsaAgent, train
from rlbook.widgets.base import FigureExplorer

__all__ = ["cliff_td_explorer", "discount_explorer", "gridworld_gamma_explorer"]


def _gamma_slider(gamma: float, low: float = 0.0, high: float = 1.0) -> Any:
    if not low <= gamma <= high:
        raise ValueError(f"gamma must be in [{low}, {high}], got {gamma}")
    return widgets.FloatSlider(
        value=gamma,
        min=low,
        max=high,
        step=0.01,
        description="gamma",
        continuous_update=False,
        readout_format=".2f",
    )


def discount_explorer(rewards: Any, gamma: float = 0.9) -> FigureExplorer:
    """Bars of ``gamma**t * r_t`` for a reward sequence, and the return
    ``G_0 = sum_t gamma**t r_t`` (chapter 1)."""
    r = np.asarray(rewards, dtype=float)
    if r.ndim != 1 or r.size == 0:
        raise ValueError(
            f"rewards must be a non-empty 1-D sequence, got shape {r.shape}"
        )
    t = np.arange(r.size)

    def draw(fig: Any, gamma: float) -> str:
        ax = fig.add_subplot()
        w = gamma**t
        ax.bar(t, r, color="0.85", label="reward $r_t$")
        ax.bar(t, w * r, color="C0", label=r"discounted $\gamma^t r_t$")
        ax.plot(t, w * np.abs(r).max(), "k:", label=r"weight $\gamma^t$ (scaled)")
        ax.set_xlabel("time step t")
        ax.set_ylabel("reward")
        ax.set_title(f"gamma = {gamma:.2f}")
        ax.legend(loc="upper right", fontsize=8)
        G = float(np.sum(w * r))
        return f"G<sub>0</sub> = {G:.3f} &nbsp; (undiscounted sum {r.sum():.1f})"

    return FigureExplorer(
        draw,
        {"gamma": _gamma_slider(gamma)},
        figsize=(6, 3.2),
        title="discount_explorer",
    )


def gridworld_gamma_explorer(env: Any, gamma: float = 0.9) -> FigureExplorer:
    """Optimal values and policy of a gridworld as the discount factor changes
    (chapter 3). ``env`` is a :class:`~rlbook.envs.gridworld.GridWorldEnv`
    (``gamma`` stays below 1 so continuing tasks keep finite values)."""
    shape = env.unwrapped.shape
    base = env.unwrapped.to_mdp(gamma)

    def draw(fig: Any, gamma: float) -> str:
        res = value_iteration(base.with_gamma(gamma), tol=1e-6)
        fig.set_layout_engine("constrained")
        ax1, ax2 = fig.subplots(1, 2)
        plot_values(ax1, res.V, shape, title=f"v* with gamma = {gamma:.2f}")
        plot_values(ax2, res.V, shape, fmt="", title="optimal actions")
        plot_policy(ax2, optimal_actions(res.Q, atol=1e-4), shape, color="w")
        return (
            f"max v* = {res.V.max():.2f}, min v* = {res.V.min():.2f}, "
            f"{res.iterations} sweeps of value iteration"
        )

    return FigureExplorer(
        draw,
        {"gamma": _gamma_slider(gamma, 0.0, 0.99)},
        figsize=(8, 3.8),
        title="gridworld_gamma_explorer",
    )


def cliff_td_explorer(
    alpha: float = 0.5,
    epsilon: float = 0.1,
    *,
    runs: int = 3,
    episodes: int = 200,
    seed: int = 0,
) -> FigureExplorer:
    """Online returns of Q-learning and SARSA on ``CliffWalking-v1`` for the chosen
    step size alpha and exploration rate epsilon (chapter 4).

    Each redraw trains both methods (``runs`` x ``episodes``, gamma = 1) and plots
    their mean online return per episode with a 10-episode moving average.
    """
    methods = {
        "Q-learning": (QLearningAgent, "tab:red"),
        "SARSA": (SarsaAgent, "tab:blue"),
    }

    def draw(fig: Any, alpha: float, epsilon: float) -> str:
        ax = fig.add_subplot()
        means = []
        for name, (cls, color) in methods.items():
            res = train_seeds(
                train,
                lambda: gym.make("CliffWalking-v1"),
                range(seed, seed + runs),
                agent=lambda s, cls=cls: cls(
                    48, 4, alpha=alpha, gamma=1.0, epsilon=epsilon, seed=s
                ),
                episodes=episodes,
                max_steps=2000,
            )
            curve = res.curve()
            plot_learning_curve(ax, curve, window=10, label=name, color=color)
            means.append(f"{name}: {curve[-50:].mean():.1f}")
        ax.set(
            ylim=(-150, 0),
            xlabel="episode",
            ylabel="online return",
            title=f"alpha = {alpha:.2f}, epsilon = {epsilon:.2f}",
        )
        ax.legend(loc="lower right")
        return "mean online return, last 50 episodes: " + ", ".join(means)

    opts = {"continuous_update": False, "readout_format": ".2f"}
    controls = {
        "alpha": widgets.FloatSlider(
            value=alpha, min=0.05, max=1.0, step=0.05, description="alpha", **opts
        ),
        "epsilon": widgets.FloatSlider(
            value=epsilon, min=0.0, max=0.5, step=0.05, description="epsilon", **opts
        ),
    }
    return FigureExplorer(draw, controls, figsize=(6.5, 3.5), title="cliff_td_explorer")
