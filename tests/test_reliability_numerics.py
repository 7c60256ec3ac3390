"""Nothing silent in the numerical core: each bad input class gets a ValueError
naming the argument (NaN and infinity, strings, complex numbers, bools, empty
arrays, wrong files), never a wrong answer or a numpy message."""

import math
import zipfile

import gymnasium as gym
import numpy as np
import pytest

from rlbook._validate import check_array
from rlbook.dp import optimal_actions
from rlbook.dqn import DQNAgent, DQNConfig, ReplayBuffer, train_dqn
from rlbook.exploration import ExponentialSchedule, LinearSchedule
from rlbook.nn import MLP, Adam, clip_grad_norm, gradient_check, huber_loss, mse_loss
from rlbook.pg import (
    LinearSoftmaxPolicy,
    MLPSoftmaxPolicy,
    PolicyGradientAgent,
    train_actor_critic,
    train_reinforce,
)
from rlbook.rollout import train_seeds
from rlbook.stats import moving_average
from rlbook.tabular import train

NAN, INF = float("nan"), float("inf")


def rng(seed=0):
    return np.random.default_rng(seed)


# ----------------------------------------------------------------- gradient_check
def _cube(x, *, loss=None, grad=None):
    def f():
        value = float(np.sum(x["x"] ** 3)) if loss is None else loss
        g = 3 * x["x"] ** 2 if grad is None else grad
        return value, {"x": g}

    return f


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"loss": NAN}, r"the loss is nan at x\[0\] \+ eps"),
        ({"loss": INF}, r"the loss is inf"),
        ({"loss": -INF}, r"the loss is -inf"),
        ({"grad": np.array([NAN, 1.0])}, r"grads\['x'\] is not finite"),
        ({"grad": np.array([1.0, INF])}, r"grads\['x'\] is not finite .*entry 1"),
        ({"loss": "0.5"}, r"f\(\) must return the loss as a number"),
    ],
)
def test_gradient_check_never_passes_on_nan(kw, match):
    x = {"x": np.array([1.0, -2.0])}
    with pytest.raises(ValueError, match=match):
        gradient_check(_cube(x, **kw), x)
    assert x["x"].tolist() == [1.0, -2.0]  # every entry put back


def test_gradient_check_nan_from_a_perturbation():
    x = {"x": np.array([1.0, 2.0])}

    def f():  # finite at x, NaN once x[1] moves up
        v = x["x"]
        return (NAN if v[1] > 2.0 else float(v @ v)), {"x": 2 * v}

    with pytest.raises(ValueError, match=r"the loss is nan at x\[1\] \+ eps"):
        gradient_check(f, x)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"atol": NAN}, "atol must be a finite number, got nan"),
        ({"atol": -1.0}, "atol must be > 0"),
        ({"atol": 0.0}, "atol must be > 0"),
        ({"atol": True}, "atol must be a number, got True"),
        ({"atol": "1e-10"}, "atol must be a number"),
        ({"eps": NAN}, "eps must be a finite number"),
        ({"eps": 1.0}, "eps must be < 1"),
    ],
)
def test_gradient_check_tolerances(kw, match):
    x = {"x": np.array([1.0])}
    with pytest.raises(ValueError, match=match):
        gradient_check(_cube(x), x, **kw)


# ------------------------------------------------------------ Adam, clip_grad_norm
@pytest.mark.parametrize(
    "betas",
    [(np.float32(0.9), 0.999), (np.float64(0.9), np.float32(0.99)), [0, 0.5]],
)
def test_adam_takes_numpy_betas(betas):
    opt = Adam({"w": np.ones(2)}, betas=betas)
    assert (opt.beta1, opt.beta2) == (float(betas[0]), float(betas[1]))


@pytest.mark.parametrize(
    "betas",
    [
        (NAN, 0.999),
        (0.9, INF),
        (1.0, 0.999),
        (-0.1, 0.9),
        (True, 0.9),
        ("0.9", 0.9),
        (0.9,),
        0.9,
        (0.9 + 0j, 0.9),
    ],  # fmt: skip
)
def test_adam_rejects_betas(betas):
    with pytest.raises(
        ValueError, match=r"Adam: betas must be two numbers in \[0, 1\)"
    ):
        Adam({"w": np.ones(2)}, betas=betas)


