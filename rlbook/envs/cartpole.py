"""The CS229 cart-pole: physics, the 163-box discretization and a Gymnasium env (ch. 7).

The dynamics are the classic Barto, Sutton & Anderson (1983) cart-pole equations,
integrated with forward Euler: all four state variables are updated from the *old*
state. With the force ``F = +-force_magnitude``, the total mass
``m = mass_cart + mass_pole`` and ``ml = mass_pole * half_pole_length``::

    temp        = (F + ml * theta_dot**2 * sin(theta)) / m
    theta_acc   = (g * sin(theta) - cos(theta) * temp)
                  / (half_pole_length * (4/3 - mass_pole * cos(theta)**2 / m))
    x_acc       = temp - ml * theta_acc * cos(theta) / m
    x, x_dot, theta, theta_dot += dt * (x_dot, x_acc, theta_dot, theta_acc)

The state is the tuple ``(x, x_dot, theta, theta_dot)`` in metres, metres per second,
radians (0 is upright, positive leans towards +x) and radians per second. Everything
here is plain Python floats and :mod:`math`: one step costs about a microsecond, which
is what makes a whole CS229 learning run take a fraction of a second.

Drawing and animation live in :mod:`rlbook.plots.cartpole`.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import InitVar, dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rlbook._validate import check_int, check_number

__all__ = [
    "CS229CartPoleEnv",
    "CS229_BINS",
    "CartPolePhysics",
    "FAILURE_STATE",
    "NUM_STATES",
    "START_STATE",
    "StateBins",
    "discretize",
    "state_bins",
]

# ------------------------------------------------------------ discretization
X_LIMIT = 2.4  # m, the cart leaves the track beyond +-X_LIMIT
# rad, the pole has fallen beyond +-12 degrees. Gymnasium's CartPole-v1 writes
# 12 * 2 * pi / 360, which rounds to one ulp (2.8e-17 rad) less than radians(12):
# the two agree on termination except within that ulp of the limit.
THETA_LIMIT = math.radians(12.0)


def _edges(value: Any, name: str, limit: float | None) -> tuple[float, ...]:
    try:
        edges = tuple(float(check_number(e, f"{name} edge")) for e in value)
    except TypeError:
        raise ValueError(
            f"{name} must be a sequence of numbers, got {value!r}"
        ) from None
    if any(b <= a for a, b in zip(edges, edges[1:], strict=False)):
        raise ValueError(f"{name} edges must increase strictly, got {edges}")
    if limit is not None and edges and not (-limit < edges[0] and edges[-1] < limit):
        raise ValueError(
            f"{name} edges must lie strictly inside +-{limit:g}, got {edges}"
        )
    return edges


_VARIABLES = ("x", "x_dot", "theta", "theta_dot")


@dataclass(frozen=True)
class StateBins:
    """The boxes of the discretization: bin edges per state variable, and where the
    pole counts as fallen. The defaults are CS229's (DESIGN section 7).

    A variable with ``k`` edges has ``k + 1`` bins; a value ``v`` is in bin ``i`` when
    it is below edge ``i`` and not below the ones before (strict ``<`` at every edge).
    The box index is ``x_bin + n_x (x_dot_bin + n_x_dot (theta_bin + n_theta
    theta_dot_bin))``, which for CS229's 3 x 3 x 6 x 3 bins is ``x_bin + 3 x_dot_bin
    + 9 theta_bin + 54 theta_dot_bin``; the failure box comes after all of them.

    Parameters
    ----------
    x : tuple of float
        Edges of the cart position, m (CS229: -1.5, 1.5; Barto, Sutton & Anderson's
        ``pole.c``: -0.8, 0.8).
    x_dot : tuple of float
        Edges of the cart velocity, m/s.
    theta : tuple of float
        Edges of the pole angle, rad (CS229: -6, -1, 0, 1, 6 degrees).
    theta_dot : tuple of float
        Edges of the angular velocity, rad/s (CS229: -50, 50 degrees/s).
    x_limit : float
        The cart has left the track when ``|x| > x_limit``, m.
    theta_limit : float
        The pole has fallen when ``|theta| > theta_limit``, rad.

    Examples
    --------
    >>> bins = StateBins()
    >>> bins.shape, bins.num_states, bins.failure_state
    ((3, 3, 6, 3), 163, 162)
    >>> StateBins(x=(-0.8, 0.8)).num_states  # pole.c's x edges: as many boxes
    163
    """

    x: tuple[float, ...] = (-1.5, 1.5)
    x_dot: tuple[float, ...] = (-0.5, 0.5)
    theta: tuple[float, ...] = (
        math.radians(-6.0),
        math.radians(-1.0),
        0.0,
        math.radians(1.0),
        math.radians(6.0),
    )
    theta_dot: tuple[float, ...] = (math.radians(-50.0), math.radians(50.0))
    x_limit: float = X_LIMIT
    theta_limit: float = THETA_LIMIT

    def __post_init__(self) -> None:
        x_limit = check_number(self.x_limit, "x_limit", low=0, open_low=True)
        theta_limit = check_number(
            self.theta_limit, "theta_limit", low=0, high=math.pi, open_low=True
        )
        for name, limit in [
            ("x", x_limit),
            ("x_dot", None),
            ("theta", theta_limit),
            ("theta_dot", None),
        ]:
            object.__setattr__(self, name, _edges(getattr(self, name), name, limit))
        object.__setattr__(self, "x_limit", x_limit)
        object.__setattr__(self, "theta_limit", theta_limit)
        # Derived once: discretize reads them at every simulated step.
        shape = tuple(len(getattr(self, n)) + 1 for n in _VARIABLES)
        object.__setattr__(self, "_shape", shape)
        object.__setattr__(self, "_failure", math.prod(shape))

    @property
    def shape(self) -> tuple[int, int, int, int]:
        """Bins per variable, ``(n_x, n_x_dot, n_theta, n_theta_dot)``."""
        return self._shape

    @property
    def num_states(self) -> int:
        """Boxes plus the failure box (163 for CS229)."""
        return self._failure + 1

    @property
    def failure_state(self) -> int:
        """Index of the failure box, the last one (162 for CS229)."""
        return self._failure


#: CS229's boxes, the default of every function that discretizes.
CS229_BINS = StateBins()
X_EDGES = CS229_BINS.x  # m
X_DOT_EDGES = CS229_BINS.x_dot  # m/s
THETA_EDGES = CS229_BINS.theta  # rad
THETA_DOT_EDGES = CS229_BINS.theta_dot  # rad/s
#: Number of discrete states: 3 * 3 * 6 * 3 = 162 boxes plus the failure state.
NUM_STATES = CS229_BINS.num_states
#: The index of the "pole has fallen or cart left the track" state.
FAILURE_STATE = CS229_BINS.failure_state


def _unpack(state: Any) -> tuple[float, float, float, float]:
    try:
        x, x_dot, theta, theta_dot = state
    except (TypeError, ValueError):
        raise ValueError(
            f"state must be (x, x_dot, theta, theta_dot), got {state!r}"
        ) from None
    return x, x_dot, theta, theta_dot


def _has_failed(state: Any, bins: StateBins) -> bool:
    x, x_dot, theta, theta_dot = state
    if -bins.x_limit <= x <= bins.x_limit and (
        -bins.theta_limit <= theta <= bins.theta_limit
    ):
        return False
    if x != x or x_dot != x_dot or theta != theta or theta_dot != theta_dot:
        raise ValueError(f"state must not contain NaN, got {tuple(state)}")
    return True


def state_bins(state: Any, bins: StateBins = CS229_BINS) -> tuple[int, int, int, int]:
    """The four bin indices ``(x_bin, x_dot_bin, theta_bin, theta_dot_bin)`` of a
    state that has not failed (see :func:`discretize`).

    Raises
    ------
    ValueError
        If ``state`` is in the failure region (it has no bins) or contains NaN.

    Examples
    --------
    >>> state_bins((0.0, 0.0, 0.0, 0.0))
    (1, 1, 3, 1)
    """
    x, x_dot, theta, theta_dot = _unpack(state)
    if _has_failed((x, x_dot, theta, theta_dot), bins):
        raise ValueError(f"state {tuple(state)} has failed; it has no bins")
    if x_dot != x_dot or theta_dot != theta_dot:
        raise ValueError(f"state must not contain NaN, got {tuple(state)}")
    return (
        bisect_right(bins.x, x),
        bisect_right(bins.x_dot, x_dot),
        bisect_right(bins.theta, theta),
        bisect_right(bins.theta_dot, theta_dot),
    )


def discretize(state: Any, bins: StateBins = CS229_BINS) -> int:
    """Map a continuous state to its box (one of CS229's 163 by default).

    Failure (``x < -2.4``, ``x > 2.4``, ``theta < -12 deg`` or ``theta > 12 deg``) is
    state 162. Otherwise, with strict ``<`` at every edge, the CS229 bins are

    * ``x``: ``< -1.5``, ``< 1.5``, else (3 bins, m);
    * ``x_dot``: ``< -0.5``, ``< 0.5``, else (3 bins, m/s);
    * ``theta``: ``< -6``, ``< -1``, ``< 0``, ``< 1``, ``< 6``, else (6 bins, degrees);
    * ``theta_dot``: ``< -50``, ``< 50``, else (3 bins, degrees/s);

    and the index is ``x_bin + 3 x_dot_bin + 9 theta_bin + 54 theta_dot_bin``.

    Termination agrees with Gymnasium's ``CartPole-v1`` except within one ulp of
    12 degrees: its limit ``12 * 2 * pi / 360`` is one ulp below
    ``math.radians(12)``, used here.

    Parameters
    ----------
    state : sequence of 4 floats
        ``(x, x_dot, theta, theta_dot)``, SI units and radians.
    bins : StateBins
        The edges and limits (CS229's by default).

    Returns
    -------
    int
        ``0 .. bins.failure_state - 1``, or ``bins.failure_state`` (162 for CS229).

    Raises
    ------
    ValueError
        If ``state`` is not four numbers or contains NaN (a NaN state is in no box;
        counting it as one would hide a broken simulation).

    Examples
    --------
    >>> discretize((0.0, 0.0, 0.0, 0.0))
    85
    >>> discretize((2.5, 0.0, 0.0, 0.0))
    162
    >>> discretize((1.0, 0.0, 0.0, 0.0), StateBins(x=(-0.8, 0.8)))  # pole.c's x
    86
    """
    x, x_dot, theta, theta_dot = _unpack(state)
    if _has_failed((x, x_dot, theta, theta_dot), bins):
        return bins._failure
    if x_dot != x_dot or theta_dot != theta_dot:
        raise ValueError(f"state must not contain NaN, got {tuple(state)}")
    n_x, n_x_dot, n_theta, _ = bins._shape
    return bisect_right(bins.x, x) + n_x * (
        bisect_right(bins.x_dot, x_dot)
        + n_x_dot
        * (
            bisect_right(bins.theta, theta)
            + n_theta * bisect_right(bins.theta_dot, theta_dot)
        )
    )


#: ``discretize((0, 0, 0, 0))``: where every CS229 trial's box count starts.
START_STATE = 85


# ------------------------------------------------------------------ physics
@dataclass(frozen=True)
class CartPolePhysics:
    """Cart-pole constants and one forward-Euler step (CS229's defaults).

    Parameters
    ----------
    gravity : float
        Gravitational acceleration, m/s^2. Pulls the pole over.
    mass_cart : float
        Mass of the cart, kg.
    mass_pole : float
        Mass of the pole, kg. A heavier pole pushes back harder on the cart.
    half_pole_length : float
        Distance from the pivot to the pole's centre of mass, m (half the pole).
        A longer pole falls more slowly and is easier to balance. ``length`` is
        accepted as an init-only alias, as in
        ``CartPolePhysics(mass_pole=0.1, length=0.5)`` (Gymnasium's ``CartPole-v1``
        constants); read the value back as ``half_pole_length``.
    force_magnitude : float
        Size of the horizontal push on the cart, N. Action 1 pushes towards +x,
        action 0 towards -x.
    dt : float
        Time step of the Euler integration, s (the assignment's and Gymnasium's
        ``tau``; this course keeps tau for the soft target update of chapter 5).

    Examples
    --------
    >>> phys = CartPolePhysics()
    >>> phys.total_mass, round(phys.mass_pole_length, 12)
    (1.3, 0.21)
    >>> x, x_dot, theta, theta_dot = phys.step((0.0, 0.0, 0.0, 0.0), 1)
    >>> x, round(x_dot, 6), theta, round(theta_dot, 6)
    (0.0, 0.186047, 0.0, -0.199336)
    """

    gravity: float = 9.8  # m/s^2
    mass_cart: float = 1.0  # kg
    mass_pole: float = 0.3  # kg
    half_pole_length: float = 0.7  # m, pivot to the pole's centre of mass
    force_magnitude: float = 10.0  # N
    dt: float = 0.02  # s, integration time step
    length: InitVar[float | None] = None  # alias of half_pole_length

    def __post_init__(self, length: float | None) -> None:
        if length is not None:
            # `length` is the API contract's (and Gymnasium's) name for the half length.
            object.__setattr__(self, "half_pole_length", length)
        for name in ("gravity", "force_magnitude"):
            value = check_number(getattr(self, name), name, low=0)
            object.__setattr__(self, name, value)
        for name in ("mass_cart", "mass_pole", "half_pole_length", "dt"):
            value = check_number(getattr(self, name), name, low=0, open_low=True)
            object.__setattr__(self, name, value)

    @property
    def total_mass(self) -> float:
        """``mass_cart + mass_pole``, kg."""
        return self.mass_pole + self.mass_cart

    @property
    def mass_pole_length(self) -> float:
        """``mass_pole * half_pole_length``, kg m."""
        return self.mass_pole * self.half_pole_length

    def step(self, state: Any, action: int) -> tuple[float, float, float, float]:
        """Advance ``state`` by one time step ``dt`` under ``action`` (0 or 1).

        Forward Euler: the new position and angle use the old velocities.
        Returns a new tuple of floats; the input is not modified.

        Raises
        ------
        ValueError
            If ``action`` is not 0 or 1, or ``state`` is not four numbers.
        """
        if action == 1:
            force = self.force_magnitude
        elif action == 0:
            force = -self.force_magnitude
        else:
            raise ValueError(f"action must be 0 or 1, got {action!r}")
        x, x_dot, theta, theta_dot = _unpack(state)
        m = self.mass_pole + self.mass_cart
        ml = self.mass_pole * self.half_pole_length
        cos_t = math.cos(theta)
        sin_t = math.sin(theta)
        temp = (force + ml * theta_dot * theta_dot * sin_t) / m
        theta_acc = (self.gravity * sin_t - cos_t * temp) / (
            self.half_pole_length * (4.0 / 3.0 - self.mass_pole * cos_t * cos_t / m)
        )
        x_acc = temp - ml * theta_acc * cos_t / m
        dt = self.dt
        return (
            x + dt * x_dot,
            x_dot + dt * x_acc,
            theta + dt * theta_dot,
            theta_dot + dt * theta_acc,
        )


# ``length`` (the API contract's and Gymnasium's name) reads back as the half length
# it sets; the InitVar keeps ``CartPolePhysics(length=0.5)`` working.
CartPolePhysics.length = property(  # type: ignore[assignment]
    lambda self: self.half_pole_length,
    doc="Alias of ``half_pole_length`` (m), the name the API contract uses.",
)


# -------------------------------------------------------------- environment
_F32_MAX = float(np.finfo(np.float32).max)


class CS229CartPoleEnv(gym.Env):
    """The CS229 inverted-pendulum task as a Gymnasium environment.

    ## Description

    A pole is hinged on a cart that moves along a frictionless track of half-width
    2.4 m. The agent pushes the cart left or right with a fixed force every
    ``dt`` seconds and must keep the pole within 12 degrees of upright. The physics
    are :class:`CartPolePhysics` (CS229's constants by default: a 0.3 kg pole of
    half-length 0.7 m on a 1 kg cart).

    ## Action Space

    ``Discrete(2)``: 0 pushes the cart towards -x, 1 towards +x.

    ## Observation Space

    ``Box(low, high, (4,), float64)``, the continuous state; ``info["state"]`` holds
    its CS229 box index (:func:`discretize`, 0 .. 162).

    | Num | Observation           | Min              | Max             |
    |-----|-----------------------|------------------|-----------------|
    | 0   | Cart position (m)     | -4.8             | 4.8             |
    | 1   | Cart velocity (m/s)   | -3.4e38          | 3.4e38          |
    | 2   | Pole angle (rad)      | -0.419 (-24 deg) | 0.419 (24 deg)  |
    | 3   | Pole angular velocity | -3.4e38          | 3.4e38          |

    ## Rewards

    -1 on the step that enters the failure state 162, 0 on every other step.

    ## Starting State

    CS229's resets: the first reset after construction or after seeding
    (``reset(seed=...)``) starts at rest, ``(0, 0, 0, 0)`` (box 85); every later reset
    draws ``x ~ U(-1.1, 1.1)`` m with the other components 0. ``options={"x": value}``
    starts at ``(value, 0, 0, 0)`` instead.

    ## Episode End

    Termination: ``|x| > 2.4`` m or ``|theta| > 12`` degrees (state 162).
    Truncation: after ``max_episode_steps`` steps, if given (CS229 has no limit).

    ## Arguments

    ``CS229CartPoleEnv(physics=CartPolePhysics(), max_episode_steps=None,
    reset_x_range=1.1)``.

    Examples
    --------
    >>> env = CS229CartPoleEnv()
    >>> obs, info = env.reset(seed=0)
    >>> obs.tolist(), info["state"]
    ([0.0, 0.0, 0.0, 0.0], 85)
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        physics: CartPolePhysics | None = None,
        max_episode_steps: int | None = None,
        reset_x_range: float = 1.1,
    ) -> None:
        if physics is None:
            physics = CartPolePhysics()
        if not isinstance(physics, CartPolePhysics):
            raise ValueError(
                f"physics must be a CartPolePhysics, got {type(physics).__name__}"
            )
        if max_episode_steps is not None:
            max_episode_steps = check_int(max_episode_steps, "max_episode_steps", low=1)
        self.physics = physics
        self.max_episode_steps = max_episode_steps
        self.reset_x_range = check_number(
            reset_x_range, "reset_x_range", low=0, high=X_LIMIT
        )
        high = np.array(
            [2 * X_LIMIT, _F32_MAX, 2 * THETA_LIMIT, _F32_MAX], dtype=np.float64
        )
        self.observation_space = spaces.Box(-high, high, dtype=np.float64)
        self.action_space = spaces.Discrete(2)
        self.state: tuple[float, float, float, float] | None = None
        self._resets_since_seed = 0
        self._steps = 0

    def reset(
        self, *, seed: int | None = None, options: dict | None = None
    ) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        if seed is not None:
            self._resets_since_seed = 0
        if options and "x" in options:
            x = check_number(options["x"], 'options["x"]', low=-X_LIMIT, high=X_LIMIT)
        elif self._resets_since_seed == 0:
            x = 0.0
        else:
            x = float(self.np_random.uniform(-self.reset_x_range, self.reset_x_range))
        self._resets_since_seed += 1
        self.state = (x, 0.0, 0.0, 0.0)
        self._steps = 0
        return np.array(self.state), {"state": discretize(self.state)}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        if self.state is None:
            raise RuntimeError("call reset() before step()")
        if not self.action_space.contains(action):
            raise ValueError(f"action must be 0 or 1, got {action!r}")
        self.state = self.physics.step(self.state, int(action))
        self._steps += 1
        index = discretize(self.state)
        terminated = index == FAILURE_STATE
        truncated = (
            self.max_episode_steps is not None
            and self._steps >= self.max_episode_steps
            and not terminated
        )
        reward = -1.0 if terminated else 0.0
        return np.array(self.state), reward, terminated, truncated, {"state": index}
