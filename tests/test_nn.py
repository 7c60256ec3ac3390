"""Tests of rlbook.nn: every backward pass and loss against centred finite
differences, Adam against a hand-computed step, target-network copies, save/load,
and every error message."""

from __future__ import annotations

import numpy as np
import pytest

from rlbook.nn import (
    MLP,
    Adam,
    Linear,
    ReLU,
    Tanh,
    clip_grad_norm,
    gradient_check,
    huber_loss,
    mse_loss,
)

TOL = 1e-6


def rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


def _weighted_sum_loss(forward, x, weights):
    """A scalar loss sum(out * weights), whose dL/dout is ``weights``."""
    out, _ = forward(x)
    return float(np.sum(out * weights))


# ------------------------------------------------------------ layers: finite diff


@pytest.mark.parametrize("init", ["he", "glorot"])
def test_linear_gradients_match_finite_differences(init):
    layer = Linear(4, 3, rng=rng(1), init=init)
    layer.b[...] = rng(2).normal(size=3)
    x = rng(3).normal(size=(5, 4))
    w = rng(4).normal(size=(5, 3))
    out, cache = layer.forward(x)
    dx, grads = layer.backward(w, cache)

    def f():
        return _weighted_sum_loss(layer.forward, x, w)

    assert gradient_check(f, layer.params, grads) < TOL
    assert gradient_check(f, {"x": x}, {"x": dx}) < TOL


@pytest.mark.parametrize("cls", [ReLU, Tanh])
def test_activation_gradients_match_finite_differences(cls):
    act = cls()
    x = rng(5).normal(size=(6, 4))
    x[np.abs(x) < 1e-3] = 0.5  # keep away from ReLU's kink
    w = rng(6).normal(size=(6, 4))
    _, cache = act.forward(x)
    dx, grads = act.backward(w, cache)
    assert grads == {}
    err = gradient_check(
        lambda: _weighted_sum_loss(act.forward, x, w), {"x": x}, {"x": dx}
    )
    assert err < TOL


def test_relu_and_tanh_values():
    x = np.array([[-2.0, 0.0, 3.0]])
    assert ReLU().forward(x)[0].tolist() == [[0.0, 0.0, 3.0]]
    np.testing.assert_allclose(Tanh().forward(x)[0], np.tanh(x))


@pytest.mark.parametrize("activation", ["relu", "tanh"])
@pytest.mark.parametrize("sizes", [[3, 2], [3, 5, 2], [4, 6, 5, 3]])
def test_mlp_gradients_match_finite_differences(activation, sizes):
    net = MLP(sizes, rng=rng(7), activation=activation)
    for k in net.params:
        if k.startswith("b"):
            net.params[k][...] = rng(8).normal(size=net.params[k].shape) * 0.1
    x = rng(9).normal(size=(7, sizes[0]))
    w = rng(10).normal(size=(7, sizes[-1]))
    out, cache = net.forward(x)
    dx, grads = net.backward(w, cache)
    assert sorted(grads) == sorted(net.params)

    def f():
        return _weighted_sum_loss(net.forward, x, w)

    assert gradient_check(f, net.params, grads) < TOL
    assert gradient_check(f, {"x": x}, {"x": dx}) < TOL


@pytest.mark.parametrize("loss_fn", [mse_loss, huber_loss])
def test_losses_match_finite_differences(loss_fn):
    pred = rng(11).normal(size=(8,)) * 2.0  # errors on both sides of Huber's delta
    target = rng(12).normal(size=(8,))
    _, dpred = loss_fn(pred, target)
    err = gradient_check(lambda: loss_fn(pred, target)[0], {"p": pred}, {"p": dpred})
    assert err < TOL


def test_mlp_with_loss_end_to_end_gradient_check():
    net = MLP([4, 8, 2], rng=rng(13))
    x = rng(14).normal(size=(16, 4))
    y = rng(15).normal(size=(16, 2))

    def f():
        out, cache = net.forward(x)
        loss, dout = huber_loss(out, y)
        return loss, net.backward(dout, cache)[1]

    assert gradient_check(f, net.params) < TOL


