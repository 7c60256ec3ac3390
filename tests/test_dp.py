"""rlbook.dp against linear solves, closed forms, Sutton & Barto, brute force."""

import itertools
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rlbook.dp import (
    BellmanModel,
    _greedy,
    _paths_to_terminal,
    bellman_expectation,
    bellman_optimality,
    expected_return_within,
    greedy_policy,
    iterative_policy_evaluation,
    optimal_actions,
    optimality_sweeps,
    policy_evaluation,
    policy_iteration,
    q_from_v,
    value_iteration,
)
from rlbook.envs.gridworld import GridWorldEnv, example_3_5, example_4_1
from rlbook.mdp import TabularMDP, uniform_random_policy

BOOK = pd.read_csv(
    Path(__file__).parents[1] / "data" / "sutton_barto_gridworld_values.csv",
    dtype={"figure": str, "k": str},
)


def book(figure, k=""):
    rows = BOOK[(BOOK["figure"] == figure) & (BOOK["k"].fillna("") == k)]
    return rows.sort_values(["row", "col"])["value"].to_numpy()


def random_mdp(seed, S=5, A=3, gamma=0.9):
    rng = np.random.default_rng(seed)
    P = rng.random((S, A, S)) ** 2
    P /= P.sum(axis=2, keepdims=True)
    return TabularMDP(P, rng.normal(size=(S, A)), gamma)


def episodic_mdp(seed, S=5, A=3, end=0.1):
    """gamma = 1 with terminal state S-1 reachable with probability >= end from every
    state under every action, so every policy is proper."""
    rng = np.random.default_rng(seed)
    P = rng.random((S, A, S)) ** 2
    P[:, :, -1] = 0.0
    P /= P.sum(axis=2, keepdims=True)
    P *= 1 - end
    P[:, :, -1] += end
    R = rng.normal(size=(S, A))
    return TabularMDP(P, R, 1.0, terminal=np.arange(S) == S - 1)


episodic_mdps = st.builds(
    episodic_mdp,
    seed=st.integers(0, 10_000),
    S=st.integers(2, 7),
    A=st.integers(1, 4),
    end=st.floats(0.05, 1.0),
)

mdps = st.builds(
    random_mdp,
    seed=st.integers(0, 10_000),
    S=st.integers(1, 7),
    A=st.integers(1, 4),
    gamma=st.floats(0.0, 0.97),
)


# ------------------------------------------------------- Sutton & Barto figures
def test_figure_3_2_random_policy_values():
    mdp = example_3_5().to_mdp(0.9)
    V = policy_evaluation(mdp, uniform_random_policy(mdp))
    assert np.max(np.abs(V - book("3.2"))) <= 0.05 + 1e-9


def test_figure_3_5_optimal_values_and_closed_form():
    mdp = example_3_5().to_mdp(0.9)
    res = value_iteration(mdp, tol=1e-10)
    assert res.converged
    assert np.max(np.abs(res.V - book("3.5"))) <= 0.05 + 1e-9
    assert res.V[1] == pytest.approx(10 / (1 - 0.9**5), abs=1e-8)


@pytest.mark.parametrize("k", ["0", "1", "2", "3", "10"])
def test_figure_4_1_sweeps(k):
    mdp = example_4_1().to_mdp(1.0)
    res = iterative_policy_evaluation(
        mdp, uniform_random_policy(mdp), record=True, tol=1e-3, max_iter=int(k) + 1
    )
    assert np.max(np.abs(res.history[int(k)] - book("4.1", k))) <= 0.05 + 1e-9


def test_figure_4_1_limit_episodic_gamma_one():
    mdp = example_4_1().to_mdp(1.0)
    V = policy_evaluation(mdp, uniform_random_policy(mdp))
    assert np.allclose(V, book("4.1", "inf"), atol=1e-9)  # the limit is exact integers
    assert np.allclose(
        value_iteration(mdp).V,
        -np.array([0, 1, 2, 3, 1, 2, 3, 2, 2, 3, 2, 1, 3, 2, 1, 0]),
    )


