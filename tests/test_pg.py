"""Tests for rlbook.pg: gradients against finite differences, the two-step MDP's
estimators against its closed-form gradient, GAE against hand computations, and the
two learners on CartPole-v1."""

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest

from rlbook.envs import TwoStepMDP
from rlbook.evaluation import CHECK_SEED, RUN_COLUMNS, check_seeds
from rlbook.pg import (
    ActorCriticConfig,
    LinearSoftmaxPolicy,
    MLPSoftmaxPolicy,
    PolicyGradientAgent,
    ReinforceConfig,
    gae,
    returns_to_go,
    softmax,
    td_errors,
    train_actor_critic,
    train_reinforce,
)
from rlbook.rollout import HISTORY_COLUMNS


def _fd_grad(f, params, eps=1e-6):
    """Centred finite differences of a scalar f() over every entry of params."""
    out = {}
    for k, p in params.items():
        g = np.zeros_like(p)
        for i in np.ndindex(p.shape):
            old = p[i]
            p[i] = old + eps
            up = f()
            p[i] = old - eps
            down = f()
            p[i] = old
            g[i] = (up - down) / (2 * eps)
        out[k] = g
    return out


def _rel_err(a, b):
    return np.max(np.abs(a - b) / np.maximum(1e-8, np.abs(a) + np.abs(b)))


# ------------------------------------------------------------------ the math
def test_softmax_sums_to_one_and_is_stable():
    p = softmax(np.array([[1000.0, 1001.0, 999.0], [-5.0, 0.0, 5.0]]))
    np.testing.assert_allclose(p.sum(axis=1), 1.0)
    assert np.all(np.isfinite(p))
    np.testing.assert_allclose(softmax([0.0, 0.0]), [0.5, 0.5])


@pytest.mark.parametrize("gamma", [0.0, 0.5, 0.99, 1.0])
def test_returns_to_go_match_direct_sums(gamma):
    r = np.random.default_rng(0).normal(size=12)
    want = [np.sum(r[t:] * gamma ** np.arange(r.size - t)) for t in range(r.size)]
    np.testing.assert_allclose(returns_to_go(r, gamma), want)


def test_td_errors_by_hand():
    # delta_0 = 1 + 0.9 * 2 - 1 = 1.8; delta_1 = 0 + 0.9 * 0 (terminal) - 2 = -2
    got = td_errors([1.0, 0.0], [1.0, 2.0], [2.0, 5.0], [False, True], 0.9)
    np.testing.assert_allclose(got, [1.8, -2.0])


def test_gae_by_hand():
    r, V, V_next = [1.0, 2.0, 3.0], [0.5, 1.0, 1.5], [1.0, 1.5, 4.0]
    gamma, lam = 0.9, 0.5
    d = [1 + 0.9 * 1.0 - 0.5, 2 + 0.9 * 1.5 - 1.0, 3 + 0.9 * 4.0 - 1.5]  # truncated
    A2 = d[2]
    A1 = d[1] + gamma * lam * A2
    A0 = d[0] + gamma * lam * A1
    np.testing.assert_allclose(gae(r, V, V_next, False, gamma, lam), [A0, A1, A2])
    # terminated: the last step does not bootstrap from V_next[-1]
    d2 = 3 - 1.5
    A1t = d[1] + gamma * lam * d2
    np.testing.assert_allclose(
        gae(r, V, V_next, True, gamma, lam), [d[0] + gamma * lam * A1t, A1t, d2]
    )


def test_gae_lambda_zero_is_the_td_error():
    rng = np.random.default_rng(1)
    r, V, Vn = rng.normal(size=(3, 9))
    done = np.zeros(9, dtype=bool)
    done[-1] = True
    np.testing.assert_allclose(
        gae(r, V, Vn, done, 0.95, 0.0), td_errors(r, V, Vn, done, 0.95)
    )


