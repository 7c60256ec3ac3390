"""Cart-pole drawing, the 163 CS229 boxes and trajectory animations (chapter 8)."""

from __future__ import annotations

import hashlib
import re
from pathlib import Path
from tempfile import TemporaryDirectory
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib import animation
from matplotlib.patches import Rectangle

from rlbook._validate import check_bool, check_int
from rlbook.envs.cartpole import (
    FAILURE_STATE,
    NUM_STATES,
    X_LIMIT,
    CartPolePhysics,
)

__all__ = [
    "CartPoleArtists",
    "animate_trajectory",
    "animation_html",
    "draw_cartpole",
    "plot_state_boxes",
]

CART_WIDTH = 0.5  # m, drawing only
CART_HEIGHT = 0.25  # m, drawing only

# Bin labels match discretize's strict edges: each bin is [lower, upper).
_X_LABELS = (r"$x<-1.5$", r"$-1.5\leq x<1.5$", r"$x\geq 1.5$")
_XD_LABELS = (
    r"$\dot x<-0.5$",
    r"$-0.5\leq\dot x<0.5$",
    r"$\dot x\geq 0.5$",
)
_TH_LABELS = (r"$<-6$", "[-6,-1)", "[-1,0)", "[0,1)", "[1,6)", r"$\geq 6$")
_TD_LABELS = (
    r"$\dot\theta<-50$",
    r"$-50\leq\dot\theta<50$",
    r"$\dot\theta\geq 50$",
)

# Text labels for the player's buttons, replacing the Font Awesome icons that
# matplotlib's template loads from a CDN (HTML entities keep this file ASCII).
_BUTTON_LABELS = {
    "fa fa-minus": "&minus;",
    "fa fa-fast-backward": "|&lt;&lt;",
    "fa fa-step-backward": "|&lt;",
    "fa fa-play fa-flip-horizontal": "&lt;",
    "fa fa-pause": "||",
    "fa fa-play": "&gt;",
    "fa fa-step-forward": "&gt;|",
    "fa fa-fast-forward": "&gt;&gt;|",
    "fa fa-plus": "+",
}


class CartPoleArtists:
    """The track, cart and pole of one Axes, updated in place by :meth:`update`.

    The pole is drawn at its full length, twice ``physics.half_pole_length``.
    """

    def __init__(self, ax: Any, physics: CartPolePhysics | None = None) -> None:
        self.physics = CartPolePhysics() if physics is None else physics
        self.ax = ax
        pole = 2 * self.physics.half_pole_length
        ax.plot([-X_LIMIT, X_LIMIT], [0, 0], color="0.3", linewidth=2)
        for edge in (-X_LIMIT, X_LIMIT):
            ax.plot([edge, edge], [-0.1, 0.1], color="tab:red", linewidth=2)
        self.cart = Rectangle(
            (-CART_WIDTH / 2, 0), CART_WIDTH, CART_HEIGHT, color="tab:blue"
        )
        ax.add_patch(self.cart)
        (self.pole,) = ax.plot(
            [], [], color="tab:orange", linewidth=4, solid_capstyle="round"
        )
        ax.set_xlim(-X_LIMIT - 0.3, X_LIMIT + 0.3)
        ax.set_ylim(-0.3, CART_HEIGHT + pole + 0.1)
        ax.set_aspect("equal")

    def update(self, state: Any) -> list[Any]:
        """Move the drawing to ``state = (x, x_dot, theta, theta_dot)``."""
        x, _, theta, _ = (float(v) for v in state)
        pole = 2 * self.physics.half_pole_length
        self.cart.set_x(x - CART_WIDTH / 2)
        top = CART_HEIGHT
        self.pole.set_data(
            [x, x + pole * np.sin(theta)], [top, top + pole * np.cos(theta)]
        )
        return [self.cart, self.pole]


def draw_cartpole(
    ax: Any, state: Any, physics: CartPolePhysics | None = None
) -> CartPoleArtists:
    """Draw the cart and pole at ``state`` on ``ax`` (the track's ends at +-2.4 m in
    red). ``theta > 0`` leans towards +x. Returns the artists for later updates."""
    artists = CartPoleArtists(ax, physics)
    artists.update(state)
    ax.set_xlabel("x (m)")
    return artists


