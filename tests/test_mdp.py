"""rlbook.mdp: validation, from_gymnasium, sampling, policies."""

import gymnasium as gym
import numpy as np
import pytest

from rlbook.mdp import TabularMDP, as_policy_matrix, sample_trajectory


def chain(gamma=0.9, terminal=True):
    """0 -> 1 -> 2 (terminal) under action 0; action 1 stays put."""
    P = np.zeros((3, 2, 3))
    P[0, 0, 1] = P[1, 0, 2] = P[2, 0, 2] = 1.0
    P[np.arange(3), 1, np.arange(3)] = 1.0
    R = np.array([[1.0, 0.0], [2.0, 0.0], [0.0, 0.0]])
    return TabularMDP(P, R, gamma, terminal=[False, False, True] if terminal else None)


def test_shapes_and_read_only():
    mdp = chain()
    assert (mdp.n_states, mdp.n_actions) == (3, 2)
    with pytest.raises(ValueError):
        mdp.P[0, 0, 0] = 0.5  # arrays are frozen


@pytest.mark.parametrize(
    "P, R, gamma, terminal, match",
    [
        (
            np.ones((2, 2)),
            np.zeros((2, 2)),
            0.9,
            None,
            r"P must have shape \(S, A, S\)",
        ),
        (np.full((2, 1, 3), 1 / 3), np.zeros((2, 1)), 0.9, None, "P must have shape"),
        (np.full((2, 1, 2), 0.5), np.zeros((2, 2)), 0.9, None, r"R must have shape"),
        (
            np.array([[[1.5, -0.5]], [[0.5, 0.5]]]),
            np.zeros((2, 1)),
            0.9,
            None,
            r"P\[0, 0, 1\] = -0.5 is negative",
        ),
        (
            np.array([[[0.5, 0.47]], [[0.5, 0.5]]]),
            np.zeros((2, 1)),
            0.9,
            None,
            r"P\[0, 0\] sums to 0.97 \(off by -0.03\); each P\[s, a\] must sum to 1",
        ),
        (
            np.array([[[np.nan, 1.0]], [[0.5, 0.5]]]),
            np.zeros((2, 1)),
            0.9,
            None,
            r"P\[0, 0, 0\] is nan",
        ),
        (
            np.full((2, 1, 2), 0.5),
            np.array([[np.inf], [0.0]]),
            0.9,
            None,
            r"R\[0, 0\] is inf; rewards must be finite",
        ),
        (
            np.full((2, 1, 2), 0.5),
            np.zeros((2, 1)),
            1.5,
            None,
            r"gamma must be >= 0 and <= 1, got 1.5",
        ),
        (np.full((2, 1, 2), 0.5), np.zeros((2, 1)), -0.1, None, r"gamma must be >= 0"),
        (
            np.full((2, 1, 2), 0.5),
            np.zeros((2, 1)),
            "x",
            None,
            "gamma must be a number",
        ),
        (
            np.full((2, 1, 2), 0.5),
            np.zeros((2, 1)),
            0.9,
            [True],
            r"terminal must be a boolean mask of shape",
        ),
        (
            np.full((2, 1, 2), 0.5),
            np.zeros((2, 1)),
            0.9,
            [2, 0],
            "terminal must hold booleans",
        ),
        (
            np.full((2, 1, 2), 0.5),
            np.zeros((2, 1)),
            1.0,
            None,
            "gamma = 1 needs terminal states",
        ),
        (
            np.full((2, 1, 2), 0.5),
            np.zeros((2, 1)),
            1.0,
            [False, False],
            "gamma = 1 needs terminal",
        ),
    ],
)
def test_validation_names_the_problem(P, R, gamma, terminal, match):
    with pytest.raises(ValueError, match=match):
        TabularMDP(P, R, gamma, terminal=terminal)


def test_rows_within_tolerance_are_accepted_and_not_renormalized():
    P = np.array([[[0.5, 0.5 + 5e-9]], [[0.0, 1.0]]])
    mdp = TabularMDP(P, np.zeros((2, 1)), 0.5)
    assert mdp.P[0, 0, 1] == 0.5 + 5e-9


def test_sample_step_frequencies_match_P():
    P = np.array([[[0.2, 0.8]], [[0.0, 1.0]]])
    mdp = TabularMDP(P, [[3.0], [0.0]], 0.9, terminal=[False, True])
    rng = np.random.default_rng(0)
    draws = [mdp.sample_step(0, 0, rng) for _ in range(20_000)]
    freq = np.mean([s for s, _, _ in draws])
    assert abs(freq - 0.8) < 4 * np.sqrt(0.8 * 0.2 / 20_000)
    assert all(r == 3.0 for _, r, _ in draws)
    assert all(t == (s == 1) for s, _, t in draws)