def test_gae_lambda_one_is_the_monte_carlo_advantage():
    rng = np.random.default_rng(2)
    r, V, _ = rng.normal(size=(3, 10))
    V_next = np.append(V[1:], 123.0)  # ignored: the episode terminated
    got = gae(r, V, V_next, True, 0.9, 1.0)
    np.testing.assert_allclose(got, returns_to_go(r, 0.9) - V)
    # truncated: the value of the last state reached is added, discounted
    trunc = gae(r, V, V_next, False, 0.9, 1.0)
    boot = 0.9 ** np.arange(10, 0, -1) * 123.0
    np.testing.assert_allclose(trunc, returns_to_go(r, 0.9) + boot - V)


def test_gae_terminal_mask_resets_between_episodes():
    # two one-step episodes in one batch: the second's advantage must not leak back
    got = gae([1.0, 5.0], [0.0, 0.0], [0.0, 0.0], np.array([True, True]), 0.9, 1.0)
    np.testing.assert_allclose(got, [1.0, 5.0])


# ------------------------------------------------------------------ policies
@pytest.mark.parametrize("n_actions", [2, 3, 5])
def test_linear_grad_log_prob_matches_finite_differences(n_actions):
    rng = np.random.default_rng(3)
    pi = LinearSoftmaxPolicy(4, n_actions, init_scale=0.7, rng=rng)
    pi.params["b"][:] = rng.normal(size=n_actions)
    X = rng.normal(size=(6, 4))
    a = rng.integers(n_actions, size=6)
    w = rng.normal(size=6)
    grads = pi.grad_log_prob(X, a, w)
    fd = _fd_grad(lambda: float(np.sum(w * pi.log_prob(X, a))), pi.params)
    for k in ("W", "b"):
        assert grads[k].shape == pi.params[k].shape
        assert _rel_err(grads[k], fd[k]) < 1e-6


def test_linear_single_state_gradient_is_outer_product():
    pi = LinearSoftmaxPolicy(3, 2, init_scale=1.0, rng=np.random.default_rng(4))
    x = np.array([0.5, -1.0, 2.0])
    p = pi.probs(x)
    g = pi.grad_log_prob(x, 1)
    np.testing.assert_allclose(g["W"], np.outer(x, np.array([0.0, 1.0]) - p))
    np.testing.assert_allclose(g["b"], np.array([0.0, 1.0]) - p)


@pytest.mark.parametrize("activation", ["tanh", "relu"])
def test_mlp_grad_log_prob_matches_finite_differences(activation):
    rng = np.random.default_rng(5)
    pi = MLPSoftmaxPolicy(
        3, 3, hidden=(5,), rng=rng, activation=activation, out_init_scale=1.0
    )
    X = rng.normal(size=(4, 3))
    a = np.array([0, 2, 1, 2])
    w = rng.normal(size=4)
    grads = pi.grad_log_prob(X, a, w)
    fd = _fd_grad(lambda: float(np.sum(w * pi.log_prob(X, a))), pi.params)
    for k in pi.params:
        assert _rel_err(grads[k], fd[k]) < 1e-6


def test_log_prob_is_log_of_probs():
    pi = LinearSoftmaxPolicy(2, 3, init_scale=2.0, rng=np.random.default_rng(6))
    X = np.array([[1.0, 2.0], [-3.0, 0.5]])
    np.testing.assert_allclose(
        pi.log_prob(X, [2, 0]), np.log(pi.probs(X)[[0, 1], [2, 0]])
    )


def test_agent_samples_with_the_policy_probabilities():
    pi = LinearSoftmaxPolicy(1, 3)
    pi.params["b"][:] = np.log([0.2, 0.3, 0.5])
    agent = PolicyGradientAgent(pi, seed=0)
    n = 20_000
    counts = np.bincount(
        [agent.choose_action(np.zeros(1)) for _ in range(n)], minlength=3
    )
    se = np.sqrt(np.array([0.2, 0.3, 0.5]) * (1 - np.array([0.2, 0.3, 0.5])) / n)
    assert np.all(np.abs(counts / n - [0.2, 0.3, 0.5]) < 4 * se)
    assert agent.greedy_action(np.zeros(1)) == 2