def plot_state_boxes(
    ax: Any,
    values: Any = None,
    *,
    annotate: bool = True,
    cmap: str = "viridis",
    label: str = "value",
) -> Any:
    """Draw the 162 non-failure CS229 boxes as a 9 x 18 grid.

    Rows: ``x`` bin within ``x_dot`` bin (3 x 3); columns: ``theta`` bin within
    ``theta_dot`` bin (6 x 3). Each cell shows its index ``x_bin + 3 x_dot_bin +
    9 theta_bin + 54 theta_dot_bin``. With ``values`` (shape (163,) or (162,)), cells
    are coloured by ``values[index]`` and a colour bar labelled ``label`` is added.
    Returns the image (or None without values).
    """
    grid_index = np.empty((9, 18), dtype=int)
    for x_dot_bin in range(3):
        for x_bin in range(3):
            for theta_dot_bin in range(3):
                for theta_bin in range(6):
                    grid_index[3 * x_dot_bin + x_bin, 6 * theta_dot_bin + theta_bin] = (
                        x_bin + 3 * x_dot_bin + 9 * theta_bin + 54 * theta_dot_bin
                    )
    image = None
    if values is not None:
        values = np.asarray(values, dtype=float)
        if values.shape not in ((NUM_STATES,), (NUM_STATES - 1,)):
            raise ValueError(
                f"values must have shape (163,) or (162,), got {values.shape}"
            )
        image = ax.imshow(values[grid_index], cmap=cmap, aspect="auto")
        plt.colorbar(image, ax=ax, label=label)
    else:
        ax.imshow(np.zeros((9, 18)), cmap="Greys", vmin=0, vmax=1, aspect="auto")
    for r in np.arange(-0.5, 9.5):
        ax.axhline(r, color="0.6", linewidth=0.5 if (r + 0.5) % 3 else 2)
    for c in np.arange(-0.5, 18.5):
        ax.axvline(c, color="0.6", linewidth=0.5 if (c + 0.5) % 6 else 2)
    if annotate:
        for (r, c), index in np.ndenumerate(grid_index):
            ax.text(c, r, str(index), ha="center", va="center", fontsize=6)
    ax.set_xticks(
        range(18), [_TH_LABELS[c % 6] for c in range(18)], rotation=90, fontsize=6
    )
    ax.set_yticks(range(9), [_X_LABELS[r % 3] for r in range(9)], fontsize=6)
    top = ax.secondary_xaxis("top")
    top.set_xticks([2.5, 8.5, 14.5], [f"{t} deg/s" for t in _TD_LABELS])
    right = ax.secondary_yaxis("right")
    right.set_yticks([1, 4, 7], _XD_LABELS, rotation=90, va="center")
    ax.set_xlabel(r"$\theta$ bin (deg)")
    ax.set_title(
        f"the 162 boxes; box {FAILURE_STATE} is 'fallen or off the track'",
        fontsize=9,
        pad=22,
    )
    return image


def animate_trajectory(
    states: Any,
    physics: CartPolePhysics | None = None,
    *,
    every: int = 5,
    interval: int = 100,
    figsize: tuple[float, float] = (4.0, 2.2),
    dpi: int = 50,
    clock: bool = False,
) -> animation.FuncAnimation:
    """A ``FuncAnimation`` of ``states`` (shape (T, 4)), one frame per ``every`` steps
    plus the last state. The figure is closed so only the animation is shown; pass
    the result to :func:`animation_html`. Frames have no text, so the pixels depend
    only on the geometry.

    Parameters
    ----------
    states : array_like, shape (T, 4)
        ``(x, x_dot, theta, theta_dot)`` per step, e.g. from
        :func:`rlbook.model_based.greedy_rollout`.
    physics : CartPolePhysics, optional
        Gives the pole's length and the time step (CS229's by default).
    every : int
        Draw one frame per ``every`` steps (>= 1).
    interval : int
        Milliseconds between frames in the player.
    figsize, dpi
        Size of each frame (small, to keep the HTML small).
    clock : bool
        Draw a step counter along the bottom edge: a bar that grows with the steps
        taken, over tick marks one second of simulated time apart (drawn, not
        written, so the frames stay free of font rendering).

    Returns
    -------
    matplotlib.animation.FuncAnimation

    Raises
    ------
    ValueError
        If ``states`` is not (T, 4) with T >= 1 or ``every`` is not a positive
        integer.
    """
    states = np.asarray(states, dtype=float)
    if states.ndim != 2 or states.shape[1] != 4 or states.shape[0] < 1:
        raise ValueError(
            f"states must have shape (T, 4) with T >= 1, got {states.shape}"
        )
    every = check_int(every, "every", low=1)
    clock = check_bool(clock, "clock")
    frames = list(range(0, len(states), every))
    if frames[-1] != len(states) - 1:
        frames.append(len(states) - 1)
    fig = plt.figure(figsize=figsize, dpi=dpi)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_axis_off()
    artists = CartPoleArtists(ax, physics)
    draw = _step_clock(ax, artists.physics, len(states) - 1) if clock else None

    def frame(i: int) -> list[Any]:
        drawn = artists.update(states[i])
        return drawn if draw is None else drawn + draw(i)

    anim = animation.FuncAnimation(
        fig, frame, frames=frames, interval=interval, blit=False
    )
    key = states[frames].tobytes() + (b"clock" if clock else b"")
    anim._rlbook_key = hashlib.sha1(key).hexdigest()[:32]
    plt.close(fig)
    return anim