def test_gradient_check_detects_a_wrong_gradient():
    layer = Linear(3, 2, rng=rng(0))
    x = rng(1).normal(size=(4, 3))
    w = rng(2).normal(size=(4, 2))
    _, cache = layer.forward(x)
    _, grads = layer.backward(w, cache)
    bad = {"W": grads["W"] * 1.1, "b": grads["b"]}
    err = gradient_check(
        lambda: _weighted_sum_loss(layer.forward, x, w), layer.params, bad
    )
    assert err > 0.05
    # the parameters are put back
    np.testing.assert_array_equal(layer.forward(x)[0], x @ layer.W + layer.b)


def test_gradient_check_max_entries_samples():
    p = {"x": rng(0).normal(size=(50,))}
    calls = []

    def f():
        calls.append(1)
        return float(np.sum(p["x"] ** 2)), {"x": 2 * p["x"]}

    err = gradient_check(f, p, max_entries=5, rng=rng(1))
    assert err < TOL
    assert len(calls) == 1 + 2 * 5


# ------------------------------------------------------------ values and init


def test_linear_forward_value_and_bias_sum():
    layer = Linear(2, 1, rng=rng(0))
    layer.W[...] = [[2.0], [-1.0]]
    layer.b[...] = [0.5]
    out, cache = layer.forward(np.array([[1.0, 1.0], [3.0, 0.0]]))
    assert out.ravel().tolist() == [1.5, 6.5]
    _, g = layer.backward(np.array([[1.0], [2.0]]), cache)
    assert g["b"].tolist() == [3.0]  # summed over the batch
    assert g["W"].ravel().tolist() == [7.0, 1.0]


@pytest.mark.parametrize(
    ("init", "std"),
    [("he", np.sqrt(2 / 400)), ("glorot", np.sqrt(6 / 800) / np.sqrt(3))],
)
def test_init_scales(init, std):
    layer = Linear(400, 400, rng=rng(0), init=init)
    assert abs(layer.W.std() / std - 1) < 0.02
    assert np.all(layer.b == 0)


def test_init_is_seeded():
    a = MLP([4, 16, 2], rng=rng(3))
    b = MLP([4, 16, 2], rng=rng(3))
    c = MLP([4, 16, 2], rng=rng(4))
    np.testing.assert_array_equal(a.params["W1"], b.params["W1"])
    assert not np.array_equal(a.params["W1"], c.params["W1"])


def test_out_init_scale_shrinks_last_layer():
    a = MLP([4, 16, 2], rng=rng(3))
    b = MLP([4, 16, 2], rng=rng(3), out_init_scale=0.01)
    np.testing.assert_allclose(b.params["W2"], 0.01 * a.params["W2"])
    np.testing.assert_array_equal(a.params["W1"], b.params["W1"])


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_dtype_is_kept(dtype):
    net = MLP([4, 8, 2], rng=rng(0), dtype=dtype)
    out, cache = net.forward(np.ones((3, 4)))
    _, grads = net.backward(np.ones((3, 2), dtype=dtype), cache)
    assert out.dtype == dtype and net.predict(np.ones((3, 4))).dtype == dtype
    assert all(g.dtype == dtype for g in grads.values())
    assert all(p.dtype == dtype for p in net.params.values())


def test_predict_equals_forward():
    net = MLP([4, 8, 8, 2], rng=rng(0), activation="tanh")
    x = rng(1).normal(size=(5, 4))
    np.testing.assert_allclose(net.predict(x), net.forward(x)[0], rtol=1e-12)
    net = MLP([4, 8, 8, 2], rng=rng(0))
    np.testing.assert_allclose(net(x), net.forward(x)[0], rtol=1e-12)


def test_params_are_the_layers_arrays():
    net = MLP([4, 8, 2], rng=rng(0))
    net.params["b2"][...] = 7.0
    assert np.all(net.forward(np.zeros((1, 4)))[0] == 7.0)


# ------------------------------------------------------------ copies and files


def test_copy_is_independent_and_load_state_hard_copies():
    net = MLP([4, 8, 2], rng=rng(0))
    target = net.copy()
    x = rng(1).normal(size=(3, 4))
    np.testing.assert_array_equal(target.predict(x), net.predict(x))
    net.params["W1"] += 1.0
    assert not np.allclose(target.predict(x), net.predict(x))
    target.load_state(net)
    np.testing.assert_array_equal(target.predict(x), net.predict(x))
    assert target.params["W1"] is not net.params["W1"]