@pytest.mark.parametrize("bad", [NAN, INF, -INF])
@pytest.mark.parametrize("kind", ["dict", "mlp_dict", "mlp_vector"])
def test_adam_step_rejects_non_finite_grads(bad, kind):
    if kind == "dict":
        params = {"w": np.ones(3), "b": np.zeros(2)}
    else:
        params = MLP([2, 3, 1], rng=rng()).params
    before = {k: p.copy() for k, p in params.items()}
    opt = Adam(params)
    grads = {k: np.ones_like(p) for k, p in params.items()}
    first = next(iter(grads))
    grads[first].flat[1] = bad
    if kind == "mlp_vector":
        grads = np.concatenate([g.reshape(-1) for g in grads.values()])
    with pytest.raises(ValueError, match=r"Adam.step: grads.* must be finite"):
        opt.step(grads)
    for k, p in params.items():
        np.testing.assert_array_equal(p, before[k])  # nothing updated
    assert opt.t == 0


@pytest.mark.parametrize(
    ("grads", "match"),
    [
        ({"W": np.array([INF, 1.0])}, r"clip_grad_norm: grads must be finite"),
        ({"W": np.array([NAN])}, r"clip_grad_norm: grads must be finite"),
        (np.array([1e200, 1e200]), r"norm of grads overflows"),
        ({"W": [1.0, 2.0]}, r"grads must be a dict of arrays or an array"),
        (np.array([1, 2]), r"grads must be float arrays"),
        ([np.ones(2)], r"grads must be a dict of arrays or an array"),
    ],
)
def test_clip_grad_norm_rejects(grads, match):
    before = (
        {k: np.copy(v) for k, v in grads.items()} if isinstance(grads, dict) else None
    )
    with pytest.raises(ValueError, match=match):
        clip_grad_norm(grads, 1.0)
    if before is not None:  # not scaled to [nan, 0.0]
        for k, v in before.items():
            np.testing.assert_array_equal(grads[k], v)


# ----------------------------------------------------------------- network inputs
@pytest.mark.parametrize(
    ("x", "match"),
    [
        ([["1", "2"]], r"x must be an array of numbers, got strings"),
        ([[1 + 2j, 0]], r"x must be an array of numbers, got complex"),
        ([[True, False]], r"x must be an array of numbers, got bools"),
        ([[NAN, 0.0]], r"x must be finite, got .*x\[0, 0\] = nan"),
        ([[0.0, INF]], r"x must be finite"),
        (np.zeros((0, 2)), r"x is an empty batch"),
        ([[1.0, 2.0, 3.0]], r"expects input of shape \(batch, 2\), got \(1, 3\)"),
        ([[1, None]], r"x must be an array of numbers"),
    ],
)
@pytest.mark.parametrize("method", ["forward", "predict", "linear"])
def test_network_inputs(x, match, method):
    net = MLP([2, 3, 1], rng=rng())
    fn = {
        "forward": net.forward,
        "predict": net.predict,
        "linear": net.layers[0].forward,
    }
    with pytest.raises(ValueError, match=match):
        fn[method](x)


@pytest.mark.parametrize(
    ("x", "match"),
    [
        (np.array([NAN, 0.0]), r"x must be finite, got .*x\[0\] = nan"),
        (np.array([0.0, -INF], dtype=np.float32), r"x must be finite"),
        (["1", "2"], r"got strings"),
        ([True, False], r"got bools"),
        (np.array([1.0, 2.0, 3.0]), r"one input of shape \(2,\)"),
    ],
)
def test_predict_one_state(x, match):
    with pytest.raises(ValueError, match=match):
        MLP([2, 3, 1], rng=rng()).predict(x)


