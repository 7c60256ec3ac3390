"""Tests of rlbook.tabular: updates against hand-computed values, terminal and
truncation handling, ε-greedy frequencies, seeding, and convergence to Q* on a chain."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest
from gymnasium import spaces
from hypothesis import given, settings
from hypothesis import strategies as st

from rlbook.dp import value_iteration
from rlbook.mdp import TabularMDP
from rlbook.rollout import TrainingRun, train_seeds
from rlbook.tabular import (
    RANDOM_WALK_VALUES,
    ConstantSchedule,
    DoubleQLearningAgent,
    ExpectedSarsaAgent,
    ExponentialSchedule,
    FastToyTextEnv,
    LinearSchedule,
    PolicyAgent,
    QLearningAgent,
    SarsaAgent,
    epsilon_greedy,
    epsilon_greedy_probs,
    maximization_bias,
    random_walk_prediction,
    train,
)

AGENTS = [QLearningAgent, SarsaAgent, ExpectedSarsaAgent]


class MDPEnv(gym.Env):
    """A Gymnasium env that samples a TabularMDP (start state 0)."""

    def __init__(self, mdp: TabularMDP, start: int = 0) -> None:
        self.mdp = mdp
        self.start = start
        self.observation_space = spaces.Discrete(mdp.n_states)
        self.action_space = spaces.Discrete(mdp.n_actions)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.s = self.start
        return self.s, {}

    def step(self, action):
        s2, r, term = self.mdp.sample_step(self.s, int(action), self.np_random)
        self.s = s2
        return s2, r, term, False, {}


def chain_mdp(gamma: float = 0.9) -> TabularMDP:
    """5-state deterministic chain: action 0 left, 1 right; entering state 4 pays 1
    and ends the episode; every other step costs 0.1."""
    S, A = 5, 2
    P = np.zeros((S, A, S))
    R = np.full((S, A), -0.1)
    for s in range(S):
        P[s, 0, max(s - 1, 0)] = 1.0
        P[s, 1, min(s + 1, S - 1)] = 1.0
    R[3, 1] = 1.0
    R[4] = 0.0
    terminal = np.zeros(S, dtype=bool)
    terminal[4] = True
    return TabularMDP(P, R, gamma, terminal=terminal)


# ------------------------------------------------------------- updates
def _q(rows):
    return np.array(rows, dtype=float)


@pytest.mark.parametrize(
    "q_next, reward, gamma, alpha, epsilon, expected",
    [
        # Q-learning: q + alpha * (r + gamma * max q_next - q), q = Q[0, 1] = 2
        ([1.0, 3.0], 1.0, 0.9, 0.5, 0.1, 2 + 0.5 * (1 + 0.9 * 3 - 2)),
        ([-1.0, -5.0], 0.0, 0.5, 0.1, 0.3, 2 + 0.1 * (0 + 0.5 * -1 - 2)),
        ([4.0, 4.0], -2.0, 1.0, 1.0, 0.0, -2 + 4.0),
    ],
)
def test_q_learning_update_by_hand(q_next, reward, gamma, alpha, epsilon, expected):
    agent = QLearningAgent(3, 2, alpha=alpha, gamma=gamma, epsilon=epsilon)
    agent.q_table[:] = _q([[0.0, 2.0], q_next, [9.0, 9.0]])
    delta = agent.update(0, 1, reward, 1)
    assert agent.q_table[0, 1] == pytest.approx(expected)
    assert delta == pytest.approx(reward + gamma * max(q_next) - 2.0)
    assert agent.q_table[1].tolist() == q_next  # nothing else changes
    assert agent.q_table[0, 0] == 0.0


def test_seed_example_gives_one():
    """The source text's 5-state example: Q[0, 1] = 0.1 * 10 = 1 after one update."""
    agent = QLearningAgent(n_states=5, n_actions=2)
    agent.update(0, 1, 10, 3)
    expected = np.zeros((5, 2))
    expected[0, 1] = 1.0
    np.testing.assert_allclose(agent.q_table, expected)


@pytest.mark.parametrize(
    "next_action, expected",
    [(0, 2 + 0.5 * (1 + 0.9 * 1 - 2)), (1, 2 + 0.5 * (1 + 0.9 * 3 - 2))],
)
def test_sarsa_update_uses_next_action(next_action, expected):
    agent = SarsaAgent(3, 2, alpha=0.5, gamma=0.9)
    agent.q_table[:] = _q([[0.0, 2.0], [1.0, 3.0], [0.0, 0.0]])
    agent.update(0, 1, 1.0, 1, next_action)
    assert agent.q_table[0, 1] == pytest.approx(expected)


@pytest.mark.parametrize(
    "q_next, epsilon, expected_value",
    [
        # pi = (eps/2, 1 - eps/2) on a unique best action 1
        ([1.0, 3.0], 0.2, 0.1 * 1 + 0.9 * 3),
        # ties share 1 - eps: pi = (eps/3 + (1-eps)/2, same, eps/3)
        ([2.0, 2.0, -4.0], 0.3, 2 * (0.1 + 0.35) * 2 + 0.1 * -4),
        ([1.0, 3.0], 0.0, 3.0),  # epsilon = 0: Q-learning's max
        ([1.0, 3.0], 1.0, 2.0),  # epsilon = 1: the plain mean
    ],
)
def test_expected_sarsa_update_by_hand(q_next, epsilon, expected_value):
    n = len(q_next)
    agent = ExpectedSarsaAgent(2, n, alpha=0.5, gamma=0.8, epsilon=epsilon)
    agent.q_table[1] = q_next
    agent.q_table[0, 0] = 1.0
    agent.update(0, 0, -1.0, 1)
    assert agent.q_table[0, 0] == pytest.approx(
        1 + 0.5 * (-1 + 0.8 * expected_value - 1)
    )


