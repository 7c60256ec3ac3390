"""Tests of rlbook.envs.cartpole (physics, discretization, the Gymnasium env) and of
its drawing functions in rlbook.plots.cartpole."""

import base64
import math
import re

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from rlbook.envs.cartpole import (
    CS229_BINS,
    FAILURE_STATE,
    NUM_STATES,
    START_STATE,
    THETA_LIMIT,
    CartPolePhysics,
    CS229CartPoleEnv,
    StateBins,
    discretize,
    state_bins,
)
from rlbook.plots.cartpole import (
    CART_HEIGHT,
    animate_trajectory,
    animation_html,
    draw_cartpole,
    plot_state_boxes,
)

DEG = math.pi / 180


# ------------------------------------------------------------------ physics
def _by_hand(state, action, g=9.8, mc=1.0, mp=0.3, half=0.7, f=10.0, dt=0.02):
    """DESIGN section 7's equations, written independently with numpy."""
    x, xd, th, thd = state
    F = f if action == 1 else -f
    m = mc + mp
    temp = (F + mp * half * thd**2 * np.sin(th)) / m
    thacc = (g * np.sin(th) - np.cos(th) * temp) / (
        half * (4 / 3 - mp * np.cos(th) ** 2 / m)
    )
    xacc = temp - mp * half * thacc * np.cos(th) / m
    return np.array([x + dt * xd, xd + dt * xacc, th + dt * thd, thd + dt * thacc])


def test_defaults_are_cs229():
    p = CartPolePhysics()
    assert (p.gravity, p.mass_cart, p.mass_pole, p.half_pole_length) == (
        9.8,
        1.0,
        0.3,
        0.7,
    )
    assert (p.force_magnitude, p.dt) == (10.0, 0.02)
    assert p.total_mass == pytest.approx(1.3)
    assert p.mass_pole_length == pytest.approx(0.21)


def test_length_alias_sets_half_pole_length():
    p = CartPolePhysics(mass_pole=0.1, length=0.5)
    assert p.half_pole_length == 0.5 and p.mass_pole == 0.1


@pytest.mark.parametrize(
    "state",
    [(0.0, 0.0, 0.0, 0.0), (0.3, -0.2, 0.1, 0.5), (-1.0, 1.2, -0.15, -1.3)],
)
@pytest.mark.parametrize("action", [0, 1])
def test_step_matches_equations(state, action):
    got = CartPolePhysics().step(state, action)
    np.testing.assert_allclose(got, _by_hand(state, action), rtol=1e-13, atol=1e-15)


def test_step_from_rest_by_hand():
    # theta = 0: temp = F/m, theta_acc = -temp / (l (4/3 - mp/m)), x_acc = temp - ...
    x, xd, th, thd = CartPolePhysics().step((0.0, 0.0, 0.0, 0.0), 1)
    temp = 10 / 1.3
    thacc = -temp / (0.7 * (4 / 3 - 0.3 / 1.3))
    assert (x, th) == (0.0, 0.0)  # forward Euler: positions use the old velocities
    assert thd == pytest.approx(0.02 * thacc, rel=1e-12)
    assert xd == pytest.approx(0.02 * (temp - 0.21 * thacc / 1.3), rel=1e-12)
    assert thd < 0 < xd  # pushing the cart to +x tips the pole towards -x


def test_step_does_not_mutate_and_is_symmetric():
    p = CartPolePhysics()
    s = [0.1, 0.2, 0.05, -0.3]
    right = p.step(s, 1)
    left = p.step([-v for v in s], 0)
    assert s == [0.1, 0.2, 0.05, -0.3]
    np.testing.assert_allclose(right, [-v for v in left], rtol=1e-14)


