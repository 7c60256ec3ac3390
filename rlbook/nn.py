"""A tiny numpy neural network with every gradient visible (chapters 5 and 6).

Layers are laid out like CS231n's: each has a ``forward`` and a ``backward`` side by
side, and the backward pass returns the gradients *named after the parameters* they
belong to. Nothing is read from globals and nothing is hidden in an autograd tape.

API
---
Layers (a batch is a 2-D array, one row per example)::

    layer = Linear(n_in, n_out, *, rng, init="he" | "glorot", dtype=np.float64)
    ReLU(), Tanh()
    out, cache = layer.forward(x)           # x (batch, n_in) -> out (batch, n_out)
    dx, grads = layer.backward(dout, cache) # grads {"W": dL/dW, "b": dL/db} or {}
    layer.params                            # {"W": (n_in, n_out), "b": (n_out,)}

Networks::

    net = MLP(sizes, *, rng, activation="relu" | "tanh", out_init_scale=1.0,
              dtype=np.float64)            # sizes = [n_in, hidden..., n_out]
    out, cache = net.forward(x)
    dx, grads = net.backward(dout, cache)  # keys "W1", "b1", "W2", "b2", ...
    _, grads = net.backward(dout, cache, out=g, input_grad=False)
                                           # into one vector g shaped like
                                           # net.flat; no dL/dx (training)
    net.predict(x)                         # forward without keeping a cache (acting)
    net.params                             # the same keys, the layers' own arrays
    target = net.copy(); target.load_state(net)           # target networks (chapter 5)
    target.load_state(net, tau=0.005)                     # soft (Polyak) update
    net.save(path); MLP.load(path)                        # np.savez round trip

Training::

    opt = Adam(net.params, lr=1e-3, betas=(0.9, 0.999), eps=1e-8)
    loss, dpred = mse_loss(pred, target)   # or huber_loss(pred, target, delta=1.0)
    norm = clip_grad_norm(grads, max_norm) # rescales grads in place, returns the norm
    opt.step(grads)                        # updates net.params in place

    gradient_check(f, params)              # max relative error of f's analytic
                                           # gradient against centred differences

Initialisation
--------------
``init="he"`` draws ``W ~ N(0, 2 / n_in)`` (He et al. 2015): a ReLU zeroes half its
inputs on average, so doubling the variance keeps the activations' scale constant
from layer to layer. ``init="glorot"`` draws ``W ~ U(-a, a)`` with
``a = sqrt(6 / (n_in + n_out))`` (Glorot & Bengio 2010), the choice for ``tanh``
whose slope is 1 near 0. Biases start at 0. :class:`MLP` picks He for ReLU and
Glorot for tanh; ``out_init_scale`` shrinks the last layer's weights so the
network's first outputs are close to 0 (a Q-network then starts near ``Q = 0``).

Precision: float64 by default (the gradient check needs it); ``dtype=np.float32``
halves the memory traffic and is what the DQN of chapter 5 trains with.
"""

from __future__ import annotations

import math
import zipfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rlbook._validate import (
    check_array,
    check_int,
    check_number,
    check_rng,
)

__all__ = [
    "MLP",
    "Adam",
    "Linear",
    "ReLU",
    "Tanh",
    "bounded_forward",
    "clip_grad_norm",
    "gradient_check",
    "huber_loss",
    "mse_loss",
    "sure_argmax",
]

_DTYPES = (np.float32, np.float64)


def _check_dtype(dtype: Any, where: str) -> np.dtype:
    try:
        dt = np.dtype(dtype)
    except TypeError:
        dt = None
    if dt is None or dt.type not in _DTYPES:
        raise ValueError(f"{where}: dtype must be float32 or float64, got {dtype!r}")
    return dt


def _check_size(value: Any, name: str, where: str) -> int:
    return check_int(value, f"{where}: {name}", low=1)


def _check_positive(value: Any, name: str, where: str) -> float:
    return check_number(value, f"{where}: {name}", low=0, open_low=True)


def _check_rng(rng: Any, where: str) -> np.random.Generator:
    return check_rng(rng, f"{where}: rng")


def _check_same_shape(dout: Any, shape: tuple, where: str, what: str) -> np.ndarray:
    dout = np.asarray(dout)
    if dout.shape != shape:
        raise ValueError(
            f"{where}: {what} has shape {dout.shape}, expected {shape} "
            "(the shape of the forward output)"
        )
    return dout


def _check_batch(x: Any, n_in: int, dtype: np.dtype, where: str) -> np.ndarray:
    """``x`` as a finite (batch, n_in) array of ``dtype``, batch >= 1; numbers only
    (no bools, strings or complex numbers), else a ValueError naming ``x``."""
    if type(x) is np.ndarray and x.dtype == dtype and x.ndim == 2:
        arr = x  # the training fast path: one finiteness check per batch
        if not np.isfinite(arr).all():
            arr = check_array(x, f"{where}: x", dtype=dtype)  # names the entry
    else:
        arr = check_array(x, f"{where}: x", dtype=dtype)
    if arr.ndim != 2 or arr.shape[1] != n_in:
        raise ValueError(
            f"{where} expects input of shape (batch, {n_in}), got {arr.shape}"
        )
    if arr.shape[0] == 0:
        raise ValueError(f"{where}: x is an empty batch, shape {arr.shape}")
    return arr


def _check_finite(g: np.ndarray, what: str, where: str) -> None:
    """One ``isfinite`` pass over a gradient vector; names the first bad entry."""
    if not np.isfinite(g).all():
        i = int(np.flatnonzero(~np.isfinite(g.reshape(-1)))[0])
        raise ValueError(
            f"{where}: {what} must be finite, got entry {i} = {g.reshape(-1)[i]} "
            "(a NaN or infinite loss or input upstream?)"
        )


# --------------------------------------------------------------------------- layers


