"""rlbook.envs.gridworld and .robot: Gymnasium API, documented spaces, models."""

import re
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rlbook.envs  # noqa: F401  (registers the ids)
from rlbook.envs.gridworld import (
    DOWN,
    LEFT,
    RIGHT,
    UP,
    GridWorldEnv,
    example_3_5,
    example_4_1,
)
from rlbook.envs.robot import FORWARD, WalkingRobotEnv

ENVS = [
    example_3_5,
    example_4_1,
    WalkingRobotEnv,
    lambda: GridWorldEnv(3, 4, walls=[(1, 1)], terminals=[(2, 3)], step_reward=-1.0),
]


@pytest.mark.parametrize("make", ENVS)
def test_passes_gymnasium_env_checker(make):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "no spec" notes about render modes
        check_env(make())


@pytest.mark.parametrize(
    "env_id",
    [
        "rlbook/GridWorldExample3.5-v0",
        "rlbook/GridWorldExample4.1-v0",
        "rlbook/WalkingRobot-v0",
    ],
)
def test_registered_ids_make_the_envs(env_id):
    env = gym.make(env_id)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs) and info == {}


@pytest.mark.parametrize("make", ENVS)
def test_documented_spaces_match(make):
    env = make()
    doc = type(env).__doc__
    n_obs = env.observation_space.n
    if isinstance(env, WalkingRobotEnv):
        assert "``Discrete(3)``" in doc and "``Discrete(width + 1)``" in doc
        assert n_obs == env.width + 1
    else:
        assert "``Discrete(4)``" in doc and "``Discrete(rows * cols)``" in doc
        assert n_obs == env.rows * env.cols
    m = re.search(r"``Discrete\((\d)\)``: 0 = ", doc)
    assert env.action_space == gym.spaces.Discrete(int(m.group(1)))


def test_example_3_5_teleports_and_walls():
    env = example_3_5()
    env.reset(seed=0)
    env.unwrapped.s = 1  # A
    assert env.step(LEFT)[:3] == (21, 10.0, False)
    env.s = 3  # B
    assert env.step(DOWN)[:3] == (13, 5.0, False)
    env.s = 0
    assert env.step(UP)[:3] == (0, -1.0, False)  # off the grid: stay, -1
    assert env.step(RIGHT)[:3] == (1, 0.0, False)


def test_example_4_1_terminal_and_reward():
    env = example_4_1()
    env.reset(seed=0)
    env.s = 1
    assert env.step(LEFT)[:3] == (0, -1.0, True)
    assert env.terminal_mask.tolist() == [True] + [False] * 14 + [True]
    starts = {env.reset(seed=i)[0] for i in range(200)}
    assert starts == set(range(1, 15))


def test_walls_block_and_truncation():
    env = GridWorldEnv(
        2,
        2,
        walls=[(0, 1)],
        step_reward=-1.0,
        off_grid_reward=-2.0,
        max_episode_steps=3,
        start_cells=[(0, 0)],
    )
    env.reset(seed=0)
    assert env.step(RIGHT)[:5] == (0, -2.0, False, False, {})
    assert env.step(DOWN)[:4] == (2, -1.0, False, False)
    assert env.step(UP)[3] is True  # third step: truncated
    assert env.to_mdp(0.9).P[1].sum() == 4  # the wall is an unreachable self-loop


@pytest.mark.parametrize("make", ENVS)
def test_model_matches_the_simulator(make):
    env = make()
    mdp = env.to_mdp(0.9)
    rng = np.random.default_rng(0)
    env.reset(seed=1)
    live = np.flatnonzero(~mdp.terminal_mask)
    if isinstance(env, GridWorldEnv):
        live = np.setdiff1d(live, np.flatnonzero(env.wall_mask))
    for _ in range(300):
        s, a = int(rng.choice(live)), int(rng.integers(env.action_space.n))
        env.s = s
        s2, r, term, _, _ = env.step(a)
        assert mdp.P[s, a, s2] > 0
        assert term == bool(mdp.terminal_mask[s2])
        if mdp.P[s, a].max() == 1.0:
            assert r == mdp.R[s, a]