@pytest.mark.parametrize("loss", [mse_loss, huber_loss])
@pytest.mark.parametrize(
    ("pred", "target", "match"),
    [
        (["1.0"], [0.0], "pred must be an array of numbers, got strings"),
        ([1.0], [0j], "target must be an array of numbers, got complex"),
        ([True], [0.0], "pred must be an array of numbers, got bools"),
        ([NAN], [0.0], r"pred must be finite, got .*pred\[0\] = nan"),
        (np.zeros(2), np.array([0.0, INF]), "target must be finite"),
        ([], [], "pred and target are empty"),
    ],
)
def test_losses_reject(loss, pred, target, match):
    with pytest.raises(ValueError, match=match):
        loss(pred, target)


# ------------------------------------------------------------------- MLP.save/load
def test_save_and_load_share_the_suffix(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    net = MLP([3, 4, 2], rng=rng())
    assert net.save("net") == tmp_path.joinpath("net.npz").relative_to(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["net.npz"]
    for name in ("net", "net.npz", tmp_path / "net"):
        np.testing.assert_array_equal(MLP.load(name).flat, net.flat)


def _saved(tmp_path, **change):
    net = MLP([3, 4, 2], rng=rng())
    arrays = {
        "sizes": np.array(net.sizes),
        "activation": np.array("relu"),
        "dtype": np.array("float64"),
        **net.params,
        **change,
    }
    path = tmp_path / "x.npz"
    np.savez(path, **arrays)
    return path


def _bad_file(tmp_path, kind):
    path = tmp_path / "bad.npz"
    if kind == "truncated":
        good = MLP([3, 4, 2], rng=rng()).save(tmp_path / "good")
        path.write_bytes(good.read_bytes()[:200])
    elif kind == "corrupt":
        path.write_bytes(b"PK\x03\x04" + b"\x00" * 100)
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "npy":
        path = tmp_path / "bad.npy"
        np.save(path, np.ones(3))
    elif kind == "text":
        path.write_text("sizes: 3 4 2\n")
    elif kind == "float_sizes":
        path = _saved(tmp_path, sizes=np.array([3.0, 4.0, 2.0]))
    elif kind == "nan_weights":
        path = _saved(tmp_path, W1=np.full((3, 4), NAN))
    elif kind == "int_weights":
        path = _saved(tmp_path, W1=np.ones((3, 4), dtype=np.int64))
    elif kind == "missing":
        path = _saved(tmp_path)
        with zipfile.ZipFile(path) as z:
            kept = {n: z.read(n) for n in z.namelist() if n != "b2.npy"}
        with zipfile.ZipFile(path, "w") as z:
            for n, data in kept.items():
                z.writestr(n, data)
    return path


@pytest.mark.parametrize(
    "kind",
    [
        "truncated",
        "corrupt",
        "empty",
        "npy",
        "text",
        "float_sizes",
        "nan_weights",
        "int_weights",
        "missing",
    ],  # fmt: skip
)
def test_load_says_not_a_saved_mlp(tmp_path, kind):
    path = _bad_file(tmp_path, kind)
    with pytest.raises(ValueError, match=r"MLP.load: .* is not a saved MLP"):
        MLP.load(path)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda d: MLP([2, 1], rng=rng()).save(d), r"MLP.save: .* is a folder"),
        (lambda d: MLP.load(d), r"MLP.load: .* is a folder"),
        (lambda d: MLP([2, 1], rng=rng()).save(""), r"path must be a file name"),
        (lambda d: MLP([2, 1], rng=rng()).save(3), r"path must be a file name"),
    ],
)
def test_save_load_paths(tmp_path, call, match):
    folder = tmp_path / "models.npz"
    folder.mkdir()
    with pytest.raises(ValueError, match=match):
        call(folder)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["models.npz"]


def test_load_of_a_missing_file_is_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError):
        MLP.load(tmp_path / "nothing")


# -------------------------------------------------------------------- ReplayBuffer
def _buffer(**kw):
    return ReplayBuffer(8, obs_dim=2, rng=rng(), **kw)


GOOD = (np.zeros(2), 1, 1.0, np.ones(2), False, False)


