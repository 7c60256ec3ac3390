"""Tests of rlbook.model_based, the CS229 learner."""

import numpy as np
import pytest

from rlbook.dp import value_iteration
from rlbook.envs.cartpole import (
    FAILURE_STATE,
    NUM_STATES,
    CartPolePhysics,
    StateBins,
    discretize,
)
from rlbook.mdp import TabularMDP
from rlbook.model_based import (
    TIE_TOLERANCE,
    CS229Config,
    action_table,
    choose_action,
    cs229_main_loop,
    flattened_at,
    greedy_rollout,
    initialize_mdp_data,
    run_cs229,
    update_mdp_transition_counts_reward_counts,
    update_mdp_transition_probs_reward,
    update_mdp_value,
)
from rlbook.stats import moving_average

# (state, action, new_state, reward) on 4 states; state 3 plays the failure state.
TRANSITIONS = [
    (0, 1, 1, 0),
    (0, 1, 2, 0),
    (0, 1, 2, 0),
    (1, 0, 3, -1),
    (2, 0, 1, 0),
    (2, 0, 3, -1),
    (1, 1, 2, 0),
]


def _observed():
    data = initialize_mdp_data(4, np.random.default_rng(0))
    for s, a, s2, r in TRANSITIONS:
        update_mdp_transition_counts_reward_counts(data, s, a, s2, r)
    return data


# ---------------------------------------------------------- initialization
def test_initialize_shapes_and_values():
    data = initialize_mdp_data(NUM_STATES, np.random.default_rng(0))
    assert data["transition_counts"].shape == (163, 163, 2)
    assert np.all(data["transition_probs"] == 1 / 163)
    assert not data["reward_counts"].any() and not data["reward"].any()
    v = data["value"]
    assert v.shape == (163,) and 0 <= v.min() and v.max() < 0.1
    np.testing.assert_array_equal(v, np.random.default_rng(0).random(163) * 0.1)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((0, np.random.default_rng(0)), "num_states"),
        ((2.5, np.random.default_rng(0)), "num_states"),
        ((3, 0), "rng must be a numpy Generator"),
    ],
)
def test_initialize_errors(args, match):
    with pytest.raises(ValueError, match=match):
        initialize_mdp_data(*args)


# ------------------------------------------------------------------ counts
def test_counts_by_hand():
    data = _observed()
    N = data["transition_counts"]
    assert N.sum() == len(TRANSITIONS)
    assert (N[0, 1, 1], N[0, 2, 1], N[1, 3, 0], N[2, 1, 0], N[2, 3, 0]) == (
        1,
        2,
        1,
        1,
        1,
    )
    # visits of each new_state and -1 rewards on entering it
    np.testing.assert_array_equal(data["reward_counts"][:, 1], [0, 2, 3, 2])
    np.testing.assert_array_equal(data["reward_counts"][:, 0], [0, 0, 0, 2])
    # the estimates are not touched per step
    assert np.all(data["transition_probs"] == 0.25) and not data["reward"].any()


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((4, 0, 1, 0), r"state = 4 is out of range \[0, 3\]"),
        ((0, 2, 1, 0), r"action = 2 is out of range \[0, 1\]"),
        ((0, 0, -1, 0), r"new_state = -1 is out of range"),
        ((0.5, 0, 1, 0), "state must be an integer"),
        ((0, True, 1, 0), "action must be an integer"),
        ((0, 0, 1, True), "reward must be -1 or 0"),
        ((0, 0, 1, 1), "reward must be -1 or 0"),
    ],
)
def test_counts_errors(args, match):
    data = initialize_mdp_data(4, np.random.default_rng(0))
    with pytest.raises(ValueError, match=match):
        update_mdp_transition_counts_reward_counts(data, *args)


def test_mdp_data_errors():
    with pytest.raises(ValueError, match="mdp_data must be a dict"):
        update_mdp_transition_probs_reward([1, 2])
    with pytest.raises(ValueError, match="missing key.*value"):
        update_mdp_transition_probs_reward({"transition_counts": 0})