def test_in_place_needs_fewer_sweeps_on_example_4_1():
    mdp = example_4_1().to_mdp(1.0)
    pi = uniform_random_policy(mdp)
    sync = iterative_policy_evaluation(mdp, pi, tol=1e-6)
    gs = iterative_policy_evaluation(mdp, pi, tol=1e-6, in_place=True)
    assert sync.converged and gs.converged and gs.iterations < sync.iterations
    assert np.allclose(gs.V, sync.V, atol=1e-4)


# ------------------------------------------------------------ small closed forms
def test_two_state_closed_form():
    # stay in 0 earning 1 per step: V = 1 / (1 - gamma); or jump to terminal for 5
    P = np.zeros((2, 2, 2))
    P[0, 0, 0] = P[0, 1, 1] = P[1, :, 1] = 1.0
    R = np.array([[1.0, 5.0], [0.0, 0.0]])
    for gamma, best in [(0.5, 1), (0.9, 0)]:
        mdp = TabularMDP(P, R, gamma, terminal=[False, True])
        res = value_iteration(mdp, tol=1e-12)
        assert res.V[0] == pytest.approx(max(1 / (1 - gamma), 5.0))
        assert res.policy[0] == best
        assert policy_iteration(mdp).policy[0] == best


def test_q_from_v_zero_for_terminals_and_formula():
    mdp = random_mdp(3)
    V = np.arange(5.0)
    Q = q_from_v(mdp, V)
    expect = np.array(
        [
            [mdp.R[s, a] + mdp.gamma * mdp.P[s, a] @ V for a in range(3)]
            for s in range(5)
        ]
    )
    assert np.allclose(Q, expect)
    ex = example_4_1().to_mdp(1.0)
    assert np.all(q_from_v(ex, np.ones(16))[[0, 15]] == 0)


def test_value_iteration_warm_start_at_fixed_point_takes_one_sweep():
    mdp = random_mdp(1)
    res = value_iteration(mdp, tol=1e-10)
    again = value_iteration(mdp, tol=1e-6, V0=res.V)
    assert again.iterations == 1 and again.converged


def test_value_iteration_reports_non_convergence():
    res = value_iteration(random_mdp(2, gamma=0.99), tol=1e-12, max_iter=5)
    assert not res.converged and res.iterations == 5 and len(res.deltas) == 5


def test_value_iteration_gamma_one_with_an_improper_policy_still_terminates():
    # Example 4.1: the "always bump into the wall" policy never ends, but VI is fine
    res = value_iteration(example_4_1().to_mdp(1.0))
    assert res.converged and res.iterations < 10


def test_brute_force_over_all_deterministic_policies():
    mdp = random_mdp(7, S=4, A=2, gamma=0.8)
    best = max(
        (
            policy_evaluation(mdp, np.array(p))
            for p in itertools.product(range(2), repeat=4)
        ),
        key=lambda V: V.sum(),
    )
    assert np.allclose(value_iteration(mdp, tol=1e-12).V, best, atol=1e-8)
    assert np.allclose(policy_iteration(mdp).V, best, atol=1e-10)


def test_greedy_policy_and_optimal_actions_ties():
    mdp = example_3_5().to_mdp(0.9)
    res = value_iteration(mdp, tol=1e-10)
    mask = optimal_actions(res.Q, atol=1e-6)
    assert mask[1].all() and mask[3].all()  # A and B: every action is optimal
    assert mask[np.arange(25), greedy_policy(mdp, res.V)].all()
    with pytest.raises(ValueError, match=r"Q must have shape \(S, A\)"):
        optimal_actions(np.zeros(3))