# ------------------------------------------------------------------ two-step MDP
def test_two_step_exact_gradient_matches_finite_differences():
    mdp = TwoStepMDP(gamma=0.8)
    theta = np.random.default_rng(7).normal(size=(3, 2))
    fd = _fd_grad(lambda: mdp.objective(theta), {"theta": theta})["theta"]
    assert _rel_err(mdp.exact_gradient(theta), fd) < 1e-6


@pytest.mark.parametrize("estimator", ["reward_to_go", "full_return"])
@pytest.mark.parametrize("baseline", [None, "mean", "value", "running"])
def test_two_step_estimator_is_unbiased(estimator, baseline):
    mdp = TwoStepMDP(gamma=0.9, reward_noise=0.5)
    theta = np.array([[0.3, -0.2], [0.0, 0.5], [-0.4, 0.1]])
    g = mdp.gradient_estimates(
        theta, 40_000, np.random.default_rng(8), estimator, baseline
    )
    se = g.std(axis=0) / np.sqrt(len(g))
    assert np.all(np.abs(g.mean(axis=0) - mdp.exact_gradient(theta)) < 4 * se + 1e-12)


def test_source_text_formula_is_biased_in_the_start_state():
    mdp = TwoStepMDP()
    theta = np.zeros((3, 2))
    g = mdp.gradient_estimates(theta, 40_000, np.random.default_rng(9), "same_step")
    se = g.std(axis=0) / np.sqrt(len(g))
    exact = mdp.exact_gradient(theta)
    assert np.all(np.abs(g.mean(axis=0)[0] - exact[0]) > 20 * se[0])
    assert np.sign(g.mean(axis=0)[0, 1]) == -np.sign(exact[0, 1])  # wrong direction


def test_default_reinforce_estimator_is_unbiased_over_1e5_episodes():
    # what train_reinforce does by default: reward to go, a running mean of the
    # earlier episodes as baseline, no normalisation
    cfg = ReinforceConfig()
    assert (cfg.baseline, cfg.normalize) == ("mean", "none")
    mdp = TwoStepMDP()
    theta = np.zeros((3, 2))
    g = mdp.gradient_estimates(
        theta,
        200_000,
        np.random.default_rng(11),
        "reward_to_go",
        "running",
        normalize=cfg.normalize,
        mean_decay=cfg.mean_decay,
    )
    se = g.std(axis=0) / np.sqrt(len(g))
    assert np.all(np.abs(g.mean(axis=0) - mdp.exact_gradient(theta)) < 3 * se + 1e-12)


def test_per_episode_normalisation_points_the_wrong_way():
    mdp = TwoStepMDP()
    theta = np.zeros((3, 2))
    exact = mdp.exact_gradient(theta)[0]  # [-0.0625, +0.0625]
    rng = np.random.default_rng(12)
    g = mdp.gradient_estimates(theta, 100_000, rng, normalize="episode").mean(axis=0)
    np.testing.assert_allclose(g[0], [0.25, -0.25], atol=0.01)  # standardised
    assert np.all(np.sign(g[0]) == -np.sign(exact))
    # over a batch the sign is right again (a positive multiple of the gradient)
    b = mdp.gradient_estimates(theta, 100_000, rng, normalize="batch").mean(axis=0)
    assert np.all(np.sign(b[0]) == np.sign(exact))


def test_baseline_and_returns_to_go_reduce_variance():
    mdp = TwoStepMDP()
    theta = np.zeros((3, 2))

    def var(est, base):
        g = mdp.gradient_estimates(theta, 40_000, np.random.default_rng(10), est, base)
        return g.var(axis=0).sum()

    assert var("reward_to_go", None) < var("full_return", None)
    assert var("reward_to_go", "value") < 0.5 * var("reward_to_go", None)


# ------------------------------------------------------------------ learners
def _drop_time(h):
    return h.drop(columns=["time_s"])


