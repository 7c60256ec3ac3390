"""PPO (rlbook.ppo) and the Gaussian policy it acts with (rlbook.pg)."""

import numpy as np
import pytest
from scipy import stats

from rlbook.nn import gradient_check
from rlbook.pg import GaussianPolicy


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
