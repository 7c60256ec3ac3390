"""Chapter 6 checkers: right answers in every accepted form pass, the mistakes
students make get the hint that names them, and an unattempted exercise gets one
line."""

import numpy as np
import pytest

from rlbook import checks
from rlbook.pg import returns_to_go, softmax


# ------------------------------------------------------------ Exercise 6.1
def grad_right(theta, x, a):
    pi = softmax(x @ theta)
    e = np.zeros(theta.shape[1])
    e[a] = 1.0
    return np.outer(x, e - pi)


def grad_right_loops(theta, x, a):
    z = [sum(x[i] * theta[i, b] for i in range(len(x))) for b in range(theta.shape[1])]
    m = max(z)
    p = [np.exp(v - m) for v in z]
    p = [v / sum(p) for v in p]
    return [
        [x[i] * ((1.0 if b == a else 0.0) - p[b]) for b in range(theta.shape[1])]
        for i in range(len(x))
    ]


def grad_transposed(theta, x, a):
    return grad_right(theta, x, a).T


def grad_no_minus_pi(theta, x, a):
    e = np.zeros(theta.shape[1])
    e[a] = 1.0
    return np.outer(x, e)


def grad_wrong_sign_other_actions(theta, x, a):
    pi = softmax(x @ theta)
    g = np.outer(x, pi)
    g[:, a] = x * (1 - pi[a])
    return g


def grad_flipped(theta, x, a):
    return -grad_right(theta, x, a)


def grad_not_log(theta, x, a):
    return softmax(x @ theta)[a] * grad_right(theta, x, a)


@pytest.mark.parametrize("fn", [grad_right, grad_right_loops])
def test_grad_log_softmax_accepts_right_answers(fn, capsys):
    checks.check_grad_log_softmax(fn)
    assert "passed" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("fn", "hint"),
    [
        (grad_transposed, "transposed"),
        (grad_no_minus_pi, "forgot the -pi term"),
        (grad_wrong_sign_other_actions, "actions not taken have the wrong sign"),
        (grad_flipped, "sign is flipped"),
        (grad_not_log, "gradient of pi"),
    ],
)
def test_grad_log_softmax_hints(fn, hint):
    with pytest.raises(AssertionError, match=hint):
        checks.check_grad_log_softmax(fn)


# ------------------------------------------------------------ Exercise 6.2
def adv_right(rewards, baseline, gamma):
    return returns_to_go(rewards, gamma) - np.asarray(baseline)


def adv_right_list(rewards, baseline, gamma):
    G, out = 0.0, []
    for r, b in zip(reversed(rewards), reversed(baseline), strict=True):
        G = r + gamma * G
        out.append(G - b)
    return out[::-1]


def adv_added(rewards, baseline, gamma):
    return returns_to_go(rewards, gamma) + np.asarray(baseline)


def adv_full_return(rewards, baseline, gamma):
    return returns_to_go(rewards, gamma)[0] - np.asarray(baseline)


def adv_same_step(rewards, baseline, gamma):
    return np.asarray(rewards) - np.asarray(baseline)


def adv_no_baseline(rewards, baseline, gamma):
    return returns_to_go(rewards, gamma)


def adv_shape(rewards, baseline, gamma):
    # uses rewards.shape and G - b: needs arrays, as the chapter passes them
    G = np.zeros(rewards.shape)
    running = 0.0
    for t in reversed(range(rewards.shape[0])):
        running = rewards[t] + gamma * running
        G[t] = running
    return G - baseline


def adv_td_error(rewards, baseline, gamma):
    b = np.asarray(baseline)
    return np.asarray(rewards) + gamma * np.append(b[1:], 0.0) - b


@pytest.mark.parametrize("fn", [adv_right, adv_right_list, adv_shape])
def test_baseline_advantage_accepts_right_answers(fn, capsys):
    checks.check_baseline_advantage(fn)
    assert "passed" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("fn", "hint"),
    [
        (adv_added, "subtracted, not added"),
        (adv_full_return, "full return G_0"),
        (adv_same_step, "source text's formula"),
        (adv_td_error, "That is the TD error"),
        (lambda r, b, g: r * 0.0, "discounted return from step t"),
        (adv_no_baseline, "did not subtract"),
    ],
)
def test_baseline_advantage_hints(fn, hint):
    with pytest.raises(AssertionError, match=hint):
        checks.check_baseline_advantage(fn)


# ------------------------------------------------------------ Exercise 6.3
def _delta(w, x, r, x_next, terminated, gamma, mask=True):
    v_next = 0.0 if (terminated and mask) else x_next @ w
    return r + gamma * v_next - x @ w


def _grad(theta, x, a):
    return grad_right(theta, x, a)


def ac_returned(
    theta, w, x, a, r, x_next, terminated, gamma, alpha_actor, alpha_critic
):
    d = _delta(w, x, r, x_next, terminated, gamma)
    return theta + alpha_actor * d * _grad(theta, x, a), w + alpha_critic * d * x


def ac_in_place(
    theta, w, x, a, r, x_next, terminated, gamma, alpha_actor, alpha_critic
):
    d = _delta(w, x, r, x_next, terminated, gamma)
    theta += alpha_actor * d * _grad(theta, x, a)
    w += alpha_critic * d * x