@pytest.mark.parametrize("train", [train_reinforce, train_actor_critic])
def test_same_seed_same_run(train):
    runs = [train(gym.make("CartPole-v1"), seed=3, max_episodes=15) for _ in range(2)]
    assert _drop_time(runs[0].history).equals(_drop_time(runs[1].history))
    for k, p in runs[0].agent.policy.params.items():
        np.testing.assert_array_equal(p, runs[1].agent.policy.params[k])
    other = train(gym.make("CartPole-v1"), seed=4, max_episodes=15)
    assert not _drop_time(other.history).equals(_drop_time(runs[0].history))


def test_history_columns_and_steps():
    h = train_reinforce(gym.make("CartPole-v1"), seed=0, max_episodes=5).history
    assert list(h.columns[:5]) == ["episode", "step", "return", "length", "terminated"]
    assert h["step"].tolist() == h["length"].cumsum().tolist()
    assert h["episode"].tolist() == list(range(5))


@pytest.mark.parametrize(
    ("train", "kw"),
    [
        (train_reinforce, {}),
        (train_reinforce, {"baseline": "value"}),
        (train_reinforce, {"baseline": "none", "normalize": "episode"}),
        (train_reinforce, {"policy": "mlp", "lr": 0.005, "max_episodes": 100}),
        (train_actor_critic, {}),
        (train_actor_critic, {"n_steps": 32, "lam": 0.9}),
    ],
)
def test_short_runs_improve(train, kw):
    kw = {"max_episodes": 200, "solve_score": None, **kw}
    run = train(gym.make("CartPole-v1"), seed=0, **kw)
    r = run.history["return"].to_numpy()
    assert r[-30:].mean() > 1.5 * r[:30].mean(), (r[:30].mean(), r[-30:].mean())


def test_one_step_actor_critic_learns():
    run = train_actor_critic(
        gym.make("CartPole-v1"),
        seed=0,
        n_steps=1,
        lam=0.0,
        lr=0.002,
        normalize="none",
        max_episodes=60,
        solve_score=None,
    )
    r = run.history["return"].to_numpy()
    assert r[-30:].mean() > 1.5 * r[:30].mean()


def test_training_stops_when_solved_and_counts_every_step():
    run = train_reinforce(gym.make("CartPole-v1"), seed=4)
    h, a = run.history, run.history.attrs
    assert h["check_return"].iloc[-1] >= 475 and a["stopped_early"]
    assert a["early_stop_checks"] == h["check_return"].notna().sum() >= 1
    assert a["env_steps"] == h["step"].iloc[-1] == a["stop_env_steps"]
    assert a["eval_steps"] >= 100 * 475  # the passing check alone: 100 episodes
    assert a["total_env_steps"] == a["env_steps"] + a["eval_steps"]


class _SeedLog(gym.Wrapper):
    """Records every reset seed in a list shared by its deep copies."""

    seeds: list = []

    def reset(self, *, seed=None, options=None):
        type(self).seeds.append(seed)
        return self.env.reset(seed=seed, options=options)


@pytest.mark.parametrize("train", [train_reinforce, train_actor_critic])
def test_checks_play_their_own_seeds_and_change_nothing(train):
    _SeedLog.seeds = []
    kw = {"max_episodes": 40, "solve_score": 20.0, "check_episodes": 3}
    env = _SeedLog(gym.make("CartPole-v1"))
    checked = train(env, seed=2, on_solved=lambda agent: None, **kw)
    plain = train(gym.make("CartPole-v1"), seed=2, **{**kw, "solve_score": None})
    a = checked.history.attrs
    assert a["early_stop_checks"] >= 1
    checks = [s for s in _SeedLog.seeds if s is not None and s >= CHECK_SEED]
    expected = [s for k in range(a["early_stop_checks"]) for s in check_seeds(2, k, 3)]
    assert checks[: len(expected)] == expected[: len(checks)]
    assert [s for s in _SeedLog.seeds if s is None or s < CHECK_SEED][0] == 2
    cols = ["episode", "step", "return", "length"]
    assert checked.history[cols].equals(plain.history[cols])
    assert a["total_env_steps"] == a["env_steps"] + a["eval_steps"]


