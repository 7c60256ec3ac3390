"""Tests of rlbook.rollout: episode returns and lengths, time limits, seeding, and the
mean return of a known policy against its exact value."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from rlbook.dp import expected_return_within, value_iteration
from rlbook.mdp import TabularMDP
from rlbook.rollout import DEFAULT_MAX_STEPS, PolicyAgent, evaluate, run_episode

# deterministic 4x4 FrozenLake: RIGHT, RIGHT, DOWN, DOWN, DOWN, RIGHT reaches the goal
GOAL_PATH = [2, 2, 1, 0, 1, 0, 1, 0, 2, 2, 1, 0, 0, 2, 2, 0]


class Recorder(gym.Wrapper):
    """Remembers the seeds passed to reset."""

    def __init__(self, env):
        super().__init__(env)
        self.seeds = []

    def reset(self, *, seed=None, options=None):
        self.seeds.append(seed)
        return self.env.reset(seed=seed, options=options)


class CountingAgent:
    """Only choose_action (always 0), counting calls."""

    def __init__(self):
        self.calls = 0

    def choose_action(self, state):
        self.calls += 1
        return 0


def test_run_episode_reaches_goal():
    env = gym.make("FrozenLake-v1", is_slippery=False)
    res = run_episode(PolicyAgent(GOAL_PATH), env, seed=0, record_states=True)
    assert res.episode_return == 1.0
    assert res.length == 6
    assert res.terminated and not res.truncated
    assert res.states == [0, 1, 2, 6, 10, 14, 15]
    assert run_episode(PolicyAgent(GOAL_PATH), env, seed=0).states is None


def test_run_episode_uses_env_time_limit():
    env = gym.make("FrozenLake-v1", is_slippery=False)  # TimeLimit of 100
    res = run_episode(PolicyAgent([0] * 16), env, seed=0)  # LEFT forever in state 0
    assert (res.length, res.truncated, res.terminated) == (100, True, False)


@pytest.mark.parametrize("max_steps", [1, 7])
def test_run_episode_max_steps_truncates(max_steps):
    env = gym.make("CliffWalking-v1")
    res = run_episode(PolicyAgent([0] * 48), env, seed=0, max_steps=max_steps)
    assert res.length == max_steps and res.truncated
    assert res.episode_return == -max_steps  # UP from the start costs -1 per step


def test_run_episode_default_cap_without_time_limit():
    env = gym.make("CliffWalking-v1")  # no TimeLimit
    res = run_episode(PolicyAgent([3] * 48), env, seed=0)  # LEFT into the wall
    assert res.length == DEFAULT_MAX_STEPS and res.truncated


def test_run_episode_greedy_false_uses_choose_action():
    agent = CountingAgent()
    env = gym.make("FrozenLake-v1", is_slippery=False)
    res = run_episode(agent, env, seed=0, greedy=False, max_steps=5)
    assert agent.calls == res.length == 5
    with pytest.raises(ValueError, match=r"agent must have a greedy_action"):
        run_episode(agent, env, seed=0)


def test_evaluate_seeds_episode_i_with_seed_plus_i():
    env = Recorder(gym.make("FrozenLake-v1"))
    evaluate(PolicyAgent(GOAL_PATH), env, episodes=4, seed=10)
    assert env.seeds == [10, 11, 12, 13]


def test_evaluate_is_reproducible_and_depends_on_seed():
    env = gym.make("FrozenLake-v1")
    agent = PolicyAgent(GOAL_PATH)
    a = [evaluate(agent, env, episodes=200, seed=s) for s in (0, 0, 1)]
    assert a[0] == a[1]
    lengths = [run_episode(agent, env, seed=s).length for s in range(20)]
    assert len(set(lengths)) > 1  # slippery: different seeds, different episodes


def test_evaluate_matches_exact_success_probability():
    """DP optimum on slippery FrozenLake: the mean of 2000 episodes lies within 5
    standard errors of the exact success probability within the 100-step limit."""
    env = gym.make("FrozenLake-v1")
    mdp = TabularMDP.from_gymnasium(env, gamma=0.99)
    policy = value_iteration(mdp).policy
    p = expected_return_within(mdp, policy, start=0, horizon=100)
    got = evaluate(PolicyAgent(policy), env, episodes=2000, seed=0)
    assert abs(got - p) < 5 * np.sqrt(p * (1 - p) / 2000)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"episodes": 0}, r"episodes must be an integer >= 1, got 0"),
        ({"episodes": 2.0}, r"episodes must be an integer"),
        ({"seed": -1}, r"seed must be an int >= 0"),
        ({"max_steps": 0}, r"max_steps must be an integer >= 1"),
    ],
)
def test_evaluate_errors(kwargs, match):
    env = gym.make("FrozenLake-v1")
    with pytest.raises(ValueError, match=match):
        evaluate(PolicyAgent(GOAL_PATH), env, **kwargs)


def test_evaluate_needs_greedy_action():
    with pytest.raises(ValueError, match=r"agent must have a greedy_action"):
        evaluate(object(), gym.make("FrozenLake-v1"))


@pytest.mark.parametrize("policy", [[9] * 16, [-1] * 16])
def test_run_episode_rejects_actions_outside_the_action_space(policy):
    """Gymnasium itself would fail with a bare KeyError (9) or silently move (-1)."""
    env = gym.make("FrozenLake-v1")
    agent = PolicyAgent.__new__(PolicyAgent)  # bypass PolicyAgent's own check
    agent._list = policy
    match = rf"the agent's action {policy[0]} \(state 0, step 0\) is not in "
    with pytest.raises(ValueError, match=match + r"env.action_space Discrete\(4\)"):
        evaluate(agent, env)


def test_run_episode_accepts_numpy_integer_actions():
    class NumpyAgent:
        def greedy_action(self, state):
            return np.int64(GOAL_PATH[state])

    env = gym.make("FrozenLake-v1", is_slippery=False)
    assert run_episode(NumpyAgent(), env, seed=0).episode_return == 1.0


def test_evaluate_rejects_out_of_range_policy_agent():
    with pytest.raises(ValueError, match=r"action 9 .* not in env.action_space"):
        evaluate(PolicyAgent([9] * 16), gym.make("FrozenLake-v1"))


# ------------------------------------------------------------ training results
def test_make_history_columns_and_steps():
    from rlbook.rollout import HISTORY_COLUMNS, make_history

    h = make_history([1.0, 2.0, 3.0], [4, 5, 6], [True, False, True], loss=[0, 1, 2])
    assert tuple(h.columns) == (*HISTORY_COLUMNS, "loss")
    assert h["step"].tolist() == [4, 9, 15]
    assert h["episode"].tolist() == [0, 1, 2]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"returns": [1.0]}, "returns has 1 entries but lengths has 2"),
        ({"lengths": [1, -1]}, "lengths must be >= 0"),
        ({"step": [1, 2]}, "extra column 'step' clashes"),
    ],
)
def test_make_history_errors(kwargs, match):
    from rlbook.rollout import make_history

    args = {"returns": [1.0, 2.0], "lengths": [1, 2], "terminated": [True, True]}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        make_history(**args)


def test_training_run_needs_the_shared_columns():
    import pandas as pd

    from rlbook.rollout import TrainingRun

    with pytest.raises(ValueError, match="history lacks the column"):
        TrainingRun(None, pd.DataFrame({"episode": [0], "return": [1.0]}))


def test_train_seeds_any_learner_and_errors():
    import gymnasium as gym

    from rlbook.rollout import train_seeds
    from rlbook.tabular import QLearningAgent, train

    res = train_seeds(
        train,
        lambda: gym.make("CliffWalking-v1"),
        [3, 4],
        agent=lambda s: QLearningAgent(48, 4, alpha=0.5, gamma=1.0, seed=s),
        episodes=3,
    )
    assert res.seeds == (3, 4)
    assert res.history["seed"].tolist() == [3, 3, 3, 4, 4, 4]
    again = train(
        gym.make("CliffWalking-v1"),
        QLearningAgent(48, 4, alpha=0.5, gamma=1.0, seed=4),
        3,
        seed=4,
    )
    assert res.runs[1].history.equals(again.history)  # run i is seed i's train()
    with pytest.raises(ValueError, match="seeds must be distinct"):
        train_seeds(train, None, [1, 1])
    with pytest.raises(ValueError, match="at least one seed"):
        train_seeds(train, None, [])
    with pytest.raises(ValueError, match="must return a TrainingRun"):
        train_seeds(lambda env, seed: 1, lambda: None, [0])


# ------------------------------------------------------------------ FastStep
def _paired_steps(make, steps, seed=0):
    """Step ``make()`` through its wrappers and through FastStep side by side
    with the same random actions; every result must be identical."""
    from rlbook.rollout import FastStep

    slow, fast = make(), FastStep(make())
    assert fast.fast
    rng = np.random.default_rng(seed)
    flags = []
    o1, _ = slow.reset(seed=seed)
    o2, _ = fast.reset(seed=seed)
    for _ in range(steps):
        a = int(rng.integers(2))
        r1, r2 = slow.step(a), fast.step(a)
        assert np.array_equal(r1[0], r2[0]) and r1[0].dtype == r2[0].dtype
        assert r1[1:4] == r2[1:4] and r1[4] == r2[4]
        flags.append(r1[2:4])
        if r1[2] or r1[3]:
            s = int(rng.integers(1000))
            assert np.array_equal(slow.reset(seed=s)[0], fast.reset(seed=s)[0])
    return flags


def test_fast_step_matches_the_wrapped_env_across_truncation():
    # a short time limit so that thousands of steps cross many truncations
    flags = _paired_steps(lambda: gym.make("CartPole-v1", max_episode_steps=12), 5000)
    assert sum(tr and not te for te, tr in flags) > 100  # truncations happened
    assert sum(te for te, tr in flags) > 30  # and terminations


def test_fast_step_truncates_as_time_limit_does_when_the_last_step_terminates():
    from rlbook.rollout import FastStep

    env = gym.make("CartPole-v1")
    env.reset(seed=3)
    k = 1
    while not env.step(0)[2]:  # pushing left: the pole falls at step k
        k += 1
    for wrapped in (gym.make("CartPole-v1", max_episode_steps=k),):
        fast = FastStep(gym.make("CartPole-v1", max_episode_steps=k))
        for e in (wrapped, fast):
            e.reset(seed=3)
            last = [e.step(0) for _ in range(k)][-1]
            assert last[2:4] == (True, True)  # terminated and truncated, as TimeLimit
        assert fast.limit == k and fast.elapsed == k


def test_fast_step_only_skips_a_plain_gym_make_stack():
    from gymnasium.wrappers import TimeLimit

    from rlbook.rollout import FastStep, fast_step

    plain = gym.make("CartPole-v1")
    step, limit = fast_step(plain)
    assert step == plain.unwrapped.step and limit == 500
    assert FastStep(plain.unwrapped).fast and FastStep(plain.unwrapped).limit is None

    class MyLimit(TimeLimit):  # a subclass may change what step does
        pass

    others = [
        Recorder(gym.make("CartPole-v1")),
        gym.wrappers.TransformReward(gym.make("CartPole-v1"), lambda r: 2 * r),
        TimeLimit(gym.make("CartPole-v1"), 10),  # two time limits
        MyLimit(gym.make("CartPole-v1").unwrapped, 10),
    ]
    for env in others:
        f = FastStep(env)
        assert not f.fast and f.limit is None and f._step == env.step
        assert fast_step(env) == (env.step, None)
    # the other path truncates through the env's own wrappers: the outer limit
    f = FastStep(others[2])
    f.reset(seed=0)
    assert [f.step(i % 2)[3] for i in range(10)] == [False] * 9 + [True]


def test_fast_step_reward_wrapper_goes_through_the_stack():
    from rlbook.rollout import FastStep

    f = FastStep(gym.wrappers.TransformReward(gym.make("CartPole-v1"), lambda r: 2 * r))
    f.reset(seed=0)
    assert f.step(0)[1] == 2.0