# --------------------------------------------------------------- estimates
def test_estimates_by_hand():
    data = _observed()
    update_mdp_transition_probs_reward(data)
    P, R = data["transition_probs"], data["reward"]
    np.testing.assert_allclose(P[0, :, 1], [0, 1 / 3, 2 / 3, 0])
    np.testing.assert_allclose(P[1, :, 0], [0, 0, 0, 1])
    np.testing.assert_allclose(P[1, :, 1], [0, 0, 1, 0])
    np.testing.assert_allclose(P[2, :, 0], [0, 0.5, 0, 0.5])
    # R(s) = mean reward on entering s: -(#-1 rewards) / visits
    np.testing.assert_array_equal(R, [0.0, 0.0, 0.0, -1.0])


@pytest.mark.parametrize(("s", "a"), [(0, 0), (2, 1), (3, 0), (3, 1)])
def test_unseen_pairs_stay_uniform(s, a):
    data = _observed()
    update_mdp_transition_probs_reward(data)
    np.testing.assert_array_equal(data["transition_probs"][s, :, a], 0.25)


def test_unvisited_state_keeps_reward_and_no_nan():
    data = _observed()
    data["reward"][0] = -0.5  # state 0 is never entered
    update_mdp_transition_probs_reward(data)
    assert data["reward"][0] == -0.5
    assert np.isfinite(data["transition_probs"]).all()
    assert np.isfinite(data["reward"]).all()


def test_estimates_are_probabilities():
    rng = np.random.default_rng(5)
    data = initialize_mdp_data(10, rng)
    for _ in range(300):
        s, s2 = rng.integers(10, size=2)
        update_mdp_transition_counts_reward_counts(
            data, int(s), int(rng.integers(2)), int(s2), -1 if s2 == 9 else 0
        )
    update_mdp_transition_probs_reward(data)
    np.testing.assert_allclose(data["transition_probs"].sum(axis=1), 1.0)
    assert data["reward"][9] == -1 and np.all(data["reward"][:9] == 0)


# --------------------------------------------------------- value iteration
def _random_model(seed, n=8):
    rng = np.random.default_rng(seed)
    data = initialize_mdp_data(n, rng)
    P = rng.random((n, n, 2)) ** 4
    data["transition_probs"][:] = P / P.sum(axis=1, keepdims=True)
    data["reward"][:] = -(rng.random(n) < 0.25).astype(float)
    return data


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize(("gamma", "tol"), [(0.9, 1e-6), (0.995, 0.01)])
def test_update_value_equals_rlbook_dp(seed, gamma, tol):
    data = _random_model(seed)
    n = data["num_states"]
    P = data["transition_probs"].transpose(0, 2, 1)  # P[s, a, s']
    R = np.repeat(data["reward"][:, None], 2, axis=1)  # R[s, a] = R(s)
    mdp = TabularMDP(P, R, gamma)
    expected = value_iteration(mdp, tol=tol, V0=data["value"])
    one_sweep = update_mdp_value(data, tol, gamma)
    assert expected.converged and expected.iterations > 1 and not one_sweep
    np.testing.assert_allclose(data["value"], expected.V, rtol=0, atol=1e-12)
    assert data["value"].shape == (n,)


def test_update_value_writes_values_and_flags_one_sweep():
    data = _random_model(0)
    assert update_mdp_value(data, 0.01, 0.995) is False  # from random values
    V1 = data["value"].copy()
    # Converged to 0.01: the next sweep changes V by < 0.01 * gamma -> one sweep.
    assert update_mdp_value(data, 0.01, 0.995) is True
    assert np.abs(data["value"] - V1).max() < 0.01


def test_update_value_is_synchronous():
    # Two states, R = (-1, 0); state 0 -> state 1 and state 1 -> state 0.
    data = initialize_mdp_data(2, np.random.default_rng(0))
    data["transition_probs"][:] = 0.0
    data["transition_probs"][0, 1, :] = 1.0
    data["transition_probs"][1, 0, :] = 1.0
    data["reward"][:] = [-1.0, 0.0]
    data["value"][:] = 0.0
    # One synchronous sweep gives (-1, 0); in place would give (-1, -0.5).
    update_mdp_value(data, 10.0, 0.5)
    np.testing.assert_array_equal(data["value"], [-1.0, 0.0])