@pytest.mark.parametrize(
    ("i", "value", "match"),
    [
        (0, 0.5, r"obs must have shape \(2\), got \(\)"),  # a scalar: not broadcast
        (0, np.zeros(3), r"obs must have shape \(2\), got \(3,\)"),
        (0, np.array([NAN, 0.0]), r"obs must be finite, got obs\[0\] = nan"),
        (3, np.array([0.0, INF]), r"next_obs must be finite"),
        (0, ["0", "1"], r"obs must be an array of numbers, got strings"),
        (0, [True, False], r"obs must be an array of numbers, got bools"),
        (0, np.array([1j, 0]), r"obs must be an array of numbers, got complex"),
        (1, 1.5, r"action must be an integer >= 0, got 1.5"),
        (1, -1, r"action must be an integer >= 0, got -1"),
        (1, True, r"action must be an integer >= 0, got True"),
        (1, "1", r"action must be an integer"),
        (2, NAN, r"reward must be a finite number, got nan"),
        (2, INF, r"reward must be a finite number"),
        (2, "1.0", r"reward must be a number"),
        (2, True, r"reward must be a number, got True"),
        (4, 2, r"terminated must be a bool, got 2"),
        (4, 1, r"terminated must be a bool"),
        (4, "False", r"terminated must be a bool"),
        (5, 0.0, r"truncated must be a bool"),
    ],
)
def test_buffer_add_rejects(i, value, match):
    buf = _buffer()
    args = list(GOOD)
    args[i] = value
    with pytest.raises(ValueError, match=match):
        buf.add(*args)
    assert len(buf) == 0 and buf.pos == 0


def test_buffer_add_accepts_numpy_scalars_and_checks_n_actions():
    buf = _buffer(n_actions=2)
    buf.add(np.zeros(2, np.float32), np.int64(1), np.float32(0.5), [1, 2], np.True_,
            np.False_)  # fmt: skip
    assert len(buf) == 1 and buf.terminated[0] == 1.0 and buf.action[0] == 1
    with pytest.raises(ValueError, match=r"action = 2 is out of range \[0, 1\]"):
        buf.add(np.zeros(2), 2, 0.0, np.zeros(2), False, False)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"dtype": int}, r"dtype must be float32 or float64, got <class 'int'>"),
        ({"dtype": bool}, r"dtype must be float32 or float64"),
        ({"dtype": "float16"}, r"dtype must be float32 or float64"),
        ({"dtype": "nonsense"}, r"dtype must be float32 or float64"),
        ({"n_actions": 0}, r"n_actions must be an integer >= 1"),
    ],
)
def test_buffer_constructor_rejects(kw, match):
    with pytest.raises(ValueError, match=match):
        _buffer(**kw)


@pytest.mark.parametrize("method", ["sample", "latest"])
@pytest.mark.parametrize("n", [-1, 0, 2.5, True, "3", None])
def test_buffer_batch_sizes(method, n):
    buf = _buffer()
    buf.add(*GOOD)
    with pytest.raises(ValueError, match=r"batch_size must be an integer >= 1"):
        getattr(buf, method)(n)


# ------------------------------------------------------------------ DQN agent/cfg
def _agent():
    return DQNAgent(2, 3, DQNConfig(hidden=(4,), dtype="float64"), rng=rng())


@pytest.mark.parametrize(
    ("state", "match"),
    [
        (np.array([NAN, 0.0]), r"state must be finite, got state\[0\] = nan"),
        (np.array([INF, 0.0], dtype=np.float32), r"state must be finite"),
        ([NAN, 0.0], r"state must be finite"),
        (["0", "1"], r"state must be an array of numbers, got strings"),
        ([True, False], r"state must be an array of numbers, got bools"),
        (np.zeros(3), r"state must have shape \(2\)"),
        (np.zeros((0, 2)), r"state must have shape \(2\)"),
    ],
)
@pytest.mark.parametrize("method", ["greedy_action", "choose_action", "q_values"])
def test_dqn_agent_rejects_states(state, match, method):
    agent = _agent()
    with pytest.raises(ValueError, match=match):
        getattr(agent, method)(state)
    assert agent.steps == 0