def test_load_state_soft_update():
    net = MLP([3, 4, 2], rng=rng(0))
    target = MLP([3, 4, 2], rng=rng(1))
    before = {k: v.copy() for k, v in target.params.items()}
    target.load_state(net, tau=0.25)
    for k in net.params:
        np.testing.assert_allclose(
            target.params[k], 0.75 * before[k] + 0.25 * net.params[k], rtol=1e-12
        )


def test_save_load_round_trip(tmp_path):
    net = MLP([4, 8, 3], rng=rng(0), activation="tanh", dtype=np.float32)
    path = tmp_path / "net.npz"
    net.save(path)
    back = MLP.load(path)
    assert back.sizes == net.sizes and back.activation == "tanh"
    assert back.dtype == np.float32
    for k in net.params:
        np.testing.assert_array_equal(back.params[k], net.params[k])
    x = rng(1).normal(size=(2, 4))
    np.testing.assert_array_equal(back.predict(x), net.predict(x))


def test_load_rejects_other_files(tmp_path):
    path = tmp_path / "other.npz"
    np.savez(path, a=np.zeros(3))
    with pytest.raises(ValueError, match="not a saved MLP"):
        MLP.load(path)


# ------------------------------------------------------------ Adam and clipping


def test_adam_matches_hand_computed_steps():
    p = {"w": np.array([1.0, 2.0])}
    opt = Adam(p, lr=0.01, betas=(0.9, 0.99), eps=1e-8)
    g1, g2 = np.array([0.5, -1.0]), np.array([0.1, 0.3])
    opt.step({"w": g1.copy()})
    opt.step({"w": g2.copy()})
    # by hand
    w = np.array([1.0, 2.0])
    m = np.zeros(2)
    v = np.zeros(2)
    for t, g in enumerate([g1, g2], start=1):
        m = 0.9 * m + 0.1 * g
        v = 0.99 * v + 0.01 * g**2
        mhat, vhat = m / (1 - 0.9**t), v / (1 - 0.99**t)
        w = w - 0.01 * mhat / (np.sqrt(vhat) + 1e-8)
    np.testing.assert_allclose(p["w"], w, rtol=1e-12)


def test_adam_first_step_is_lr_times_sign():
    p = {"W": np.zeros((2, 2)), "b": np.zeros(2)}
    Adam(p, lr=0.1).step({"W": np.array([[1.0, -3.0], [2.0, -0.1]]), "b": np.ones(2)})
    np.testing.assert_allclose(p["W"], [[-0.1, 0.1], [-0.1, 0.1]], rtol=1e-6)


def test_adam_trains_a_regression():
    x = rng(0).normal(size=(64, 3))
    y = x @ np.array([[1.0], [-2.0], [0.5]])
    net = MLP([3, 16, 1], rng=rng(1))
    opt = Adam(net.params, lr=1e-2)
    losses = []
    for _ in range(300):
        out, cache = net.forward(x)
        loss, d = mse_loss(out, y)
        opt.step(net.backward(d, cache)[1])
        losses.append(loss)
    assert losses[-1] < 0.02 * losses[0]


def test_clip_grad_norm():
    g = {"W": np.array([[3.0, 0.0]]), "b": np.array([4.0])}
    assert clip_grad_norm(g, 10.0) == pytest.approx(5.0)
    assert g["b"].tolist() == [4.0]  # under the limit: unchanged
    assert clip_grad_norm(g, 2.5) == pytest.approx(5.0)
    np.testing.assert_allclose(g["W"], [[1.5, 0.0]])
    np.testing.assert_allclose(g["b"], [2.0])


def test_huber_equals_mse_half_inside_delta():
    p, t = np.array([0.1, -0.3]), np.zeros(2)
    assert huber_loss(p, t)[0] == pytest.approx(mse_loss(p, t)[0] / 2)
    assert huber_loss(np.array([5.0]), np.zeros(1), delta=2.0)[0] == pytest.approx(8.0)