def test_robot_drift_frequencies():
    env = WalkingRobotEnv(drift=0.2)
    env.reset(seed=0)
    lands = []
    for _ in range(5000):
        env.s = 2
        lands.append(env.step(FORWARD)[0])
    freq = np.bincount(lands, minlength=6) / 5000
    assert np.allclose(freq[1:4], [0.2, 0.6, 0.2], atol=0.025)


def test_render_ansi():
    env = example_4_1(render_mode="ansi")
    env.reset(seed=0)
    text = env.render()
    assert text.count("T") == 2 and "@" in text
    robot = WalkingRobotEnv(render_mode="ansi")
    robot.reset(seed=0)
    assert robot.render() == "|..R..|\n"


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"rows": 0}, "rows must be an integer >= 1"),
        ({"rows": True}, "rows must be an integer >= 1, got True"),
        ({"step_reward": float("nan")}, "step_reward must be a finite number"),
        ({"off_grid_reward": "x"}, "off_grid_reward must be a number"),
        (
            {"walls": [(1, 1)], "teleports": {(0, 0): ((1, 1), 1.0)}},
            r"teleport \(0, 0\) leads onto the wall \(1, 1\)",
        ),
        (
            {"teleports": {(0, 0): ((1, 1), float("inf"))}},
            r"the reward of teleport \(0, 0\) must be a finite number",
        ),
        ({"walls": [(5, 5)]}, r"walls cell \(5, 5\) is outside the 4x4 grid"),
        (
            {"walls": [(0, 0)], "terminals": [(0, 0)]},
            "cannot be walls and also special",
        ),
        (
            {"start_cells": [(0, 0)], "terminals": [(0, 0)]},
            "start_cells must be non-empty free",
        ),
        ({"max_episode_steps": 0}, "max_episode_steps must be an integer >= 1"),
        ({"render_mode": "human"}, "render_mode must be None or 'ansi'"),
        ({"walls": ["ab"]}, r"walls must hold \(row, col\) pairs"),
    ],
)
def test_gridworld_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        GridWorldEnv(**kwargs)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"width": 0}, "width must be an integer >= 1"),
        ({"drift": 0.7}, r"drift must be >= 0 and <= 0.5"),
        ({"drift": float("nan")}, r"drift must be a finite number"),
        ({"max_episode_steps": 0}, "max_episode_steps must be an integer >= 1"),
    ],
)
def test_robot_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        WalkingRobotEnv(**kwargs)


@pytest.mark.parametrize("make", [example_4_1, WalkingRobotEnv])
@pytest.mark.parametrize(
    ("action", "match"),
    [
        (7, r"action = 7 is out of range \[0, \d\]"),
        (-1, r"action = -1 is out of range"),
        (True, r"action must be an integer in \[0, \d\], got True"),
        (np.True_, r"action must be an integer"),
        (1.0, r"action must be an integer in \[0, \d\], got 1.0"),
        ("1", r"action must be an integer"),
        (None, r"action must be an integer"),
    ],
)
def test_step_rejects_bad_actions(make, action, match):
    env = make()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


@pytest.mark.parametrize("make", [example_3_5, example_4_1, WalkingRobotEnv])
def test_step_before_reset_raises(make):
    env = make()
    with pytest.raises(RuntimeError, match=r"call reset\(\) before step\(\)"):
        env.step(0)
    env.reset(seed=0)
    env.step(0)  # fine once reset
    assert env.step(np.int64(0))[0] in range(env.observation_space.n)


def test_cs229_cartpole_is_registered():
    env = gym.make("rlbook/CS229CartPole-v0")
    obs, info = env.reset(seed=0)
    assert obs.tolist() == [0.0, 0.0, 0.0, 0.0] and info["state"] == 85


def test_robot_transition_diagram_draws_every_forward_transition():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rlbook.envs.robot import plot_transitions

    env = WalkingRobotEnv()
    fig, ax = plt.subplots()
    arrows = plot_transitions(ax, env)
    assert len(arrows) == sum(len(env.P[s][0]) for s in range(env.width))
    with pytest.raises(ValueError, match="action"):
        plot_transitions(ax, env, action=3)
    plt.close(fig)