@pytest.mark.parametrize("cls", AGENTS)
def test_terminal_transition_does_not_bootstrap(cls):
    agent = cls(2, 2, alpha=0.5, gamma=0.9, epsilon=0.1)
    agent.q_table[1] = [100.0, 100.0]  # would dominate any bootstrapped target
    args = (0, 1, 3.0, 1) + ((None,) if cls is SarsaAgent else ())
    delta = agent.update(*args, done=True)
    assert delta == pytest.approx(3.0)
    assert agent.q_table[0, 1] == pytest.approx(1.5)


@pytest.mark.parametrize("cls", AGENTS)
def test_non_terminal_transition_bootstraps(cls):
    agent = cls(2, 2, alpha=1.0, gamma=0.5, epsilon=0.0)
    agent.q_table[1] = [4.0, 4.0]
    args = (0, 1, 1.0, 1) + ((0,) if cls is SarsaAgent else ())
    agent.update(*args)
    assert agent.q_table[0, 1] == pytest.approx(1.0 + 0.5 * 4.0)


# ------------------------------------------------------------- ε-greedy
def _freq(draw, n_actions, n=20_000):
    counts = np.bincount([draw() for _ in range(n)], minlength=n_actions)
    return counts / n


@pytest.mark.parametrize(
    "q_row, epsilon",
    [
        ([0.0, 1.0, 0.5], 0.0),
        ([0.0, 1.0, 0.5], 0.3),
        ([2.0, 2.0, 0.0, 2.0], 0.0),  # three tied best actions
        ([2.0, 2.0, 0.0, 1.0], 0.5),
        ([0.0, 0.0], 1.0),
    ],
)
@pytest.mark.parametrize("which", ["function", "agent"])
def test_epsilon_greedy_frequencies(q_row, epsilon, which):
    """Frequencies within 5 standard errors of eps/A + (1-eps)[best]/#best."""
    A = len(q_row)
    want = np.full(A, epsilon / A)
    best = np.flatnonzero(np.array(q_row) == max(q_row))
    want[best] += (1 - epsilon) / best.size
    if which == "function":
        rng = np.random.default_rng(1)
        got = _freq(lambda: epsilon_greedy(q_row, epsilon, rng), A)
    else:
        agent = QLearningAgent(1, A, epsilon=epsilon, seed=1)
        agent.q_table[0] = q_row
        got = _freq(lambda: agent.choose_action(0), A)
    se = np.sqrt(want * (1 - want) / 20_000)
    assert np.all(np.abs(got - want) <= 5 * se + 1e-12), (got, want)
    np.testing.assert_allclose(epsilon_greedy_probs(q_row, epsilon), want)


def test_epsilon_greedy_returns_python_int():
    a = epsilon_greedy(np.zeros(3), 0.5, np.random.default_rng(0))
    assert type(a) is int


def test_greedy_action_lowest_index_on_ties_and_no_randomness():
    agent = QLearningAgent(2, 3, seed=0)
    agent.q_table[0] = [1.0, 5.0, 5.0]
    before = agent.rng.bit_generator.state
    assert [agent.greedy_action(0) for _ in range(20)] == [1] * 20
    assert agent.greedy_action(1) == 0  # all zero: lowest index
    assert agent.rng.bit_generator.state == before
    np.testing.assert_array_equal(agent.greedy_policy(), [1, 0])


def test_zero_table_explores_all_actions_when_greedy():
    """The seed's np.argmax always picks action 0 on a zero table; ours does not."""
    agent = QLearningAgent(1, 4, epsilon=0.0, seed=3)
    picks = {agent.choose_action(0) for _ in range(200)}
    assert picks == {0, 1, 2, 3}


# ------------------------------------------------------------ schedules
@pytest.mark.parametrize(
    "schedule, episode, value",
    [
        (ConstantSchedule(0.2), 0, 0.2),
        (ConstantSchedule(0.2), 1000, 0.2),
        (LinearSchedule(1.0, 0.0, steps=4), 1, 0.75),
        (LinearSchedule(1.0, 0.0, steps=4), 4, 0.0),
        (LinearSchedule(0.5, 1.0, steps=2), 9, 1.0),
        (ExponentialSchedule(0.8, 0.1, decay=0.5), 2, 0.2),
        (ExponentialSchedule(0.8, 0.1, decay=0.5), 3, 0.1),
    ],
)
def test_schedules(schedule, episode, value):
    assert schedule(episode) == pytest.approx(value)


def test_train_applies_schedule():
    env = MDPEnv(chain_mdp())
    agent = QLearningAgent(5, 2, seed=0)
    log = train(
        env, agent, 6, seed=0, epsilon=LinearSchedule(1.0, 0.5, steps=5)
    ).history
    np.testing.assert_allclose(log["epsilon"], [1.0, 0.9, 0.8, 0.7, 0.6, 0.5])
    assert agent.epsilon == pytest.approx(0.5)


