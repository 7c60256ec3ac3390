"""PPO (rlbook.ppo) and the Gaussian policy it acts with (rlbook.pg)."""

import copy

import gymnasium as gym
import numpy as np
import pytest
from scipy import stats

from rlbook import ppo
from rlbook.envs import LinearQuadraticEnv
from rlbook.evaluation import SOLVED_EPISODES
from rlbook.nn import Adam, gradient_check
from rlbook.pg import GaussianPolicy, MLPSoftmaxPolicy, gae
from rlbook.ppo import PPOConfig, clipped_surrogate, gae_batch, train_ppo
from rlbook.rollout import HISTORY_COLUMNS


# ------------------------------------------------------------------ Gaussian policy
def _policies():
    rng = np.random.default_rng(0)
    lin = GaussianPolicy(3, [-1.0, -2.0], [1.0, 2.0], init_log_std=-0.3)
    lin.params["W"][:] = rng.normal(size=(3, 2))
    lin.params["b"][:] = rng.normal(size=2)
    lin.params["log_std"][:] = [-0.5, 0.2]
    mlp = GaussianPolicy(
        3, [-1.0, -2.0], [1.0, 2.0], hidden=(5,), rng=rng, out_init_scale=1.0
    )
    mlp.params["log_std"][:] = [0.3, -0.4]
    return {"linear": lin, "mlp": mlp}


@pytest.mark.parametrize("kind", ["linear", "mlp"])
def test_gaussian_log_prob_matches_scipy(kind):
    pi = _policies()[kind]
    rng = np.random.default_rng(1)
    X, A = rng.normal(size=(6, 3)), rng.normal(size=(6, 2))
    mu, sd = pi.mean(X), pi.std
    want = stats.norm.logpdf(A, mu, sd).sum(axis=1)
    np.testing.assert_allclose(pi.log_prob(X, A), want, rtol=1e-12)
    ent = stats.norm.entropy(scale=sd).sum()
    assert pi.entropy() == pytest.approx(ent, rel=1e-12)


@pytest.mark.parametrize("kind", ["linear", "mlp"])
def test_gaussian_score_passes_finite_differences(kind):
    """(a - mu) / sigma^2 and ((a - mu)^2 / sigma^2 - 1), through the mean's
    parameters, against centred differences of sum_n w_n log pi(a_n | x_n)."""
    pi = _policies()[kind]
    rng = np.random.default_rng(2)
    X, A, w = rng.normal(size=(7, 3)), rng.normal(size=(7, 2)), rng.normal(size=7)

    def f():
        return float(w @ pi.log_prob(X, A))

    err = gradient_check(f, pi.params, pi.grad_log_prob(X, A, w))
    assert err < 1e-6


def test_gaussian_score_at_the_mean_is_zero_and_scales_with_sigma():
    pi = GaussianPolicy(1, [-5.0], [5.0], init_log_std=np.log(2.0))
    g = pi.grad_log_prob([1.0], [0.0])
    assert g["W"].item() == 0.0 and g["log_std"].item() == -1.0
    g = pi.grad_log_prob([1.0], [4.0])  # (a - mu) / sigma^2 = 4 / 4
    assert g["W"].item() == pytest.approx(1.0)
    assert g["log_std"].item() == pytest.approx(3.0)  # 16 / 4 - 1


def test_gaussian_greedy_action_is_the_clipped_mean_and_sampling_is_seeded():
    pi = _policies()["linear"]
    x = np.array([5.0, -5.0, 5.0])
    np.testing.assert_array_equal(
        pi.greedy_action(x), np.clip(pi.mean(x), pi.low, pi.high)
    )
    a1 = pi.sample(x, np.random.default_rng(3))
    a2 = pi.sample(x, np.random.default_rng(3))
    np.testing.assert_array_equal(a1, a2)
    draws = pi.sample(np.tile(x, (20000, 1)), np.random.default_rng(4))
    np.testing.assert_allclose(draws.std(axis=0), pi.std, rtol=0.03)