# ------------------------------------------------------------ error messages


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: Linear(0, 3, rng=rng()), "n_in must be an integer >= 1"),
        (lambda: Linear(3, 2.5, rng=rng()), "n_out must be an integer"),
        (lambda: Linear(True, 2, rng=rng()), "n_in must be an integer"),
        (lambda: Linear(3, 2, rng=0), "rng must be a numpy Generator"),
        (lambda: Linear(3, 2, rng=rng(), init="xavier"), "init must be 'he' or"),
        (lambda: Linear(3, 2, rng=rng(), dtype=np.int64), "float32 or float64"),
        (lambda: MLP([4], rng=rng()), "at least"),
        (lambda: MLP("44", rng=rng()), "sizes must be a list"),
        (lambda: MLP([4, 0, 2], rng=rng()), r"MLP: sizes\[1\] must be an integer >= 1"),
        (lambda: MLP([4, 2], rng=rng(), activation="sigmoid"), "activation must be"),
        (lambda: MLP([4, 2], rng=rng(), out_init_scale=0), "out_init_scale"),
        (lambda: MLP([4, 2], rng=None), "rng must be a numpy Generator"),
    ],
)
def test_construction_errors(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_forward_shape_errors_name_layer_and_shapes():
    layer = Linear(4, 3, rng=rng())
    with pytest.raises(
        ValueError,
        match=r"Linear\(4, 3\) expects input of shape "
        r"\(batch, 4\), got \(2, 5\)",
    ):
        layer.forward(np.zeros((2, 5)))
    with pytest.raises(ValueError, match=r"got \(4,\)"):
        layer.forward(np.zeros(4))
    net = MLP([4, 8, 2], rng=rng())
    with pytest.raises(
        ValueError,
        match=r"MLP\[4, 8, 2\] expects input of shape "
        r"\(batch, 4\), got \(3, 3\)",
    ):
        net.forward(np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"expects input"):
        net.predict(np.zeros((3, 3)))


def test_backward_shape_errors_name_layer_and_shapes():
    net = MLP([4, 8, 2], rng=rng())
    _, cache = net.forward(np.zeros((3, 4)))
    with pytest.raises(
        ValueError,
        match=r"layer 2 \(Linear 8->2\): dout has shape \(3, 3\), expected \(3, 2\)",
    ):
        net.backward(np.zeros((3, 3)), cache)
    _, cache = ReLU().forward(np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"ReLU: dout has shape \(2, 3\)"):
        ReLU().backward(np.zeros((2, 3)), cache)
    _, cache = Tanh().forward(np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"Tanh: dout has shape \(1, 2\)"):
        Tanh().backward(np.zeros((1, 2)), cache)


def test_loss_errors():
    with pytest.raises(
        ValueError,
        match=r"mse_loss: pred has shape \(3,\) but "
        r"target has shape \(3, 1\)",
    ):
        mse_loss(np.zeros(3), np.zeros((3, 1)))
    with pytest.raises(ValueError, match="huber_loss: pred has shape"):
        huber_loss(np.zeros(2), np.zeros(3))
    with pytest.raises(ValueError, match="empty"):
        mse_loss(np.zeros(0), np.zeros(0))
    with pytest.raises(ValueError, match="huber_loss: delta must be > 0"):
        huber_loss(np.zeros(2), np.zeros(2), delta=-1)
    with pytest.raises(ValueError, match="max_norm"):
        clip_grad_norm({"W": np.ones(2)}, 0)
    with pytest.raises(ValueError, match="grads must be a dict"):
        clip_grad_norm([np.ones(2)], 1.0)


def test_adam_errors():
    p = {"W": np.zeros(2)}
    with pytest.raises(ValueError, match="non-empty dict"):
        Adam({})
    with pytest.raises(ValueError, match=r"params\['W'\] must be a float32/float64"):
        Adam({"W": [0.0, 1.0]})
    with pytest.raises(ValueError, match="Adam: lr must be > 0"):
        Adam(p, lr=0)
    with pytest.raises(ValueError, match="betas must be two numbers"):
        Adam(p, betas=(0.9, 1.0))
    with pytest.raises(ValueError, match="eps must be"):
        Adam(p, eps=-1.0)
    opt = Adam(p)
    with pytest.raises(ValueError, match=r"grads has keys \['b'\], expected \['W'\]"):
        opt.step({"b": np.zeros(2)})
    with pytest.raises(ValueError, match=r"grads\['W'\] has shape \(3,\)"):
        opt.step({"W": np.zeros(3)})


def test_load_state_errors():
    net = MLP([4, 8, 2], rng=rng())
    with pytest.raises(ValueError, match=r"sizes \[4, 8, 2\], got \[4, 4, 2\]"):
        net.load_state(MLP([4, 4, 2], rng=rng()))
    with pytest.raises(ValueError, match="tau must be in"):
        net.load_state(net.copy(), tau=1.5)
    with pytest.raises(ValueError, match="load_state: tau must be > 0"):
        net.load_state(net.copy(), tau=0.0)


def test_gradient_check_errors():
    p = {"x": np.zeros(3)}
    with pytest.raises(ValueError, match="f must be callable"):
        gradient_check(None, p)
    with pytest.raises(ValueError, match="non-empty dict"):
        gradient_check(lambda: 0.0, {})
    with pytest.raises(ValueError, match="must be a float64 ndarray"):
        gradient_check(lambda: 0.0, {"x": np.zeros(3, dtype=np.float32)})
    with pytest.raises(ValueError, match=r"f\(\) must return \(loss, grads\)"):
        gradient_check(lambda: 0.0, p)
    with pytest.raises(ValueError, match="no analytic gradient for 'x'"):
        gradient_check(lambda: 0.0, p, {})
    with pytest.raises(ValueError, match=r"gradient of 'x' has shape \(2,\)"):
        gradient_check(lambda: 0.0, p, {"x": np.zeros(2)})
    with pytest.raises(ValueError, match="max_entries needs an rng"):
        gradient_check(lambda: 0.0, p, {"x": np.zeros(3)}, max_entries=2)


def test_adam_on_an_mlp_uses_one_vector_and_matches_the_dict_path():
    net = MLP([3, 5, 2], rng=rng(0))
    plain = {k: v.copy() for k, v in net.params.items()}
    fast, slow = Adam(net.params, lr=0.05), Adam(plain, lr=0.05)
    assert fast._flat is net.flat and slow._flat is None
    for seed in range(3):
        g = {k: rng(seed).normal(size=v.shape) for k, v in plain.items()}
        fast.step({k: v.copy() for k, v in g.items()})
        slow.step(g)
    for k in plain:
        np.testing.assert_allclose(net.params[k], plain[k], rtol=1e-12)


def test_mlp_params_are_views_of_flat():
    net = MLP([3, 4, 2], rng=rng(0))
    assert net.flat.size == 3 * 4 + 4 + 4 * 2 + 2
    net.flat[:] = 0.0
    assert all(np.all(p == 0) for p in net.params.values())
    copy = net.copy()
    assert all(np.shares_memory(p, copy.flat) for p in copy.params.values())
    assert not np.shares_memory(copy.flat, net.flat)


def test_predict_one_example():
    net = MLP([4, 8, 2], rng=rng(0))
    x = rng(1).normal(size=4)
    out = net.predict(x)
    assert out.shape == (2,)
    np.testing.assert_allclose(out, net.predict(x[None, :])[0])
    with pytest.raises(ValueError, match=r"got \(5,\)"):
        net.predict(np.zeros(5))


def test_backward_into_one_vector_matches_and_feeds_adam():
    net = MLP([3, 5, 2], rng=rng(0))
    twin = net.copy()
    x, d = rng(1).normal(size=(4, 3)), rng(2).normal(size=(4, 2))
    _, cache = net.forward(x)
    dx, grads = net.backward(d, cache)
    g = np.empty_like(net.flat)
    dx2, views = net.backward(d, cache, out=g)
    np.testing.assert_allclose(dx2, dx)
    for k in grads:
        np.testing.assert_allclose(views[k], grads[k])
        assert np.shares_memory(views[k], g)
    assert list(views) == list(net.params)
    a, b = Adam(net.params, lr=0.1), Adam(twin.params, lr=0.1)
    a.step(grads)
    b.step(g)
    np.testing.assert_allclose(twin.flat, net.flat, rtol=1e-12)
    assert clip_grad_norm(g, 1e-3) == pytest.approx(
        np.sqrt(sum(np.sum(v**2) for v in grads.values()))
    )
    assert np.linalg.norm(g) == pytest.approx(1e-3)


def test_gradient_vector_errors():
    net = MLP([3, 5, 2], rng=rng(0))
    _, cache = net.forward(np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"out must be an array of shape \(32,\)"):
        net.backward(np.zeros((2, 2)), cache, out=np.zeros(3))
    with pytest.raises(ValueError, match="a gradient vector needs parameters"):
        Adam({"w": np.zeros(3)}).step(np.zeros(3))


# ------------------------------------------------- fast paths against plain code


def _plain_forward(net, x):
    """The network run as a student reads it: each layer's public forward."""
    caches = []
    for layer in net.layers:
        x, c = layer.forward(x)
        caches.append(c)
    return x, caches


def _plain_backward(net, dout, caches):
    """Each layer's public backward in reverse, gradients keyed W1, b1, ..."""
    grads, k = {}, len(net.layers) // 2 + 1
    for layer, c in zip(reversed(net.layers), reversed(caches), strict=True):
        dout, g = layer.backward(dout, c)
        if g:
            grads[f"W{k}"], grads[f"b{k}"] = g["W"], g["b"]
            k -= 1
    return dout, grads


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("activation", ["relu", "tanh"])
@pytest.mark.parametrize("sizes", [[3, 2], [4, 6, 5, 3]])
def test_mlp_passes_equal_the_layers_own_passes_bit_for_bit(dtype, activation, sizes):
    net = MLP(sizes, rng=rng(20), activation=activation, dtype=dtype)
    net.flat[:] = rng(21).normal(size=net.flat.size)  # nonzero biases too
    x = rng(22).normal(size=(9, sizes[0])).astype(dtype)
    d = rng(23).normal(size=(9, sizes[-1])).astype(dtype)
    out, cache = net.forward(x)
    plain_out, plain_cache = _plain_forward(net, x)
    assert np.array_equal(out, plain_out)
    assert all(np.array_equal(a, b) for a, b in zip(cache, plain_cache, strict=True))
    assert np.array_equal(net.predict(x), out)
    plain_dx, plain = _plain_backward(net, d, plain_cache)
    d_before = d.copy()
    dx, grads = net.backward(d, cache)
    assert np.array_equal(dx, plain_dx)
    assert all(np.array_equal(grads[k], plain[k]) for k in net.params)
    g = np.full_like(net.flat, np.nan)
    none, views = net.backward(d, cache, out=g, input_grad=False)
    assert none is None
    assert np.array_equal(g, np.concatenate([plain[k].ravel() for k in net.params]))
    assert np.array_equal(d, d_before)  # dout is read, never written
    assert np.array_equal(x, rng(22).normal(size=(9, sizes[0])).astype(dtype))


def test_gradient_views_are_built_once_per_vector():
    net = MLP([3, 5, 2], rng=rng(0))
    x, d = rng(1).normal(size=(4, 3)), rng(2).normal(size=(4, 2))
    _, cache = net.forward(x)
    g1, g2 = np.empty_like(net.flat), np.empty_like(net.flat)
    _, v1 = net.backward(d, cache, out=g1)
    _, v1b = net.backward(2 * d, cache, out=g1)
    assert all(v1[k] is v1b[k] for k in v1)  # the same views, refilled
    _, v2 = net.backward(d, cache, out=g2)
    assert all(np.shares_memory(v2[k], g2) for k in v2)
    np.testing.assert_array_equal(g1, 2 * g2)
    twin = net.copy()  # a copy builds views of its own vectors
    _, vt = twin.backward(d, twin.forward(x)[1], out=g1)
    assert all(np.shares_memory(vt[k], g1) for k in vt)
    np.testing.assert_array_equal(g1, g2)


def test_backward_rejects_a_cache_that_is_not_the_networks():
    net = MLP([3, 5, 2], rng=rng(0))
    out, cache = net.forward(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="cache must be the list of layer caches"):
        net.backward(np.zeros((2, 2)), cache[:-1])


def _plain_huber(pred, target, delta=1.0):
    """The textbook formula, written out on fresh arrays."""
    d = pred - target
    a = np.abs(d)
    quad = np.minimum(a, delta)
    loss = np.mean(quad * (a - 0.5 * quad))
    return float(loss), np.clip(d, -delta, delta) / d.size


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("delta", [1.0, 0.3])
def test_losses_equal_the_plain_formulas_bit_for_bit(dtype, delta):
    for seed in range(20):
        pred = (rng(seed).normal(size=64) * 3).astype(dtype)
        target = rng(seed + 100).normal(size=64).astype(dtype)
        loss, d = huber_loss(pred, target, delta)
        want, want_d = _plain_huber(pred, target, delta)
        assert loss == want and d.dtype == want_d.dtype
        assert np.array_equal(d, want_d)
        diff = pred - target
        loss, d = mse_loss(pred, target)
        assert loss == float(np.mean(diff * diff))
        assert np.array_equal(d, diff * (2.0 / diff.size))
    loss, d = huber_loss(np.float64(3.0), np.float64(0.0))  # 0-d inputs
    assert (loss, d) == (2.5, 1.0) and np.ndim(d) == 0
