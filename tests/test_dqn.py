"""Tests of rlbook.dqn: the replay buffer (wrap-around, sampling distribution,
terminated and truncated apart), target updates, Double DQN, the TD target's
terminal mask against closed-form values, determinism, a short CartPole run that
learns, and every error message."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from rlbook.dqn import (
    EXTRA_COLUMNS,
    DQNAgent,
    DQNConfig,
    ReplayBuffer,
    _batches,
    train_dqn,
)
from rlbook.evaluation import CHECK_SEED, RUN_COLUMNS, check_seeds
from rlbook.nn import Adam, clip_grad_norm, huber_loss, mse_loss


class ConstantEnv(gym.Env):
    """One observation (always [1, 0]), two actions, reward 1 per step.

    ``terminate=True``: the episode terminates after ``horizon`` steps, so
    ``Q = sum of gamma^k for k < horizon`` ... at the last step ``Q = 1``.
    ``terminate=False``: a time limit truncates it after ``horizon`` steps; the
    task goes on, so ``Q = 1 / (1 - gamma)`` whatever the horizon.
    """

    observation_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
    action_space = spaces.Discrete(2)

    def __init__(self, horizon: int, terminate: bool) -> None:
        self.horizon, self.terminate = horizon, terminate

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.array([1.0, 0.0], dtype=np.float32), {}

    def step(self, action):
        self.t += 1
        end = self.t >= self.horizon
        obs = np.array([1.0, 0.0], dtype=np.float32)
        return obs, 1.0, end and self.terminate, end and not self.terminate, {}


FAST = DQNConfig(
    total_steps=1500,
    hidden=(16,),
    dtype="float64",
    lr=5e-3,
    learning_starts=100,
    train_every=1,
    gradient_steps=1,
    target_update_every=50,
    batch_size=32,
    epsilon_decay_steps=500,
    early_stop_return=None,
)


# ------------------------------------------------------------------ replay buffer


def test_buffer_wraps_around_and_overwrites_the_oldest():
    buf = ReplayBuffer(4, obs_dim=1, rng=np.random.default_rng(0))
    for t in range(6):
        buf.add([t], t % 2, float(t), [t + 1], t == 5, t == 2)
    assert len(buf) == 4 and buf.pos == 2
    assert buf.obs[:, 0].tolist() == [4.0, 5.0, 2.0, 3.0]
    assert buf.next_obs[:, 0].tolist() == [5.0, 6.0, 3.0, 4.0]
    assert buf.reward.tolist() == [4.0, 5.0, 2.0, 3.0]
    assert buf.action.tolist() == [0, 1, 0, 1]
    assert buf.terminated.tolist() == [0.0, 1.0, 0.0, 0.0]
    assert buf.truncated.tolist() == [0.0, 0.0, 1.0, 0.0]
    latest = buf.latest(3)
    assert latest.obs[:, 0].tolist() == [3.0, 4.0, 5.0]  # oldest first


def test_buffer_sampling_is_uniform_over_stored_transitions():
    buf = ReplayBuffer(10, obs_dim=1, rng=np.random.default_rng(1))
    for t in range(7):  # only 7 stored: never sample the empty rows
        buf.add([t], 0, 0.0, [t], False, False)
    draws = np.concatenate([buf.sample(100).obs[:, 0] for _ in range(70)])
    counts = np.bincount(draws.astype(int), minlength=10)
    assert counts[7:].sum() == 0
    expected = len(draws) / 7
    chi2 = float(np.sum((counts[:7] - expected) ** 2 / expected))
    assert chi2 < 22.5  # 6 degrees of freedom, p = 0.001


def test_buffer_sampling_is_seeded():
    def draw(seed):
        buf = ReplayBuffer(50, obs_dim=2, rng=np.random.default_rng(seed))
        for t in range(50):
            buf.add([t, -t], 1, 1.0, [t, t], False, False)
        return buf.sample(16).obs

    np.testing.assert_array_equal(draw(3), draw(3))
    assert not np.array_equal(draw(3), draw(4))


def test_buffer_batch_fields_and_dtypes():
    buf = ReplayBuffer(5, obs_dim=3, rng=np.random.default_rng(0), dtype=np.float32)
    buf.add([1, 2, 3], 1, 0.5, [4, 5, 6], True, False)
    b = buf.sample(2)
    assert b._fields == (
        "obs",
        "action",
        "reward",
        "next_obs",
        "terminated",
        "truncated",
    )
    assert b.obs.dtype == np.float32 and b.action.dtype == np.int64
    assert b.terminated.tolist() == [1.0, 1.0] and b.truncated.tolist() == [0.0, 0.0]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"capacity": 0, "obs_dim": 2}, "capacity must be an integer >= 1"),
        ({"capacity": 2.0, "obs_dim": 2}, "capacity must be an integer"),
        ({"capacity": 2, "obs_dim": 0}, "obs_dim must be an integer >= 1"),
    ],
)
def test_buffer_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ReplayBuffer(**kwargs, rng=np.random.default_rng(0))


def test_buffer_needs_a_generator_and_data():
    with pytest.raises(ValueError, match="rng must be a numpy Generator"):
        ReplayBuffer(3, 2, rng=0)
    buf = ReplayBuffer(3, 2, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="empty ReplayBuffer"):
        buf.sample(1)
    with pytest.raises(ValueError, match="empty ReplayBuffer"):
        buf.latest(1)


# ------------------------------------------------------------------ agent


def make_agent(**kw) -> DQNAgent:
    cfg = dataclasses.replace(FAST, **kw)
    return DQNAgent(2, 3, cfg, rng=np.random.default_rng(0))


def test_hard_target_update_copies_and_is_otherwise_frozen():
    agent = make_agent()
    x = np.random.default_rng(1).normal(size=(8, 2))
    agent.fit(x, np.zeros(8, dtype=int), np.ones(8))
    assert not np.allclose(agent.q_target.flat, agent.q.flat)
    agent.update_target()
    np.testing.assert_array_equal(agent.q_target.flat, agent.q.flat)
    assert agent.q_target.flat is not agent.q.flat


def test_soft_target_update():
    agent = make_agent(tau=0.1)
    before = agent.q_target.flat.copy()
    agent.fit(np.ones((4, 2)), np.array([0, 1, 2, 0]), np.ones(4))
    agent.update_target()
    np.testing.assert_allclose(
        agent.q_target.flat, 0.9 * before + 0.1 * agent.q.flat, rtol=1e-12
    )


def test_no_target_network_bootstraps_from_the_online_net():
    agent = make_agent(target_network=False)
    assert agent.q_target is agent.q


@pytest.mark.parametrize("double", [True, False])
def test_next_q_is_max_or_double(double):
    agent = make_agent(double_dqn=double)
    agent.q.flat[:] = np.random.default_rng(2).normal(size=agent.q.flat.size)
    x = np.random.default_rng(3).normal(size=(10, 2))
    q_bar, q_online = agent.q_target.predict(x), agent.q.predict(x)
    rows = np.arange(10)
    if double:
        expected = q_bar[rows, q_online.argmax(1)]
    else:
        expected = q_bar.max(1)
    np.testing.assert_allclose(agent.next_q(x), expected)


def test_fit_moves_only_towards_the_chosen_action():
    agent = make_agent(lr=1e-2, hidden=(32,))
    x = np.tile([1.0, 0.0], (32, 1))
    for _ in range(300):
        agent.fit(x, np.full(32, 1), np.full(32, 3.0))
    q = agent.q_values([1.0, 0.0])
    assert abs(q[1] - 3.0) < 0.05
    assert agent.greedy_action([1.0, 0.0]) == 1


def _plain_fit(net, opt, cfg, obs, action, target):
    """One update written with the public, checked functions only: forward, the
    loss on Q(s, a), a dL/dQ of zeros with the chosen entries set, backward into
    a dict, the gradient gathered into one vector, clip, Adam."""
    q, cache = net.forward(obs)
    rows = np.arange(len(action))
    if cfg.loss == "huber":
        loss, dq_sa = huber_loss(q[rows, action], target, cfg.huber_delta)
    else:
        loss, dq_sa = mse_loss(q[rows, action], target)
    dq = np.zeros_like(q)
    dq[rows, action] = dq_sa
    _, grads = net.backward(dq, cache)
    g = np.concatenate([grads[k].ravel() for k in net.params])
    if cfg.max_grad_norm is not None:
        clip_grad_norm(g, cfg.max_grad_norm)
    opt.step(g)
    return loss


@pytest.mark.parametrize(
    "kw",
    [
        {"dtype": "float32", "hidden": (64, 64)},
        {"dtype": "float32", "huber_delta": 0.3, "max_grad_norm": 0.05},
        {"dtype": "float64", "loss": "mse", "max_grad_norm": None},
        {"dtype": "float32", "loss": "mse", "max_grad_norm": 0.1},
    ],
)
def test_fit_equals_the_plain_update_bit_for_bit(kw):
    agent = make_agent(**kw)
    net = agent.q.copy()
    opt = Adam(net.params, lr=agent.config.lr)
    data = np.random.default_rng(4)
    for n in (32, 32, 7, 32):  # a new batch size midway
        obs = data.normal(size=(n, 2)).astype(agent.dtype)
        action = data.integers(0, 3, size=n)
        target = (3 * data.normal(size=n)).astype(agent.dtype)
        loss = agent.fit(obs, action, target)
        assert loss == _plain_fit(net, opt, agent.config, obs, action, target)
        assert np.array_equal(agent.q.flat, net.flat)
    assert np.array_equal(agent.optimizer._v, opt._v)


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_acting_values_equal_predict_and_bad_states_are_named(dtype):
    agent = make_agent(dtype=dtype)
    agent.q.flat[:] = np.random.default_rng(2).normal(size=agent.q.flat.size)
    for state in (np.array([0.3, -1.2], dtype=np.float32), np.array([0.3, -1.2])):
        q = agent.q_values(state)
        assert q.dtype == agent.dtype and np.array_equal(q, agent.q.predict(state))
        assert agent.greedy_action(state) == int(np.argmax(q))
    assert np.array_equal(agent.q_values([0.3, -1.2]), q)  # a list: checked path
    for bad, match in (([np.nan, 0.0], "state"), ([1.0, 2.0, 3.0], "shape")):
        with pytest.raises(ValueError, match=match):
            agent.q_values(np.array(bad))
    x = np.random.default_rng(3).normal(size=(6, 2)).astype(agent.dtype)
    q_bar, q_online = agent.q_target.predict(x), agent.q.predict(x)
    expected = q_bar[np.arange(6), q_online.argmax(1)]  # Double DQN, plainly
    assert np.array_equal(agent.next_q(x), expected)


def test_huber_delta_shapes_the_gradient():
    x, a, y = np.zeros((4, 2)), np.zeros(4, dtype=int), np.full(4, 5.0)
    small, one = make_agent(huber_delta=0.1), make_agent()
    assert small.fit(x, a, y) < one.fit(x, a, y)  # linear beyond 0.1: 5 - 0.05


def test_fit_names_a_prediction_that_is_not_finite():
    agent = make_agent()
    agent.q.params["b2"][0] = np.inf
    with pytest.raises(ValueError, match="huber_loss: pred"):
        agent.fit(np.zeros((4, 2)), np.zeros(4, dtype=int), np.ones(4))
    agent = make_agent(loss="mse")
    agent.q.params["b2"][0] = np.nan
    with pytest.raises(ValueError, match="mse_loss: pred"):
        agent.fit(np.zeros((4, 2)), np.zeros(4, dtype=int), np.ones(4))


def test_epsilon_follows_the_schedule_per_step():
    agent = make_agent(epsilon_start=1.0, epsilon_end=0.1, epsilon_decay_steps=10)
    assert agent.epsilon == 1.0
    for _ in range(5):
        agent.choose_action([0.0, 0.0])
    assert agent.epsilon == pytest.approx(0.55)
    for _ in range(20):
        agent.choose_action([0.0, 0.0])
    assert agent.epsilon == pytest.approx(0.1)


def test_choose_action_explores_uniformly_when_epsilon_is_one():
    agent = make_agent(epsilon_start=1.0, epsilon_end=1.0)
    acts = np.array([agent.choose_action([0.0, 0.0]) for _ in range(3000)])
    np.testing.assert_allclose(np.bincount(acts, minlength=3) / 3000, 1 / 3, atol=0.03)


# ------------------------------------------------------------------ the TD target


def test_termination_is_masked_q_equals_the_one_step_reward():
    env = ConstantEnv(horizon=1, terminate=True)
    run = train_dqn(env, FAST, seed=0)
    q = run.agent.q_values([1.0, 0.0])
    np.testing.assert_allclose(q, [1.0, 1.0], atol=0.05)


def test_truncation_bootstraps_q_equals_one_over_one_minus_gamma():
    env = ConstantEnv(horizon=3, terminate=False)
    cfg = dataclasses.replace(FAST, gamma=0.5, total_steps=2000)
    run = train_dqn(env, cfg, seed=0)
    q = run.agent.q_values([1.0, 0.0])
    np.testing.assert_allclose(q, [2.0, 2.0], atol=0.05)  # 1 / (1 - 0.5)
    assert not run.history["terminated"].any()


def test_the_time_limit_of_a_wrapped_env_truncates_and_bootstraps():
    # stepping the unwrapped env: train_dqn applies the TimeLimit itself
    env = gym.wrappers.TimeLimit(ConstantEnv(horizon=10**9, terminate=False), 4)
    cfg = dataclasses.replace(FAST, gamma=0.5, total_steps=2000)
    run = train_dqn(env, cfg, seed=0)
    assert (run.history["length"] == 4).all()
    np.testing.assert_allclose(run.agent.q_values([1.0, 0.0]), [2.0, 2.0], atol=0.05)


def test_loss_falls_on_a_fixed_target():
    run = train_dqn(ConstantEnv(horizon=1, terminate=True), FAST, seed=0)
    loss = run.history["loss"].dropna().to_numpy()
    assert loss[:20].mean() > 10 * loss[-20:].mean()


# ------------------------------------------------------------------ training runs


def test_history_columns_and_steps():
    run = train_dqn(ConstantEnv(horizon=7, terminate=True), FAST, seed=0)
    h = run.history
    shared = ("episode", "step", "return", "length", "terminated")
    assert tuple(h.columns) == shared + EXTRA_COLUMNS
    assert h["episode"].tolist() == list(range(len(h)))
    assert (h["length"] == 7).all() and h["terminated"].all()
    assert h["step"].tolist() == [7 * (i + 1) for i in range(len(h))]
    assert h["loss"].iloc[:14].isna().all() and h["loss"].iloc[15:].notna().all()
    assert h["epsilon"].is_monotonic_decreasing
    assert h.attrs["env_steps"] == 1500 and not h.attrs["stopped_early"]


def test_same_seed_same_run_other_seed_other_run():
    env = gym.make("CartPole-v1")
    cfg = dataclasses.replace(FAST, total_steps=600)
    a, b, c = (train_dqn(env, cfg, seed=s) for s in (3, 3, 4))
    assert a.history.equals(b.history)
    np.testing.assert_array_equal(a.agent.q.flat, b.agent.q.flat)
    assert not np.array_equal(a.agent.q.flat, c.agent.q.flat)


def test_early_stop_stops_at_the_first_check_that_passes():
    cfg = dataclasses.replace(
        FAST, early_stop_return=0.0, early_stop_every=1, early_stop_episodes=2
    )
    run = train_dqn(ConstantEnv(horizon=5, terminate=True), cfg, seed=0)
    h = run.history
    assert h.attrs["stopped_early"] and h.attrs["early_stop_checks"] == 1
    assert h.attrs["env_steps"] == 105  # first episode ending after learning_starts
    assert h.attrs["eval_steps"] == 10 and run.agent.eval_steps == 10


def test_a_short_cartpole_run_learns():
    # one gradient step per env step, seed 1, no early stop: 2 500 steps suffice
    cfg = DQNConfig(
        total_steps=2500,
        hidden=(32, 32),
        lr=1e-3,
        train_every=1,
        gradient_steps=1,
        target_update_every=100,
        epsilon_decay_steps=5000,
        epsilon_end=0.05,
        early_stop_return=None,
    )
    run = train_dqn(gym.make("CartPole-v1"), cfg, seed=1)
    h = run.history
    assert h["loss"].notna().sum() > 10  # reached the learning branch
    first, last = h["return"].iloc[:20].mean(), h["return"].iloc[-5:].mean()
    assert last > 3 * first, (first, last)


# ------------------------------------------------------------------ errors


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"total_steps": 0}, "total_steps must be an integer >= 1"),
        ({"hidden": [64]}, "hidden must be a non-empty tuple"),
        ({"hidden": ()}, "hidden must be a non-empty tuple"),
        ({"hidden": (64, 0)}, r"hidden\[1\] must be an integer >= 1"),
        ({"dtype": "float16"}, "dtype must be one of"),
        ({"lr": 0.0}, "lr must be > 0"),
        ({"max_grad_norm": -1.0}, "max_grad_norm must be > 0"),
        ({"loss": "l1"}, "loss must be one of"),
        ({"huber_delta": 0}, "huber_delta must be > 0"),
        ({"gamma": 1.5}, r"gamma must be in \[0, 1\]"),
        ({"double_dqn": 1}, "double_dqn must be a bool"),
        ({"target_network": "yes"}, "target_network must be a bool"),
        ({"replay": None}, "replay must be a bool"),
        ({"target_update_every": 0}, "target_update_every must be an integer >= 1"),
        ({"tau": 0.0}, r"tau must be in \(0, 1\]"),
        ({"tau": 2.0}, r"tau must be in \(0, 1\]"),
        ({"buffer_size": 0}, "buffer_size must be an integer >= 1"),
        ({"batch_size": True}, "batch_size must be an integer"),
        ({"learning_starts": -1}, "learning_starts must be an integer >= 0"),
        ({"train_every": 0}, "train_every must be an integer >= 1"),
        ({"gradient_steps": 0}, "gradient_steps must be an integer >= 1"),
        ({"epsilon_start": 1.1}, r"epsilon_start must be in \[0, 1\]"),
        ({"epsilon_end": -0.1}, r"epsilon_end must be in \[0, 1\]"),
        ({"epsilon_decay_steps": 0}, "epsilon_decay_steps must be an integer >= 1"),
        ({"early_stop_return": "high"}, "early_stop_return must be a number"),
        ({"early_stop_every": 0}, "early_stop_every must be an integer >= 1"),
        ({"early_stop_episodes": 0}, "early_stop_episodes must be an integer >= 1"),
    ],
)
def test_config_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DQNConfig(**kwargs)


def test_config_is_frozen_and_documents_itself():
    cfg = DQNConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.lr = 1.0  # type: ignore[misc]
    assert cfg.to_dict()["gamma"] == 0.99


def test_agent_errors():
    with pytest.raises(ValueError, match="config must be a DQNConfig"):
        DQNAgent(2, 2, {"lr": 1}, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="obs_dim must be an integer >= 1"):
        DQNAgent(0, 2, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="n_actions must be an integer"):
        DQNAgent(2, "2", rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="rng must be a numpy Generator"):
        DQNAgent(2, 2, rng=1)


def test_train_errors():
    env = gym.make("CartPole-v1")
    with pytest.raises(ValueError, match="config must be a DQNConfig"):
        train_dqn(env, {"lr": 1})
    with pytest.raises(ValueError, match="seed must be an int >= 0"):
        train_dqn(env, FAST, seed=-1)
    with pytest.raises(ValueError, match="seed must be an int >= 0"):
        train_dqn(env, FAST, seed=1.5)
    with pytest.raises(ValueError, match="observation_space must be a 1-D Box"):
        train_dqn(gym.make("FrozenLake-v1"), FAST)
    with pytest.raises(
        ValueError, match="action_space must be gymnasium.spaces.Discrete"
    ):
        train_dqn(gym.make("Pendulum-v1"), FAST)


# ------------------------------------------------------------------ experiment


def test_experiment_variants_and_rows():
    from rlbook.experiments.dqn import CURVE_COLUMNS, run, variant_config

    assert variant_config("double_dqn") == DQNConfig()
    assert variant_config("dqn").double_dqn is False
    assert variant_config("no_replay").replay is False
    assert variant_config("small_buffer").buffer_size == 256
    assert variant_config("no_target").target_network is False
    assert variant_config("mse", total_steps=1100).loss == "mse"
    with pytest.raises(ValueError, match="variant must be one of"):
        variant_config("rainbow")
    frames = run(seed=0, variant="no_target", total_steps=1100)
    assert tuple(frames["curves"].columns) == CURVE_COLUMNS
    assert tuple(frames["summary"].columns) == RUN_COLUMNS
    row = frames["summary"].iloc[0]
    assert row["variant"] == "no_target" and row["env_steps"] == 1100
    assert row["final_env_steps"] == 1100 and not row["stopped"]
    assert row["total_env_steps"] == row["env_steps"] + row["eval_steps"]
    assert row["final_total_env_steps"] == 1100 + row["final_eval_steps"]
    assert not row["held_out"]
    assert (frames["curves"]["variant"] == "no_target").all()


# ------------------------------------------------------------------ the protocol


class SeedLog(ConstantEnv):
    """ConstantEnv recording every reset seed in a list shared by its copies
    (the checks play a deep copy)."""

    seeds: list = []

    def reset(self, *, seed=None, options=None):
        type(self).seeds.append(seed)
        return super().reset(seed=seed, options=options)


def test_checks_play_their_own_seeds_and_every_step_counts():
    SeedLog.seeds = []
    cfg = dataclasses.replace(
        FAST, early_stop_return=6.0, early_stop_every=50, early_stop_episodes=3
    )
    run = train_dqn(SeedLog(horizon=5, terminate=True), cfg, seed=4)
    a = run.history.attrs
    training = [s for s in SeedLog.seeds if s is None or s < CHECK_SEED]
    checks = [s for s in SeedLog.seeds if s is not None and s >= CHECK_SEED]
    assert training[0] == 4 and set(training[1:]) == {None}  # one seeded reset
    expected = [s for k in range(a["early_stop_checks"]) for s in check_seeds(4, k, 3)]
    assert checks == expected and a["early_stop_checks"] > 5  # never passes (5 < 6)
    assert a["eval_steps"] == 5 * len(checks) == run.agent.eval_steps
    assert (
        a["total_env_steps"]
        == a["env_steps"] + a["eval_steps"]
        == 1500 + 5 * len(checks)
    )
    assert not a["stopped_early"] and a["stop_env_steps"] is None


def test_checks_do_not_change_training_and_on_solved_goes_on():
    env = ConstantEnv(horizon=5, terminate=True)
    cfg = dataclasses.replace(
        FAST, early_stop_return=5.0, early_stop_every=200, early_stop_episodes=2
    )
    stopped = train_dqn(env, cfg, seed=0)
    seen = []
    going = train_dqn(env, cfg, seed=0, on_solved=seen.append)
    plain = train_dqn(env, dataclasses.replace(cfg, early_stop_return=None), seed=0)
    n = len(stopped.history)
    a, b = stopped.history.attrs, going.history.attrs
    assert a["stopped_early"] and a["env_steps"] == a["stop_env_steps"] < 1500
    assert len(seen) == 1 and b["early_stop_checks"] == 1  # no check after the pass
    assert b["env_steps"] == 1500 and b["stop_env_steps"] == a["env_steps"]
    assert b["stop_eval_steps"] == a["eval_steps"] == 10
    assert going.history.iloc[:n].equals(stopped.history)
    assert going.history.equals(plain.history)  # the checks changed nothing
    np.testing.assert_array_equal(going.agent.q.flat, plain.agent.q.flat)


def test_a_failing_cartpole_check_gives_up_early():
    env = gym.make("CartPole-v1")
    cfg = DQNConfig(total_steps=1200, learning_starts=1000, early_stop_every=1000)
    a = train_dqn(env, cfg, seed=0).history.attrs
    assert a["early_stop_checks"] == 1 and not a["stopped_early"]
    assert 0 < a["eval_steps"] < 10 * 500  # far fewer than 100 episodes


# ------------------------------------------------------------------ no replay


def _filled(n: int) -> ReplayBuffer:
    buf = ReplayBuffer(1000, obs_dim=1, rng=np.random.default_rng(0))
    for t in range(n):
        buf.add([t], 0, 1.0, [t + 1], False, False)
    return buf


def test_no_replay_steps_through_the_fresh_transitions_in_order():
    cfg = DQNConfig(replay=False, train_every=256, gradient_steps=128, batch_size=64)
    buf = _filled(600)  # the last 256: transitions 344 .. 599
    batches = [b.obs[:, 0].astype(int).tolist() for b in _batches(buf, cfg)]
    assert len(batches) == 128  # as many gradient steps as with replay
    assert all(len(b) == 64 for b in batches)
    assert batches[0] == list(range(344, 408)) and batches[1] == list(range(408, 472))
    assert batches[4] == batches[0]  # the next pass over the same 256
    counts = np.bincount(np.concatenate(batches), minlength=600)
    assert set(counts[344:]) == {32} and counts[:344].sum() == 0  # each used 32x


def test_replay_and_no_replay_make_the_same_number_of_gradient_steps():
    buf = _filled(600)
    for replay in (True, False):
        cfg = DQNConfig(replay=replay, buffer_size=256)
        assert sum(1 for _ in _batches(buf, cfg)) == cfg.gradient_steps
