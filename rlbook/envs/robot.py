"""The walking robot: the first environment of the course (chapters 1 and 2).

A robot walks forward along a narrow path. Each step forward earns +1 but the robot
may drift sideways; stepping off the path is a fall, which earns -1 and ends the
episode. Small enough to write out as arrays, rich enough to need a policy.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rlbook._validate import check_index, check_int, check_number
from rlbook.mdp import TabularMDP

__all__ = ["FORWARD", "LEFT", "RIGHT", "WalkingRobotEnv", "plot_transitions"]

FORWARD, LEFT, RIGHT = 0, 1, 2


class WalkingRobotEnv(gym.Env):
    """A robot walking along a path ``width`` cells wide.

    ## Description
    The robot's state is its lateral position ``y`` on the path, ``0 .. width - 1``
    (the centre is ``width // 2``), plus one extra state ``width`` meaning "fallen".
    Walking forward makes progress but the robot drifts: with probability ``drift``
    it slides one cell left, with probability ``drift`` one cell right. Side steps
    are exact and make no progress. Leaving the path is a fall.

    ## Action Space
    ``Discrete(3)``: 0 = step forward, 1 = side step left (y - 1), 2 = side step
    right (y + 1).

    ## Observation Space
    ``Discrete(width + 1)``: the lateral position, or ``width`` once fallen.

    ## Rewards
    +1 for a step forward that stays on the path, -1 for a fall (whatever the
    action), 0 for a side step that stays on the path.

    ## Starting State
    The centre of the path, ``width // 2``.

    ## Episode End
    Termination: the robot falls (enters state ``width``). Truncation: after
    ``max_episode_steps`` steps.

    ## Arguments
    ``width`` (default 5), ``drift`` in ``[0, 0.5]`` (default 0.2),
    ``max_episode_steps`` (default 50), ``render_mode`` ``"ansi"`` or None.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 4}

    def __init__(
        self,
        width: int = 5,
        drift: float = 0.2,
        max_episode_steps: int = 50,
        render_mode: str | None = None,
    ) -> None:
        width = check_int(width, "width", low=1)
        drift = check_number(drift, "drift", low=0, high=0.5)
        max_episode_steps = check_int(max_episode_steps, "max_episode_steps", low=1)
        if render_mode not in (None, "ansi"):
            raise ValueError(f"render_mode must be None or 'ansi', got {render_mode!r}")
        self.width = int(width)
        self.drift = float(drift)
        self.max_episode_steps = int(max_episode_steps)
        self.render_mode = render_mode
        self.fallen = self.width
        self.start = self.width // 2
        self.observation_space = spaces.Discrete(self.width + 1)
        self.action_space = spaces.Discrete(3)
        #: toy-text convention: the start distribution (always the centre)
        self.initial_state_distrib = np.zeros(self.width + 1)
        self.initial_state_distrib[self.start] = 1.0
        self.P = self._build_model()
        self.s = self.start
        self._t = 0
        self._started = False  # step() needs a reset() first, as Gymnasium's

    def _land(self, y: int, reward: float) -> tuple[int, float, bool]:
        if 0 <= y < self.width:
            return y, reward, False
        return self.fallen, -1.0, True

    def _build_model(
        self,
    ) -> dict[int, dict[int, list[tuple[float, int, float, bool]]]]:
        P: dict[int, dict[int, list[tuple[float, int, float, bool]]]] = {}
        for y in range(self.width):
            fwd = [(self.drift, y - 1), (1 - 2 * self.drift, y), (self.drift, y + 1)]
            P[y] = {
                FORWARD: [(p, *self._land(y2, 1.0)) for p, y2 in fwd if p > 0],
                LEFT: [(1.0, *self._land(y - 1, 0.0))],
                RIGHT: [(1.0, *self._land(y + 1, 0.0))],
            }
        P[self.fallen] = {a: [(1.0, self.fallen, 0.0, True)] for a in range(3)}
        return P

    def to_mdp(self, gamma: float) -> TabularMDP:
        """The exact model as a TabularMDP; the "fallen" state is terminal."""
        return TabularMDP.from_gymnasium(self, gamma)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[int, dict[str, Any]]:
        super().reset(seed=seed)
        self.s = self.start
        self._t = 0
        self._started = True
        return self.s, {}

    def step(self, action: Any) -> tuple[int, float, bool, bool, dict[str, Any]]:
        if not self._started:
            raise RuntimeError("call reset() before step()")
        action = check_index(action, 3, "action")  # a bool is not an action
        outcomes = self.P[self.s][action]
        i = 0
        if len(outcomes) > 1:
            i = int(self.np_random.choice(len(outcomes), p=[o[0] for o in outcomes]))
        _, s_next, reward, terminated = outcomes[i]
        self.s = int(s_next)
        self._t += 1
        truncated = not terminated and self._t >= self.max_episode_steps
        return self.s, float(reward), bool(terminated), bool(truncated), {}

    def render(self) -> str | None:
        if self.render_mode != "ansi":
            return None
        if self.s == self.fallen:
            return "|" + " " * self.width + "|  fallen\n"
        return (
            "|"
            + "".join("R" if y == self.s else "." for y in range(self.width))
            + "|\n"
        )


