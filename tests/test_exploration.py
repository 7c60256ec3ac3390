"""ε-greedy and schedules: one implementation, its distribution, its stream."""

import numpy as np
import pytest

from rlbook.exploration import (
    ConstantSchedule,
    ExponentialSchedule,
    LinearSchedule,
    UniformStream,
    epsilon_greedy,
    epsilon_greedy_probs,
    select_epsilon_greedy,
)
from rlbook.tabular import QLearningAgent


def test_agent_and_function_choose_the_same_actions():
    # the issue this module fixes: one ε-greedy, so one seed gives one sequence
    agent = QLearningAgent(3, 4, epsilon=0.3, seed=7)
    agent.q_table[:] = [[0.0, 1.0, 1.0, 0.0], [2.0, 0.0, 0.0, 0.0], [0.0] * 4]
    rng = np.random.default_rng(7)
    states = [0, 1, 2] * 200
    got = [agent.choose_action(s) for s in states]
    want = [epsilon_greedy(agent.q_table[s], 0.3, rng) for s in states]
    assert got == want


def test_uniform_stream_matches_the_generator():
    a, b = np.random.default_rng(1), np.random.default_rng(1)
    stream = UniformStream(a)
    assert [stream() for _ in range(5000)] == [b.random() for _ in range(5000)]


@pytest.mark.parametrize(
    ("q", "eps"),
    [([0.0, 1.0, 1.0, 0.0], 0.2), ([5.0, 0.0, 0.0], 0.0), ([1.0, 1.0], 1.0)],
)
def test_frequencies_match_probabilities(q, eps):
    rng = np.random.default_rng(0)
    n = 20_000
    counts = np.bincount(
        [epsilon_greedy(q, eps, rng) for _ in range(n)], minlength=len(q)
    )
    p = epsilon_greedy_probs(q, eps)
    se = np.sqrt(p * (1 - p) / n)
    assert np.all(np.abs(counts / n - p) <= 4 * se + 1e-12)


def test_select_never_returns_n_when_uniform_rounds_up():
    assert select_epsilon_greedy([0.0, 0.0], 1.0, lambda: 1.0 - 1e-17) == 1


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (([1.0, np.nan], 0.1), r"q_row must be finite, got q_row\[1\] = nan"),
        (([], 0.1), "q_row must be a non-empty"),
        (([1.0], 1.5), r"epsilon must be in \[0, 1\]"),
        (([1.0], True), "epsilon must be a number"),
    ],
)
def test_epsilon_greedy_errors(args, match):
    with pytest.raises(ValueError, match=match):
        epsilon_greedy(*args, np.random.default_rng(0))


def test_epsilon_greedy_needs_a_generator():
    with pytest.raises(ValueError, match="rng must be a numpy Generator"):
        epsilon_greedy([1.0], 0.1, np.random.RandomState(0))


def test_schedules():
    assert LinearSchedule(1.0, 0.0, 4)(2) == 0.5
    assert LinearSchedule(1.0, 0.0, 4)(-3) == 1.0
    assert ExponentialSchedule(1.0, 0.1, 0.5)(3) == 0.125
    assert ConstantSchedule(0.2)(10**9) == 0.2


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: LinearSchedule(1.0, 0.1, steps=0), "steps must be an integer >= 1"),
        (lambda: LinearSchedule(1.5, 0.1, steps=3), r"start must be in \[0, 1\]"),
        (lambda: ExponentialSchedule(1.0, 0.1, decay=0), r"decay must be in \(0, 1\]"),
        (lambda: ConstantSchedule(True), "value must be a number"),
    ],
)
def test_schedule_errors(make, match):
    with pytest.raises(ValueError, match=match):
        make()