@pytest.mark.parametrize("reset_seed", [0, 1, 7])
def test_reproduces_gymnasium_cartpole(reset_seed):
    env = gym.make("CartPole-v1").unwrapped
    env.reset(seed=reset_seed)
    phys = CartPolePhysics(mass_pole=0.1, length=0.5)
    rng = np.random.default_rng(reset_seed)
    ours = tuple(float(v) for v in env.state)
    for _ in range(60):
        action = int(rng.integers(2))
        env.state = np.array(ours)
        env.steps_beyond_terminated = None  # we only compare the dynamics
        env.step(action)
        ours = phys.step(ours, action)
        np.testing.assert_allclose(ours, env.state, rtol=1e-12, atol=1e-14)


def test_gymnasium_trajectory_one_set_state():
    # Set the state once, then let both run on their own for 40 steps.
    env = gym.make("CartPole-v1").unwrapped
    env.reset(seed=0)
    start = (0.01, -0.02, 0.03, 0.04)
    env.state = np.array(start)
    phys = CartPolePhysics(mass_pole=0.1, length=0.5)
    ours = start
    for t in range(40):
        action = t % 3 % 2
        env.steps_beyond_terminated = None
        env.step(action)
        ours = phys.step(ours, action)
    np.testing.assert_allclose(ours, env.state, rtol=1e-10, atol=1e-12)


def test_termination_agrees_with_gymnasium_away_from_the_edge():
    # Gymnasium ends an episode on |x| > 2.4 or |theta| > 12 * 2 * pi / 360; we use
    # math.radians(12), one ulp larger. Compare on Gymnasium's own trajectories.
    gym_limit = 12 * 2 * math.pi / 360
    assert np.nextafter(THETA_LIMIT, 0.0) == gym_limit < THETA_LIMIT
    env = gym.make("CartPole-v1").unwrapped
    assert env.theta_threshold_radians == gym_limit and env.x_threshold == 2.4
    rng = np.random.default_rng(0)
    ends = {"theta": 0, "x": 0}
    for episode in range(40):
        env.reset(seed=episode)
        if episode % 2:  # start near an end, moving out: the cart leaves the track
            side = 1 if episode % 4 == 1 else -1
            env.state = np.array([2.0 * side, 2.0 * side, 0.0, 0.0])
        terminated = False
        while not terminated:
            action = int(rng.random() < 0.5)
            _, _, terminated, _, _ = env.step(action)
            x, _, theta, _ = (float(v) for v in env.state)
            if abs(abs(theta) - THETA_LIMIT) < 1e-12:
                continue  # the one-ulp band where the two definitions differ
            assert terminated == (discretize(env.state) == FAILURE_STATE)
        ends["x" if abs(x) > 2.4 else "theta"] += 1
    assert ends["x"] > 0 and ends["theta"] > 0  # both kinds of ending were compared


@pytest.mark.parametrize("bad", [(0.0, 0.0, 0.0), (0.0,) * 5, 3.0])
def test_step_rejects_bad_state(bad):
    with pytest.raises(ValueError, match="state must be"):
        CartPolePhysics().step(bad, 1)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"mass_pole": 0.0}, "mass_pole"),
        ({"mass_cart": -1.0}, "mass_cart"),
        ({"half_pole_length": 0.0}, "half_pole_length"),
        ({"length": -0.5}, "half_pole_length"),
        ({"dt": 0.0}, "dt"),
        ({"dt": float("inf")}, "dt"),
        ({"gravity": True}, "gravity must be a number"),
        ({"gravity": float("nan")}, "gravity"),
        ({"force_magnitude": -1.0}, "force_magnitude"),
    ],
)
def test_physics_rejects_bad_constants(kwargs, match):
    with pytest.raises(ValueError, match=match):
        CartPolePhysics(**kwargs)


@pytest.mark.parametrize("action", [2, -1, 0.5])
def test_step_rejects_bad_action(action):
    with pytest.raises(ValueError, match="action must be 0 or 1"):
        CartPolePhysics().step((0.0, 0.0, 0.0, 0.0), action)


# ----------------------------------------------------------- discretization
def _index(xb, xdb, thb, thdb):
    return xb + 3 * xdb + 9 * thb + 54 * thdb


