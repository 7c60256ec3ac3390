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


# ------------------------------------------------------------------ the check


class _Const:
    """A policy that always pushes the same way."""

    def __init__(self, action):
        self.action = action

    def greedy_action(self, state):
        return self.action


def test_solved_check_gives_up_once_out_of_reach_with_the_same_verdict():
    from rlbook.evaluation import return_bound, solved_check

    env = gym.make("CartPole-v1")
    assert (
        return_bound(env) == 500.0 and return_bound(gym.make("FrozenLake-v1")) is None
    )
    seeds = check_seeds(0, 0)
    early = solved_check(_Const(0), env, seeds, max_return=500.0)
    full = solved_check(_Const(0), env, seeds)  # no bound: plays every seed
    assert full.episodes == 100 and early.episodes < 10
    assert early.solved() == full.solved() is False
    assert full.steps == evaluate_greedy(_Const(0), env, seeds).steps


def test_solved_check_passes_a_policy_whose_mean_reaches_the_score():
    from rlbook.evaluation import solved_check

    env = gym.make("CartPole-v1")
    seeds = check_seeds(0, 0, 5)
    lengths = evaluate_greedy(_Const(1), env, seeds).lengths
    ev = solved_check(_Const(1), env, seeds, float(lengths.mean()), max_return=500.0)
    assert ev.episodes == 5 and ev.solved(float(lengths.mean()), 5)


# ------------------------------------------------------------------ intervals


def test_iqm_and_bootstrap_interval():
    from rlbook.evaluation import bootstrap_interval, iqm

    assert iqm([1.0, 2.0, 3.0, 4.0, 100.0, 5.0, 6.0, 7.0]) == 4.5
    x = np.random.default_rng(0).normal(10.0, 1.0, size=200)
    for stat in ("median", "mean", "iqm"):
        point, lo, hi = bootstrap_interval(x, stat)
        assert lo < point < hi and hi - lo < 0.6  # about 4 standard errors wide
    assert bootstrap_interval(x) == bootstrap_interval(x)  # seeded
    assert bootstrap_interval([3.0] * 5) == (3.0, 3.0, 3.0)
    # coverage: the 95% interval of the mean holds the true mean about 95% of the time
    rng = np.random.default_rng(1)
    hits = sum(
        lo <= 0.0 <= hi
        for lo, hi in (
            bootstrap_interval(rng.normal(size=30), "mean", resamples=2000, seed=i)[1:]
            for i in range(200)
        )
    )
    assert 175 <= hits <= 199


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: __import__("rlbook.evaluation").evaluation.iqm([]), "values must be"),
        (
            lambda: __import__("rlbook.evaluation").evaluation.bootstrap_interval(
                [1.0, np.nan]
            ),
            "values must be",
        ),
        (
            lambda: __import__("rlbook.evaluation").evaluation.bootstrap_interval(
                [1.0], "mode"
            ),
            "statistic must be",
        ),
        (
            lambda: __import__("rlbook.evaluation").evaluation.bootstrap_interval(
                [1.0], level=1.0
            ),
            "level must lie",
        ),
    ],
)
def test_interval_errors(call, match):
    with pytest.raises(ValueError, match=match):
        call()


# ------------------------------------------------------------------ two views


def test_two_views_counts_every_step():
    from rlbook.dqn import DQNConfig, train_dqn
    from rlbook.evaluation import RUN_COLUMNS, two_views

    cfg = DQNConfig(total_steps=1500, learning_starts=500, early_stop_every=500)
    cfg = __import__("dataclasses").replace(cfg, early_stop_return=10.0)

    def train(on_solved):
        return train_dqn(gym.make("CartPole-v1"), cfg, seed=6, on_solved=on_solved)

    row, run = two_views(train, lambda: gym.make("CartPole-v1"), 6)
    assert set(row) == set(RUN_COLUMNS) - {"variant"}
    assert row["stopped"] and row["held_out"]
    a = run.history.attrs
    assert row["env_steps"] == a["stop_env_steps"] < row["final_env_steps"] == 1500
    assert row["check_steps"] == a["stop_eval_steps"] == a["eval_steps"]
    assert row["total_env_steps"] == row["env_steps"] + row["eval_steps"]
    assert row["eval_steps"] == row["check_steps"] + round(
        100 * row["stop_eval_return"]
    )
    assert row["final_total_env_steps"] == 1500 + row["final_eval_steps"]


# ------------------------------------------------------------------ lockstep
def _sequential(agent, env, seeds, score=None, max_return=None, max_steps=None):
    """The protocol as written: one episode after another on ``env`` through all
    its wrappers, giving up after the first episode that puts the mean out of
    reach. The truth the lockstep evaluation must reproduce."""
    from rlbook.rollout import run_episode

    seeds = list(seeds)
    returns, lengths = [], []
    for i, s in enumerate(seeds):
        res = run_episode(agent, env, s, True, max_steps)
        returns.append(res.episode_return)
        lengths.append(res.length)
        left = len(seeds) - i - 1
        need = None if score is None else score * len(seeds)
        if max_return is not None and sum(returns) + left * max_return < need:
            break
    return returns, lengths


