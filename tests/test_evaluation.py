"""The evaluation protocol: disjoint seeds, counted steps, one definition of solved."""

import gymnasium as gym
import numpy as np
import pytest

from rlbook.evaluation import (
    CHECK_SEED,
    EVAL_SEED,
    MAX_CHECKS,
    MAX_RUN_SEED,
    SOLVED_EPISODES,
    SOLVED_RETURN,
    Evaluation,
    check_seeds,
    eval_seeds,
    evaluate_greedy,
)
from rlbook.pg import gae
from rlbook.rollout import PolicyAgent


def test_solved_is_475_over_100():
    assert (SOLVED_RETURN, SOLVED_EPISODES) == (475.0, 100)
    ok = Evaluation(np.full(100, 475.0), np.full(100, 475))
    assert ok.solved()
    assert not Evaluation(np.full(99, 500.0), np.full(99, 500)).solved()
    assert not Evaluation(np.full(100, 474.9), np.full(100, 474)).solved()


@pytest.mark.parametrize("seed", [0, 1, 9, MAX_RUN_SEED - 1])
def test_check_and_eval_seeds_are_disjoint(seed):
    checks = [set(check_seeds(seed, k)) for k in (0, 1, MAX_CHECKS - 1)]
    assert not checks[0] & checks[1] and not checks[1] & checks[2]
    final = set(eval_seeds(seed))
    assert all(not c & final for c in checks)
    assert min(min(c) for c in checks) >= CHECK_SEED  # training seeds lie below
    assert min(final) >= EVAL_SEED > max(max(c) for c in checks)


def test_runs_do_not_share_seeds():
    a = set(check_seeds(0, MAX_CHECKS - 1)) | set(eval_seeds(0))
    b = set(check_seeds(1, 0)) | set(eval_seeds(1))
    assert not a & b


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: check_seeds(MAX_RUN_SEED, 0), "seed must be below"),
        (lambda: check_seeds(0, -1), "k must be"),
        (lambda: check_seeds(0, MAX_CHECKS), "k must be"),
        (lambda: check_seeds(0, 0, 0), "episodes must be"),
        (lambda: eval_seeds(-1), "seed must be"),
        (lambda: eval_seeds(0, 2.0), "episodes must be"),
    ],
)
def test_bad_seed_requests(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_evaluate_greedy_counts_every_step():
    env = gym.make("FrozenLake-v1", is_slippery=False)
    path = PolicyAgent([2, 2, 1, 0, 1, 0, 1, 0, 2, 2, 1, 0, 0, 2, 2, 0])
    ev = evaluate_greedy(path, env, eval_seeds(3, 4))
    assert ev.returns.tolist() == [1.0] * 4 and ev.lengths.tolist() == [6] * 4
    assert ev.steps == 24 and ev.episodes == 4
    with pytest.raises(ValueError, match="at least one"):
        evaluate_greedy(path, env, [])


def test_gae_truncation_inside_a_batch_does_not_leak():
    # two episodes concatenated: the first cut by a time limit after step 1
    r = np.array([1.0, 1.0, 5.0])
    v = np.zeros(3)
    v_next = np.array([0.0, 2.0, 0.0])
    trunc = np.array([False, True, False])
    A = gae(r, v, v_next, np.array([False, False, True]), 0.9, 0.8, truncated=trunc)
    # episode 1 bootstraps from V = 2 at its cut and sees nothing of episode 2
    assert A[1] == pytest.approx(1.0 + 0.9 * 2.0)
    assert A[0] == pytest.approx(1.0 + 0.9 * 0.8 * A[1])
    assert A[2] == pytest.approx(5.0)
    # without the flag the second episode's reward leaks into the first
    leak = gae(r, v, v_next, np.array([False, False, True]), 0.9, 0.8)
    assert leak[1] != pytest.approx(A[1])
    with pytest.raises(ValueError, match="truncated must be"):
        gae(r, v, v_next, True, 0.9, 0.8, truncated=[0, 1, 0])