# ------------------------------------------------------------- hypothesis laws
@settings(max_examples=60, deadline=None)
@given(mdps, st.integers(0, 1000))
def test_bellman_operators_are_gamma_contractions(mdp, seed):
    rng = np.random.default_rng(seed)
    V, U = rng.normal(scale=5, size=(2, mdp.n_states))
    pi = rng.random((mdp.n_states, mdp.n_actions))
    pi /= pi.sum(axis=1, keepdims=True)
    dist = np.max(np.abs(V - U))
    assert np.max(np.abs(bellman_optimality(mdp, V) - bellman_optimality(mdp, U))) <= (
        mdp.gamma * dist + 1e-9
    )
    assert np.max(
        np.abs(bellman_expectation(mdp, pi, V) - bellman_expectation(mdp, pi, U))
    ) <= (mdp.gamma * dist + 1e-9)


@settings(max_examples=60, deadline=None)
@given(mdps)
def test_value_and_policy_iteration_agree(mdp):
    vi = value_iteration(mdp, tol=1e-11)
    pi = policy_iteration(mdp)
    assert pi.converged and vi.converged
    assert np.allclose(vi.V, pi.V, atol=1e-7)
    assert optimal_actions(vi.Q, atol=1e-6)[np.arange(mdp.n_states), pi.policy].all()


@settings(max_examples=60, deadline=None)
@given(mdps, st.integers(0, 1000), st.booleans())
def test_exact_and_iterative_evaluation_agree(mdp, seed, in_place):
    rng = np.random.default_rng(seed)
    pi = rng.random((mdp.n_states, mdp.n_actions))
    pi /= pi.sum(axis=1, keepdims=True)
    exact = policy_evaluation(mdp, pi)
    it = iterative_policy_evaluation(mdp, pi, tol=1e-12, in_place=in_place)
    assert it.converged
    assert np.allclose(exact, it.V, atol=1e-9)
    # and the exact values are the fixed point of the expectation operator
    assert np.allclose(bellman_expectation(mdp, pi, exact), exact, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(episodic_mdps)
def test_episodic_gamma_one_solvers_agree(mdp):
    vi = value_iteration(mdp, tol=1e-12)
    pi = policy_iteration(mdp)
    assert vi.converged and pi.converged
    assert np.allclose(vi.V, pi.V, atol=1e-7)
    assert np.allclose(policy_evaluation(mdp, vi.policy), vi.V, atol=1e-7)
    rand = uniform_random_policy(mdp)
    it = iterative_policy_evaluation(mdp, rand, tol=1e-12)
    assert np.allclose(it.V, policy_evaluation(mdp, rand), atol=1e-7)


def zero_reward_loop():
    """State 0 can stay (reward 0) or step to the terminal state 1 (reward 0)."""
    P = np.zeros((2, 2, 2))
    P[0, 0, 0] = P[0, 1, 1] = P[1, :, 1] = 1.0
    return TabularMDP(P, np.zeros((2, 2)), 1.0, terminal=[False, True])


def test_gamma_one_greedy_policies_end_their_episodes():
    mdp = zero_reward_loop()
    assert value_iteration(mdp).policy[0] == 1  # the tie goes to the action that ends
    assert greedy_policy(mdp, np.zeros(2))[0] == 1
    assert policy_iteration(mdp).policy[0] == 1  # default (random) start works
    import gymnasium as gym

    lake = TabularMDP.from_gymnasium(gym.make("FrozenLake-v1", is_slippery=False), 1.0)
    res = value_iteration(lake)
    assert np.allclose(policy_evaluation(lake, res.policy), res.V)
    assert res.V[0] == 1.0
    assert np.allclose(policy_iteration(lake).V, res.V)


def test_gamma_one_gridworld_with_walls():
    mdp = example_4_1(walls=[(0, 1), (1, 0)]).to_mdp(1.0)
    V = policy_evaluation(mdp, uniform_random_policy(mdp))
    assert V[1] == V[4] == 0.0 and np.all(V[[2, 5, 8]] < 0)
    assert np.allclose(policy_iteration(mdp).V, value_iteration(mdp).V)
    # the walls seal off the top-left corner: (1, 1) is now 4 steps from (3, 3)
    assert value_iteration(mdp).V[5] == -4.0


def test_policy_iteration_counts_only_deterministic_steps():
    res = policy_iteration(example_3_5().to_mdp(0.9))
    assert res.iterations == len(res.deltas) and res.deltas[-1] == 0
    assert res.deltas[0] < 25  # the greedification of the random start is not counted


def test_history_rows_are_the_sweeps():
    mdp = random_mdp(4)
    res = value_iteration(mdp, tol=1e-6, record=True)
    assert res.history.shape == (res.iterations + 1, mdp.n_states)
    assert np.allclose(res.history[1], bellman_optimality(mdp, res.history[0]))
    assert np.allclose(np.max(np.abs(np.diff(res.history, axis=0)), axis=1), res.deltas)


# ------------------------------------------------------------------ bad input
def test_gamma_one_improper_policy_is_an_error_not_a_hang():
    mdp = example_4_1().to_mdp(1.0)
    bump = np.full(16, 0)  # always "up": the top row bumps into the wall forever
    with pytest.raises(ValueError, match=r"never does \(their values are unbounded\)"):
        policy_evaluation(mdp, bump)
    with pytest.raises(ValueError, match="must reach a terminal state"):
        iterative_policy_evaluation(mdp, bump)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda m: value_iteration(m, tol=0), "tol must be"),
        (lambda m: value_iteration(m, tol=-1.0), "tol must be"),
        (
            lambda m: value_iteration(m, max_iter=0),
            "max_iter must be an integer >= 1",
        ),
        (
            lambda m: value_iteration(m, V0=np.zeros(4)),
            r"V0 must have shape \(S,\) = \(5,\)",
        ),
        (lambda m: value_iteration(m, V0=np.full(5, np.nan)), "V0 must be finite"),
        (lambda m: q_from_v(m, np.zeros((5, 1))), r"V must have shape \(S,\)"),
        (lambda m: policy_evaluation(m, [0, 1]), r"policy must have shape"),
        (
            lambda m: policy_iteration(m, max_iter=0),
            "max_iter must be an integer >= 1",
        ),
        (
            lambda m: iterative_policy_evaluation(m, [0] * 5, max_iter=1.5),
            "max_iter must be",
        ),
        (lambda m: value_iteration("not an mdp"), "mdp must be a TabularMDP"),
        (lambda m: value_iteration(m, tol="a"), "tol must be"),
        (lambda m: value_iteration(m, tol=None), "tol must be"),
        (lambda m: value_iteration(m, tol=np.inf), "tol must be"),
        (lambda m: policy_iteration(m, atol=-1.0), "atol must be >= 0"),
    ],
)
def test_bad_input_messages(call, match):
    with pytest.raises(ValueError, match=match):
        call(random_mdp(0))