class _Batched:
    """A linear threshold controller on CartPole with a batched greedy action
    (counted), so the lockstep path runs."""

    def __init__(self, w, bad_episode_state=None):
        self.w = np.asarray(w, dtype=float)
        self.batches = 0
        self.bad = bad_episode_state

    def greedy_action(self, s):
        if self.bad is not None and float(s[0]) == self.bad:
            return 7  # not an action of CartPole
        return int(float(np.dot(s, self.w)) > 0)

    def greedy_actions(self, states):
        self.batches += 1
        return [self.greedy_action(s) for s in states]


def _agents():
    from rlbook.pg import LinearSoftmaxPolicy, MLPSoftmaxPolicy, PolicyGradientAgent

    out = [_Batched([0.0, 0.0, 1.0, 0.0])]
    out.append(_Batched([0.1, 0.5, 1.0, 0.5]))  # balances to the limit mostly
    for scale in (0.0, 1.0, 3.0):  # 0: every logit ties; the others: varied returns
        pi = LinearSoftmaxPolicy(4, 2, init_scale=scale, rng=np.random.default_rng(3))
        out.append(PolicyGradientAgent(pi, seed=0))
    pi = LinearSoftmaxPolicy(4, 2)
    pi.params["W"][:] = [[0.0, 0.1], [0.0, 0.6], [0.0, 1.0], [0.0, 0.5]]
    out.append(PolicyGradientAgent(pi, seed=0))
    mlp = MLPSoftmaxPolicy(4, 2, hidden=(8,), rng=np.random.default_rng(1))
    out.append(PolicyGradientAgent(mlp, seed=0))

    class OneByOne:  # no batch: one episode after another, past the wrappers
        greedy_action = out[1].greedy_action

    out.append(OneByOne())
    return out


@pytest.mark.parametrize("k", range(8))
def test_lockstep_evaluation_is_the_sequential_protocol(k):
    from rlbook.evaluation import solved_check

    agent = _agents()[k]
    env = gym.make("CartPole-v1")
    seeds = check_seeds(1, 2, 16)
    full = _sequential(agent, gym.make("CartPole-v1"), seeds)
    ev = evaluate_greedy(agent, env, seeds)
    assert ev.returns.tolist() == full[0] and ev.lengths.tolist() == full[1]
    capped = _sequential(agent, gym.make("CartPole-v1"), seeds[:20], max_steps=37)
    ev = evaluate_greedy(agent, env, seeds[:20], max_steps=37)
    assert (ev.returns.tolist(), ev.lengths.tolist()) == capped
    # give-up points from hopeless to just reachable (episodes depend on their
    # seed only, so the sequential check plays a prefix of ``full``)
    for score in (10.0, 300.0, 450.0, float(np.mean(full[0])), 500.0):
        n = next(
            (
                i + 1
                for i in range(len(seeds))
                if sum(full[0][: i + 1]) + (len(seeds) - i - 1) * 500.0
                < score * len(seeds)
            ),
            len(seeds),
        )
        want = (full[0][:n], full[1][:n])
        if score == 300.0:  # and once played as written
            assert want == _sequential(agent, gym.make("CartPole-v1"), seeds, 300, 500)
        ev = solved_check(agent, env, seeds, score, max_return=500.0)
        assert (ev.returns.tolist(), ev.lengths.tolist()) == want
        assert ev.steps == sum(want[1])  # the steps of those episodes, no more
        assert ev.solved(score, len(seeds)) == (np.mean(full[0]) >= score)
    if isinstance(agent, _Batched):
        assert agent.batches > 0  # the lockstep path was the one tested


def test_lockstep_raises_an_episode_error_only_when_its_turn_comes():
    from rlbook.evaluation import solved_check

    env = gym.make("CartPole-v1")
    seeds = check_seeds(0, 0, 30)
    first = [float(env.reset(seed=s)[0][0]) for s in seeds]
    # episode 12 chooses an invalid action at its first step
    agent = _Batched([0.0, 0.0, 1.0, 0.0], bad_episode_state=first[12])
    quick = _sequential(agent, gym.make("CartPole-v1"), seeds, 400.0, 500.0)
    assert len(quick[0]) < 12  # the sequential check gives up before episode 12
    ev = solved_check(agent, env, seeds, 400.0, max_return=500.0)
    assert (ev.returns.tolist(), ev.lengths.tolist()) == quick
    with pytest.raises(ValueError, match=r"action 7 .*step 0\)"):
        _sequential(agent, gym.make("CartPole-v1"), seeds)
    with pytest.raises(ValueError, match=r"action 7 .*step 0\)"):
        evaluate_greedy(agent, env, seeds)


def test_lockstep_leaves_the_callers_env_and_other_envs_alone():
    from rlbook.evaluation import _lockstep_ok

    agent = _agents()[0]
    assert _lockstep_ok(agent, gym.make("CartPole-v1"))
    assert not _lockstep_ok(_Const(0), gym.make("CartPole-v1"))  # no batch
    wrapped = gym.wrappers.TransformReward(gym.make("CartPole-v1"), lambda r: r)
    assert not _lockstep_ok(agent, wrapped)
    env = gym.make("CartPole-v1")
    before = env.unwrapped.action_space.contains
    evaluate_greedy(agent, env, eval_seeds(0, 5))
    assert env.unwrapped.action_space.contains == before