def test_start_state_is_85():
    assert discretize((0.0, 0.0, 0.0, 0.0)) == START_STATE == 85
    assert (NUM_STATES, FAILURE_STATE) == (163, 162)


# (variable position, edge, bin below the edge, bin at the edge)
EDGES = [
    (0, -1.5, 0, 1),
    (0, 1.5, 1, 2),
    (1, -0.5, 0, 1),
    (1, 0.5, 1, 2),
    (2, -6 * DEG, 0, 1),
    (2, -1 * DEG, 1, 2),
    (2, 0.0, 2, 3),
    (2, 1 * DEG, 3, 4),
    (2, 6 * DEG, 4, 5),
    (3, -50 * DEG, 0, 1),
    (3, 50 * DEG, 1, 2),
]
CENTRE_BINS = [1, 1, 3, 1]  # bins of (0, 0, 0, 0)


@pytest.mark.parametrize(("var", "edge", "below", "at"), EDGES)
def test_bin_edges_are_strict(var, edge, below, at):
    for value, expected_bin in [(np.nextafter(edge, -np.inf), below), (edge, at)]:
        state = [0.0, 0.0, 0.0, 0.0]
        state[var] = float(value)
        bins = list(CENTRE_BINS)
        bins[var] = expected_bin
        assert discretize(state) == _index(*bins)
        assert state_bins(state) == tuple(bins)


@pytest.mark.parametrize(
    ("var", "limit"), [(0, -2.4), (0, 2.4), (2, -12 * DEG), (2, 12 * DEG)]
)
def test_failure_limits_are_strict(var, limit):
    state = [0.0, 0.0, 0.0, 0.0]
    state[var] = limit
    assert discretize(state) != FAILURE_STATE  # exactly at the limit: still alive
    state[var] = float(np.nextafter(limit, np.sign(limit) * np.inf))
    assert discretize(state) == FAILURE_STATE


def test_velocities_never_fail():
    assert discretize((0.0, 100.0, 0.0, -100.0)) == _index(1, 2, 3, 0)


def test_all_162_boxes_are_reached_once():
    reps = {
        0: [-2.0, 0.0, 2.0],
        1: [-1.0, 0.0, 1.0],
        2: [-0.15, -0.05, -0.01, 0.01, 0.05, 0.15],
        3: [-1.0, 0.0, 1.0],
    }
    seen = sorted(
        discretize((x, xd, th, thd))
        for x in reps[0]
        for xd in reps[1]
        for th in reps[2]
        for thd in reps[3]
    )
    assert seen == list(range(162))


@pytest.mark.parametrize("bad", [(0.0, 0.0, 0.0), "abcd1", 3.0])
def test_discretize_rejects_bad_state(bad):
    with pytest.raises(ValueError, match="state must be"):
        discretize(bad)


@pytest.mark.parametrize("index", range(4))
def test_discretize_rejects_nan(index):
    # A NaN state used to land in box 161, a valid box: the env then never ended.
    state = [0.0, 0.0, 0.0, 0.0]
    state[index] = float("nan")
    with pytest.raises(ValueError, match="state must not contain NaN"):
        discretize(state)
    with pytest.raises(ValueError, match="NaN"):
        state_bins(state)


def test_default_bins_hold_the_cs229_edges_once():
    b = CS229_BINS
    assert b.x == (-1.5, 1.5) and b.x_dot == (-0.5, 0.5)
    assert np.allclose(np.degrees(b.theta), [-6, -1, 0, 1, 6])
    assert np.allclose(np.degrees(b.theta_dot), [-50, 50])
    assert (b.shape, b.num_states, b.failure_state) == ((3, 3, 6, 3), 163, 162)