def plot_transitions(ax: Any, env: WalkingRobotEnv, action: int = FORWARD) -> list:
    """Draw the robot's transition diagram for one action, read from ``env.P``.

    One circle per cell (and one for "fallen"); an arrow for every transition of
    ``action`` with positive probability, labelled ``probability, reward``.

    Returns
    -------
    list of the arrow annotations (one per transition drawn).
    """
    from matplotlib.patches import Circle

    env = getattr(env, "unwrapped", env)
    check_index(action, 3, "action")
    W = env.width
    pos = {y: (2.0 * y, 0.0) for y in range(W)} | {W: (W - 1.0, -2.6)}
    for s, (x, y) in pos.items():
        ax.add_patch(Circle((x, y), 0.42, fc="white", ec="k", lw=1.2))
        name, size = ("fallen", 9) if s == W else (str(s), 11)
        ax.text(x, y, name, ha="center", va="center", fontsize=size)
    arrows = [
        _transition_arrow(ax, pos[s], pos[s2], f"{p:.1f}, {r:+.0f}", s, s2, W)
        for s in range(W)
        for p, s2, r, _ in env.P[s][action]
    ]
    ax.set_xlim(-1.0, 2.0 * W - 1.0)
    ax.set_ylim(-3.3, 1.6)
    ax.set_aspect("equal")
    ax.axis("off")
    return arrows


def _transition_arrow(ax, start, end, label, s, s2, fallen):
    """One labelled arrow of :func:`plot_transitions` (a loop when ``s2 == s``)."""
    (x1, y1), (x2, y2) = start, end
    style = {"arrowstyle": "->", "lw": 1.0}
    if s2 == s:  # a loop above the cell
        style["connectionstyle"] = "arc3,rad=-2.2"
        ax.text(x1, y1 + 1.05, label, ha="center", fontsize=8)
        return ax.annotate(
            "", xy=(x1 + 0.2, y1 + 0.4), xytext=(x1 - 0.2, y1 + 0.4), arrowprops=style
        )
    bend = 0.0 if s2 == fallen else 0.35
    style |= {"shrinkA": 12, "shrinkB": 12, "connectionstyle": f"arc3,rad={bend}"}
    off = 0.0 if s2 == fallen else (-0.55 if s2 > s else 0.35)
    ax.text(
        (x1 + x2) / 2, (y1 + y2) / 2 + off, label, ha="center", fontsize=8, color="0.2"
    )
    return ax.annotate("", xy=(x2, y2), xytext=(x1, y1), arrowprops=style)