def _step_clock(ax: Any, physics: CartPolePhysics, last: int) -> Any:
    """A bar along the bottom of ``ax`` whose length is the steps taken so far, on
    the track's scale: the full width is ``last`` steps, a tick every second."""
    left, right = ax.get_xlim()
    y = ax.get_ylim()[0] + 0.1
    per_second = 1.0 / physics.dt  # steps
    width = right - left
    for t in np.arange(0.0, last + 1, per_second):
        x = left + width * t / max(last, 1)
        ax.plot([x, x], [y - 0.07, y + 0.07], color="0.4", linewidth=1)
    (bar,) = ax.plot([left, left], [y, y], color="tab:green", linewidth=3)

    def draw(i: int) -> list[Any]:
        bar.set_data([left, left + width * i / max(last, 1)], [y, y])
        return [bar]

    return draw


def animation_html(anim: animation.Animation) -> str:
    """``anim.to_jshtml()`` made reproducible and self-contained.

    Its random element id is replaced by a fixed one (a hash of the frames), so the
    same animation always gives the same HTML; the PNG frames are written without
    the ``Software`` metadata that names matplotlib's version (as
    :func:`rlbook.widgets.base.figure_png` does), so the HTML does not change with
    the installed release; the stylesheet link to Font Awesome
    on a CDN is removed and the icon buttons get text labels (``>`` play, ``||``
    pause, ...), so the player works offline and in exported HTML.

    Parameters
    ----------
    anim : matplotlib.animation.Animation
        Usually from :func:`animate_trajectory`.

    Returns
    -------
    str
        HTML with the frames embedded as base64 PNGs and no external URL.

    Raises
    ------
    ValueError
        If the template changed so that an icon has no text label.
    """
    html = _jshtml(anim)
    html = re.sub(r"<link[^>]*>\s*", "", html)

    def label(match: re.Match) -> str:
        classes = match.group(1)
        if classes not in _BUTTON_LABELS:
            raise ValueError(f"no text label for the animation button {classes!r}")
        return _BUTTON_LABELS[classes]

    html = re.sub(r'<i class="([^"]+)"></i>', label, html)
    ids = sorted(set(re.findall(r"_anim_img([0-9a-f]{32})", html)))
    key = getattr(anim, "_rlbook_key", None)
    if key is None:
        key = hashlib.sha1(re.sub(r"[0-9a-f]{32}", "", html).encode()).hexdigest()[:32]
    for random_id in ids:
        html = html.replace(random_id, key)
    return html


def _jshtml(anim: animation.Animation) -> str:
    """``anim.to_jshtml(default_mode="once")``, with PNG frames that carry no
    ``Software`` (matplotlib version) metadata."""
    fps = 1000 / getattr(anim, "_interval", 200)
    with TemporaryDirectory() as tmp:
        path = Path(tmp, "animation.html")
        writer = animation.HTMLWriter(fps=fps, embed_frames=True, default_mode="once")
        anim.save(
            str(path), writer=writer, savefig_kwargs={"metadata": {"Software": None}}
        )
        return path.read_text()