@pytest.mark.parametrize(
    ("key", "index", "bad", "match"),
    [
        ("reward", 0, np.nan, r"mdp_data\['reward'\] contains NaN \(state\(s\) 0\)"),
        ("reward", 3, np.inf, r"mdp_data\['reward'\] contains inf"),
        (
            "transition_probs",
            (2, 1, 0),
            np.nan,
            r"\['transition_probs'\].*state\(s\) 2",
        ),
        ("value", 5, np.nan, r"mdp_data\['value'\] contains NaN"),
    ],
)
def test_update_value_rejects_non_finite_model(key, index, bad, match):
    data = _random_model(0)
    data[key][index] = bad
    with pytest.raises(ValueError, match=match):
        update_mdp_value(data, 0.01, 0.9)


def test_update_value_out_of_sweeps_returns_false():
    data = _random_model(0)
    assert update_mdp_value(data, 1e-9, 0.99, max_iter=1) is False
    with pytest.raises(ValueError, match="max_iter"):
        update_mdp_value(data, 0.01, 0.9, max_iter=0)


@pytest.mark.parametrize(
    ("tol", "gamma", "match"),
    [
        (0.0, 0.9, "tolerance"),
        (np.inf, 0.9, "tolerance must be a finite number"),
        (None, 0.9, "tolerance must be a number"),
        (0.01, 1.0, "gamma"),
        (0.01, 1.5, "gamma must be >= 0 and <= 1, got 1.5"),
        (0.01, -0.1, "gamma"),
        (0.01, "x", "gamma must be a number"),
    ],
)
def test_update_value_errors(tol, gamma, match):
    with pytest.raises(ValueError, match=match):
        update_mdp_value(_random_model(0), tol, gamma)


# ----------------------------------------------------------------- actions
def test_choose_action_prefers_higher_expected_value():
    data = initialize_mdp_data(3, np.random.default_rng(0))
    data["value"][:] = [1.0, 1.5, 0.0]
    data["transition_probs"][0, :, 0] = [1.0, 0.0, 0.0]  # expected 1.0
    data["transition_probs"][0, :, 1] = [0.0, 0.5, 0.5]  # expected 0.75
    assert all(choose_action(0, data, np.random.default_rng(s)) == 0 for s in range(20))


def test_ties_are_broken_at_random_about_evenly():
    data = initialize_mdp_data(NUM_STATES, np.random.default_rng(0))
    rng = np.random.default_rng(1)
    picks = np.array([choose_action(85, data, rng) for _ in range(4000)])
    # Binomial(4000, 1/2): sd ~ 32 -> 2000 +- 150 is ~4.7 sd.
    assert 1850 < picks.sum() < 2150


def test_choose_action_on_nan_values_always_pushes_right():
    # Every comparison with NaN is false: no tie, not q0 > q1, so action 1.
    data = initialize_mdp_data(4, np.random.default_rng(0))
    data["value"][:] = np.nan
    rng = np.random.default_rng(0)
    state = rng.bit_generator.state
    assert [choose_action(s, data, rng) for s in range(4)] == [1, 1, 1, 1]
    assert rng.bit_generator.state == state  # no random draw was made


def test_choose_action_errors():
    data = initialize_mdp_data(3, np.random.default_rng(0))
    with pytest.raises(ValueError, match="state = 3 is out of range"):
        choose_action(3, data, np.random.default_rng(0))
    with pytest.raises(ValueError, match="rng must be a numpy Generator"):
        choose_action(0, data, None)


# -------------------------------------------------------------- full runs
@pytest.fixture(scope="module")
def runs():
    return {seed: run_cs229(seed) for seed in range(4)}


def _random_policy_log_steps(n=300):
    """Mean log(steps to failure) of the uniformly random controller."""
    rng = np.random.default_rng(123)
    phys, logs = CartPolePhysics(), []
    for _ in range(n):
        s, t = (rng.uniform(-1.1, 1.1), 0.0, 0.0, 0.0), 0
        while discretize(s) != FAILURE_STATE:
            s = phys.step(s, int(rng.integers(2)))
            t += 1
        logs.append(np.log(t))
    return float(np.mean(logs))