def test_discretize_with_other_edges():
    pole_c = StateBins(x=(-0.8, 0.8))  # Barto, Sutton & Anderson's pole.c
    assert discretize((1.0, 0.0, 0.0, 0.0)) == 85
    assert discretize((1.0, 0.0, 0.0, 0.0), pole_c) == 86
    assert discretize((2.5, 0.0, 0.0, 0.0), pole_c) == 162
    finer = StateBins(theta=(0.0,))  # 2 angle bins: 3 * 3 * 2 * 3 = 54 boxes
    assert finer.num_states == 55
    assert discretize((0.0, 0.0, -0.01, 0.0), finer) == 1 + 3 * 1 + 9 * 0 + 18 * 1
    assert discretize((0.0, 0.0, 0.3, 0.0), finer) == 54  # fallen


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"x": (1.5, -1.5)}, "x edges must increase"),
        ({"x": (-3.0, 1.5)}, "inside"),
        ({"theta": (float("nan"),)}, "theta edge must be a finite"),
        ({"x_dot": 0.5}, "x_dot must be a sequence"),
        ({"x_limit": 0.0}, "x_limit"),
    ],
)
def test_bins_reject_bad_edges(kwargs, match):
    with pytest.raises(ValueError, match=match):
        StateBins(**kwargs)


def test_state_bins_rejects_failed_state():
    with pytest.raises(ValueError, match="has failed"):
        state_bins((3.0, 0.0, 0.0, 0.0))


# -------------------------------------------------------------- environment
def test_env_passes_gymnasium_checker():
    check_env(CS229CartPoleEnv(), skip_render_check=True)


def test_documented_spaces_match():
    env = CS229CartPoleEnv()
    doc = CS229CartPoleEnv.__doc__
    assert "``Discrete(2)``" in doc and env.action_space == gym.spaces.Discrete(2)
    rows = re.findall(r"\| (\d)\s+\| [^|]+\| ([-\d.e]+)[^|]*\| ([-\d.e]+)", doc)
    assert [int(r[0]) for r in rows] == [0, 1, 2, 3]
    low = np.array([float(r[1]) for r in rows])
    high = np.array([float(r[2]) for r in rows])
    np.testing.assert_allclose(env.observation_space.low, low, rtol=1e-2)
    np.testing.assert_allclose(env.observation_space.high, high, rtol=1e-2)
    assert env.observation_space.shape == (4,)
    assert env.observation_space.dtype == np.float64 and "float64" in doc


def test_resets_follow_cs229():
    env = CS229CartPoleEnv()
    obs, info = env.reset(seed=3)
    assert obs.tolist() == [0.0, 0.0, 0.0, 0.0] and info["state"] == 85
    xs = [env.reset()[0] for _ in range(200)]
    xs = np.array(xs)
    assert np.all(xs[:, 1:] == 0.0)
    assert -1.1 <= xs[:, 0].min() < -0.9 and 0.9 < xs[:, 0].max() <= 1.1
    again = CS229CartPoleEnv()
    again.reset(seed=3)
    np.testing.assert_array_equal(xs, [again.reset()[0] for _ in range(200)])
    assert env.reset(options={"x": 0.5})[0].tolist() == [0.5, 0.0, 0.0, 0.0]


def test_episode_ends_with_minus_one():
    env = CS229CartPoleEnv()
    env.reset(seed=0)
    total, steps = 0.0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(1)
        total += reward
        steps += 1
        assert info["state"] == discretize(obs)
        if terminated:
            break
        assert reward == 0.0 and not truncated
    assert total == -1.0 and info["state"] == FAILURE_STATE
    assert 5 < steps < 100


def test_truncation():
    env = CS229CartPoleEnv(max_episode_steps=3)
    env.reset(seed=0)
    flags = [env.step(t % 2)[3] for t in range(3)]
    assert flags == [False, False, True]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"physics": "cs229"}, "physics must be"),
        ({"max_episode_steps": 0}, "max_episode_steps"),
        ({"reset_x_range": 3.0}, "reset_x_range"),
    ],
)
def test_env_rejects_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        CS229CartPoleEnv(**kwargs)