@pytest.mark.parametrize(
    "state, action, match",
    [
        (3, 0, r"state = 3 is out of range \[0, 2\]"),
        (-1, 0, "state = -1 is out of range"),
        (0, 2, r"action = 2 is out of range \[0, 1\]"),
        (0.5, 0, "state must be an integer"),
        (True, 0, "state must be an integer"),
    ],
)
def test_sample_step_rejects_bad_indices(state, action, match):
    with pytest.raises(ValueError, match=match):
        chain().sample_step(state, action, np.random.default_rng(0))


def test_sample_step_needs_a_generator():
    with pytest.raises(ValueError, match="rng must be a numpy Generator"):
        chain().sample_step(0, 0, 42)


def test_sample_trajectory_stops_at_terminal_and_returns_discounted():
    traj = sample_trajectory(chain(), [0, 0, 0], 0, 10, np.random.default_rng(0))
    assert traj.states.tolist() == [0, 1, 2]
    assert traj.rewards.tolist() == [1.0, 2.0] and traj.terminated
    assert traj.discounted_return(0.5) == pytest.approx(2.0)
    with pytest.raises(ValueError, match="max_steps must be an integer >= 0"):
        sample_trajectory(chain(), [0, 0, 0], 0, -1, np.random.default_rng(0))


def _trajectory_by_choice(mdp, pi, s, max_steps, rng):
    """The simulation written with rng.choice, one call per draw (the reference)."""
    states, actions, rewards = [s], [], []
    terminated = bool(mdp.terminal_mask[s])
    for _ in range(max_steps):
        if terminated:
            break
        a = int(rng.choice(mdp.n_actions, p=pi[s]))
        s, r, terminated = mdp.sample_step(s, a, rng)
        states.append(s)
        actions.append(a)
        rewards.append(r)
    return states, actions, rewards, terminated


@pytest.mark.parametrize("seed", range(12))
def test_sample_trajectory_makes_the_draws_of_rng_choice(seed):
    # random MDPs with zero-probability outcomes, a terminal state or none, and
    # deterministic or stochastic policies: the same episode as rng.choice gives,
    # and the generator left where rng.choice leaves it
    gen = np.random.default_rng(1000 + seed)
    S, A = int(gen.integers(2, 7)), int(gen.integers(1, 4))
    P = gen.random((S, A, S)) * (gen.random((S, A, S)) < 0.6)
    P[..., 0] += 1e-3
    P /= P.sum(axis=-1, keepdims=True)
    terminal = gen.random(S) < 0.3 if seed % 2 else None
    mdp = TabularMDP(P, gen.normal(size=(S, A)), 0.9, terminal=terminal)
    if seed % 3 == 0:
        policy = gen.integers(0, A, size=S)
    else:
        policy = gen.dirichlet(np.ones(A), size=S) * (1 - 1e-12) + 1e-12 / A
    for start in range(S):
        fast, slow = np.random.default_rng(seed), np.random.default_rng(seed)
        traj = sample_trajectory(mdp, policy, start, 40, fast)
        states, actions, rewards, terminated = _trajectory_by_choice(
            mdp, as_policy_matrix(mdp, policy), start, 40, slow
        )
        assert traj.states.tolist() == states and traj.actions.tolist() == actions
        assert traj.rewards.tolist() == rewards and traj.terminated == terminated
        assert fast.random() == slow.random()
    assert sample_trajectory(mdp, policy, 0, 0, fast).states.tolist() == [0]


@pytest.mark.parametrize(
    "policy, match",
    [
        ([0, 1], r"policy must have shape \(S,\) = \(3,\)"),
        ([0, 2, 0], r"policy\[1\] = 2 is not an action in \[0, 1\]"),
        ([0.5, 0, 0], r"policy\[0\] = 0.5 is not an action"),
        ([np.inf, 0, 0], r"policy\[0\] = inf is not an action"),
        ([np.nan, 0, 0], r"policy\[0\] = nan is not an action"),
        (["a", "b", "c"], "must hold integer actions"),
        ([[0.5, 0.5], [1.0, 0.0], [0.3, 0.6]], r"policy\[2\] sums to 0.9"),
        ([[1.5, -0.5], [1.0, 0.0], [0.5, 0.5]], r"policy\[0, 1\] = -0.5"),
    ],
)
def test_policy_validation(policy, match):
    with pytest.raises(ValueError, match=match):
        as_policy_matrix(chain(), policy)