def test_full_run_learns_and_stops(runs):
    baseline = _random_policy_log_steps()
    assert 2.5 < baseline < 3.5
    for res in runs.values():
        assert res.converged and 30 <= res.num_failures < 500
        final = moving_average(res.log_steps, 30)[-1]
        assert final > baseline + 1.5  # about 5x longer than pushing at random
        assert res.log_steps[:3].mean() < final - 1
        assert res.steps_to_failure.dtype.kind == "i"
        assert res.steps_to_failure.sum() == res.total_steps
        # the stopping rule: the last 20 value iterations took one sweep each
        assert res.one_sweep[-20:].all() and np.all(res.vi_sweeps[-20:] == 1)
        assert not res.one_sweep[0]
        np.testing.assert_array_equal(res.one_sweep, res.vi_sweeps == 1)


def test_seeds_0_to_3_land_in_the_expected_range(runs):
    failures = [runs[s].num_failures for s in range(4)]
    assert all(60 <= f <= 400 for f in failures)
    assert len(set(failures)) == 4  # the seed matters


def test_fast_run_equals_assignment_loop(runs):
    slow = cs229_main_loop(0)
    fast = runs[0]
    np.testing.assert_array_equal(slow.steps_to_failure, fast.steps_to_failure)
    np.testing.assert_array_equal(slow.transition_counts, fast.transition_counts)
    np.testing.assert_array_equal(slow.reward_counts, fast.reward_counts)
    np.testing.assert_array_equal(slow.value, fast.value)
    np.testing.assert_array_equal(slow.vi_sweeps, fast.vi_sweeps)
    np.testing.assert_array_equal(slow.vi_converged, fast.vi_converged)
    assert fast.vi_unconverged == 0


def test_main_loop_with_custom_value_function_does_not_record_sweeps():
    def update_value(mdp_data, tolerance, gamma):
        return update_mdp_value(mdp_data, tolerance, gamma)

    res = cs229_main_loop(0, update_value=update_value, max_failures=3)
    assert res.vi_sweeps is None and res.vi_converged is None
    assert res.vi_unconverged is None


@pytest.mark.parametrize(
    "params",
    [
        {"initial_value_scale": 0.0, "max_failures": 3},
        {"initial_value_scale": 5.0, "max_failures": 4},
        {"max_vi_iter": 3, "max_failures": 6},
    ],
)
def test_main_loop_passes_value_scale_and_max_vi_iter_through(params):
    slow, fast = cs229_main_loop(0, **params), run_cs229(0, **params)
    np.testing.assert_array_equal(slow.steps_to_failure, fast.steps_to_failure)
    np.testing.assert_array_equal(slow.value, fast.value)
    np.testing.assert_array_equal(slow.vi_converged, fast.vi_converged)
    default = cs229_main_loop(0, max_failures=params["max_failures"])
    assert not np.array_equal(slow.value, default.value)  # the parameter did act


@pytest.mark.parametrize(
    ("fn", "params", "match"),
    [
        ("initialize", {"initial_value_scale": 0.0}, "initial_value_scale"),
        ("update_value", {"max_vi_iter": 3}, "max_vi_iter"),
    ],
)
def test_main_loop_rejects_params_a_custom_function_cannot_take(fn, params, match):
    custom = {
        "initialize": lambda n, rng: initialize_mdp_data(n, rng),
        "update_value": lambda d, tol, gamma: update_mdp_value(d, tol, gamma),
    }
    with pytest.raises(ValueError, match=match):
        cs229_main_loop(0, **{fn: custom[fn]}, **params)


def test_value_iteration_that_runs_out_of_sweeps_is_reported():
    res = run_cs229(0, max_vi_iter=2, max_failures=10)
    assert res.vi_unconverged > 0 and np.all(res.vi_sweeps <= 2)
    assert res.vi_converged[res.vi_sweeps == 1].all()  # one sweep: it converged
    # a value iteration cut off after its one allowed sweep is not "one-sweep"
    cut = run_cs229(0, max_vi_iter=1, max_failures=10)
    assert cut.vi_unconverged == 10 and not cut.one_sweep.any()


