"""Tests of the chapter 5 checkers: right answers in every accepted form pass,
each common wrong answer gets the hint naming its mistake, and an unattempted
exercise gets one line."""

from __future__ import annotations

import numpy as np
import pytest

from rlbook.checks import check_dqn_targets, check_linear_backward

# ------------------------------------------------------------ linear backward


def lb_right(dout, x, W, b):
    return dout @ W.T, x.T @ dout, dout.sum(axis=0)


def lb_dict(dout, x, W, b):
    return {"dx": dout @ W.T, "dW": x.T @ dout, "db": dout.sum(axis=0)}


def lb_dict_param_names(dout, x, W, b):
    return {"x": dout @ W.T, "W": x.T @ dout, "b": dout.sum(axis=0)}


def lb_lists(dout, x, W, b):
    return [(dout @ W.T).tolist(), (x.T @ dout).tolist(), dout.sum(0).tolist()]


def lb_einsum(dout, x, W, b):
    return (
        np.einsum("bo,io->bi", dout, W),
        np.einsum("bi,bo->io", x, dout),
        np.einsum("bo->o", dout),
    )


def lb_float32(dout, x, W, b):
    # in the dtype of the course's networks: relative error about 1e-6
    d, x, W = (a.astype(np.float32) for a in (dout, x, W))
    return d @ W.T, x.T @ d, d.sum(axis=0)


@pytest.mark.parametrize(
    "fn", [lb_right, lb_dict, lb_dict_param_names, lb_lists, lb_einsum, lb_float32]
)
def test_linear_backward_accepts_right_answers(fn, capsys):
    check_linear_backward(fn)
    assert (
        capsys.readouterr().out
        == "✓ Exercise 5.1 (linear_backward): all 9 checks passed\n"
    )


@pytest.mark.parametrize(
    ("fn", "hint"),
    [
        (lambda d, x, W, b: (d @ W.T, d.T @ x, d.sum(0)), "transpose"),
        (lambda d, x, W, b: (d @ W.T, x.T @ d, d), "sum dout over the batch"),
        (lambda d, x, W, b: (d @ W.T, x.T @ d, d.mean(0)), "mean of dout"),
        (lambda d, x, W, b: (d @ W.T, x.T @ d, d.sum(1)), "wrong axis"),
        (lambda d, x, W, b: (d @ W.T, x.T @ d / len(x), d.sum(0)), "averaged"),
        (lambda d, x, W, b: (d, x.T @ d, d.sum(0)), r"dL/dx = dout @ W.T"),
        (lambda d, x, W, b: (np.zeros_like(x), x.T @ d, d.sum(0)), "dx is zero"),
        (lambda d, x, W, b: (d @ W.T, 2 * x.T @ d, d.sum(0)), "finite differences"),
        (lambda d, x, W, b: (d @ W.T, x.T @ d), "three gradients"),
        (lambda d, x, W, b: {"dW": x.T @ d}, "keys"),
        (lambda d, x, W, b: {0: d @ W.T, "dW": x.T @ d}, "the keys 0, 'dW'"),
        (
            lambda d, x, W, b: tuple(
                a.astype(np.float16) for a in (d @ W.T, 2 * x.T @ d, d.sum(0))
            ),
            "finite differences",
        ),
    ],
)
def test_linear_backward_hints(fn, hint):
    with pytest.raises(AssertionError, match=hint):
        check_linear_backward(fn)


def test_linear_backward_does_not_let_the_student_change_the_inputs():
    def sneaky(dout, x, W, b):
        W[...] = 0.0
        return lb_right(dout, x, W, b)

    with pytest.raises(AssertionError, match="changed its input W"):
        check_linear_backward(sneaky)


def test_an_error_in_the_student_code_is_named():
    def broken(dout, x, W, b):
        return dout @ W, x.T @ dout, dout.sum(0)  # (5, 3) @ (4, 3)

    with pytest.raises(AssertionError, match="raised ValueError"):
        check_linear_backward(broken)


def test_linear_backward_not_attempted_is_one_line(capsys):
    def todo(dout, x, W, b):
        raise NotImplementedError

    check_linear_backward(todo)
    assert capsys.readouterr().out == (
        "Exercise 5.1 is not attempted yet: replace `raise NotImplementedError` "
        "with your answer\n"
    )


# ------------------------------------------------------------ DQN targets


def t_right(r, term, q_next, gamma):
    return r + gamma * (1 - term) * q_next.max(axis=1)


def t_where(r, term, q_next, gamma):
    return np.where(term, r, r + gamma * q_next.max(axis=1))


def t_list(r, term, q_next, gamma):
    return [
        float(r[i]) + (0.0 if term[i] else gamma * max(q_next[i]))
        for i in range(len(r))
    ]


def t_column(r, term, q_next, gamma):
    return (r + gamma * (1 - term) * q_next.max(axis=1))[:, None]


def t_in_place(r, term, q_next, gamma):
    r += gamma * ~np.asarray(term, dtype=bool) * q_next.max(axis=1)
    return r


def t_invert(r, term, q_next, gamma):
    return r + gamma * ~term * q_next.max(axis=1)


def t_zero_terminal(r, term, q_next, gamma):
    q = q_next.max(axis=1)
    q[term] = 0.0
    return r + gamma * q


@pytest.mark.parametrize(
    "fn", [t_right, t_where, t_list, t_column, t_in_place, t_invert, t_zero_terminal]
)
def test_dqn_targets_accepts_right_answers(fn, capsys):
    check_dqn_targets(fn)
    assert (
        capsys.readouterr().out == "✓ Exercise 5.2 (dqn_targets): all 5 checks passed\n"
    )


@pytest.mark.parametrize(
    ("fn", "hint"),
    [
        (lambda r, t, q, g: r + g * q.max(axis=1), "no terminal mask"),
        (lambda r, t, q, g: r + g * (1 - t) * q.max(axis=0), "axis=1"),
        (lambda r, t, q, g: r + g * (1 - t) * q.mean(axis=1), "not the mean"),
        (lambda r, t, q, g: (1 - t) * (r + g * q.max(axis=1)), "reward too"),
        (lambda r, t, q, g: r + g * t * q.max(axis=1), "inverted"),
        (lambda r, t, q, g: r + (1 - t) * q.max(axis=1), "not discounted"),
        (lambda r, t, q, g: r + g * (1 - t) * q[:, 0], "first action"),
        (lambda r, t, q, g: r + g * (1 - t) * q.max(), "should be"),
        (lambda r, t, q, g: r + g * (1 - t)[:, None] * q, r"shape \(5,\)"),
        (
            lambda r, t, q, g: r + g * (1 - t) * q.max(axis=1, keepdims=True),
            "keepdims",
        ),
        (lambda r, t, q, g: None, "return the array"),
    ],
)
def test_dqn_targets_hints(fn, hint):
    with pytest.raises(AssertionError, match=hint):
        check_dqn_targets(fn)


def test_dqn_targets_not_attempted_is_one_line(capsys):
    def todo(r, t, q, g):
        raise NotImplementedError

    check_dqn_targets(todo)
    assert capsys.readouterr().out == (
        "Exercise 5.2 is not attempted yet: replace `raise NotImplementedError` "
        "with your answer\n"
    )
