"""LinearQuadraticEnv: the dynamics, the documented spaces, and optimal_gain()
against independent solutions."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from rlbook.envs import LinearQuadraticEnv

scipy_linalg = pytest.importorskip("scipy.linalg")

SYSTEMS = [
    {},
    {"A": [[1.2]], "B": [[1.0]], "Q": [[1.0]], "R": [[1.0]], "gamma": 0.9},
    {
        "A": [[1.0, 0.1, 0.0], [0.0, 1.0, 0.1], [0.2, 0.0, 0.95]],
        "B": [[0.0, 0.1], [1.0, 0.0], [0.0, 1.0]],
        "Q": np.diag([1.0, 0.5, 2.0]),
        "R": [[0.3, 0.05], [0.05, 0.2]],
        "gamma": 0.97,
    },
]


@pytest.mark.parametrize("kw", SYSTEMS)
def test_optimal_gain_matches_scipy_on_the_scaled_system(kw):
    env = LinearQuadraticEnv(**kw)
    g = env.gamma
    As, Bs = np.sqrt(g) * env.A, np.sqrt(g) * env.B
    P = scipy_linalg.solve_discrete_are(As, Bs, env.Q, env.R)
    K_scipy = np.linalg.solve(env.R + Bs.T @ P @ Bs, Bs.T @ P @ As)
    np.testing.assert_allclose(env.optimal_gain(), K_scipy, rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("kw", SYSTEMS)
def test_optimal_gain_beats_every_perturbed_gain(kw):
    """Brute force: the exact policy value of K* is above that of random nearby
    gains (and its P_K matches scipy's Riccati solution)."""
    env = LinearQuadraticEnv(**kw)
    K = env.optimal_gain()
    best = env.expected_return(K)
    rng = np.random.default_rng(0)
    for _ in range(200):
        dK = rng.normal(0.0, 0.05, K.shape) * (1 + np.abs(K))
        try:
            assert env.expected_return(K + dK) < best
        except ValueError:  # an unstable gain: infinite cost, also worse
            pass
    g = env.gamma
    P = scipy_linalg.solve_discrete_are(
        np.sqrt(g) * env.A, np.sqrt(g) * env.B, env.Q, env.R
    )
    np.testing.assert_allclose(env.gain_matrix(K), P, rtol=1e-8)


def test_policy_value_matches_monte_carlo():
    """expected_return(K) against the mean discounted return of rollouts."""
    env = LinearQuadraticEnv(noise_std=0.3, max_episode_steps=200)
    K = env.optimal_gain() * 0.8
    returns = []
    for s in range(400):
        x, _ = env.reset(seed=s)
        G, disc = 0.0, 1.0
        for _ in range(200):
            x, r, term, trunc, _ = env.step(-K @ x)
            G += disc * r
            disc *= env.gamma
        returns.append(G)
    se = np.std(returns) / np.sqrt(len(returns))
    assert abs(np.mean(returns) - env.expected_return(K)) < 4 * se


def test_dynamics_and_reward_follow_the_equations():
    env = LinearQuadraticEnv(noise_std=0.0, action_bound=10.0)
    x, _ = env.reset(seed=3)
    u = np.array([0.7])
    x2, r, term, trunc, info = env.step(u)
    np.testing.assert_allclose(x2, env.A @ x + env.B @ u)
    assert r == pytest.approx(-(x @ env.Q @ x + u @ env.R @ u))
    assert term is False and trunc is False and info == {}
    x3, r_clip, *_ = env.step(np.array([1e6]))  # clipped to the bound, costed so
    bound = np.array([env.action_bound])
    np.testing.assert_allclose(x3, env.A @ x2 + env.B @ bound)
    assert r_clip == pytest.approx(-(x2 @ env.Q @ x2 + bound @ env.R @ bound))


def test_truncates_at_the_time_limit_and_never_terminates():
    env = LinearQuadraticEnv(max_episode_steps=5)
    env.reset(seed=0)
    flags = [env.step(np.zeros(1))[2:4] for _ in range(5)]
    assert flags == [(False, False)] * 4 + [(False, True)]


def test_documented_spaces_match():
    env = LinearQuadraticEnv(action_bound=3.0)
    doc = LinearQuadraticEnv.__doc__
    assert "Box(-action_bound, action_bound, (m,), float64)" in doc
    assert "Box(-inf, inf, (n,), float64)" in doc
    assert env.action_space.shape == (1,) and env.observation_space.shape == (2,)
    assert np.all(env.action_space.high == env.action_bound)
    assert np.all(env.action_space.low == -env.action_bound)
    assert np.all(np.isinf(env.observation_space.high))
    assert env.action_space.dtype == np.float64 == env.observation_space.dtype
    for section in (
        "Description",
        "Action Space",
        "Observation Space",
        "Rewards",
        "Starting State",
        "Episode End",
        "Arguments",
    ):
        assert f"## {section}" in doc
    for arg, value in [("gamma", 0.9), ("max_episode_steps", 200)]:
        assert getattr(env, arg) == value and f"default {value}" in doc.replace(
            "\n    ", " "
        )


def test_gymnasium_env_checker_passes():
    check_env(LinearQuadraticEnv(), skip_render_check=True)


def test_same_seed_same_episode():
    a, b = LinearQuadraticEnv(), LinearQuadraticEnv()
    xa, _ = a.reset(seed=5)
    xb, _ = b.reset(seed=5)
    np.testing.assert_array_equal(xa, xb)
    np.testing.assert_array_equal(a.step([0.1])[0], b.step([0.1])[0])


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"A": [[1.0, 0.0]]}, "A must be square"),
        ({"B": [[1.0]]}, "B must be a 2-D array of shape"),
        ({"R": [[0.0]]}, "R must be positive definite"),
        ({"Q": [[1.0, 2.0], [0.0, 1.0]]}, "Q must be a symmetric"),
        ({"Q": -np.eye(2)}, "Q must be positive semi-definite"),
        ({"gamma": 1.0}, "gamma must be below 1"),
        ({"noise_std": -1.0}, "noise_std"),
        ({"A": [[np.nan, 0.0], [0.0, 1.0]]}, "A must be finite"),
    ],
)
def test_bad_arguments_are_named(kw, match):
    with pytest.raises(ValueError, match=match):
        LinearQuadraticEnv(**kw)


def test_bad_actions_and_gains_are_named():
    env = LinearQuadraticEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be 1 finite"):
        env.step([np.nan])
    with pytest.raises(ValueError, match="action must be 1 finite"):
        env.step([0.0, 1.0])
    with pytest.raises(ValueError, match="K must be a 2-D array of shape"):
        env.gain_matrix([[1.0]])
    with pytest.raises(ValueError, match="does not stabilise"):
        env.gain_matrix([[0.0, -5.0]])