@pytest.mark.parametrize("x", [float("nan"), 3.0, "0.5", None])
def test_env_reset_rejects_bad_start(x):
    with pytest.raises(ValueError, match=r'options\["x"\] must be'):
        CS229CartPoleEnv().reset(seed=0, options={"x": x})


def test_env_step_errors():
    env = CS229CartPoleEnv()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be 0 or 1"):
        env.step(2)


# ----------------------------------------------------------------- drawing
def test_drawing_puts_the_pole_where_theta_says():
    fig, ax = plt.subplots()
    artists = draw_cartpole(ax, (0.5, 0.0, math.radians(30), 0.0))
    xs, ys = artists.pole.get_data()
    assert xs[0] == 0.5 and xs[1] == pytest.approx(0.5 + 1.4 * 0.5)  # sin 30 = 0.5
    assert ys[1] - ys[0] == pytest.approx(1.4 * math.cos(math.radians(30)))
    assert ys[0] == CART_HEIGHT and artists.cart.get_x() == pytest.approx(0.25)
    plt.close(fig)


def test_box_grid_shows_every_index_once():
    fig, ax = plt.subplots()
    image = plot_state_boxes(ax, np.arange(163.0))
    labels = sorted(int(t.get_text()) for t in ax.texts)
    assert labels == list(range(162))
    # each cell is coloured by its own index
    for t in ax.texts:
        c, r = t.get_position()
        assert image.get_array()[int(r), int(c)] == int(t.get_text())
    with pytest.raises(ValueError, match="values must have shape"):
        plot_state_boxes(ax, np.zeros(10))
    plt.close(fig)


def test_animation_html_is_deterministic_and_self_contained():
    phys = CartPolePhysics()
    states = [(0.0, 0.0, 0.0, 0.0)]
    for t in range(30):
        states.append(phys.step(states[-1], t % 2))
    first = animation_html(animate_trajectory(states, every=10))
    second = animation_html(animate_trajectory(states, every=10))
    assert first == second
    assert first.count("data:image/png;base64") == 4  # frames 0, 10, 20, 30
    # no "Software: Matplotlib version ..." chunk: the HTML is the same on every
    # matplotlib release that draws the same pixels
    for frame in re.findall(r"base64,(.*?)\"", first, re.S):
        raw = base64.b64decode(re.sub(r"[^A-Za-z0-9+/=]", "", frame.replace("\\n", "")))
        assert raw.startswith(b"\x89PNG") and b"Software" not in raw
    clocked = animation_html(animate_trajectory(states, every=10, clock=True))
    assert clocked != first and clocked.count("data:image/png;base64") == 4
    # self-contained: no link, script or stylesheet to fetch (the stock template
    # loads Font Awesome from a CDN for its button icons)
    assert "http" not in first and "<link" not in first and "fa fa-" not in first
    assert len(first) < 200_000
    # every control is still there, labelled with text
    for method in ("play_animation", "pause_animation", "reverse_animation", "faster"):
        assert f".{method}()" in first
    assert re.search(r'aria-label="Play" onclick="[^"]+">\s*&gt;</button>', first)
    other = animation_html(animate_trajectory(states[:25], every=10))
    assert re.findall(r"_anim_img([0-9a-f]{32})", other) != re.findall(
        r"_anim_img([0-9a-f]{32})", first
    )


@pytest.mark.parametrize(
    ("states", "every", "match"),
    [(np.zeros((5, 3)), 1, "states must have shape"), (np.zeros((5, 4)), 0, "every")],
)
def test_animate_errors(states, every, match):
    with pytest.raises(ValueError, match=match):
        animate_trajectory(states, every=every)


def test_length_alias_reads_back_the_half_length():
    import dataclasses

    phys = CartPolePhysics(mass_pole=0.1, length=0.5)
    assert phys.length == phys.half_pole_length == 0.5
    assert CartPolePhysics().length == 0.7
    assert dataclasses.replace(phys, dt=0.01).length == 0.5