# ------------------------------------------------------------ training
def test_train_log_columns_and_consistency():
    env = gym.make("CliffWalking-v1")
    agent = SarsaAgent(48, 4, alpha=0.5, gamma=1.0, epsilon=0.1, seed=0)
    run = train(env, agent, 30, seed=0)
    assert isinstance(run, TrainingRun) and run.agent is agent
    log = run.history
    assert isinstance(log, pd.DataFrame)
    assert list(log.columns) == [
        "episode",
        "step",
        "return",
        "length",
        "terminated",
        "epsilon",
    ]
    assert log["step"].tolist() == np.cumsum(log["length"]).tolist()
    assert log["episode"].tolist() == list(range(30))
    assert log["terminated"].all()
    # each step costs -1 or -100 on CliffWalking, so -100 * length <= return <= -length
    assert (log["return"] <= -log["length"]).all()
    assert (log["return"] >= -100 * log["length"]).all()
    assert np.any(agent.q_table != 0)  # it learned


@pytest.mark.parametrize("cls", AGENTS)
def test_train_is_deterministic_for_a_seed(cls):
    def run(seed):
        env = gym.make("FrozenLake-v1")
        agent = cls(16, 4, alpha=0.2, gamma=0.95, epsilon=0.2, seed=seed)
        return train(env, agent, 100, seed=seed).history, agent.q_table

    log1, q1 = run(3)
    log2, q2 = run(3)
    log3, _ = run(4)
    pd.testing.assert_frame_equal(log1, log2)
    np.testing.assert_array_equal(q1, q2)
    assert not log1["length"].equals(log3["length"])


class OneStateEnv(gym.Env):
    """One state, one action, reward 1 per step; every step terminates the episode
    when ``terminated`` is True, none ever does otherwise."""

    observation_space = spaces.Discrete(1)
    action_space = spaces.Discrete(1)

    def __init__(self, terminated=False):
        self.terminated = terminated

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return 0, {}

    def step(self, action):
        return 0, 1.0, self.terminated, False, {}


@pytest.mark.parametrize("cls", AGENTS)
@pytest.mark.parametrize("how", ["max_steps", "TimeLimit"])
def test_truncation_bootstraps(cls, how):
    """Q <- 1 + 0.5 Q with alpha = 1, one step per episode: 1, 1.5, 1.75. Treating
    truncation as termination would leave Q at 1."""
    agent = cls(1, 1, alpha=1.0, gamma=0.5, epsilon=0.0)
    if how == "max_steps":
        log = train(
            OneStateEnv(terminated=False), agent, 3, seed=0, max_steps=1
        ).history
    else:
        env = gym.wrappers.TimeLimit(OneStateEnv(terminated=False), max_episode_steps=1)
        log = train(env, agent, 3, seed=0).history
    assert agent.q_table[0, 0] == pytest.approx(1.75)
    assert not log["terminated"].any()
    assert log["length"].tolist() == [1, 1, 1]


@pytest.mark.parametrize("cls", AGENTS)
def test_train_does_not_bootstrap_after_termination(cls):
    """alpha = 1, gamma = 0.5, one terminating step per episode: the target is r = 1
    every time, so Q = 1. Bootstrapping (as if done were False) would give
    1, 1.5, 1.75 after 3 episodes."""
    agent = cls(1, 1, alpha=1.0, gamma=0.5, epsilon=0.0)
    log = train(OneStateEnv(terminated=True), agent, 3, seed=0).history
    assert agent.q_table[0, 0] == 1.0
    assert log["terminated"].all()
    assert log["length"].tolist() == [1, 1, 1]


class ActionRecorder(gym.Wrapper):
    """Remembers every action passed to step."""

    def __init__(self, env):
        super().__init__(env)
        self.actions = []

    def step(self, action):
        self.actions.append(action)
        return self.env.step(action)