# ------------------------------------------------------------ the one backup
def test_bellman_model_q_matches_the_definition():
    mdp = random_mdp(3, S=6, A=3)
    mdp = TabularMDP(mdp.P, mdp.R, 0.8, terminal=[False] * 5 + [True])
    V = np.random.default_rng(0).normal(size=6)
    want = mdp.R + 0.8 * np.einsum("sat,t->sa", mdp.P, V)
    want[5] = 0.0
    model = BellmanModel.from_mdp(mdp)
    np.testing.assert_allclose(model.q(V), want, atol=1e-12)
    new, Q = model.optimality_backup(V)
    np.testing.assert_allclose(Q, want, atol=1e-12)
    np.testing.assert_allclose(new, want.max(axis=1), atol=1e-12)
    np.testing.assert_allclose(q_from_v(mdp, V), want, atol=1e-12)


def test_bellman_model_cs229_layout_and_state_rewards():
    """transition_probs[s, s', a] with R(s): the chapter 8 learner's model."""
    rng = np.random.default_rng(1)
    S, A, gamma = 7, 2, 0.95
    P = rng.random((S, A, S))
    P /= P.sum(axis=2, keepdims=True)
    R_state = rng.normal(size=S)
    P_ssa = np.ascontiguousarray(P.transpose(0, 2, 1))
    model = BellmanModel.from_arrays(P_ssa, R_state, gamma, p_layout="ss'a")
    same = BellmanModel.from_arrays(P, np.repeat(R_state[:, None], A, 1), gamma)
    V = rng.normal(size=S)
    np.testing.assert_allclose(model.q(V), same.q(V), atol=1e-12)
    # the handout's update: V(s) = R(s) + gamma * max_a sum_s' P(s, s', a) V(s')
    want = R_state + gamma * np.max(np.einsum("sta,t->sa", P_ssa, V), axis=1)
    np.testing.assert_allclose(model.optimality_backup(V)[0], want, atol=1e-12)
    V1, sweeps, ok, deltas, _ = optimality_sweeps(model, V, 1e-10, 10_000)
    assert ok and sweeps == deltas.size and deltas[-1] < 1e-10
    np.testing.assert_allclose(model.optimality_backup(V1)[0], V1, atol=1e-9)
    assert P_ssa.flags.writeable  # the caller's arrays are not touched