def ac_no_mask(theta, w, x, a, r, x_next, terminated, gamma, alpha_actor, alpha_critic):
    d = _delta(w, x, r, x_next, terminated, gamma, mask=False)
    return theta + alpha_actor * d * _grad(theta, x, a), w + alpha_critic * d * x


def ac_transposed(
    theta, w, x, a, r, x_next, terminated, gamma, alpha_actor, alpha_critic
):
    new_theta, new_w = ac_returned(
        theta, w, x, a, r, x_next, terminated, gamma, alpha_actor, alpha_critic
    )
    return new_theta.T, new_w


def ac_delta_after_critic(
    theta, w, x, a, r, x_next, terminated, gamma, alpha_actor, alpha_critic
):
    d = _delta(w, x, r, x_next, terminated, gamma)
    w = w + alpha_critic * d * x
    d = _delta(w, x, r, x_next, terminated, gamma)
    return theta + alpha_actor * d * _grad(theta, x, a), w


def ac_no_minus_pi(
    theta, w, x, a, r, x_next, terminated, gamma, alpha_actor, alpha_critic
):
    d = _delta(w, x, r, x_next, terminated, gamma)
    return theta + alpha_actor * d * grad_no_minus_pi(
        theta, x, a
    ), w + alpha_critic * d * x


def ac_critic_wrong_way(
    theta, w, x, a, r, x_next, terminated, gamma, alpha_actor, alpha_critic
):
    d = _delta(w, x, r, x_next, terminated, gamma)
    return theta + alpha_actor * d * _grad(theta, x, a), w - alpha_critic * d * x


@pytest.mark.parametrize("fn", [ac_returned, ac_in_place])
def test_actor_critic_update_accepts_right_answers(fn, capsys):
    checks.check_actor_critic_update(fn)
    assert "passed" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("fn", "hint"),
    [
        (ac_no_mask, "no next state"),
        (ac_transposed, "transposed"),
        (ac_delta_after_critic, "compute delta once"),
        (ac_no_minus_pi, "lacks the -pi term"),
        (ac_critic_wrong_way, "towards the target"),
    ],
)
def test_actor_critic_update_hints(fn, hint):
    with pytest.raises(AssertionError, match=hint):
        checks.check_actor_critic_update(fn)


def ac_no_gamma(
    theta, w, x, a, r, x_next, terminated, gamma, alpha_actor, alpha_critic
):
    return ac_returned(
        theta, w, x, a, r, x_next, terminated, 1.0, alpha_actor, alpha_critic
    )


def ac_zero_on_terminal(
    theta, w, x, a, r, x_next, terminated, gamma, alpha_actor, alpha_critic
):
    d = 0.0 if terminated else _delta(w, x, r, x_next, terminated, gamma)
    return theta + alpha_actor * d * _grad(theta, x, a), w + alpha_critic * d * x


def ac_swapped(*args):
    theta, w = ac_returned(*args)
    return w, theta


def ac_three(*args):
    theta, w = ac_returned(*args)
    return theta, w, 0.0


@pytest.mark.parametrize(
    ("fn", "hint"),
    [
        (ac_no_gamma, "gamma is missing"),
        (ac_zero_on_terminal, "r - V\\(x\\), not 0"),
        (ac_swapped, r"order \(theta, w\)"),
        (ac_three, "tuple of 3; return a tuple of 2"),
    ],
)
def test_actor_critic_update_names_the_mistake(fn, hint):
    with pytest.raises(AssertionError, match=hint) as err:
        checks.check_actor_critic_update(fn)
    assert "did not change" not in str(err.value)


def test_generic_hints_do_not_print_the_answer():
    def odd(theta, x, a):
        return np.ones_like(theta)

    with pytest.raises(AssertionError) as err:
        checks.check_grad_log_softmax(odd)
    assert "np.outer" not in str(err.value) and "softmax(x @ theta)" not in str(
        err.value
    )
    with pytest.raises(AssertionError) as err:
        checks.check_baseline_advantage(lambda r, b, g: np.zeros(len(r)))
    assert "returns_to_go" not in str(err.value)


def test_actor_critic_update_bad_return():
    with pytest.raises(AssertionError, match=r"return \(theta, w\), or update both"):
        checks.check_actor_critic_update(lambda *args: 3.0)


# ------------------------------------------------------------ not attempted
@pytest.mark.parametrize(
    ("check", "exercise"),
    [
        (checks.check_grad_log_softmax, "6.1"),
        (checks.check_baseline_advantage, "6.2"),
        (checks.check_actor_critic_update, "6.3"),
    ],
)
def test_unattempted_exercise_prints_one_line(check, exercise, capsys):
    def student(*args):
        raise NotImplementedError

    check(student)
    out = capsys.readouterr().out.strip().splitlines()
    assert out == [
        f"Exercise {exercise} is not attempted yet: replace "
        "`raise NotImplementedError` with your answer"
    ]


def test_changing_an_input_is_a_wrong_answer():
    def grad_in_place(theta, x, a):
        theta[:] = grad_right(theta, x, a)
        return theta

    with pytest.raises(AssertionError, match="changed its input theta"):
        checks.check_grad_log_softmax(grad_in_place)


def test_an_error_in_the_student_code_is_reported():
    def broken(rewards, baseline, gamma):
        return returns_to_go(rewards, gamma) - baselin  # noqa: F821

    with pytest.raises(AssertionError, match="NameError"):
        checks.check_baseline_advantage(broken)