@pytest.mark.parametrize(
    ("i", "value", "match"),
    [
        (2, np.array([NAN, 0.0]), r"target must be finite, got target\[0\] = nan"),
        (2, np.array([0.0, INF]), r"target must be finite"),
        (2, np.zeros(3), r"target must have shape \(2\)"),
        (0, np.array([[NAN, 0.0], [0.0, 0.0]]), r"obs must be finite"),
        (0, np.zeros((0, 2)), r"obs must hold at least one transition"),
        (1, np.array([0, 3]), r"action 3 is out of range \[0, 2\]"),
        (1, np.array([-1, 0]), r"action -1 is out of range"),
        (1, np.array([0.0, 1.0]), r"action must be 2 integers"),
        (1, np.array([True, False]), r"action must be 2 integers"),
    ],
)
def test_dqn_fit_rejects(i, value, match):
    agent = _agent()
    before = agent.q.flat.copy()
    args = [np.zeros((2, 2)), np.array([0, 1]), np.zeros(2)]
    args[i] = value
    with pytest.raises(ValueError, match=match):
        agent.fit(*args)
    np.testing.assert_array_equal(agent.q.flat, before)  # weights untouched


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"total_steps": 300}, r"total_steps = 300 ends before the first gradient"),
        (
            {"total_steps": 1000, "learning_starts": 1000, "train_every": 1},
            r"at env step 1001",
        ),  # fmt: skip
        (
            {"total_steps": 500, "learning_starts": 0, "train_every": 501},
            r"never learn",
        ),  # fmt: skip
    ],
)
def test_dqn_config_that_never_learns(kw, match):
    with pytest.raises(ValueError, match=match):
        DQNConfig(**kw)


def test_dqn_config_first_gradient_step_at_the_budget_is_fine():
    cfg = DQNConfig(total_steps=1024, learning_starts=1000, train_every=256)
    assert cfg.total_steps == 1024