def test_optimality_sweeps_is_value_iteration():
    mdp = random_mdp(5)
    res = value_iteration(mdp, tol=1e-9, record=True)
    V, sweeps, ok, deltas, hist = optimality_sweeps(
        BellmanModel.from_mdp(mdp), np.zeros(5), 1e-9, 100_000, record=True
    )
    assert (sweeps, ok) == (res.iterations, res.converged)
    np.testing.assert_array_equal(V, res.V)
    np.testing.assert_array_equal(deltas, res.deltas)
    np.testing.assert_array_equal(hist, res.history)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: BellmanModel.from_arrays(np.ones((2, 2)), [0, 0], 0.9), "P must be"),
        (
            lambda: BellmanModel.from_arrays(np.ones((2, 1, 3)), [0, 0], 0.9),
            "P must hold",
        ),
        (
            lambda: BellmanModel.from_arrays(np.ones((2, 1, 2)), [0, 0, 0], 0.9),
            "R must have shape",
        ),
        (lambda: BellmanModel.from_arrays(np.ones((2, 1, 2)), [0, 0], 1.5), "gamma"),
        (
            lambda: BellmanModel.from_arrays(
                np.ones((2, 1, 2)), [0, 0], 0.5, p_layout="as's"
            ),
            "p_layout",
        ),
        (
            lambda: optimality_sweeps(
                BellmanModel.from_arrays(np.ones((2, 1, 2)), [0, 0], 0.5), [0], 1, 1
            ),
            "V0 must have shape",
        ),
        (lambda: optimality_sweeps("model", [0], 1, 1), "model must be a BellmanModel"),
    ],
)
def test_bellman_model_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()


# ----------------------------------------- gamma = 1 tie-break, unreachable ends
def _greedy_old_rule(mdp, Q, atol=1e-9):
    """The former tie-break: a backward search re-summing P over the settled set."""
    best = np.argmax(Q, axis=1)
    tied = optimal_actions(Q, atol=atol)
    settled = mdp.terminal_mask.copy()
    policy = best.copy()
    while True:
        reach = (mdp.P[:, :, settled].sum(axis=2) > 0) & tied & ~settled[:, None]
        new = reach.any(axis=1)
        if not new.any():
            return policy
        policy[new] = np.argmax(reach[new], axis=1)
        settled |= new


@pytest.mark.parametrize("seed", range(12))
def test_breadth_first_tie_break_agrees_with_the_old_rule(seed):
    rng = np.random.default_rng(seed)
    rows, cols = rng.integers(2, 7, size=2)
    cells = [(r, c) for r in range(rows) for c in range(cols)]
    picks = rng.permutation(len(cells))
    terminals = [cells[i] for i in picks[:2]]
    walls = [cells[i] for i in picks[2 : 2 + min(rng.integers(0, 4), len(cells) - 3)]]
    env = GridWorldEnv(rows, cols, terminals=terminals, walls=walls, step_reward=-1.0)
    mdp = env.to_mdp(1.0)
    V = np.round(rng.normal(size=mdp.n_states))
    for Q in (
        q_from_v(mdp, V),
        np.round(rng.normal(size=(mdp.n_states, 4))),  # many random ties
        np.zeros((mdp.n_states, 4)),
    ):
        np.testing.assert_array_equal(_greedy(mdp, Q), _greedy_old_rule(mdp, Q))


