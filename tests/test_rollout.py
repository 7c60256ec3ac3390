"""Tests of rlbook.rollout: episode returns and lengths, time limits, seeding, and the
mean return of a known policy against its exact value."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from rlbook.dp import value_iteration
from rlbook.mdp import TabularMDP
from rlbook.rollout import DEFAULT_MAX_STEPS, PolicyAgent, evaluate, run_episode
from rlbook.tabular import expected_return_within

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