class RecordingSarsa(SarsaAgent):
    """Remembers the next action of every update (what train hands to _learn)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.bootstrapped = []  # (a2, done) per update

    def _learn(self, s, a, r, s2, a2, done):
        self.bootstrapped.append((a2, done))
        return super()._learn(s, a, r, s2, a2, done)


def test_train_sarsa_takes_the_action_it_bootstrapped_on():
    """SARSA's target uses Q(s', a') for the a' it then takes: the a2 of update t is
    the action of env.step t + 1 (with epsilon = 0.5 a fresh draw would differ)."""
    env = ActionRecorder(gym.make("CliffWalking-v1"))
    agent = RecordingSarsa(48, 4, alpha=0.5, gamma=1.0, epsilon=0.5, seed=0)
    log = train(env, agent, 5, seed=0).history
    steps = int(log["length"].sum())
    assert len(env.actions) == len(agent.bootstrapped) == steps > 50
    ends = set(np.cumsum(log["length"]) - 1)  # index of each episode's last step
    for t, (a2, done) in enumerate(agent.bootstrapped):
        assert done == (t in ends)
        if not done:
            assert a2 == env.actions[t + 1], f"update {t} bootstrapped on {a2}"


def test_q_learning_converges_to_q_star_on_chain():
    """Off-policy: learning from a uniformly random behaviour policy (eps = 1) still
    converges to Q* of the optimality equation (rlbook.dp)."""
    mdp = chain_mdp(gamma=0.9)
    q_star = value_iteration(mdp, tol=1e-12).Q
    agent = QLearningAgent(5, 2, alpha=0.2, gamma=0.9, epsilon=1.0, seed=0)
    train(MDPEnv(mdp), agent, 3000, seed=0)
    live = ~mdp.terminal_mask
    np.testing.assert_allclose(agent.q_table[live], q_star[live], atol=1e-6)
    np.testing.assert_array_equal(agent.greedy_policy()[live], [1, 1, 1, 1])


def test_expected_sarsa_with_epsilon_zero_is_q_learning():
    mdp = chain_mdp()
    agents = [
        cls(5, 2, alpha=0.3, gamma=0.9, epsilon=0.0, seed=7)
        for cls in (QLearningAgent, ExpectedSarsaAgent)
    ]
    rng = np.random.default_rng(0)
    for _ in range(300):
        s, a = int(rng.integers(4)), int(rng.integers(2))
        s2, r, done = mdp.sample_step(s, a, rng)
        for agent in agents:
            agent.update(s, a, r, s2, done)
    np.testing.assert_allclose(agents[0].q_table, agents[1].q_table)


def test_cliff_q_learning_finds_the_13_step_path():
    env = gym.make("CliffWalking-v1")
    agent = QLearningAgent(48, 4, alpha=0.5, gamma=1.0, epsilon=0.1, seed=0)
    train(env, agent, 300, seed=0)
    mdp = TabularMDP.from_gymnasium(env, gamma=1.0)
    opt = value_iteration(mdp).policy
    s, steps = 36, 0
    while s != 47 and steps < 50:
        assert agent.greedy_action(s) == opt[s]
        s = int(np.argmax(mdp.P[s, agent.greedy_action(s)]))
        steps += 1
    assert steps == 13


def test_train_seeds_with_an_agent_factory():
    res = train_seeds(
        train,
        lambda: gym.make("CliffWalking-v1"),
        [10, 11, 12],
        agent=lambda seed: QLearningAgent(48, 4, alpha=0.5, gamma=1.0, seed=seed),
        episodes=4,
    )
    df = res.history
    assert df["seed"].tolist() == [10] * 4 + [11] * 4 + [12] * 4
    assert df["episode"].tolist() == list(range(4)) * 3
    assert len(res.agents) == 3 and res.agents[0] is not res.agents[1]
    np.testing.assert_allclose(
        res.curve(), df.groupby("episode")["return"].mean().to_numpy()
    )
    # run i is exactly train(env, factory(seed), seed=seed)
    alone = train(
        gym.make("CliffWalking-v1"),
        QLearningAgent(48, 4, alpha=0.5, gamma=1.0, seed=11),
        4,
        seed=11,
    )
    pd.testing.assert_frame_equal(res.runs[1].history, alone.history)


def test_policy_agent():
    agent = PolicyAgent(np.array([2, 0, 1]))
    assert [agent.greedy_action(s) for s in range(3)] == [2, 0, 1]
    assert agent.choose_action(0) == 2


# ------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"alpha": 0.0}, r"alpha must be in \(0, 1\], got 0"),
        ({"alpha": 1.5}, r"alpha must be in \(0, 1\], got 1.5"),
        ({"alpha": "big"}, r"alpha must be a number"),
        ({"gamma": 1.01}, r"gamma must be in \[0, 1\], got 1.01"),
        ({"gamma": -0.1}, r"gamma must be in \[0, 1\]"),
        ({"epsilon": -0.1}, r"epsilon must be in \[0, 1\], got -0.1"),
        ({"epsilon": 2}, r"epsilon must be in \[0, 1\], got 2"),
        ({"n_states": 0}, r"n_states must be an integer >= 1"),
        ({"n_actions": 2.5}, r"n_actions must be an integer >= 1"),
    ],
)
@pytest.mark.parametrize("cls", AGENTS)
def test_constructor_errors(cls, kwargs, match):
    args = {"n_states": 3, "n_actions": 2, **kwargs}
    with pytest.raises(ValueError, match=match):
        cls(**args)


@pytest.mark.parametrize(
    "seed, match",
    [
        (-1, r"seed must be an int >= 0 or None, got -1"),
        (1.5, r"seed must be an int >= 0 or None, got 1.5"),
        (True, r"seed must be an int >= 0 or None, got True"),
        ("0", r"seed must be an int >= 0 or None"),
    ],
)
@pytest.mark.parametrize("cls", AGENTS)
def test_constructor_seed_errors(cls, seed, match):
    with pytest.raises(ValueError, match=match):
        cls(16, 4, seed=seed)


@pytest.mark.parametrize("seed", [None, 0, np.int64(3)])
def test_constructor_accepts_seeds(seed):
    assert QLearningAgent(2, 2, seed=seed).rng is not None


def test_setting_epsilon_later_is_checked():
    agent = QLearningAgent(3, 2)
    with pytest.raises(ValueError, match=r"epsilon must be in \[0, 1\]"):
        agent.epsilon = 1.2


@pytest.mark.parametrize(
    "args, match",
    [
        ((3, 0, 1.0, 0), r"state = 3 is out of range \[0, 2\]"),
        ((-1, 0, 1.0, 0), r"state = -1 is out of range"),
        ((0, 2, 1.0, 0), r"action = 2 is out of range \[0, 1\]"),
        ((0, 0, 1.0, 5), r"next_state = 5 is out of range"),
        ((0.5, 0, 1.0, 0), r"state must be an integer"),
        ((True, 0, 1.0, 0), r"state must be an integer"),
        ((0, 0, "x", 0), r"reward must be a number"),
        ((0, 0, float("nan"), 0), r"reward must be finite"),
    ],
)
@pytest.mark.parametrize("cls", [QLearningAgent, ExpectedSarsaAgent])
def test_update_errors(cls, args, match):
    with pytest.raises(ValueError, match=match):
        cls(3, 2).update(*args)


@pytest.mark.parametrize("done", ["no", 1, 0.0, None, [True]])
@pytest.mark.parametrize("cls", AGENTS)
def test_update_done_must_be_a_bool(cls, done):
    args = (0, 0, 1.0, 1) + ((0,) if cls is SarsaAgent else ())
    agent = cls(3, 2)
    with pytest.raises(ValueError, match=r"done must be a bool, got "):
        agent.update(*args, done=done)
    assert not agent.q_table.any()  # nothing was learned


@pytest.mark.parametrize("done", [True, np.bool_(True)])
def test_update_accepts_numpy_bools(done):
    agent = QLearningAgent(2, 2, alpha=1.0)
    agent.q_table[1] = 5.0
    agent.update(0, 0, 1.0, 1, done=done)
    assert agent.q_table[0, 0] == 1.0


@pytest.mark.parametrize(
    "args, kwargs, match",
    [
        ((0, 0, 1.0, 1, None), {}, r"next_action is required unless done=True"),
        ((0, 0, 1.0, 1, 2), {}, r"next_action = 2 is out of range"),
        ((0, 3, 1.0, 1, 0), {}, r"action = 3 is out of range"),
    ],
)
def test_sarsa_update_errors(args, kwargs, match):
    with pytest.raises(ValueError, match=match):
        SarsaAgent(3, 2).update(*args, **kwargs)


@pytest.mark.parametrize("method", ["choose_action", "greedy_action"])
def test_action_selection_state_errors(method):
    with pytest.raises(ValueError, match=r"state = 7 is out of range"):
        getattr(QLearningAgent(3, 2), method)(7)


@pytest.mark.parametrize(
    "q_row, epsilon, rng, match",
    [
        ([1.0, 2.0], 1.5, np.random.default_rng(0), r"epsilon must be in \[0, 1\]"),
        ([[1.0, 2.0]], 0.1, np.random.default_rng(0), r"q_row must be a 1-D array"),
        ([], 0.1, np.random.default_rng(0), r"q_row must be a non-empty"),
        ([1.0, 2.0], 0.1, 0, r"rng must be a numpy Generator"),
        ([np.nan, 1.0], 0.0, np.random.default_rng(0), r"q_row must be finite"),
        ([1.0, np.inf], 0.5, np.random.default_rng(0), r"q_row\[1\] = inf"),
        (["a", "b"], 0.1, np.random.default_rng(0), r"q_row must be an array of"),
    ],
)
def test_epsilon_greedy_errors(q_row, epsilon, rng, match):
    with pytest.raises(ValueError, match=match):
        epsilon_greedy(q_row, epsilon, rng)


@pytest.mark.parametrize(
    "q_row, epsilon, match",
    [
        ([np.nan, 1.0], 0.1, r"q_row must be finite, got q_row\[0\] = nan"),
        ([1.0, -np.inf], 0.1, r"q_row must be finite"),
        ([], 0.1, r"q_row must be a non-empty"),
        ([1.0, 2.0], -0.5, r"epsilon must be in \[0, 1\]"),
    ],
)
def test_epsilon_greedy_probs_errors(q_row, epsilon, match):
    with pytest.raises(ValueError, match=match):
        epsilon_greedy_probs(q_row, epsilon)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: ConstantSchedule(1.5), r"value must be in \[0, 1\]"),
        (lambda: LinearSchedule(1.0, -0.1, 10), r"end must be in \[0, 1\]"),
        (lambda: LinearSchedule(1.0, 0.1, 0), r"steps must be an integer >= 1"),
        (lambda: ExponentialSchedule(2.0, 0.1, 0.9), r"start must be in \[0, 1\]"),
        (lambda: ExponentialSchedule(1.0, 0.1, 0.0), r"decay must be in \(0, 1\]"),
    ],
)
def test_schedule_errors(make, match):
    with pytest.raises(ValueError, match=match):
        make()


@pytest.mark.parametrize(
    "env, agent, kwargs, match",
    [
        (
            "FrozenLake-v1",
            QLearningAgent(48, 4),
            {},
            r"env has 16 states and 4 actions but the agent's table is 48 x 4",
        ),
        ("FrozenLake-v1", QLearningAgent(16, 4), {"episodes": 0}, r"episodes must"),
        ("FrozenLake-v1", QLearningAgent(16, 4), {"max_steps": 0}, r"max_steps must"),
        ("FrozenLake-v1", QLearningAgent(16, 4), {"seed": 1.5}, r"seed must be"),
        ("FrozenLake-v1", QLearningAgent(16, 4), {"seed": -2}, r"seed must be an int"),
        ("FrozenLake-v1", PolicyAgent([0] * 16), {}, r"agent must be a QLearningAgent"),
        ("CartPole-v1", QLearningAgent(16, 2), {}, r"env.observation_space must be"),
    ],
)
def test_train_errors(env, agent, kwargs, match):
    kwargs = {"episodes": 1, **kwargs}
    with pytest.raises(ValueError, match=match):
        train(gym.make(env), agent, **kwargs)


def test_policy_agent_errors():
    with pytest.raises(ValueError, match=r"policy must be a 1-D array of int"):
        PolicyAgent([0.5, 1.0])
    with pytest.raises(ValueError, match=r"policy\[1\] = -1 is not an action"):
        PolicyAgent([0, -1])
    with pytest.raises(ValueError, match=r"state = 3 is out of range"):
        PolicyAgent([0, 1]).greedy_action(3)


# ------------------------------------------------------------ properties
q_rows = st.lists(
    st.floats(-10, 10, allow_nan=False).map(lambda v: round(v, 1)),
    min_size=1,
    max_size=6,
)


@given(q_rows, st.floats(0, 1))
@settings(max_examples=100, deadline=None)
def test_epsilon_greedy_probs_is_a_distribution_favouring_the_best(q_row, epsilon):
    p = epsilon_greedy_probs(q_row, epsilon)
    q = np.array(q_row)
    assert p.sum() == pytest.approx(1.0)
    assert np.all(p >= epsilon / q.size - 1e-12)
    best = q == q.max()
    assert np.allclose(p[best], p[best][0])  # tied best actions share equally
    assert np.all(p[best].min() >= p.max() - 1e-12)


@given(q_rows, st.floats(-5, 5, allow_nan=False), st.floats(0, 1), st.booleans())
@settings(max_examples=100, deadline=None)
def test_expected_sarsa_target_lies_between_mean_and_max(q_row, r, epsilon, done):
    """Expected SARSA's target is a convex combination: between the plain mean of
    Q(s', .) (epsilon = 1) and its max (epsilon = 0, Q-learning)."""
    n = len(q_row)
    agent = ExpectedSarsaAgent(2, n, alpha=1.0, gamma=1.0, epsilon=epsilon)
    agent.q_table[1] = q_row
    agent.update(0, 0, r, 1, done)
    got = agent.q_table[0, 0]
    if done:
        assert got == r
    else:
        assert r + np.mean(q_row) - 1e-9 <= got <= r + max(q_row) + 1e-9


# ------------------------------------------------------ Double Q-learning
def test_double_q_update_by_hand():
    """alpha = 1: the chosen table jumps to r + gamma * other[s', argmax own[s']]."""
    agent = DoubleQLearningAgent(2, 2, alpha=1.0, gamma=0.5, seed=0)
    agent.q1[1] = [4.0, 1.0]  # q1 prefers action 0 in s' = 1 ...
    agent.q2[1] = [0.0, 8.0]  # ... which q2 values at 0
    agent.q_table[1] = (agent.q1[1] + agent.q2[1]) / 2
    coins = []
    for _ in range(20):
        before = agent.q1[0, 0], agent.q2[0, 0]
        agent.q1[0, 0] = agent.q2[0, 0] = 0.0
        agent.update(0, 0, 1.0, 1)
        if agent.q1[0, 0] != 0.0:
            coins.append(1)
            assert agent.q1[0, 0] == 1.0 + 0.5 * 0.0  # q2[1, argmax q1[1]] = q2[1, 0]
            assert agent.q2[0, 0] == 0.0
        else:
            coins.append(2)
            assert agent.q2[0, 0] == 1.0 + 0.5 * 1.0  # q1[1, argmax q2[1]] = q1[1, 1]
        assert agent.q_table[0, 0] == (agent.q1[0, 0] + agent.q2[0, 0]) / 2
        del before
    assert 1 in coins and 2 in coins  # both tables get updated


def test_double_q_terminal_and_errors():
    agent = DoubleQLearningAgent(2, 2, alpha=1.0, gamma=1.0, seed=1)
    agent.q1[1] = agent.q2[1] = 5.0
    agent.update(0, 1, 2.0, 1, done=True)
    assert max(agent.q1[0, 1], agent.q2[0, 1]) == 2.0  # no bootstrap after done
    with pytest.raises(ValueError, match=r"done must be a bool"):
        agent.update(0, 1, 2.0, 1, done=1)
    with pytest.raises(ValueError, match=r"action = 2 is out of range"):
        agent.update(0, 2, 2.0, 1)


def test_double_q_learns_the_chain_optimum():
    mdp = chain_mdp(gamma=0.9)
    agent = DoubleQLearningAgent(5, 2, alpha=0.2, gamma=0.9, epsilon=0.3, seed=0)
    run = train(MDPEnv(mdp), agent, 2000, seed=0)
    assert isinstance(run, TrainingRun)
    q_star = value_iteration(mdp).Q
    live = ~mdp.terminal_mask
    np.testing.assert_allclose(agent.q_table[live], q_star[live], atol=0.05)
    np.testing.assert_allclose(agent.q1[live], q_star[live], atol=0.1)


def test_double_q_removes_the_maximization_bias():
    """Sutton & Barto Figure 6.5: Q-learning goes LEFT from A most of the time in
    episodes 10-30; Double Q-learning soon approaches the optimal eps / 2 = 5%."""
    q = maximization_bias(False, episodes=150, runs=400, seed=1).mean(axis=0)
    dq = maximization_bias(True, episodes=150, runs=400, seed=1).mean(axis=0)
    assert 0.45 < q[0] < 0.55 and 0.45 < dq[0] < 0.55  # ties broken at random
    assert q[10:30].mean() > 0.8
    assert dq[10:30].mean() < q[10:30].mean() - 0.3
    assert dq[-30:].mean() < 0.12


def _maximization_bias_step_by_step(double, runs, episodes, seed):
    """Example 6.7 one run and one update at a time, each update flipping its own
    coin (the reference the batched maximization_bias is checked against)."""
    rng = np.random.default_rng(seed)
    left = np.zeros((runs, episodes))

    def act(q):
        if rng.random() < 0.1:
            return int(rng.integers(len(q)))
        return int(rng.choice(np.flatnonzero(q == q.max())))

    for run in range(runs):
        tables = [(np.zeros(2), np.zeros(10)) for _ in range(2 if double else 1)]
        for ep in range(episodes):
            a = act(sum(t[0] for t in tables))
            left[run, ep] = a == 1
            k = int(rng.random() < 0.5) if double else 0
            qa, qb = tables[k]
            value_b = tables[1 - k][1] if double else qb  # values argmax qb
            boot = value_b[int(np.argmax(qb))] if a == 1 else 0.0
            qa[a] += 0.1 * (boot - qa[a])
            if a == 1:
                b = act(sum(t[1] for t in tables))
                r = rng.normal(-0.1, 1.0)
                qb = tables[int(rng.random() < 0.5) if double else 0][1]
                qb[b] += 0.1 * (r - qb[b])
    return left


@pytest.mark.parametrize("double", [False, True])
def test_maximization_bias_agrees_with_a_step_by_step_run(double):
    """The batched runs give the % LEFT curve of one run at a time, within the
    sampling error (1000 runs each: a window's mean has s.e. below 0.01)."""
    batch = maximization_bias(double, episodes=40, runs=1000, seed=0).mean(axis=0)
    ref = _maximization_bias_step_by_step(double, 1000, 40, seed=1).mean(axis=0)
    for lo, hi in [(0, 5), (5, 15), (15, 25), (25, 40)]:
        assert abs(batch[lo:hi].mean() - ref[lo:hi].mean()) < 0.04, (lo, hi)


def test_maximization_bias_errors():
    with pytest.raises(ValueError, match=r"double must be a bool"):
        maximization_bias(1)
    with pytest.raises(ValueError, match=r"runs must be an integer >= 1"):
        maximization_bias(True, runs=0)


# ------------------------------------------------------ TD(0) and MC prediction
@pytest.mark.parametrize("method, alpha", [("td", 0.05), ("mc", 0.02)])
def test_random_walk_prediction_converges_to_the_true_values(method, alpha):
    V = random_walk_prediction(method, alpha, episodes=300, runs=200, seed=0)
    assert V.shape == (200, 301, 5)
    np.testing.assert_array_equal(V[:, 0], 0.5)
    np.testing.assert_allclose(V[:, -1].mean(axis=0), RANDOM_WALK_VALUES, atol=0.03)


def test_random_walk_td_first_episode_changes_one_end_only():
    """All estimates start equal, so TD(0)'s first episode changes only the state
    it last left (Sutton & Barto's Example 6.2 remark): A or E."""
    V = random_walk_prediction("td", 0.1, episodes=1, runs=100, seed=3)
    changed = V[:, 1] != 0.5
    assert (changed.sum(axis=1) == 1).all()
    assert (changed[:, 1:4] == 0).all()
    np.testing.assert_allclose(V[changed[:, 0], 1, 0], 0.45)
    np.testing.assert_allclose(V[changed[:, 4], 1, 4], 0.55)


def test_random_walk_td_beats_mc_early():
    """Example 6.2's right panel: TD(0) alpha = 0.1 has a lower RMS error than MC
    alpha = 0.02 after 50 episodes (averaged over runs)."""

    def rms(V):
        return np.sqrt(((V - RANDOM_WALK_VALUES) ** 2).mean(axis=2)).mean(axis=0)

    td = rms(random_walk_prediction("td", 0.1, episodes=50, runs=200, seed=0))
    mc = rms(random_walk_prediction("mc", 0.02, episodes=50, runs=200, seed=0))
    assert td[-1] < mc[-1]


def test_random_walk_prediction_errors():
    with pytest.raises(ValueError, match=r"method must be one of 'td', 'mc'"):
        random_walk_prediction("dp", 0.1, 1, 1)
    with pytest.raises(ValueError, match=r"alpha must be in \(0, 1\]"):
        random_walk_prediction("td", 0.0, 1, 1)


# ------------------------------------------------------ the fast toy-text env
@pytest.mark.parametrize(
    "env_id, kwargs",
    [("FrozenLake-v1", {}), ("CliffWalking-v1", {}), ("Taxi-v4", {})],
)
def test_fast_env_gives_the_same_trajectories(env_id, kwargs):
    slow = gym.make(env_id, **kwargs)
    fast = FastToyTextEnv(slow)
    actions = np.random.default_rng(0).integers(slow.action_space.n, size=3000)
    s1, _ = slow.reset(seed=5)
    s2, _ = fast.reset(seed=5)
    assert s1 == s2
    for a in actions.tolist():
        out1, out2 = slow.step(a)[:4], fast.step(a)[:4]
        assert out1 == out2
        if out1[2] or out1[3]:
            assert slow.reset()[0] == fast.reset()[0]


def test_fast_env_trains_identically():
    def run(env):
        agent = SarsaAgent(16, 4, alpha=0.2, gamma=0.95, epsilon=0.2, seed=2)
        return train(env, agent, 200, seed=2).history

    pd.testing.assert_frame_equal(
        run(gym.make("FrozenLake-v1")), run(FastToyTextEnv(gym.make("FrozenLake-v1")))
    )


def test_fast_env_follows_its_generator_and_its_time_limit():
    fast = FastToyTextEnv(gym.make("FrozenLake-v1"))
    with pytest.raises(gym.error.ResetNeeded, match=r"reset\(\) before step"):
        fast.step(0)
    slow = gym.make("FrozenLake-v1", max_episode_steps=7)
    fast.max_episode_steps = 7
    slow.reset(seed=1)
    fast.reset(seed=1)
    # a generator assigned from outside is the one the next reset reads
    slow.unwrapped.np_random = np.random.default_rng(9)
    fast.np_random = np.random.default_rng(9)
    truncated = 0
    for _ in range(40):
        assert slow.reset()[0] == fast.reset()[0]
        done = False
        while not done:
            out1, out2 = slow.step(2)[:4], fast.step(2)[:4]
            assert out1 == out2
            done, truncated = out1[2] or out1[3], truncated + out1[3]
    assert truncated > 0  # some episodes ended at the 7-step limit
    with pytest.raises(ValueError, match=r"max_episode_steps must be"):
        fast.max_episode_steps = 0


def test_td_step_of_a_float32_table_is_float32_arithmetic():
    # q = -1.245911 and target -0.73226735...: float64 arithmetic rounds the new
    # value to -1.1945466, float32 arithmetic (the table's) to -1.1945467
    agent = QLearningAgent(2, 2, alpha=0.1, gamma=1.0)
    agent.q_table = np.full((2, 2), -1.245911, dtype=np.float32)
    target = -0.7322673547034516
    agent.update(0, 0, target, 1, done=True)
    q = np.float32(-1.245911)
    assert agent.q_table[0, 0] == q + np.float32(0.1) * (target - q)
    assert agent.q_table[0, 0] == np.float32(-1.1945467)


def test_q_learning_from_random_behaviour_finds_the_dp_path_on_every_seed():
    """Chapter 4's off-policy demonstration (one seed there) on seeds 0-9: ten
    episodes of uniformly random behaviour (epsilon = 1) are enough for the greedy
    policy of the learned table to walk the DP-optimal path along the cliff."""
    from rlbook.rollout import run_episode

    cliff = FastToyTextEnv(gym.make("CliffWalking-v1"))
    dp = value_iteration(TabularMDP.from_gymnasium(cliff, gamma=1.0))
    dp_path = run_episode(PolicyAgent(dp.policy), cliff, seed=0, record_states=True)
    assert dp_path.length == 13
    for seed in range(10):
        agent = QLearningAgent(48, 4, alpha=0.5, gamma=1.0, epsilon=1.0, seed=seed)
        train(cliff, agent, episodes=10, seed=seed)
        greedy = run_episode(agent, cliff, seed=seed, max_steps=100, record_states=True)
        assert greedy.states == dp_path.states, seed


def test_fast_env_rejects_a_non_toy_text_env():
    with pytest.raises(ValueError, match=r"env must be a toy-text environment"):
        FastToyTextEnv(gym.make("CartPole-v1"))


def test_fast_env_keeps_the_model():
    fast = FastToyTextEnv(gym.make("CliffWalking-v1"))
    mdp = TabularMDP.from_gymnasium(fast, gamma=1.0)
    ref = TabularMDP.from_gymnasium(gym.make("CliffWalking-v1"), gamma=1.0)
    np.testing.assert_array_equal(mdp.P, ref.P)
    np.testing.assert_array_equal(mdp.R, ref.R)


# ------------------------------------------------ python -m rlbook.experiments tabular
def test_experiment_tabular_writes_both_files(tmp_path, capsys):
    from rlbook.experiments import main
    from rlbook.experiments.tabular import make_agent

    args = ["tabular", "--seeds", "3", "--variants", "cliff-sarsa,lake-q-learning",
            "--workers", "1", "--out-dir", str(tmp_path)]  # fmt: skip
    assert main(args) == 0
    assert "wrote 100 rows" in capsys.readouterr().out
    curves = pd.read_csv(tmp_path / "tabular_curves.csv")
    runs = pd.read_csv(tmp_path / "tabular_runs.csv")
    sizes = curves.groupby("variant").size().to_dict()
    assert sizes == {"cliff-sarsa": 50, "lake-q-learning": 50}
    assert runs["variant"].tolist() == ["cliff-sarsa", "lake-q-learning"]
    cliff, lake = runs.iloc[0], runs.iloc[1]
    assert np.isnan(cliff["success_exact"]) and 0 < cliff["greedy_length"] <= 100
    assert 0 < lake["success_exact"] <= 0.7402 + 1e-6
    # the block means are those of train() on the same seed
    env = FastToyTextEnv(gym.make("CliffWalking-v1"))
    returns = train(env, make_agent("cliff-sarsa", 3), 500, seed=3).history["return"]
    blocks = returns.to_numpy().reshape(50, 10).mean(axis=1)
    sarsa = curves[curves["variant"] == "cliff-sarsa"]["mean_return"].to_numpy()
    np.testing.assert_allclose(sarsa, blocks, atol=1e-4)
    assert cliff["last100"] == pytest.approx(returns.iloc[-100:].mean(), abs=1e-4)


def test_committed_tabular_results_are_the_default_runs():
    from pathlib import Path

    data = Path(__file__).resolve().parent.parent / "data"
    runs = pd.read_csv(data / "tabular_runs.csv")
    curves = pd.read_csv(data / "tabular_curves.csv")
    assert len(runs) == 80 and sorted(runs["seed"].unique()) == list(range(20))
    assert len(curves) == 3 * 20 * 50 + 20 * 50
    lake = runs[runs["variant"] == "lake-q-learning"].set_index("seed")
    assert lake.loc[0, "success_exact"] == pytest.approx(0.7298, abs=5e-5)
    assert lake["success_exact"].min() == pytest.approx(0.6390, abs=5e-5)