def test_run_is_reproducible_and_counts_are_consistent(runs):
    again = run_cs229(1)
    np.testing.assert_array_equal(again.steps_to_failure, runs[1].steps_to_failure)
    res = runs[1]
    assert res.transition_counts.sum() == res.total_steps
    assert res.reward_counts[FAILURE_STATE, 0] == res.num_failures
    assert res.reward_counts[:, 1].sum() == res.total_steps
    assert res.reward[FAILURE_STATE] == -1.0 and np.all(res.reward[:162] == 0)
    np.testing.assert_allclose(res.transition_probs.sum(axis=1), 1.0)


def test_cap_stops_the_run():
    res = run_cs229(0, max_failures=5)
    assert res.num_failures == 5 and not res.converged


def test_config_defaults_are_cs229():
    cfg = CS229Config()
    assert (cfg.gamma, cfg.tolerance, cfg.no_learning_threshold) == (0.995, 0.01, 20)
    assert (cfg.max_failures, cfg.reset_x_range, cfg.initial_value_scale) == (
        500,
        1.1,
        0.1,
    )


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"gama": 0.9}, "unknown parameter.*gama"),
        ({"gamma": 1.0}, "gamma"),
        ({"tolerance": 0}, "tolerance"),
        ({"max_failures": 0}, "max_failures"),
        ({"no_learning_threshold": 2.5}, "no_learning_threshold"),
        ({"reset_x_range": 3.0}, "reset_x_range"),
        ({"physics": None}, "physics"),
        ({"bins": (-0.8, 0.8)}, "bins must be a StateBins"),
        ({"tolerance": np.inf}, "tolerance must be a finite number"),
        ({"gamma": "x"}, "gamma must be a number, got 'x'"),
        ({"initial_value_scale": np.inf}, "initial_value_scale must be a finite"),
        ({"initial_value_scale": np.nan}, "initial_value_scale must be a finite"),
        ({"max_vi_iter": True}, "max_vi_iter must be an integer"),
    ],
)
def test_run_errors(params, match):
    with pytest.raises(ValueError, match=match):
        run_cs229(0, **params)


# ---------------------------------------------------------------- analysis
def test_flattened_at_by_hand():
    steps = np.exp(np.r_[np.zeros(10), np.full(40, 5.0)])
    # window 5: at trial k (10 < k < 15) the mean is 5 (k - 10) / 5 = k - 10, within
    # 0.5 of the final 5 from k = 15 on.
    assert flattened_at(steps, window=5) == 15
    assert flattened_at(np.full(40, 100.0), window=30) == 30
    with pytest.raises(ValueError, match="at least window"):
        flattened_at([1, 2], window=30)


def test_greedy_rollout_balances(runs):
    res = runs[0]
    states, actions = greedy_rollout(res.transition_probs, res.value, max_steps=2000)
    assert states.shape == (len(actions) + 1, 4)
    assert len(actions) > 100
    # Re-simulate independently: each state follows from the previous by the
    # physics, each action is the model's greedy action in that box (or a draw
    # from the seeded generator on a tie), and the rollout stops exactly at the
    # first fall.
    phys = CartPolePhysics()
    P, V = res.transition_probs, res.value
    rng = np.random.default_rng(0)
    for t, action in enumerate(actions):
        box = discretize(states[t])
        assert box != FAILURE_STATE
        q0, q1 = P[box, :, 0] @ V, P[box, :, 1] @ V
        if abs(q0 - q1) <= TIE_TOLERANCE:
            assert action == (0 if rng.random() < 0.5 else 1)
        else:
            assert action == int(q1 > q0)
        np.testing.assert_array_equal(states[t + 1], phys.step(states[t], action))
    assert len(actions) == 2000 or discretize(states[-1]) == FAILURE_STATE


def test_greedy_rollout_follows_the_values():
    # A model where action 1 always leads to a better box than action 0: the
    # controller must push right every step (and so fall quickly).
    P = np.zeros((NUM_STATES, NUM_STATES, 2))
    P[:, 0, 0] = 1.0  # action 0 -> box 0 (value 0)
    P[:, 1, 1] = 1.0  # action 1 -> box 1 (value 1)
    V = np.zeros(NUM_STATES)
    V[1] = 1.0
    states, actions = greedy_rollout(P, V, max_steps=500)
    assert actions.size > 0 and np.all(actions == 1)
    assert discretize(states[-1]) == FAILURE_STATE and actions.size < 500