class _NaNEnv(gym.Env):
    """A flat-feature env whose observation (or reward) turns NaN at step ``at``."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (2,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def __init__(self, at=5, what="obs"):
        self.at, self.what, self.t = at, what, 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(2, np.float32), {}

    def step(self, action):
        self.t += 1
        obs = np.full(2, 0.1 * self.t, np.float32)
        reward = 1.0
        if self.t >= self.at:
            if self.what == "obs":
                obs[1] = np.nan
            else:
                reward = float("nan")
        return obs, reward, False, self.t >= 20, {}


@pytest.mark.parametrize(
    ("what", "match"),
    [("obs", r"next_obs must be finite"), ("reward", r"reward must be a finite")],
)
def test_train_dqn_stops_at_the_first_nan(what, match):
    cfg = DQNConfig(total_steps=300, learning_starts=50, train_every=50,
                    gradient_steps=1, batch_size=8, hidden=(4,),
                    early_stop_return=None)  # fmt: skip
    with pytest.raises(ValueError, match=match):
        train_dqn(_NaNEnv(at=5, what=what), cfg, seed=0)


@pytest.mark.parametrize("train_fn", [train_reinforce, train_actor_critic])
def test_policy_gradient_training_stops_at_a_nan_observation(train_fn):
    with pytest.raises(ValueError, match=r"x must be finite, got x\[\d\] = nan"):
        train_fn(_NaNEnv(at=3, what="obs"), seed=0, max_episodes=3)


@pytest.mark.parametrize("train_fn", [train_reinforce, train_actor_critic])
def test_policy_gradient_training_stops_at_a_nan_reward(train_fn):
    with pytest.raises(ValueError, match=r"(rewards|reward) must be finite"):
        train_fn(_NaNEnv(at=3, what="reward"), seed=0, max_episodes=3)


# ------------------------------------------------------------------------ policies
def _policies():
    return [
        LinearSoftmaxPolicy(2, 3, init_scale=0.1, rng=rng()),
        LinearSoftmaxPolicy(2, 3),
        MLPSoftmaxPolicy(2, 3, hidden=(4,), rng=rng()),
    ]


@pytest.mark.parametrize("k", range(3))
@pytest.mark.parametrize(
    ("state", "match"),
    [
        (np.array([NAN, 0.0]), r"x must be finite, got x\[0\] = nan"),
        (np.array([0.0, INF]), r"x must be finite, got x\[1\] = inf"),
        (np.array([[0.0, 0.0], [NAN, 0.0]]), r"x must be finite, got x\[1, 0\]"),
        (["1", "0"], r"x must be an array of numbers, got strings"),
        ([True, False], r"x must be an array of numbers, got bools"),
        (np.array([1j, 0]), r"x must be an array of numbers, got complex"),
        (np.zeros((0, 2)), r"x is an empty batch"),
    ],
)
@pytest.mark.parametrize("method", ["logits", "probs", "greedy", "choose"])
def test_policies_reject_states(k, state, match, method):
    policy = _policies()[k]
    agent = PolicyGradientAgent(policy, seed=0)
    fn = {
        "logits": policy.logits,
        "probs": policy.probs,
        "greedy": agent.greedy_action,
        "choose": agent.choose_action,
    }[method]
    with pytest.raises(ValueError, match=match):
        fn(state)


# --------------------------------------------------------- stats, schedules, misc
@pytest.mark.parametrize(
    ("x", "window", "want"),
    [
        ([1e16, 1, 1, 1], 2, [5e15, 1.0, 1.0]),
        ([1e300, 1e300, 1.0], 2, [1e300, 5e299]),
        ([-1e16, 1e16, 2.0, 4.0], 2, [0.0, 5e15, 3.0]),
        ([1, 2, 3, 4, 5], 5, [3.0]),
    ],
)
def test_moving_average_is_exact_on_large_values(x, window, want):
    np.testing.assert_allclose(moving_average(x, window), want, rtol=1e-15)


def test_moving_average_matches_a_direct_mean():
    x = np.random.default_rng(3).lognormal(5, 3, 2000)
    m = moving_average(x, 30)
    direct = [math.fsum(x[i : i + 30]) / 30 for i in range(x.size - 29)]
    np.testing.assert_allclose(m, direct, rtol=1e-13)


@pytest.mark.parametrize(
    ("x", "window", "match"),
    [
        ([NAN, 1, 1, 1], 2, r"x must be finite, got x\[0\] = nan"),
        ([INF, 1, 1], 2, r"x must be finite, got x\[0\] = inf"),
        ([1, -INF], 1, r"x must be finite"),
        (["1", "2"], 1, r"x must be an array of numbers, got strings"),
        ([True, False], 1, r"got bools"),
        ([1j, 2], 1, r"got complex"),
        ([[1.0, 2.0]], 1, r"x must be a 1-D array"),
        ([1.0, 2.0], True, r"window must be a positive integer, got True"),
        ([1.0, 2.0], 1.0, r"window must be a positive integer"),
        ([1.0, 2.0], 3, r"window = 3 is longer than x \(2 points\)"),
        ([], 1, r"window = 1 is longer than x \(0 points\)"),
    ],
)
def test_moving_average_rejects(x, window, match):
    with pytest.raises(ValueError, match=match):
        moving_average(x, window)


SCHEDULES = [
    lambda: LinearSchedule(1.0, 0.1, 10),
    lambda: ExponentialSchedule(1.0, 0.1, 0.5),
]


@pytest.mark.parametrize("make", SCHEDULES)
@pytest.mark.parametrize(
    ("k", "match"),
    [
        (NAN, "k must be an integer, got nan"),
        (2.5, "k must be an integer"),
        (True, "k must be an integer, got True"),
        ("3", "k must be an integer"),
        (INF, "k must be an integer"),
    ],  # fmt: skip
)
def test_schedules_reject_steps(make, k, match):
    with pytest.raises(ValueError, match=match):
        make()(k)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((NAN, 0.1, 10), r"start must be in \[0, 1\], got nan"),
        ((1.0, NAN, 10), r"end must be in \[0, 1\], got nan"),
        ((1.0, 0.1, NAN), r"steps must be an integer >= 1, got nan"),
        ((True, 0.1, 10), r"start must be a number"),
    ],
)
def test_linear_schedule_rejects(args, match):
    with pytest.raises(ValueError, match=match):
        LinearSchedule(*args)


@pytest.mark.parametrize(
    ("Q", "kw", "match"),
    [
        ([[1.0, NAN], [0.0, 1.0]], {}, r"Q must be finite, got Q\[0, 1\] = nan"),
        ([[1.0, INF]], {}, r"Q must be finite"),
        ([[1.0, 0.0]], {"atol": NAN}, r"atol must be a finite number, got nan"),
        ([[1.0, 0.0]], {"atol": -1.0}, r"atol must be >= 0, got -1"),
        ([[1.0, 0.0]], {"atol": True}, r"atol must be a number, got True"),
        ([[1.0, 0.0]], {"atol": "0.1"}, r"atol must be a number"),
        ([["1", "0"]], {}, r"Q must be an array of numbers, got strings"),
        (np.zeros((0, 2)), {}, r"Q must not be empty"),
        ([1.0, 0.0], {}, r"Q must have shape \(S, A\)"),
    ],
)
def test_optimal_actions_rejects(Q, kw, match):
    with pytest.raises(ValueError, match=match):
        optimal_actions(Q, **kw)


def _env():
    return gym.make("CliffWalking-v1")


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((train, _env, 5), r"seeds must be a list \(or range\) of ints >= 0, got 5"),
        ((train, _env, None), r"seeds must be a list .* got None"),
        ((train, _env, "01"), r"seeds must be a list .* got '01'"),
        ((train, _env, {0: 1}), r"seeds must be a list"),
        ((train, _env, [0, -1]), r"seeds\[1\] must be an int >= 0, got -1"),
        ((train, _env, [0, True]), r"seeds\[1\] must be an int >= 0, got True"),
        ((train, _env, [0.0]), r"seeds\[0\] must be an int >= 0, got 0.0"),
        ((None, _env, [0]), r"train_fn must be callable, got None"),
        ((train, None, [0]), r"make_env must be callable, got None"),
        ((train, _env(), [0]), r"make_env must be callable"),
    ],
)
def test_train_seeds_rejects(args, match):
    with pytest.raises(ValueError, match=match):
        train_seeds(*args)


@pytest.mark.parametrize(
    ("value", "match"),
    [
        (np.array(["1.5"]), "got strings"),
        (np.array([b"1"]), "got bytes"),
        (np.array([1 + 0j]), "got complex numbers"),
        (np.array([True]), "got bools"),
        (np.array([1, "a"], dtype=object), "got non-numbers"),
    ],
)
def test_check_array_never_casts(value, match):
    with pytest.raises(ValueError, match=f"v must be an array of numbers, {match}"):
        check_array(value, "v")


@pytest.mark.parametrize("name", ["models", "models.npz"])
def test_save_into_a_folder_writes_nothing_beside_it(tmp_path, name):
    folder = tmp_path / name
    folder.mkdir()
    with pytest.raises(ValueError, match=r"MLP.save: .* is a folder; give a file name"):
        MLP([2, 1], rng=rng()).save(folder)
    assert [p.name for p in tmp_path.iterdir()] == [name]
    assert list(folder.iterdir()) == []


@pytest.mark.parametrize(
    ("kind", "reason"),
    [
        ("text", r"\(not an .npz archive\)$"),
        ("npy", r"\(a .npy array\)$"),
        ("empty", r"\(not an .npz archive\)$"),
    ],  # fmt: skip
)
def test_load_reasons_do_not_mislead(tmp_path, kind, reason):
    with pytest.raises(ValueError, match=reason) as err:
        MLP.load(_bad_file(tmp_path, kind))
    assert "pickle" not in str(err.value)


def test_messages_name_the_entry_once():
    with pytest.raises(ValueError) as err:
        MLP([2, 1], rng=rng()).predict(np.array([np.nan, 0.0]))
    assert str(err.value) == "MLP[2, 1]: x must be finite, got x[0] = nan"
    with pytest.raises(ValueError) as err:
        Adam({"w": np.ones(1)}).step({"w": np.array([np.nan])})
    assert (
        str(err.value)
        == "Adam.step: grads['w'] must be finite, got grads['w'][0] = nan"
    )