def test_tie_break_is_one_pass_per_layer_on_a_100_by_50_grid():
    """The search runs over the positive-probability edges only: a 100 x 50 grid
    (5000 states, 200 layers) is settled in one breadth-first pass (the former
    rule re-summed the dense P over every settled state for every layer)."""
    env = GridWorldEnv(100, 50, terminals=[(0, 0)], step_reward=-1.0)
    s, a, t = (
        np.array(x)
        for x in zip(
            *(
                (s, a, nxt)
                for s in env.P
                for a in env.P[s]
                for _, nxt, _, _ in env.P[s][a]
            ),
            strict=True,
        )
    )
    terminal = env.terminal_mask
    settled, action = _paths_to_terminal((s, a, t), terminal)
    assert settled.all() and (action[~terminal] >= 0).all()
    row, col = np.divmod(np.arange(env.n_states), env.cols)
    # every chosen move is a shortest-path step towards (0, 0): up or left,
    # whichever comes first in the action order (UP = 0 < LEFT = 3)
    want = np.where(row > 0, 0, 3)
    np.testing.assert_array_equal(action[~terminal], want[~terminal])


def test_greedy_policy_on_a_long_corridor_ends_its_episodes():
    env = GridWorldEnv(1, 600, terminals=[(0, 0)], step_reward=0.0)
    mdp = env.to_mdp(1.0)
    policy = greedy_policy(mdp, np.zeros(mdp.n_states))  # every action tied
    assert (policy[1:] == 3).all()  # LEFT, towards the end


def test_value_iteration_gamma_one_with_an_unreachable_terminal_is_an_error():
    # state 0 loops on itself under both actions; state 1 is terminal
    P = [[[1.0, 0.0], [1.0, 0.0]], [[0.0, 1.0], [0.0, 1.0]]]
    mdp = TabularMDP(P, [[-1.0, -1.0], [0.0, 0.0]], 1.0, terminal=[False, True])
    with pytest.raises(ValueError, match=r"from states \[0\] no action sequence"):
        value_iteration(mdp)
    assert value_iteration(mdp.with_gamma(0.9)).converged


# ------------------------------------------------------ finite-horizon evaluation
def test_expected_return_within_matches_policy_evaluation_for_long_horizon():
    import gymnasium as gym

    mdp = TabularMDP.from_gymnasium(gym.make("FrozenLake-v1"), gamma=1.0)
    policy = value_iteration(mdp.with_gamma(0.99)).policy
    v = policy_evaluation(mdp, policy)[0]
    assert expected_return_within(mdp, policy, 0, 5000) == pytest.approx(v, abs=1e-9)
    # the 100-step time limit costs success probability
    assert expected_return_within(mdp, policy, 0, 100) < v - 0.05


def test_expected_return_within_by_hand():
    mdp = TabularMDP(
        [[[0.5, 0.5]], [[0.0, 1.0]]], [[0.5], [0.0]], 1.0, terminal=[False, True]
    )
    assert expected_return_within(mdp, [0, 0], 0, 1) == pytest.approx(0.5)
    assert expected_return_within(mdp, [0, 0], [0.5, 0.5], 2) == pytest.approx(0.375)


@pytest.mark.parametrize(
    "policy, start, horizon, match",
    [
        ([0, 0], 0, 0, r"horizon must be an integer >= 1"),
        ([0, 0], 5, 3, r"start = 5 is out of range"),
        ([0, 0], [0.2, 0.2], 3, r"start must be a state or a distribution"),
        ([0, 3], 0, 3, r"policy\[1\] = 3 is not an action"),
    ],
)
def test_expected_return_within_errors(policy, start, horizon, match):
    mdp = TabularMDP(
        [[[0.5, 0.5]], [[0.0, 1.0]]], [[0.5], [0.0]], 1.0, terminal=[False, True]
    )
    with pytest.raises(ValueError, match=match):
        expected_return_within(mdp, policy, start, horizon)