def test_policy_matrix_from_actions_and_probabilities():
    mdp = chain()
    assert as_policy_matrix(mdp, [1, 0, 1]).tolist() == [[0, 1], [1, 0], [0, 1]]
    pi = [[0.25, 0.75], [1.0, 0.0], [0.5, 0.5]]
    assert np.allclose(as_policy_matrix(mdp, pi), pi)


# -------------------------------------------------------------- from_gymnasium
@pytest.mark.parametrize(
    "env_id, S, A, terminals",
    [
        ("FrozenLake-v1", 16, 4, [5, 7, 11, 12, 15]),
        ("CliffWalking-v1", 48, 4, [47]),
        ("Taxi-v4", 500, 6, None),
    ],
)
def test_from_gymnasium_matches_the_env_model(env_id, S, A, terminals):
    env = gym.make(env_id)
    mdp = TabularMDP.from_gymnasium(env, 0.95)
    assert (mdp.n_states, mdp.n_actions) == (S, A)
    if terminals is not None:
        assert np.flatnonzero(mdp.terminal).tolist() == terminals
    model = env.unwrapped.P
    rng = np.random.default_rng(0)
    for s in rng.integers(S, size=20):
        for a in range(A):
            probs = np.zeros(S)
            for p, s2, _, _ in model[s][a]:
                probs[s2] += p
            assert np.allclose(mdp.P[s, a], probs)
            assert mdp.R[s, a] == pytest.approx(
                sum(p * r for p, _, r, _ in model[s][a])
            )


def test_from_gymnasium_taxi_terminal_states_are_delivered_passengers():
    env = gym.make("Taxi-v4")
    mdp = TabularMDP.from_gymnasium(env, 0.95)
    decoded = [tuple(env.unwrapped.decode(s)) for s in np.flatnonzero(mdp.terminal)]
    locs = env.unwrapped.locs
    # taxi at a destination, the passenger dropped there (pass_idx == dest_idx)
    assert len(decoded) == 4
    assert all(p == d and (r, c) == tuple(locs[d]) for r, c, p, d in decoded)


def test_from_gymnasium_simulation_agrees_with_env():
    """Sampled FrozenLake transitions from the env follow the converted P."""
    env = gym.make("FrozenLake-v1", is_slippery=True)
    mdp = TabularMDP.from_gymnasium(env, 0.9)
    counts = np.zeros(16)
    env.reset(seed=0)
    for _ in range(3000):
        env.unwrapped.s = 6
        s2, *_ = env.step(2)
        counts[s2] += 1
    assert np.allclose(counts / counts.sum(), mdp.P[6, 2], atol=0.04)


class _FakeEnv:
    def __init__(self, P, start=None):
        self.P = P
        if start is not None:
            self.initial_state_distrib = start


def _values(model, gamma, start=None):
    from rlbook.dp import value_iteration

    mdp = TabularMDP.from_gymnasium(_FakeEnv(model, start), gamma)
    return mdp, value_iteration(mdp, tol=1e-12).V


def test_from_gymnasium_terminating_into_a_start_state_adds_a_sink():
    # a one-state bandit: every pull ends the episode and lands back in state 0
    bandit = {0: {0: [(1.0, 0, 1.0, True)], 1: [(1.0, 0, 0.5, True)]}}
    mdp, V = _values(bandit, 0.9, start=np.array([1.0]))
    assert mdp.n_states == 2 and mdp.terminal.tolist() == [False, True]
    assert V[0] == pytest.approx(1.0)


def test_from_gymnasium_goal_that_resets_to_start():
    # 0 -> 1 -> (reward 10, terminated) back to 0: V(0) = 0.9 * 10
    chain = {0: {0: [(1.0, 1, 0.0, False)]}, 1: {0: [(1.0, 0, 10.0, True)]}}
    mdp, V = _values(chain, 0.9, start=np.array([1.0, 0.0]))
    assert mdp.n_states == 3 and V[0] == pytest.approx(9.0) and V[1] == 10.0


def test_from_gymnasium_state_entered_with_and_without_the_flag():
    # state 1 is entered with terminated=True from 0/a0 and without from 0/a1
    P = {
        0: {0: [(1.0, 1, 1.0, True)], 1: [(1.0, 1, 0.0, False)]},
        1: {0: [(1.0, 1, 0.0, True)], 1: [(1.0, 1, 0.0, True)]},
    }
    mdp, V = _values(P, 0.9, start=np.array([1.0, 0.0]))
    assert mdp.n_states == 3 and V[0] == pytest.approx(1.0)
    # without a start distribution every state may start: still a sink, same values
    mdp, V2 = _values(P, 0.9)
    assert mdp.n_states == 3 and np.allclose(V, V2)