class Linear:
    """Affine layer ``out = x @ W + b``.

    Parameters
    ----------
    n_in, n_out : int
        Input and output widths: ``W`` is ``(n_in, n_out)``, ``b`` is ``(n_out,)``.
    rng : numpy.random.Generator
        Draws the initial weights.
    init : {"he", "glorot"}
        He normal (for ReLU networks) or Glorot uniform (for tanh); see the module
        docstring for the reason.
    dtype : float32 or float64
    name : str
        Used in error messages (an :class:`MLP` names its layers "layer 1", ...).

    Examples
    --------
    >>> layer = Linear(3, 2, rng=np.random.default_rng(0))
    >>> out, cache = layer.forward(np.ones((5, 3)))
    >>> out.shape
    (5, 2)
    >>> dx, grads = layer.backward(np.ones((5, 2)), cache)
    >>> dx.shape, grads["W"].shape, grads["b"].tolist()
    ((5, 3), (3, 2), [5.0, 5.0])
    """

    def __init__(
        self,
        n_in: int,
        n_out: int,
        *,
        rng: np.random.Generator,
        init: str = "he",
        dtype: Any = np.float64,
        name: str | None = None,
    ) -> None:
        where = name or "Linear"
        self.n_in = _check_size(n_in, "n_in", where)
        self.n_out = _check_size(n_out, "n_out", where)
        self.name = name or f"Linear({self.n_in}, {self.n_out})"
        rng = _check_rng(rng, self.name)
        self.dtype = _check_dtype(dtype, self.name)
        if init == "he":
            W = rng.normal(0.0, np.sqrt(2.0 / self.n_in), (self.n_in, self.n_out))
        elif init == "glorot":
            a = np.sqrt(6.0 / (self.n_in + self.n_out))
            W = rng.uniform(-a, a, (self.n_in, self.n_out))
        else:
            raise ValueError(
                f"{self.name}: init must be 'he' or 'glorot', got {init!r}"
            )
        self.W = W.astype(self.dtype)
        self.b = np.zeros(self.n_out, dtype=self.dtype)

    @property
    def params(self) -> dict[str, np.ndarray]:
        """``{"W": W, "b": b}``: the layer's own arrays (updating them in place
        updates the layer)."""
        return {"W": self.W, "b": self.b}

    def _check_input(self, x: Any) -> np.ndarray:
        return _check_batch(x, self.n_in, self.dtype, self.name)

    def forward(self, x: Any) -> tuple[np.ndarray, np.ndarray]:
        """``out = x W + b`` for a batch ``x`` of shape (batch, n_in); the cache is
        ``x`` (the backward pass needs it for ``dW``)."""
        x = self._check_input(x)
        return self._forward(x)

    def _forward(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`forward` on an input already checked (inside an MLP); the bias is
        added in place to the product (the same sum, one array fewer)."""
        out = x @ self.W
        out += self.b
        return out, x

    def backward(
        self,
        dout: Any,
        cache: np.ndarray,
        out: Mapping[str, np.ndarray] | None = None,
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Gradients of a loss L given ``dout = dL/dout`` (batch, n_out):

        ``dL/dx = dout W^T``, ``dL/dW = x^T dout`` (summed over the batch by the
        product), ``dL/db = sum over the batch of dout``.

        ``out``, optional: arrays ``{"W": ..., "b": ...}`` of the parameters' shapes
        to write the gradients into (no new arrays).
        """
        x = cache
        dout = _check_same_shape(dout, (x.shape[0], self.n_out), self.name, "dout")
        return self._backward(dout, x, out)

    def _backward(
        self,
        dout: np.ndarray,
        x: np.ndarray,
        out: Mapping[str, np.ndarray] | None = None,
        input_grad: bool = True,
    ) -> tuple[np.ndarray | None, dict[str, np.ndarray]]:
        """:meth:`backward` on a ``dout`` of the right shape (inside an MLP);
        ``input_grad=False`` skips ``dL/dx`` (returns None in its place)."""
        if out is None:
            grads = {"W": x.T @ dout, "b": dout.sum(axis=0)}
        else:
            np.matmul(x.T, dout, out=out["W"])
            dout.sum(axis=0, out=out["b"])
            grads = {"W": out["W"], "b": out["b"]}
        return (dout @ self.W.T if input_grad else None), grads


class ReLU:
    """``out = max(x, 0)`` elementwise; no parameters.

    Examples
    --------
    >>> out, cache = ReLU().forward(np.array([[-1.0, 2.0]]))
    >>> out.tolist(), ReLU().backward(np.array([[5.0, 5.0]]), cache)[0].tolist()
    ([[0.0, 2.0]], [[0.0, 5.0]])
    """

    def __init__(self, name: str = "ReLU") -> None:
        self.name = name
        self.params: dict[str, np.ndarray] = {}

    def forward(self, x: Any) -> tuple[np.ndarray, np.ndarray]:
        """The cache is the mask ``x > 0``: the slope is 1 there and 0 elsewhere."""
        x = np.asarray(x)
        mask = x > 0
        return x * mask, mask

    def backward(self, dout: Any, cache: np.ndarray) -> tuple[np.ndarray, dict]:
        """``dL/dx = dout * [x > 0]``."""
        dout = _check_same_shape(dout, cache.shape, self.name, "dout")
        return dout * cache, {}


class Tanh:
    """``out = tanh(x)`` elementwise; no parameters.

    Examples
    --------
    >>> out, cache = Tanh().forward(np.zeros((1, 2)))
    >>> Tanh().backward(np.ones((1, 2)), cache)[0].tolist()
    [[1.0, 1.0]]
    """

    def __init__(self, name: str = "Tanh") -> None:
        self.name = name
        self.params: dict[str, np.ndarray] = {}

    def forward(self, x: Any) -> tuple[np.ndarray, np.ndarray]:
        """The cache is the output: ``d tanh(x)/dx = 1 - tanh(x)^2``."""
        out = np.tanh(np.asarray(x))
        return out, out

    def backward(self, dout: Any, cache: np.ndarray) -> tuple[np.ndarray, dict]:
        """``dL/dx = dout * (1 - out^2)``."""
        dout = _check_same_shape(dout, cache.shape, self.name, "dout")
        return dout * (1.0 - cache * cache), {}


_ACTIVATIONS = {"relu": (ReLU, "he"), "tanh": (Tanh, "glorot")}


# --------------------------------------------------------------------------- MLP


class MLP:
    """A multilayer perceptron ``Linear -> act -> ... -> Linear`` (no activation on
    the output: Q-values and logits are unbounded).

    Parameters
    ----------
    sizes : sequence of int
        ``[n_in, hidden_1, ..., n_out]``, at least two entries.
    rng : numpy.random.Generator
        Draws every initial weight.
    activation : {"relu", "tanh"}
        Hidden activation; it also picks the initialisation (He for ReLU, Glorot
        for tanh).
    out_init_scale : float
        Multiplies the output layer's initial weights (e.g. 0.01 for outputs that
        start near 0).
    dtype : float32 or float64

    Attributes
    ----------
    layers : list
        ``[Linear, act, Linear, ..., Linear]``.
    params : dict
        ``"W1", "b1", ..., "WL", "bL"``: the layers' own arrays, so an optimiser
        updating them in place trains the network.
    flat : ndarray
        All parameters in one vector; every entry of ``params`` is a view of it
        (update parameters in place; rebinding ``layer.W`` breaks the link).

    Examples
    --------
    >>> net = MLP([4, 8, 2], rng=np.random.default_rng(0))
    >>> out, cache = net.forward(np.zeros((3, 4)))
    >>> out.shape, sorted(net.params)
    ((3, 2), ['W1', 'W2', 'b1', 'b2'])
    >>> dx, grads = net.backward(np.ones((3, 2)), cache)
    >>> sorted(grads) == sorted(net.params)
    True
    """

    def __init__(
        self,
        sizes: Sequence[int],
        *,
        rng: np.random.Generator,
        activation: str = "relu",
        out_init_scale: float = 1.0,
        dtype: Any = np.float64,
    ) -> None:
        if isinstance(sizes, (str, bytes)) or not isinstance(sizes, Sequence):
            raise ValueError(f"MLP: sizes must be a list of integers, got {sizes!r}")
        if len(sizes) < 2:
            raise ValueError(
                f"MLP: sizes needs at least [n_in, n_out], got {list(sizes)!r}"
            )
        self.sizes = [_check_size(n, f"sizes[{i}]", "MLP") for i, n in enumerate(sizes)]
        if activation not in _ACTIVATIONS:
            raise ValueError(
                f"MLP: activation must be 'relu' or 'tanh', got {activation!r}"
            )
        self.activation = activation
        self.out_init_scale = _check_positive(out_init_scale, "out_init_scale", "MLP")
        self.dtype = _check_dtype(dtype, "MLP")
        _check_rng(rng, "MLP")
        act_cls, init = _ACTIVATIONS[activation]
        self.layers: list[Any] = []
        self.params: dict[str, np.ndarray] = {}
        n_linear = len(self.sizes) - 1
        for i in range(n_linear):
            name = f"layer {i + 1} (Linear {self.sizes[i]}->{self.sizes[i + 1]})"
            lin = Linear(
                self.sizes[i],
                self.sizes[i + 1],
                rng=rng,
                init=init,
                dtype=self.dtype,
                name=name,
            )
            if i == n_linear - 1 and self.out_init_scale != 1.0:
                lin.W *= self.dtype.type(self.out_init_scale)
            self.layers.append(lin)
            if i < n_linear - 1:
                self.layers.append(act_cls(name=f"{activation} after layer {i + 1}"))
        self._flatten()

    @staticmethod
    def _relu(x: np.ndarray, out: np.ndarray) -> np.ndarray:
        return np.maximum(x, 0, out=out)

    def _flatten(self) -> None:
        """Move every weight into one contiguous vector ``self.flat`` and make the
        layers' ``W`` and ``b`` views of it, so an optimiser, a target update or a
        norm touches all parameters in one numpy operation."""
        self._linear = self.layers[::2]
        self._views_of: tuple[np.ndarray, list] | None = None  # see _grad_views
        act = MLP._relu if self.activation == "relu" else np.tanh
        self._hidden_act = [act] * (len(self._linear) - 1) + [None]
        total = sum(lin.W.size + lin.b.size for lin in self._linear)
        self.flat = np.empty(total, dtype=self.dtype)
        self.params = {}
        o = 0
        for k, lin in enumerate(self._linear, start=1):
            for name in ("W", "b"):
                arr = getattr(lin, name)
                view = self.flat[o : o + arr.size].reshape(arr.shape)
                view[...] = arr
                setattr(lin, name, view)
                self.params[f"{name}{k}"] = view
                o += arr.size

    @property
    def n_in(self) -> int:
        return self.sizes[0]

    @property
    def n_out(self) -> int:
        return self.sizes[-1]

    def _check_input(self, x: Any) -> np.ndarray:
        return _check_batch(x, self.sizes[0], self.dtype, f"MLP{self.sizes}")

    def forward(self, x: Any) -> tuple[np.ndarray, list]:
        """Run every layer; the cache is the list of the layers' caches."""
        return self._forward(self._check_input(x))

    def _forward(self, x: np.ndarray) -> tuple[np.ndarray, list]:
        """:meth:`forward` on a checked (batch, n_in) array of the network's dtype
        (the hidden activations need no second check)."""
        caches = []
        for layer in self.layers:
            if isinstance(layer, Linear):
                x, c = layer._forward(x)
            elif isinstance(layer, ReLU):  # ReLU.forward, in place: x is the
                c = x > 0  # previous Linear's own output, which nothing else holds
                np.multiply(x, c, out=x)
            elif isinstance(layer, Tanh):  # Tanh.forward, in place (as ReLU)
                c = np.tanh(x, out=x)  # the cache is the output
            else:
                x, c = layer.forward(x)
            caches.append(c)
        return x, caches

    def backward(
        self,
        dout: Any,
        cache: list,
        out: np.ndarray | None = None,
        *,
        input_grad: bool = True,
    ) -> tuple[np.ndarray | None, dict[str, np.ndarray]]:
        """Backpropagate ``dout = dL/d(output)`` through the layers in reverse;
        returns ``dL/dx`` and the gradients keyed like :attr:`params`.

        ``out``, optional: a vector shaped like :attr:`flat` to write every gradient
        into (the returned gradients are then views of it, laid out like the
        parameters, so ``Adam.step(out)`` and ``clip_grad_norm(out, ...)`` work on
        it in one piece).

        ``input_grad=False`` skips ``dL/dx`` (the first layer's ``dout W1^T``, which
        training never uses) and returns None in its place.

        The layers' own ``backward`` run in order, with ``dout``'s shape checked
        once here rather than by every layer, and each ReLU's ``dout * mask``
        written in place into the ``dout`` the layer above just made.
        """
        if not isinstance(cache, list) or len(cache) != len(self.layers):
            raise ValueError(
                "MLP.backward: cache must be the list of layer caches that "
                f"forward returned ({len(self.layers)} of them)"
            )
        views = self._grad_views(out) if out is not None else None
        last = self._linear[-1]
        dout = _check_same_shape(
            dout, (cache[-1].shape[0], last.n_out), last.name, "dout"
        )
        grads: dict[str, np.ndarray] = {}
        k = len(self._linear)
        for i in range(len(self.layers) - 1, -1, -1):
            layer, c = self.layers[i], cache[i]
            if isinstance(layer, Linear):
                target = None if views is None else views[k - 1]
                dout, g = layer._backward(dout, c, target, input_grad or i > 0)
                grads[f"W{k}"], grads[f"b{k}"] = g["W"], g["b"]
                k -= 1
            elif isinstance(layer, ReLU):
                np.multiply(dout, c, out=dout)  # dout is the Linear's fresh dx
            else:
                dout, _ = layer.backward(dout, c)
        return dout, {k: grads[k] for k in self.params}

    def _grad_views(self, out: Any) -> list[dict[str, np.ndarray]]:
        """Per Linear layer, ``{"W": ..., "b": ...}`` views of the gradient vector
        ``out`` (built once per vector: training passes the same one every step)."""
        if self._views_of is not None and self._views_of[0] is out:
            return self._views_of[1]
        if not isinstance(out, np.ndarray) or out.shape != self.flat.shape:
            raise ValueError(
                f"MLP.backward: out must be an array of shape {self.flat.shape} "
                "(like net.flat)"
            )
        v = _views_like(self.params, out)
        views = [{"W": v[f"W{k}"], "b": v[f"b{k}"]} for k in range(1, len(v) // 2 + 1)]
        self._views_of = (out, views)
        return views

    def predict(self, x: Any) -> np.ndarray:
        """The forward pass without a cache (for acting and for target values).

        ``x`` is a batch (batch, n_in), or one example (n_in,), which gives one
        output row (n_out,).
        """
        n_in = self.sizes[0]
        if type(x) is np.ndarray and x.shape == (n_in,) and x.dtype.kind == "f":
            if not all(map(math.isfinite, x.tolist())):  # cheapest for one state
                check_array(x, f"MLP{self.sizes}: x")  # raises, naming the entry
            x = x.astype(self.dtype, copy=False)
        elif type(x) is np.ndarray and x.ndim == 2:
            x = self._check_input(x)  # a batch: one isfinite pass
        else:
            x = check_array(x, f"MLP{self.sizes}: x", dtype=self.dtype)
            if x.ndim == 1 and x.shape != (n_in,):
                raise ValueError(
                    f"MLP{self.sizes} expects one input of shape ({n_in},) or a "
                    f"batch (batch, {n_in}), got {x.shape}"
                )
            x = (
                self._check_input(x[None, :])[0]
                if x.ndim == 1
                else self._check_input(x)
            )
        return self._predict(x)

    def _predict(self, x: np.ndarray) -> np.ndarray:
        """:meth:`predict` on a checked input of the network's dtype."""
        acts = self._hidden_act
        for lin, act in zip(self._linear, acts, strict=True):
            x = x @ lin.W
            x += lin.b
            if act is not None:
                act(x, out=x)
        return x

    __call__ = predict

    def _layer_weights(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """``[(W1, b1), (W2, b2), ...]``, for :func:`bounded_forward`."""
        return [(lin.W, lin.b) for lin in self._linear]

    def copy(self) -> MLP:
        """An independent network with the same sizes and a copy of the weights
        (how a target network starts)."""
        new = object.__new__(MLP)
        new.__dict__.update(self.__dict__)
        act_cls, _ = _ACTIVATIONS[self.activation]
        new.sizes = list(self.sizes)
        new.layers = []
        for layer in self.layers:
            if isinstance(layer, Linear):
                lin = object.__new__(Linear)
                lin.__dict__.update(layer.__dict__)
                lin.W, lin.b = layer.W.copy(), layer.b.copy()
                new.layers.append(lin)
            else:
                new.layers.append(act_cls(name=layer.name))
        new._flatten()
        return new

    def load_state(self, other: MLP, tau: float = 1.0) -> None:
        """Copy ``other``'s weights into this network, in place.

        With ``tau < 1`` this is the soft (Polyak) update of a target network,
        ``theta <- tau * theta_other + (1 - tau) * theta``; ``tau = 1`` is the hard
        copy.
        """
        if not isinstance(other, MLP) or other.sizes != self.sizes:
            got = other.sizes if isinstance(other, MLP) else type(other).__name__
            raise ValueError(
                f"load_state: other must be an MLP with sizes {self.sizes}, got {got}"
            )
        tau = _check_positive(tau, "tau", "load_state")
        if tau > 1:
            raise ValueError(f"load_state: tau must be in (0, 1], got {tau}")
        if tau == 1.0:
            np.copyto(self.flat, other.flat, casting="same_kind")
        else:
            self.flat *= 1.0 - tau
            self.flat += tau * other.flat

    def save(self, path: str | Path) -> Path:
        """Write sizes, activation and weights to ``path`` (``.npz`` is added when
        missing, as ``np.savez`` does) and return the path written."""
        if isinstance(path, (str, Path)) and str(path) and Path(path).is_dir():
            raise ValueError(f"MLP.save: {path} is a folder; give a file name")
        path = _npz_path(path, "MLP.save")
        if path.is_dir():
            raise ValueError(f"MLP.save: {path} is a folder; give a file name")
        with open(path, "wb") as f:  # a file object: np.savez adds no suffix
            np.savez(
                f,
                sizes=np.array(self.sizes),
                activation=np.array(self.activation),
                dtype=np.array(self.dtype.name),
                **self.params,
            )
        return path

    @classmethod
    def load(cls, path: str | Path) -> MLP:
        """Rebuild a network written by :meth:`save` (``.npz`` added when missing).

        Raises ``ValueError("<path> is not a saved MLP (...)")`` for any other file:
        truncated, corrupt, empty, ``.npy``, text, or with sizes that are not
        integers or weights that are not finite.
        """
        if not (isinstance(path, (str, Path)) and Path(path).is_file()):
            path = _npz_path(path, "MLP.load")  # as saved: "net" -> "net.npz"
        path = Path(path)
        if path.is_dir():
            raise ValueError(f"MLP.load: {path} is a folder, not a saved MLP")
        try:
            data = np.load(path, allow_pickle=False)
        except FileNotFoundError:
            raise
        except (zipfile.BadZipFile, EOFError, OSError, ValueError):
            # (numpy's own message about pickled data misleads here)
            raise ValueError(
                f"MLP.load: {path} is not a saved MLP (not an .npz archive)"
            ) from None
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise ValueError(f"MLP.load: {path} is not a saved MLP (a .npy array)")
        with data:
            try:
                return cls._from_arrays(data, path)
            except (zipfile.BadZipFile, EOFError, OSError, KeyError) as err:
                raise ValueError(
                    f"MLP.load: {path} is not a saved MLP ({err})"
                ) from None
            except (ValueError, AttributeError, TypeError) as err:
                if str(err).startswith("MLP.load"):
                    raise
                raise ValueError(
                    f"MLP.load: {path} is not a saved MLP ({err})"
                ) from None

    @classmethod
    def _from_arrays(cls, data: Any, path: Path) -> MLP:
        def bad(why: str) -> ValueError:
            return ValueError(f"MLP.load: {path} is not a saved MLP ({why})")

        missing = {"sizes", "activation", "dtype"} - set(data.files)
        if missing:
            raise bad(f"missing {sorted(missing)}")
        sizes = data["sizes"]
        if sizes.ndim != 1 or sizes.dtype.kind not in "iu":
            raise bad(f"sizes must be integers, got {sizes.tolist()!r}")
        net = cls(
            [int(n) for n in sizes],
            rng=np.random.default_rng(0),
            activation=str(data["activation"]),
            dtype=str(data["dtype"]),
        )
        for k, p in net.params.items():
            if k not in data.files or data[k].shape != p.shape:
                raise bad(f"no {k} of shape {p.shape}")
            w = data[k]
            if w.dtype.kind != "f" or not np.isfinite(w).all():
                raise bad(f"{k} must hold finite floats")
            p[...] = w
        return net


def _npz_path(path: Any, where: str) -> Path:
    if not isinstance(path, (str, Path)) or not str(path):
        raise ValueError(f"{where}: path must be a file name, got {path!r}")
    path = Path(path)
    return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")


# ----------------------------------------------------- batched decisions, exactly
def bounded_forward(
    layers: Sequence[tuple[np.ndarray, np.ndarray]],
    activation: str | None,
    X: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The outputs of an MLP (``layers`` = its ``[(W1, b1), ...]``, ``activation``
    between them) for a batch ``X`` (batch, n_in) of the weights' dtype, and per
    output a bound eight times the rounding error of any evaluation of it.

    Layer by layer, with ``e`` the input's bound: ``u = h W + b`` is within
    :math:`\\gamma_{n+1} (|h| |W| + |b|) + e |W|` of its exact value in any
    summation order (:math:`\\gamma_k \\approx k u`, ``u`` the unit roundoff),
    taken as :math:`4 (n + 2)\\,\\epsilon (|h| |W| + |b|) + e |W|` with
    :math:`\\epsilon = 2 u` the dtype's machine epsilon; ReLU adds nothing and
    tanh (1-Lipschitz) adds :math:`32\\epsilon`, eight times 8 ulps of a value in
    [-1, 1]. So two evaluations of one row (a batch and a single state, say)
    differ by at most a quarter of the bound.

    Returns
    -------
    (Z, bound) : arrays of shape (batch, n_out)

    Examples
    --------
    >>> W, b = np.array([[1.0, -1.0]]), np.zeros(2)
    >>> Z, bound = bounded_forward([(W, b)], None, np.array([[2.0]]))
    >>> Z.tolist(), bool(np.all(bound < 1e-14))
    ([[2.0, -2.0]], True)
    """
    eps = float(np.finfo(X.dtype).eps)
    Z, err = X, None
    for k, (W, b) in enumerate(layers):
        if k and activation == "tanh":
            Z, err = np.tanh(Z), err + 32 * eps
        elif k and activation == "relu":
            Z = np.maximum(Z, 0)
        elif k:
            raise ValueError(f"activation must be 'tanh' or 'relu', got {activation!r}")
        absW = np.abs(W)
        bound = np.abs(Z) @ absW + np.abs(b)
        bound *= 4 * (W.shape[0] + 2) * eps
        if err is not None:
            bound += err @ absW
        Z, err = Z @ W + b, bound
    return Z, err


def sure_argmax(Z: np.ndarray, bound: np.ndarray) -> tuple[list[int], np.ndarray]:
    """Each row's argmax (the first maximiser) and whether it is sure: the best
    output beats every other by more than the sum of their two bounds
    (:func:`bounded_forward`), so any other evaluation of the row has the same
    argmax, strictly. False for a row with a NaN or infinite output.

    Examples
    --------
    >>> Z = np.array([[1.0, 0.0], [1.0, 1.0 - 1e-12]])
    >>> best, sure = sure_argmax(Z, np.full((2, 2), 1e-10))
    >>> best, sure.tolist()
    ([0, 0], [True, False])
    """
    rows, best = np.arange(Z.shape[0]), Z.argmax(axis=1)
    # the margin of the best output over each other one, beyond that one's bound
    margin = Z[rows, best][:, None] - Z - bound
    margin[rows, best] = np.inf
    sure = margin.min(axis=1) > bound[rows, best]  # False for NaN or inf
    return best.tolist(), sure


# --------------------------------------------------------------------------- Adam


class Adam:
    """Adam (Kingma & Ba 2015), updating the given arrays in place.

    For each parameter ``p`` with gradient ``g`` at step ``t = 1, 2, ...``::

        m = beta1 m + (1 - beta1) g          v = beta2 v + (1 - beta2) g^2
        p -= lr * (m / (1 - beta1^t)) / (sqrt(v / (1 - beta2^t)) + eps)

    Parameters
    ----------
    params : dict of str to ndarray
        The arrays to train (e.g. ``MLP.params``); updated in place.
    lr : float
    betas : (float, float)
        Decay rates of the first and second moment estimates, each in [0, 1).
    eps : float

    Examples
    --------
    The first step moves every entry by ``lr`` against the gradient's sign:

    >>> p = {"w": np.array([1.0, -1.0])}
    >>> Adam(p, lr=0.1).step({"w": np.array([3.0, -0.5])})
    >>> p["w"].round(6).tolist()
    [0.9, -0.9]
    """

    def __init__(
        self,
        params: Mapping[str, np.ndarray],
        lr: float = 1e-3,
        betas: tuple[float, float] = (0.9, 0.999),
        eps: float = 1e-8,
    ) -> None:
        if not isinstance(params, Mapping) or not params:
            raise ValueError("Adam: params must be a non-empty dict of arrays")
        for k, p in params.items():
            if not isinstance(p, np.ndarray) or p.dtype.type not in _DTYPES:
                raise ValueError(
                    f"Adam: params[{k!r}] must be a float32/float64 ndarray, "
                    f"got {type(p).__name__}"
                )
        self.params = params
        self.lr = _check_positive(lr, "lr", "Adam")
        self.beta1, self.beta2 = _check_betas(betas)
        self.eps = _check_positive(eps, "eps", "Adam")
        self.t = 0
        self._flat = _tiled_base(params)
        if self._flat is not None:  # one vector holds every parameter (an MLP)
            self._m = np.zeros_like(self._flat)
            self._v = np.zeros_like(self._flat)
            self._tmp = np.empty_like(self._flat)
            self._g = np.empty_like(self._flat)
            self.m = _views_like(params, self._m)
            self.v = _views_like(params, self._v)
        else:
            self.m = {k: np.zeros_like(p) for k, p in params.items()}
            self.v = {k: np.zeros_like(p) for k, p in params.items()}

    def step(self, grads: Mapping[str, np.ndarray] | np.ndarray) -> None:
        """One update of every parameter from ``grads`` (same keys and shapes), or,
        when the parameters are one network's (``MLP.params``), from one gradient
        vector laid out like ``MLP.flat`` (``MLP.backward(..., out=g)``)."""
        if isinstance(grads, np.ndarray):
            if self._flat is None or grads.shape != self._flat.shape:
                raise ValueError(
                    "Adam.step: a gradient vector needs parameters that form one "
                    f"vector (MLP.params) of its shape; got {grads.shape}"
                )
            _check_finite(grads, "grads", "Adam.step")
            self._step_flat(grads)
            return
        if not isinstance(grads, Mapping):
            raise ValueError(
                "Adam.step: grads must be a dict like params or a gradient vector, "
                f"got {type(grads).__name__}"
            )
        if grads.keys() != self.params.keys():
            raise ValueError(
                f"Adam.step: grads has keys {sorted(grads)}, "
                f"expected {sorted(self.params)}"
            )
        for k, p in self.params.items():
            if np.shape(grads[k]) != p.shape:
                raise ValueError(
                    f"Adam.step: grads[{k!r}] has shape {np.shape(grads[k])}, "
                    f"params[{k!r}] has shape {p.shape}"
                )
            g = check_array(grads[k], f"Adam.step: grads[{k!r}]", dtype=p.dtype)
            _check_finite(g, f"grads[{k!r}]", "Adam.step")
        if self._flat is not None:
            o = 0
            for k in self.params:  # gather the gradient into one vector
                g = grads[k]
                self._g[o : o + g.size] = g.reshape(-1)
                o += g.size
            self._step_flat(self._g)
            return
        step, eps = self._step_size()
        for k, p in self.params.items():
            g = np.asarray(grads[k], dtype=p.dtype)
            self._moments_and_update(
                p, g, self.m[k], self.v[k], np.empty_like(p), step, eps
            )

    def _step_flat(self, g: np.ndarray) -> None:
        step, eps = self._step_size()
        self._moments_and_update(self._flat, g, self._m, self._v, self._tmp, step, eps)

    def _step_size(self) -> tuple[float, float]:
        self.t += 1
        b1, b2 = self.beta1, self.beta2
        # the bias corrections m / (1 - b1^t), v / (1 - b2^t) folded into the step
        # size and eps (Python floats, so float32 parameters stay float32)
        c2 = float(np.sqrt(1.0 - b2**self.t))
        step = self.lr * c2 / (1.0 - b1**self.t)
        eps = self.eps * c2
        return step, eps

    def _moments_and_update(self, p, g, m, v, tmp, step, eps) -> None:
        b1, b2 = self.beta1, self.beta2
        np.subtract(g, m, out=tmp)  # m <- b1 m + (1 - b1) g
        tmp *= 1.0 - b1
        m += tmp
        np.multiply(g, g, out=tmp)  # v <- b2 v + (1 - b2) g^2
        tmp -= v
        tmp *= 1.0 - b2
        v += tmp
        np.sqrt(v, out=tmp)  # p <- p - step m / (sqrt(v) + eps)
        tmp += eps
        np.divide(m, tmp, out=tmp)
        tmp *= step
        p -= tmp


def _check_betas(betas: Any) -> tuple[float, float]:
    """Two numbers in [0, 1) (Python or numpy floats; no bools, no NaN)."""
    what = f"Adam: betas must be two numbers in [0, 1), got {betas!r}"
    if not isinstance(betas, (tuple, list)) or len(betas) != 2:
        raise ValueError(what)
    try:
        b1, b2 = (check_number(b, "betas", low=0) for b in betas)
    except ValueError:
        raise ValueError(what) from None
    if b1 >= 1 or b2 >= 1:
        raise ValueError(what)
    return b1, b2


def _tiled_base(params: Mapping[str, np.ndarray]) -> np.ndarray | None:
    """The 1-D array that ``params`` (in order) tile exactly as views, or None."""
    arrays = list(params.values())
    base = arrays[0].base
    if (
        not isinstance(base, np.ndarray)
        or base.ndim != 1
        or not base.flags.c_contiguous
    ):
        return None
    o = 0
    start = base.__array_interface__["data"][0]
    for p in arrays:
        if p.base is not base or not p.flags.c_contiguous or p.dtype != base.dtype:
            return None
        if p.__array_interface__["data"][0] != start + o * base.itemsize:
            return None
        o += p.size
    return base if o == base.size else None


def _views_like(params: Mapping[str, np.ndarray], flat: np.ndarray) -> dict:
    out, o = {}, 0
    for k, p in params.items():
        out[k] = flat[o : o + p.size].reshape(p.shape)
        o += p.size
    return out


# --------------------------------------------------------------------------- losses


def _check_loss_input(x: Any, name: str, where: str) -> np.ndarray:
    """A float array kept in its own precision (float32 training stays float32),
    finite; anything else through check_array (numbers only)."""
    if type(x) is np.ndarray and x.dtype.kind == "f" and np.isfinite(x).all():
        return x
    if type(x) is np.ndarray and x.dtype.kind == "f":
        return check_array(x, f"{where}: {name}", dtype=x.dtype)  # names the entry
    return check_array(x, f"{where}: {name}")


def _check_pair(pred: Any, target: Any, where: str) -> tuple[np.ndarray, np.ndarray]:
    pred = _check_loss_input(pred, "pred", where)
    target = _check_loss_input(target, "target", where)
    if pred.shape != target.shape:
        raise ValueError(
            f"{where}: pred has shape {pred.shape} but target has shape "
            f"{target.shape}; they must match"
        )
    if pred.size == 0:
        raise ValueError(f"{where}: pred and target are empty")
    return pred, target


def mse_loss(pred: Any, target: Any) -> tuple[float, np.ndarray]:
    """Mean squared error ``L = mean((pred - target)^2)`` and ``dL/dpred``.

    Returns
    -------
    loss : float
    dpred : ndarray, the shape of ``pred``
        ``2 (pred - target) / N`` with ``N`` the number of entries.

    Examples
    --------
    >>> loss, d = mse_loss(np.array([1.0, 3.0]), np.array([0.0, 0.0]))
    >>> float(loss), d.tolist()
    (5.0, [1.0, 3.0])
    """
    pred, target = _check_pair(pred, target, "mse_loss")
    return _scalar_or_array(_mse, pred - target)


def _mse(diff: np.ndarray) -> tuple[float, np.ndarray]:
    """:func:`mse_loss` from ``diff = pred - target``, which becomes ``dL/dpred``."""
    loss = float(np.mean(diff * diff))
    diff *= 2.0 / diff.size
    return loss, diff


def huber_loss(pred: Any, target: Any, delta: float = 1.0) -> tuple[float, np.ndarray]:
    """Huber loss, the mean of ``d^2 / 2`` where ``|d| <= delta`` and
    ``delta (|d| - delta / 2)`` beyond (``d = pred - target``), and ``dL/dpred``.

    Quadratic for small errors, linear for large ones, so one surprising target
    cannot produce a huge gradient: ``dL/dpred = clip(d, -delta, delta) / N``.
    With ``delta = 1`` it is PyTorch's ``smooth_l1_loss`` (what DQN's error clipping
    amounts to).

    Examples
    --------
    >>> loss, d = huber_loss(np.array([0.5, 3.0]), np.zeros(2))
    >>> float(loss), d.tolist()
    (1.3125, [0.25, 0.5])
    """
    pred, target = _check_pair(pred, target, "huber_loss")
    delta = _check_positive(delta, "delta", "huber_loss")
    return _scalar_or_array(_huber, pred - target, delta)


def _scalar_or_array(loss: Callable, diff: Any, *args: Any) -> tuple[float, Any]:
    """``loss(diff, *args)``, a 0-d ``pred`` (a numpy scalar ``diff``) included."""
    if isinstance(diff, np.ndarray):
        return loss(diff, *args)
    value, d = loss(np.array([diff]), *args)
    return value, d[0]


def _huber(diff: np.ndarray, delta: float) -> tuple[float, np.ndarray]:
    """:func:`huber_loss` from ``diff = pred - target`` (unchecked), which is
    overwritten with ``dL/dpred``; two temporary arrays in all."""
    a = np.abs(diff)
    quad = np.minimum(a, delta)
    a -= 0.5 * quad
    a *= quad  # quad (|d| - quad / 2) = d^2/2 inside, delta(|d|-delta/2) out
    loss = float(a.mean())
    np.maximum(diff, -delta, out=diff)  # clip(d, -delta, delta)
    np.minimum(diff, delta, out=diff)
    diff /= diff.size
    return loss, diff


def clip_grad_norm(
    grads: Mapping[str, np.ndarray] | np.ndarray, max_norm: float
) -> float:
    """Rescale ``grads`` (a dict of arrays, or one array) in place so that their
    global L2 norm is at most ``max_norm``.

    Returns the norm *before* clipping (as PyTorch's ``clip_grad_norm_`` does).

    Examples
    --------
    >>> g = {"W": np.array([3.0]), "b": np.array([4.0])}
    >>> clip_grad_norm(g, 1.0), g["W"].tolist(), g["b"].tolist()
    (5.0, [0.6], [0.8])
    """
    if isinstance(grads, np.ndarray):
        arrays = [grads]
    elif isinstance(grads, Mapping) and all(
        isinstance(g, np.ndarray) for g in grads.values()
    ):
        arrays = list(grads.values())
    else:
        raise ValueError("clip_grad_norm: grads must be a dict of arrays or an array")
    if any(g.dtype.kind != "f" for g in arrays):
        raise ValueError("clip_grad_norm: grads must be float arrays (scaled in place)")
    max_norm = _check_positive(max_norm, "max_norm", "clip_grad_norm")
    return _clip_norm(arrays, max_norm)


def _clip_norm(arrays: Sequence[np.ndarray], max_norm: float) -> float:
    """:func:`clip_grad_norm` on float arrays and a checked ``max_norm``."""
    norm = math.sqrt(sum(float(np.vdot(g, g)) for g in arrays))
    if not math.isfinite(norm):  # a NaN or inf entry (or an overflowing square)
        for g in arrays:
            _check_finite(g, "grads", "clip_grad_norm")
        raise ValueError(f"clip_grad_norm: the norm of grads overflows ({norm})")
    if norm > max_norm:
        scale = max_norm / (norm + 1e-12)
        for g in arrays:
            g *= scale
    return norm


# --------------------------------------------------------------------------- check


def _check_gradient_inputs(
    f: Any, params: Any, grads: Any, eps: Any, max_entries: Any, rng: Any
) -> tuple[float, Mapping[str, np.ndarray], int | None]:
    """:func:`gradient_check`'s argument checks; returns (eps, grads, max_entries)."""
    if not callable(f):
        raise ValueError("gradient_check: f must be callable, f() -> loss")
    if not isinstance(params, Mapping) or not params:
        raise ValueError("gradient_check: params must be a non-empty dict of arrays")
    for k, p in params.items():
        if not isinstance(p, np.ndarray) or p.dtype != np.float64:
            got = p.dtype if isinstance(p, np.ndarray) else type(p).__name__
            raise ValueError(
                f"gradient_check: params[{k!r}] must be a float64 ndarray "
                f"(finite differences in float32 are too coarse), got {got}"
            )
    eps = _check_positive(eps, "eps", "gradient_check")
    if not eps < 1:
        raise ValueError(f"gradient_check: eps must be < 1, got {eps:g}")
    if grads is None:
        out = f()
        if not (isinstance(out, tuple) and len(out) == 2):
            raise ValueError(
                "gradient_check: without grads, f() must return (loss, grads)"
            )
        grads = out[1]
    if max_entries is not None:
        max_entries = _check_size(max_entries, "max_entries", "gradient_check")
        if rng is None:
            raise ValueError("gradient_check: max_entries needs an rng to pick entries")
    return eps, grads, max_entries


def _finite_loss(f: Callable[[], Any], where: str) -> float:
    """``f()``'s loss as a float; a ValueError if it is not a finite number (a
    gradient check must never pass on NaN: ``max(0.0, nan)`` is 0.0)."""
    out = f()
    value = out[0] if isinstance(out, tuple) else out
    if isinstance(value, np.ndarray) and value.shape == ():
        value = value[()]  # a 0-d array
    if isinstance(value, (bool, np.bool_)) or not isinstance(
        value, (int, float, np.integer, np.floating)
    ):
        raise ValueError(
            f"gradient_check: f() must return the loss as a number, got {value!r}"
        )
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(
            f"gradient_check: the loss is {v} {where}; a check cannot pass on a "
            "loss that is not finite"
        )
    return v


def _analytic_gradient(g: Any, k: str) -> np.ndarray:
    """The analytic gradient of ``params[k]`` as float64, finite."""
    g = check_array(g, f"gradient_check: grads[{k!r}]", dtype=np.float64, finite=False)
    if not np.isfinite(g).all():
        i = int(np.flatnonzero(~np.isfinite(g.reshape(-1)))[0])
        raise ValueError(
            f"gradient_check: the analytic gradient grads[{k!r}] is not finite "
            f"(flat entry {i} = {g.reshape(-1)[i]}); a check cannot pass on it"
        )
    return g


def gradient_check(
    f: Callable[[], Any],
    params: Mapping[str, np.ndarray],
    grads: Mapping[str, np.ndarray] | None = None,
    *,
    eps: float = 1e-5,
    atol: float = 1e-10,
    max_entries: int | None = None,
    rng: np.random.Generator | None = None,
) -> float:
    """Largest relative error between analytic gradients and centred differences.

    For each entry ``p_i`` of each array in ``params`` (changed in place and put
    back), the numerical derivative is ``(f(p_i + eps) - f(p_i - eps)) / (2 eps)``
    and the relative error is ``|analytic - numeric| / max(|analytic|, |numeric|,
    atol)``. A correct backward pass gives about 1e-8 or less in float64; a wrong
    one gives errors of order 1. The default ``eps = 1e-5`` balances the rounding
    noise of the two losses (about ``1e-16 |L| / eps``, large for small gradient
    entries when ``eps`` is small) against the truncation error (``~eps^2``).

    Parameters
    ----------
    f : callable
        ``f()`` computes the loss from the current values of ``params``; it returns
        either the loss (then pass ``grads``) or ``(loss, grads)``.
    params : dict of str to float64 ndarray
        The arrays to perturb (e.g. ``net.params``, or ``{"x": x}`` for an input).
    grads : dict, optional
        The analytic gradients, keyed like ``params``; default: ``f()[1]``.
    eps : float
        Half-width of the centred difference, ``h``.
    atol : float
        Floor of the denominator, so two gradients that are both ~0 count as equal.
    max_entries : int, optional
        Check at most this many randomly chosen entries per array (drawn from
        ``rng``); default: all of them.
    rng : numpy.random.Generator, optional
        Needed with ``max_entries``.

    Returns
    -------
    float
        The maximum relative error over every checked entry.

    Examples
    --------
    >>> x = {"x": np.array([1.0, -2.0])}
    >>> def f():  # L = sum(x^3), dL/dx = 3 x^2
    ...     return float(np.sum(x["x"] ** 3)), {"x": 3 * x["x"] ** 2}
    >>> err = gradient_check(f, x)
    >>> err < 1e-8
    True
    """
    eps, grads, max_entries = _check_gradient_inputs(
        f, params, grads, eps, max_entries, rng
    )
    atol = _check_positive(atol, "atol", "gradient_check")

    worst = 0.0
    for k, p in params.items():
        if k not in grads:
            raise ValueError(f"gradient_check: no analytic gradient for {k!r}")
        g = _analytic_gradient(grads[k], k)
        if g.shape != p.shape:
            raise ValueError(
                f"gradient_check: gradient of {k!r} has shape {g.shape}, "
                f"the parameter has shape {p.shape}"
            )
        if not p.flags.c_contiguous:
            raise ValueError(f"gradient_check: params[{k!r}] must be contiguous")
        flat, gflat = p.reshape(-1), g.reshape(-1)
        idx = np.arange(flat.size)
        if max_entries is not None and flat.size > max_entries:
            idx = rng.choice(flat.size, size=max_entries, replace=False)
        for i in idx:
            old = flat[i]
            try:
                flat[i] = old + eps
                up = _finite_loss(f, f"at {k}[{i}] + eps")
                flat[i] = old - eps
                down = _finite_loss(f, f"at {k}[{i}] - eps")
            finally:
                flat[i] = old
            num = (up - down) / (2 * eps)
            ana = gflat[i]
            err = abs(ana - num) / max(abs(ana), abs(num), atol)
            worst = max(worst, float(err))
    return worst