@pytest.mark.parametrize(
    ("train", "kw"),
    [
        (train_reinforce, {}),
        (train_reinforce, {"baseline": "value"}),
        (train_actor_critic, {}),
        (train_actor_critic, {"n_steps": 7, "lam": 0.5}),  # segments cross the limit
    ],
)
def test_fast_stepping_changes_nothing(train, kw):
    # a plain gym.make stack is stepped past its wrappers (rlbook.rollout.FastStep)
    # and checked in lockstep; behind one more wrapper every step and every check
    # episode goes through the whole stack one after another, as before
    def make():
        return gym.make("CartPole-v1", max_episode_steps=30)

    kw = {**kw, "max_episodes": 60, "solve_score": 25.0, "check_episodes": 20}
    fast = train(make(), seed=1, on_solved=lambda agent: None, **kw)
    slow = train(gym.Wrapper(make()), seed=1, on_solved=lambda agent: None, **kw)
    h1, h2 = fast.history.drop(columns="time_s"), slow.history.drop(columns="time_s")
    pd.testing.assert_frame_equal(h1, h2)
    assert h1["truncated"].sum() >= 3 and h1["check_return"].notna().any()
    assert fast.history.attrs == slow.history.attrs
    for k, p in fast.agent.policy.params.items():
        assert np.array_equal(p, slow.agent.policy.params[k])


def test_greedy_actions_are_greedy_action_exactly():
    rng = np.random.default_rng(0)
    states = [rng.normal(size=4) * 10.0 ** rng.integers(-3, 3) for _ in range(300)]
    states += [s.astype(np.float32) for s in states[:50]]
    pi = LinearSoftmaxPolicy(4, 3, init_scale=1.0, rng=rng)
    tie = LinearSoftmaxPolicy(4, 2)  # W = 0: every state a tie, action 0
    near = LinearSoftmaxPolicy(4, 2, init_scale=1.0, rng=rng)
    near.params["W"][:, 1] = near.params["W"][:, 0] * (1 + 1e-13)  # near ties
    mlp = MLPSoftmaxPolicy(4, 2, hidden=(5,), rng=rng)
    for policy in (pi, tie, near, mlp):
        agent = PolicyGradientAgent(policy, seed=0)
        want = [agent.greedy_action(s) for s in states]
        calls = []
        single = agent.greedy_action
        agent.greedy_action = lambda s, f=single, c=calls: c.append(1) or f(s)
        assert agent.greedy_actions(states) == want
        if policy is pi:
            assert len(calls) < 10  # nearly all from the batch
        if policy is near:
            assert 0 < len(calls) < len(states)  # the near ties asked one by one
    agent = PolicyGradientAgent(pi, seed=0)
    odd = [[0.1, 0.2, 0.3, 0.4], np.arange(4), states[0]]  # a list, ints: one by one
    assert agent.greedy_actions(odd) == [agent.greedy_action(s) for s in odd]
    with pytest.raises(ValueError, match="finite"):
        agent.greedy_actions([states[0], np.array([0.0, np.nan, 0.0, 0.0])])