def test_gaussian_bad_input_is_named():
    pi = GaussianPolicy(2, [-1.0], [1.0])
    with pytest.raises(ValueError, match="actions must be finite"):
        pi.log_prob([0.0, 0.0], [np.nan])
    with pytest.raises(ValueError, match="actions must have shape"):
        pi.grad_log_prob(np.zeros((3, 2)), np.zeros((2, 1)))
    with pytest.raises(ValueError, match="weights must be 3 finite"):
        pi.grad_log_prob(np.zeros((3, 2)), np.zeros((3, 1)), [1.0, np.inf, 0.0])
    with pytest.raises(ValueError, match="x must have shape"):
        pi.mean([0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="low < high"):
        GaussianPolicy(2, [1.0], [1.0])
    with pytest.raises(ValueError, match="rng"):
        GaussianPolicy(2, [-1.0], [1.0], hidden=(4,))


# ------------------------------------------------------------------ PPO


def test_clipped_surrogate_by_cases():
    eps = 0.2
    r = np.array([1.5, 1.5, 0.5, 0.5, 1.1, 0.9])
    A = np.array([2.0, -2.0, 2.0, -2.0, 1.0, -1.0])
    L, d = clipped_surrogate(r, A, eps)
    # A > 0: min(r A, 1.2 A); A < 0: min(r A, 0.8 A) -- pessimistic both ways
    per = [1.2 * 2, 1.5 * -2, 0.5 * 2, 0.8 * -2, 1.1, -0.9]
    assert L == pytest.approx(np.mean(per))
    np.testing.assert_allclose(d, np.array([0, -2, 2, 0, 1, -1]) / 6)
    L0, d0 = clipped_surrogate(r, A, None)
    assert L0 == pytest.approx(np.mean(r * A)) and np.allclose(d0, A / 6)


def test_clipped_surrogate_derivative_by_finite_differences():
    rng = np.random.default_rng(0)
    r = rng.uniform(0.3, 1.7, 200)
    r = r[np.abs(np.abs(r - 1) - 0.2) > 1e-3]  # away from the kinks
    A = rng.normal(size=r.size)
    _, d = clipped_surrogate(r, A, 0.2)
    h = 1e-6
    for i in range(0, r.size, 7):
        up, dn = r.copy(), r.copy()
        up[i] += h
        dn[i] -= h
        num = (clipped_surrogate(up, A, 0.2)[0] - clipped_surrogate(dn, A, 0.2)[0]) / (
            2 * h
        )
        assert d[i] == pytest.approx(num, abs=1e-8)


def _softmax_and_gaussian():
    rng = np.random.default_rng(5)
    soft = MLPSoftmaxPolicy(3, 3, hidden=(6,), rng=rng, out_init_scale=1.0)
    gauss = _policies()["mlp"]
    X = rng.normal(size=(40, 3))
    return [
        (soft, X, rng.integers(3, size=40)),
        (gauss, X, rng.normal(size=(40, 2))),
    ]


@pytest.mark.parametrize("which", [0, 1])
def test_clipped_surrogate_gradient_in_the_parameters(which):
    """The weights d_ratio * ratio on grad log pi give the gradient of the clipped
    surrogate in theta (finite differences), with ratios on both sides of the
    clip range."""
    policy, X, A = _softmax_and_gaussian()[which]
    old = policy.log_prob(X, A) + np.random.default_rng(1).normal(0, 0.3, len(X))
    adv = np.random.default_rng(2).normal(size=len(X))

    def f():
        ratio = np.exp(policy.log_prob(X, A) - old)
        return clipped_surrogate(ratio, adv, 0.2)[0]

    logp, _, grad = ppo._policy_terms(policy, X, A)
    ratio = np.exp(logp - old)
    assert np.min(np.abs(np.abs(ratio - 1) - 0.2)) > 1e-4  # no kink within reach
    assert 0 < np.mean(np.abs(ratio - 1) > 0.2) < 1  # some clipped, some not
    _, d = clipped_surrogate(ratio, adv, 0.2)
    assert gradient_check(f, policy.params, grad(d * ratio, 0.0)) < 1e-5


def test_softmax_entropy_gradient_by_finite_differences():
    policy, X, A = _softmax_and_gaussian()[0]

    def f():
        return ppo._policy_terms(policy, X, A)[1]

    grads = ppo._policy_terms(policy, X, A)[2](np.zeros(len(X)), 1.0)
    assert gradient_check(f, policy.params, grads) < 1e-6


def test_gae_batch_equals_pg_gae_column_by_column():
    rng = np.random.default_rng(0)
    T, N = 30, 4
    r, v, nv = rng.normal(size=(3, T, N))
    term = rng.random((T, N)) < 0.1
    trunc = (rng.random((T, N)) < 0.1) & ~term
    A = gae_batch(r, v, nv, term, trunc, 0.97, 0.9)
    for j in range(N):
        want = gae(
            r[:, j], v[:, j], nv[:, j], term[:, j], 0.97, 0.9, truncated=trunc[:, j]
        )
        np.testing.assert_allclose(A[:, j], want, rtol=1e-12)


def _batch_and_agent(**kw):
    cfg = PPOConfig(n_envs=2, n_steps=64, early_stop_return=None, **kw)
    env = gym.make("CartPole-v1")
    rng = np.random.default_rng(0)
    agent = ppo._make_agent(env, cfg, rng)
    venv = ppo._VecEnvs(ppo._make_envs(env, cfg.n_envs), 0, [])
    return cfg, agent, ppo._rollout(agent, venv, cfg, 0)


def test_ratio_is_one_at_the_first_minibatch(monkeypatch):
    cfg, agent, batch = _batch_and_agent(epochs=2, minibatches=2)
    seen = []
    real = ppo.clipped_surrogate

    def spy(ratio, adv, clip):
        seen.append(np.array(ratio))
        return real(ratio, adv, clip)

    monkeypatch.setattr(ppo, "clipped_surrogate", spy)
    opts = (Adam(agent.policy.params, lr=0.01), Adam(agent.critic.params, lr=0.01))
    ppo._update(agent, opts, batch, cfg)
    assert len(seen) == 4
    np.testing.assert_allclose(seen[0], 1.0, atol=1e-12)
    assert np.max(np.abs(seen[-1] - 1)) > 1e-3  # later minibatches have moved


def test_no_clip_is_unconstrained_multi_epoch_policy_gradient():
    """clip=None: each minibatch step is an Adam ascent step along
    mean_n ratio_n A_n grad log pi(a_n|s_n), written here with the policy's own
    grad_log_prob; and a clip range too wide to bite gives the same run."""
    kw = dict(clip=None, epochs=3, minibatches=2, max_grad_norm=None, ent_coef=0.0)
    cfg, agent, batch = _batch_and_agent(**kw)
    ref_policy, ref_rng = copy.deepcopy(agent.policy), copy.deepcopy(agent.rng)
    wide = copy.deepcopy(agent)
    for a in (agent, wide):
        opts = (Adam(a.policy.params, lr=0.01), Adam(a.critic.params, lr=0.01))
        ppo._update(
            a,
            opts,
            batch,
            cfg if a is agent else PPOConfig(**{**cfg.__dict__, "clip": 1e9}),
        )
    opt = Adam(ref_policy.params, lr=0.01)
    n = len(batch["adv"])
    for _ in range(3):
        perm = ref_rng.permutation(n)
        for idx in (perm[: n // 2], perm[n // 2 :]):
            X, A = batch["X"][idx], batch["A"][idx]
            ratio = np.exp(ref_policy.log_prob(X, A) - batch["old_logp"][idx])
            g = ref_policy.grad_log_prob(X, A, ratio * batch["adv"][idx] / len(idx))
            opt.step({k: -v for k, v in g.items()})
    for k in agent.policy.params:
        np.testing.assert_allclose(agent.policy.params[k], ref_policy.params[k])
        np.testing.assert_allclose(wide.policy.params[k], ref_policy.params[k])


def test_batch_normalisation_is_over_the_whole_batch():
    _, _, batch = _batch_and_agent()
    assert abs(batch["adv"].mean()) < 1e-12 and batch["adv"].std() == pytest.approx(1)
    _, _, raw = _batch_and_agent(normalize="none")
    np.testing.assert_allclose(raw["ret"], batch["ret"])
    assert raw["adv"].std() > 1.5  # CartPole's raw advantages are not unit scale


def test_truncated_steps_bootstrap_from_the_real_final_observation():
    env = gym.make("CartPole-v1", max_episode_steps=5)
    finished = []
    venv = ppo._VecEnvs([env], 0, finished)
    twin = gym.make("CartPole-v1", max_episode_steps=5)
    twin.reset(seed=0)
    for t in range(5):
        reached, r, term, trunc = venv.step(np.array([t % 2]), 0)
        want = twin.step(t % 2)[0]
    np.testing.assert_allclose(reached[0], want)  # not the reset observation
    assert trunc[0] and not term[0] and finished == [(5.0, 5, False, True, 0)]
    assert not np.allclose(venv.obs[0], want)


def test_train_ppo_takes_gradient_steps_and_counts_steps():
    env = gym.make("CartPole-v1")
    run = train_ppo(env, seed=3, total_steps=2048, n_envs=2, n_steps=256)
    h = run.history
    assert tuple(h.columns) == HISTORY_COLUMNS + ppo.EXTRA_COLUMNS
    assert h.attrs["env_steps"] == 2048 and len(run.agent.updates) == 4
    assert h.attrs["total_env_steps"] == 2048 + h.attrs["eval_steps"]
    init = ppo._make_agent(env, PPOConfig(), np.random.default_rng(3))
    moved = [
        np.abs(run.agent.policy.params[k] - init.policy.params[k]).max()
        for k in init.policy.params
    ]
    assert min(moved) > 1e-4  # every layer took steps
    assert (run.agent.updates["epochs"] == 4).all()
    assert h["length"].sum() <= 2048 and h["update"].is_monotonic_increasing
    again = train_ppo(
        gym.make("CartPole-v1"), seed=3, total_steps=2048, n_envs=2, n_steps=256
    )
    assert again.history["return"].tolist() == h["return"].tolist()


def test_train_ppo_learns_cartpole_and_stops_early():
    run = train_ppo(gym.make("CartPole-v1"), seed=0, total_steps=40_000)
    h = run.history
    assert h.attrs["stopped_early"] and h.attrs["env_steps"] < 40_000
    assert h.attrs["stop_env_steps"] == h.attrs["env_steps"]
    assert h.attrs["stop_eval_steps"] == h.attrs["eval_steps"]
    assert h["check_return"].notna().sum() == h.attrs["early_stop_checks"]
    # the passing check is the protocol's test: 100 greedy episodes, mean >= 475
    assert h.attrs["eval_steps"] >= SOLVED_EPISODES * 475
    assert h["check_return"].dropna().iloc[-1] >= 475


def test_the_checks_change_nothing_in_training_and_on_solved_goes_on():
    seen = []
    kw = {"seed": 0, "total_steps": 20_480}  # solved at 6 144, 14 336 steps to go
    run = train_ppo(gym.make("CartPole-v1"), on_solved=seen.append, **kw)
    plain = train_ppo(gym.make("CartPole-v1"), early_stop_return=None, **kw)
    a = run.history.attrs
    assert len(seen) == 1 and seen[0] is run.agent
    assert a["stopped_early"] and a["env_steps"] == 20_480 > a["stop_env_steps"]
    assert a["eval_steps"] == a["stop_eval_steps"]  # no check after the stop
    assert run.history["return"].tolist() == plain.history["return"].tolist()
    for k, w in plain.agent.policy.params.items():
        np.testing.assert_array_equal(run.agent.policy.params[k], w)
    assert plain.history.attrs["eval_steps"] == 0
    assert plain.history.attrs["stop_env_steps"] is None


def test_a_failing_check_gives_up_early():
    class Left:
        def greedy_action(self, state):
            return 0

    log = ppo._Log(PPOConfig(), 0, gym.make("CartPole-v1"), None)
    log.episodes.append((500.0, 500, False, True, 0))
    assert not log.end_update(Left(), 0, 4096, {}, 1e-3)
    assert 0 < log.eval_steps < 20 * 12  # a few episodes, not 100
    assert log.stop_steps is None and len(log.checks) == 1


def test_train_ppo_accepts_a_sync_vector_env_and_box_actions():
    venv = gym.vector.SyncVectorEnv([LinearQuadraticEnv for _ in range(3)])
    run = train_ppo(
        venv,
        seed=0,
        policy="linear",
        total_steps=600,
        n_steps=50,
        early_stop_return=None,
        gamma=0.9,
    )
    assert run.history.attrs["env_steps"] == 600 and len(run.history) == 3
    assert run.agent.continuous and run.agent.policy.params["W"].shape == (2, 1)
    a = run.agent.greedy_action(np.zeros(2))
    assert a.shape == (1,) and a.dtype == np.float64


def test_kl_early_stop_cuts_the_epochs():
    run = train_ppo(
        gym.make("CartPole-v1"),
        seed=0,
        total_steps=2048,
        epochs=10,
        target_kl=1e-6,
        early_stop_return=None,
    )
    assert (run.agent.updates["epochs"] < 10).all()
    full = train_ppo(
        gym.make("CartPole-v1"),
        seed=0,
        total_steps=2048,
        epochs=10,
        early_stop_return=None,
    )
    assert (full.agent.updates["epochs"] == 10).all()
    assert (full.agent.updates["approx_kl"] >= 0).all()


@pytest.mark.parametrize(
    ("make", "kw", "match"),
    [
        (
            lambda: gym.make("CartPole-v1"),
            {"action_dist": "gaussian"},
            "action_dist='gaussian' needs a Box action space",
        ),
        (
            LinearQuadraticEnv,
            {"action_dist": "softmax"},
            "action_dist='softmax' needs a Discrete action space",
        ),
        (lambda: gym.make("FrozenLake-v1"), {}, "observation_space must be a 1-D Box"),
        (lambda: "CartPole-v1", {}, "must be a gymnasium.Env or SyncVectorEnv"),
        (lambda: gym.make("CartPole-v1"), {"clip": -0.1}, "clip"),
        (lambda: gym.make("CartPole-v1"), {"normalize": "episodes"}, "normalize"),
        (lambda: gym.make("CartPole-v1"), {"minibatches": 1000}, "minibatches"),
        (lambda: gym.make("CartPole-v1"), {"epoch": 3}, "unknown PPOConfig field"),
    ],
)
def test_bad_input_is_named(make, kw, match):
    with pytest.raises(ValueError, match=match):
        train_ppo(make(), seed=0, total_steps=512, **kw)


def test_nan_actions_are_named():
    cfg = PPOConfig(policy="linear")
    agent = ppo._make_agent(LinearQuadraticEnv(), cfg, np.random.default_rng(0))
    agent.policy.params["W"][:] = np.nan
    with pytest.raises(ValueError, match="non-finite action"):
        agent.act(np.ones((2, 2)))
    soft = ppo._make_agent(gym.make("CartPole-v1"), cfg, np.random.default_rng(0))
    soft.policy.params["W"][:] = np.nan
    with pytest.raises(ValueError, match="non-finite action"):
        soft.act(np.ones((2, 4)))


# ------------------------------------------------------------------ the experiment
def test_experiment_rows(monkeypatch):
    from rlbook.evaluation import RUN_COLUMNS
    from rlbook.experiments import EXPERIMENTS
    from rlbook.experiments import ppo as exp

    assert EXPERIMENTS["ppo"] is exp.EXPERIMENT
    assert exp.SUMMARY_COLUMNS[: len(RUN_COLUMNS)] == RUN_COLUMNS
    assert not any("wall" in c or c.endswith("_s") for c in exp.SUMMARY_COLUMNS)
    monkeypatch.setitem(
        exp.VARIANTS, "tiny", ("CartPole-v1", PPOConfig(total_steps=1024))
    )
    monkeypatch.setitem(
        exp.VARIANTS,
        "tiny_lqr",
        ("lqr", PPOConfig(**{**exp.LQR_CONFIG.__dict__, "total_steps": 800})),
    )
    out = exp.run(seed=1, variant="tiny")
    row = out["summary"].iloc[0]
    assert list(out["summary"].columns) == list(exp.SUMMARY_COLUMNS)
    assert row["final_env_steps"] == 1024 and not row["stopped"]
    assert row["env_steps"] == 1024 and row["check_steps"] == 0
    assert row["total_env_steps"] == 1024 + row["eval_steps"]
    assert len(out["curves"]) and len(out["updates"]) == 2
    lqr = exp.run(seed=1, variant="tiny_lqr")["summary"].iloc[0]
    K = LinearQuadraticEnv().optimal_gain()[0]
    want = np.hypot(lqr["k1"] - K[0], lqr["k2"] - K[1]) / np.linalg.norm(K)
    assert lqr["gain_error"] == pytest.approx(want, rel=1e-3)
    assert set(exp.VARIANTS) >= {"ac_lr_x1", "ac_lr_x10"}
    assert exp.VARIANTS["ac_lr_x10"][1].lr == 10 * exp.VARIANTS["ac_lr_x1"][1].lr
    with pytest.raises(ValueError, match="variant must be one of"):
        exp.run_variant("nope", 0)
