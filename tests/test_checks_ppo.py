"""Chapter 7 checkers: right answers in every accepted form pass, the usual
mistakes get the hint that names them, an unattempted exercise gets one line."""

import numpy as np
import pytest

from rlbook.checks import ppo as checks


# ------------------------------------------------------------ Exercise 7.1
def surr_right(ratio, adv, eps):
    n = len(ratio)
    L = np.mean(np.minimum(ratio * adv, np.clip(ratio, 1 - eps, 1 + eps) * adv))
    flat = ((adv > 0) & (ratio > 1 + eps)) | ((adv < 0) & (ratio < 1 - eps))
    return L, np.where(flat, 0.0, adv / n)


def surr_right_loops(ratio, adv, eps):
    n, total, grad = len(ratio), 0.0, []
    for r, a in zip(ratio, adv, strict=True):
        unclipped, clipped = r * a, min(max(r, 1 - eps), 1 + eps) * a
        total += min(unclipped, clipped)
        grad.append(a / n if unclipped <= clipped else 0.0)
    return [total / n], grad


def surr_no_min(ratio, adv, eps):
    L, d = surr_right(ratio, adv, eps)
    return np.mean(np.clip(ratio, 1 - eps, 1 + eps) * adv), d


def surr_max(ratio, adv, eps):
    L, d = surr_right(ratio, adv, eps)
    return np.mean(np.maximum(ratio * adv, np.clip(ratio, 1 - eps, 1 + eps) * adv)), d


def surr_clip_adv(ratio, adv, eps):
    L, d = surr_right(ratio, adv, eps)
    return np.mean(np.minimum(ratio * adv, ratio * np.clip(adv, -eps, eps))), d


def surr_sum(ratio, adv, eps):
    L, d = surr_right(ratio, adv, eps)
    return L * len(ratio), d


def surr_grad_ignores_clip(ratio, adv, eps):
    return surr_right(ratio, adv, eps)[0], adv / len(ratio)


def surr_grad_both_sides(ratio, adv, eps):
    L, _ = surr_right(ratio, adv, eps)
    return L, np.where(np.abs(ratio - 1) > eps, 0.0, adv / len(ratio))


def surr_grad_no_mean(ratio, adv, eps):
    L, d = surr_right(ratio, adv, eps)
    return L, d * len(ratio)


def surr_not_attempted(ratio, adv, eps):
    raise NotImplementedError


@pytest.mark.parametrize("fn", [surr_right, surr_right_loops])
def test_clipped_surrogate_accepts_right_answers(fn, capsys):
    checks.check_clipped_surrogate(fn)
    assert "passed" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("fn", "hint"),
    [
        (surr_no_min, "clipped term alone"),
        (surr_max, "not the maximum"),
        (surr_clip_adv, "not the advantage"),
        (surr_sum, "not the sum"),
        (surr_grad_ignores_clip, "ignores the clip"),
        (surr_grad_both_sides, "on the other side"),
        (surr_grad_no_mean, "factor 1 / n"),
    ],
)
def test_clipped_surrogate_hints(fn, hint):
    with pytest.raises(AssertionError, match=hint):
        checks.check_clipped_surrogate(fn)


def test_clipped_surrogate_not_attempted(capsys):
    checks.check_clipped_surrogate(surr_not_attempted)
    assert "not attempted" in capsys.readouterr().out.lower()


# ------------------------------------------------------------ Exercise 7.2
def score_right(a, mu, log_std):
    var = np.exp(2 * log_std)
    return (a - mu) / var, (a - mu) ** 2 / var - 1


def score_right_lists(a, mu, log_std):
    out_mu, out_s = [], []
    for ai, mi, si in zip(a, mu, log_std, strict=True):
        sigma = np.exp(si)
        out_mu.append((ai - mi) / sigma / sigma)
        out_s.append(((ai - mi) / sigma) ** 2 - 1.0)
    return out_mu, out_s


def score_sigma_not_var(a, mu, log_std):
    return (a - mu) / np.exp(log_std), score_right(a, mu, log_std)[1]


def score_flipped(a, mu, log_std):
    return (mu - a) / np.exp(2 * log_std), score_right(a, mu, log_std)[1]


def score_no_minus_one(a, mu, log_std):
    return score_right(a, mu, log_std)[0], (a - mu) ** 2 / np.exp(2 * log_std)


def score_in_sigma(a, mu, log_std):
    s = np.exp(log_std)
    return score_right(a, mu, log_std)[0], (a - mu) ** 2 / s**3 - 1 / s


@pytest.mark.parametrize("fn", [score_right, score_right_lists])
def test_gaussian_score_accepts_right_answers(fn, capsys):
    checks.check_gaussian_score(fn)
    assert "passed" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("fn", "hint"),
    [
        (score_sigma_not_var, "not by sigma"),
        (score_flipped, "sign is flipped"),
        (score_no_minus_one, "lacks the -1"),
        (score_in_sigma, "derivative in sigma"),
    ],
)
def test_gaussian_score_hints(fn, hint):
    with pytest.raises(AssertionError, match=hint):
        checks.check_gaussian_score(fn)


# ------------------------------------------------------------ Exercise 7.3
def _gae(
    r, v, nv, term, trunc, g, lam, *, boot_trunc=True, stop_trunc=True, lam_on=True
):
    r, v, nv = (np.asarray(x, float) for x in (r, v, nv))
    term, trunc = np.asarray(term, bool), np.asarray(trunc, bool)
    no_boot = term | (trunc & ~boot_trunc)
    stop = term | (trunc & stop_trunc)
    A, running = np.zeros_like(r), 0.0
    for t in range(len(r) - 1, -1, -1):
        delta = r[t] + g * (0.0 if no_boot[t] else nv[t]) - v[t]
        running = delta + g * (lam if lam_on else 1.0) * (0.0 if stop[t] else running)
        A[t] = running
    return A


def gae_right(r, v, nv, term, trunc, g, lam):
    return _gae(r, v, nv, term, trunc, g, lam)


def gae_right_list(r, v, nv, term, trunc, g, lam):
    out, running = [], 0.0
    for t in reversed(range(len(r))):
        boot = 0.0 if term[t] else g * nv[t]
        running = (
            r[t] + boot - v[t] + (0.0 if term[t] or trunc[t] else g * lam * running)
        )
        out.insert(0, running)
    return out


def gae_trunc_as_term(r, v, nv, term, trunc, g, lam):
    return _gae(r, v, nv, term, trunc, g, lam, boot_trunc=False)


def gae_leaks(r, v, nv, term, trunc, g, lam):
    return _gae(r, v, nv, term, trunc, g, lam, stop_trunc=False)


def gae_no_lam(r, v, nv, term, trunc, g, lam):
    return _gae(r, v, nv, term, trunc, g, lam, lam_on=False)


@pytest.mark.parametrize("fn", [gae_right, gae_right_list])
def test_gae_truncation_accepts_right_answers(fn, capsys):
    checks.check_gae_truncation(fn)
    assert "passed" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("fn", "hint"),
    [
        (gae_trunc_as_term, "not a termination"),
        (gae_leaks, "leaks across the time limit"),
        (gae_no_lam, "gamma \\* lam"),
    ],
)
def test_gae_truncation_hints(fn, hint):
    with pytest.raises(AssertionError, match=hint):
        checks.check_gae_truncation(fn)


def test_checkers_are_exported():
    from rlbook import checks as all_checks

    for name in checks.__all__:
        assert getattr(all_checks, name) is getattr(checks, name)