# ------------------------------------------------------------------ errors
@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: returns_to_go([1.0], 1.5), "gamma must be in"),
        (lambda: returns_to_go([[1.0]], 0.9), "rewards must be one-dimensional"),
        (lambda: gae([1.0, 2.0], [0.0], [0.0, 0.0], True, 0.9, 0.5), "values has 1"),
        (lambda: gae([1.0], [0.0], [0.0], True, 0.9, 2.0), "lam must be in"),
        (lambda: gae([1.0], [0.0], [0.0], [1, 0], 0.9, 0.5), "terminated must be"),
        (lambda: td_errors([1.0], [0.0], [0.0], "yes", 0.9), "terminated must be"),
        (lambda: LinearSoftmaxPolicy(3, 1), "n_actions must be an integer >= 2"),
        (lambda: LinearSoftmaxPolicy(3, 2).probs(np.zeros(4)), r"shape \(3,\)"),
        (lambda: LinearSoftmaxPolicy(3, 2).grad_log_prob(np.zeros(3), 2), "action 2"),
        (
            lambda: LinearSoftmaxPolicy(3, 2).grad_log_prob(np.zeros((2, 3)), [0]),
            "actions must be 2",
        ),
        (
            lambda: LinearSoftmaxPolicy(3, 2).grad_log_prob(np.zeros(3), 0, [1, 2]),
            "weights must be 1",
        ),
        (lambda: PolicyGradientAgent("pi"), "policy must be"),
        (lambda: TwoStepMDP(r1=[[1.0, 2.0]]), "r1 must be"),
        (lambda: TwoStepMDP().objective(np.zeros((2, 3))), "theta must have shape"),
        (
            lambda: TwoStepMDP().gradient_estimates(
                np.zeros((3, 2)), 5, np.random.default_rng(0), "sum"
            ),
            "estimator must be",
        ),
        (lambda: ReinforceConfig(baseline="median"), "baseline must be"),
        (lambda: ReinforceConfig(gamma=-0.1), "gamma must be in"),
        (lambda: ReinforceConfig(lr=True), "lr must be a number"),
        (lambda: ReinforceConfig(normalize=True), "normalize must be one of"),
        (
            lambda: TwoStepMDP().gradient_estimates(
                np.zeros((3, 2)), 5, np.random.default_rng(0), normalize="step"
            ),
            "normalize must be one of",
        ),
        (lambda: ReinforceConfig(policy="cnn"), "policy must be one of"),
        (lambda: ActorCriticConfig(n_steps=0), "n_steps must be an integer >= 1"),
        (lambda: ActorCriticConfig(hidden=[32]), "hidden must be a tuple"),
        (
            lambda: train_reinforce(gym.make("CartPole-v1"), learning_rate=0.1),
            "unknown ReinforceConfig field",
        ),
        (lambda: train_reinforce(gym.make("CartPole-v1"), seed=-1), "seed must be"),
        (
            lambda: train_actor_critic(gym.make("CartPole-v1"), ReinforceConfig()),
            "config must be an ActorCriticConfig",
        ),
        (
            lambda: train_reinforce(gym.make("FrozenLake-v1")),
            "observation_space must be a 1-D Box",
        ),
    ],
)
def test_errors_name_the_offender(call, match):
    with pytest.raises(ValueError, match=match):
        call()


# ------------------------------------------------------------------ experiment
def test_pg_experiment_writes_both_files(tmp_path, capsys):
    from rlbook import experiments as ex

    assert ex.EXPERIMENTS["pg"].outputs == {
        "summary": "pg_summary.csv",
        "curves": "pg_curves.csv",
    }
    args = ["pg", "--seeds", "4", "--variants", "reinforce", "--workers", "1"]
    assert ex.main([*args, "--out-dir", str(tmp_path)]) == 0
    assert "reinforce: solved 1/1 at the stop" in capsys.readouterr().out
    summary = pd.read_csv(tmp_path / "pg_summary.csv")
    curves = pd.read_csv(tmp_path / "pg_curves.csv")
    assert tuple(summary.columns) == RUN_COLUMNS
    assert tuple(curves.columns[:7]) == ("variant", "seed", *HISTORY_COLUMNS)
    row = summary.iloc[0]
    assert row["final_env_steps"] == curves["step"].iloc[-1] >= 100_000
    assert row["stopped"] and row["env_steps"] < row["final_env_steps"]
    assert row["env_steps"] in set(curves["step"])
    assert row["total_env_steps"] == row["env_steps"] + row["eval_steps"]
    assert row["eval_steps"] == row["check_steps"] + 100 * row["stop_eval_return"]


def test_run_variant_rejects_unknown_names():
    from rlbook.experiments.pg import run_variant

    with pytest.raises(ValueError, match="variant must be one of"):
        run_variant("ppo", 0)