def test_from_gymnasium_own_envs_keep_their_numbering():
    from rlbook.envs import WalkingRobotEnv, example_3_5, example_4_1

    for env, S in [(WalkingRobotEnv(), 6), (example_4_1(), 16), (example_3_5(), 25)]:
        assert env.to_mdp(0.9).n_states == S


@pytest.mark.parametrize(
    "model, match",
    [
        ({1: {0: [(1.0, 1, 0.0, False)]}}, r"keyed by the states 0..0"),
        ({0: {0: [(1.0, 3, 0.0, False)]}}, r"leads to state 3, outside 0..0"),
        ({0: {0: [(1.0, 0.5, 0.0, False)]}}, r"leads to state 0.5"),
        ({0: {1: [(1.0, 0, 0.0, False)]}}, r"P\[0\] must list all 1 actions"),
    ],
)
def test_from_gymnasium_malformed_models(model, match):
    with pytest.raises(ValueError, match=match):
        TabularMDP.from_gymnasium(_FakeEnv(model), 0.9)


@pytest.mark.parametrize(
    "P, R, match",
    [
        ([[[1.0]], [[0.5, 0.5]]], [[0.0], [0.0]], "P must be a rectangular array"),
        ([[["a"]]], [[0.0]], "P must hold real numbers"),
        ([[[1.0]]], [[1j]], "R must hold real numbers"),
        ([[[True]]], [[0.0]], "P must hold real numbers"),
    ],
)
def test_non_numeric_arrays_are_named(P, R, match):
    with pytest.raises(ValueError, match=match):
        TabularMDP(P, R, 0.5)


def test_sample_trajectory_needs_a_generator():
    with pytest.raises(ValueError, match="rng must be a numpy Generator"):
        sample_trajectory(chain(), [0, 0, 0], 0, 5, None)


@pytest.mark.parametrize("bad", [None, {}, [1, 2]])
def test_from_gymnasium_needs_a_model(bad):
    with pytest.raises(ValueError, match="env must expose a toy-text model"):
        TabularMDP.from_gymnasium(_FakeEnv(bad), 0.9)


def test_from_gymnasium_needs_all_actions():
    P = {
        0: {0: [(1.0, 1, 0.0, False)], 1: [(1.0, 0, 0.0, False)]},
        1: {0: [(1.0, 1, 0.0, False)]},
    }
    with pytest.raises(
        ValueError, match=r"env.unwrapped.P\[1\] must list all 2 actions"
    ):
        TabularMDP.from_gymnasium(_FakeEnv(P), 0.9)


@pytest.mark.parametrize("gamma", [1.5, -1, "a"])
def test_discounted_return_checks_gamma(gamma):
    traj = sample_trajectory(chain(), [0, 0, 0], 0, 10, np.random.default_rng(0))
    with pytest.raises(ValueError, match="gamma must be"):
        traj.discounted_return(gamma)


def test_with_gamma_keeps_the_model():
    mdp = chain(0.9)
    other = mdp.with_gamma(0.5)
    assert other.gamma == 0.5 and np.array_equal(other.P, mdp.P)
    assert np.array_equal(other.terminal, mdp.terminal)


def test_float32_row_off_by_1e7_prints_enough_digits():
    P = np.array([[[0.5, 0.5]], [[0.5, 0.4999999]]], dtype=np.float32)
    with pytest.raises(ValueError, match=r"P\[1, 0\] sums to 0.9999999 \(off by"):
        TabularMDP(P, np.zeros((2, 1)), 0.9)


def test_policy_model_zero_terminal():
    P = [[[0.5, 0.5], [0.0, 1.0]], [[0.0, 1.0], [0.0, 1.0]]]
    mdp = TabularMDP(P, [[1.0, 2.0], [3.0, 3.0]], 1.0, terminal=[False, True])
    P_pi, r_pi = mdp.policy_model([0, 0])
    assert P_pi.tolist() == [[0.5, 0.5], [0.0, 1.0]] and r_pi.tolist() == [1.0, 3.0]
    P_pi, r_pi = mdp.policy_model([0, 0], zero_terminal=True)
    assert P_pi.tolist() == [[0.5, 0.5], [0.0, 0.0]] and r_pi.tolist() == [1.0, 0.0]