def test_greedy_rollout_errors(runs):
    res = runs[0]
    with pytest.raises(ValueError, match="transition_probs must have shape"):
        greedy_rollout(res.transition_probs[:10], res.value)
    with pytest.raises(ValueError, match="max_steps"):
        greedy_rollout(res.transition_probs, res.value, max_steps=-1)


def test_update_value_rejects_bad_shape():
    data = _random_model(0)
    data["transition_probs"] = data["transition_probs"][:, :, :1]
    with pytest.raises(ValueError, match="transition_probs must have shape"):
        update_mdp_value(data, 0.01, 0.9)


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"tolerance": np.inf}, "tolerance must be a finite number, got inf"),
        ({"gamma": "x"}, "gamma must be a number, got 'x'"),
        ({"gamma": 1.5}, "gamma must be >= 0 and <= 1"),
    ],
)
def test_config_errors_name_the_field(params, match):
    with pytest.raises(ValueError, match=match):
        CS229Config(**params)


@pytest.mark.parametrize("seed", [-1, "a", 1.5, True, None])
@pytest.mark.parametrize("run", [run_cs229, cs229_main_loop])
def test_bad_seed_is_named(run, seed):
    with pytest.raises(ValueError, match="seed must be an int >= 0"):
        run(seed)


def test_infinite_initial_values_are_rejected_before_any_sweep():
    # It used to spend 100 000 NaN sweeps per fall (about 45 minutes a run).
    for run in (run_cs229, cs229_main_loop):
        with pytest.raises(ValueError, match="initial_value_scale"):
            run(0, initial_value_scale=np.inf)


@pytest.mark.parametrize("scale", [np.nan, -1.0, np.inf, "0.1", True])
def test_initialize_rejects_bad_value_scale(scale):
    with pytest.raises(ValueError, match="value_scale must be"):
        initialize_mdp_data(3, np.random.default_rng(0), value_scale=scale)


@pytest.mark.parametrize(
    ("steps", "match"),
    [
        ([5] * 29 + [0], r"steps_to_failure\[29\] = 0"),
        ([5] * 10 + [-3] + [5] * 30, r"steps_to_failure\[10\] = -3"),
        ([5, np.nan] * 20, "steps_to_failure must be finite"),
        (np.ones((5, 6)), "1-D"),
    ],
)
def test_flattened_at_rejects_bad_steps(steps, match):
    with pytest.raises(ValueError, match=match):
        flattened_at(steps, window=5)


@pytest.mark.parametrize(
    ("kwargs", "match"), [({"window": 0}, "window"), ({"band": -1}, "band")]
)
def test_flattened_at_rejects_bad_window_and_band(kwargs, match):
    with pytest.raises(ValueError, match=match):
        flattened_at([5] * 40, **kwargs)


def test_bins_are_a_parameter_of_the_run():
    wide = StateBins(x=(-0.8, 0.8))  # Barto, Sutton & Anderson's pole.c
    fast = run_cs229(0, bins=wide, max_failures=40)
    slow = cs229_main_loop(0, bins=wide, max_failures=40)
    np.testing.assert_array_equal(fast.steps_to_failure, slow.steps_to_failure)
    np.testing.assert_array_equal(fast.value, slow.value)
    default = run_cs229(0, max_failures=40)
    assert not np.array_equal(fast.steps_to_failure, default.steps_to_failure)
    finer = StateBins(x=(-1.5, -0.5, 0.5, 1.5))  # 5 x bins: 270 boxes + failure
    res = run_cs229(0, bins=finer, max_failures=5)
    assert res.value.shape == (finer.num_states,) == (271,)
    states, _ = greedy_rollout(
        res.transition_probs, res.value, bins=finer, max_steps=50
    )
    assert states.shape[1] == 4


def test_action_table_matches_choose_action(runs):
    res = runs[1]
    greedy, tie = action_table(res.transition_probs, res.value)
    data = res.mdp_data()
    for s in range(NUM_STATES):
        rng = np.random.default_rng(0)
        if tie[s]:
            assert choose_action(s, data, rng) == (
                0 if np.random.default_rng(0).random() < 0.5 else 1
            )
        else:
            assert choose_action(s, data, rng) == greedy[s]
    assert tie.sum() > 40  # many boxes end as ties (untried pairs, unseen boxes)
