"""The batched greedy decisions of rlbook.pg._greedy_batch (PolicyGradientAgent and
PPOAgent's ``greedy_actions``): exactly ``greedy_action`` state by state, from one
batched pass of an MLP's logits wherever the rounding bound makes that sure."""

import gymnasium as gym
import numpy as np
import pytest

from rlbook.dqn import DQNAgent, DQNConfig
from rlbook.evaluation import check_seeds, evaluate_greedy
from rlbook.nn import bounded_forward
from rlbook.pg import MLPSoftmaxPolicy, PolicyGradientAgent
from rlbook.ppo import PPOConfig, _make_agent


def _states(rng, n=400):
    states = [rng.normal(size=4) * 10.0 ** rng.integers(-3, 2) for _ in range(n)]
    return states + [s.astype(np.float32) for s in states[:50]]


def _counting(agent):
    calls = []
    single = agent.greedy_action
    agent.greedy_action = lambda s, f=single, c=calls: c.append(1) or f(s)
    return calls


@pytest.mark.parametrize("activation", ["tanh", "relu"])
def test_mlp_batch_is_greedy_action_exactly(activation):
    rng = np.random.default_rng(1)
    states = _states(rng)
    pi = MLPSoftmaxPolicy(
        4, 3, hidden=(16, 16), rng=rng, activation=activation, out_init_scale=1.0
    )
    agent = PolicyGradientAgent(pi, seed=0)
    want = [agent.greedy_action(s) for s in states]
    calls = _counting(agent)
    assert agent.greedy_actions(states) == want
    assert len(calls) < 10  # nearly all decided by the batch


def test_mlp_near_ties_are_asked_one_by_one():
    rng = np.random.default_rng(2)
    states = _states(rng)
    pi = MLPSoftmaxPolicy(4, 2, hidden=(8,), rng=rng, out_init_scale=1.0)
    W, b = pi.net._linear[-1].W, pi.net._linear[-1].b
    W[:, 1] = W[:, 0] * (1 + 1e-13)  # logits equal up to rounding: near ties
    b[1] = b[0]
    agent = PolicyGradientAgent(pi, seed=0)
    want = [agent.greedy_action(s) for s in states]
    calls = _counting(agent)
    assert agent.greedy_actions(states) == want
    assert len(calls) > len(states) // 2


def test_ppo_greedy_actions_and_lockstep_check_are_exact():
    """Greedy episodes in lockstep (batched decisions) are those played one by one
    with greedy_action (the sequential path, taken when greedy_actions is
    missing)."""
    agent = _make_agent(gym.make("CartPole-v1"), PPOConfig(), np.random.default_rng(0))
    agent.policy.net._linear[-1].W *= 300.0  # the first policy is nearly uniform
    states = _states(np.random.default_rng(3))
    assert agent.greedy_actions(states) == [agent.greedy_action(s) for s in states]

    class OneByOne:
        greedy_action = staticmethod(agent.greedy_action)

    seeds = check_seeds(0, 0, 20)
    env = gym.make("CartPole-v1")
    fast = evaluate_greedy(agent, env, seeds)
    slow = evaluate_greedy(OneByOne(), env, seeds)
    assert fast.returns.tolist() == slow.returns.tolist()
    assert fast.lengths.tolist() == slow.lengths.tolist()


def test_ppo_gaussian_greedy_actions_state_by_state():
    env = gym.make("Pendulum-v1")
    agent = _make_agent(env, PPOConfig(), np.random.default_rng(0))
    states = [np.array([np.cos(t), np.sin(t), 0.5]) for t in np.linspace(0, 3, 7)]
    got = agent.greedy_actions(states)
    for g, s in zip(got, states, strict=True):
        np.testing.assert_array_equal(g, agent.greedy_action(s))


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_dqn_greedy_actions_and_lockstep_evaluation_are_exact(dtype):
    rng = np.random.default_rng(4)
    agent = DQNAgent(4, 2, DQNConfig(dtype=dtype, hidden=(16, 16)), rng=rng)
    for lin in agent.q._linear:  # weights of a trained scale, not the tiny init
        lin.W *= 5.0
    states = _states(rng)
    want = [agent.greedy_action(s) for s in states]
    calls = _counting(agent)
    assert agent.greedy_actions(states) == want
    assert len(calls) < 10
    del agent.greedy_action  # the method again, for the episodes below

    class OneByOne:
        greedy_action = staticmethod(agent.greedy_action)

    env, seeds = gym.make("CartPole-v1"), check_seeds(1, 0, 20)
    fast, slow = (
        evaluate_greedy(agent, env, seeds),
        evaluate_greedy(OneByOne(), env, seeds),
    )
    assert fast.returns.tolist() == slow.returns.tolist()
    assert fast.lengths.tolist() == slow.lengths.tolist()


def test_dqn_near_ties_are_asked_one_by_one():
    agent = DQNAgent(4, 2, DQNConfig(hidden=(8,)), rng=np.random.default_rng(5))
    W, b = agent.q._linear[-1].W, agent.q._linear[-1].b
    W[:, 1] = W[:, 0] * np.float32(1 + 2e-6)  # one float32 ulp or so apart
    b[1] = b[0]
    states = _states(np.random.default_rng(6))
    want = [agent.greedy_action(s) for s in states]
    calls = _counting(agent)
    assert agent.greedy_actions(states) == want
    assert len(calls) > len(states) // 2


def test_bounded_forward_rejects_an_unknown_activation():
    W, b = np.ones((2, 2)), np.zeros(2)
    with pytest.raises(ValueError, match="activation must be 'tanh' or 'relu'"):
        bounded_forward([(W, b), (W, b)], "sigmoid", np.ones((1, 2)))


def test_bounded_forward_bounds_the_float32_error():
    """float32 outputs stay within a quarter of the bound of the float64 ones."""
    rng = np.random.default_rng(7)
    layers = [
        (rng.normal(size=(4, 32)), rng.normal(size=32)),
        (rng.normal(size=(32, 3)), rng.normal(size=3)),
    ]
    X = rng.normal(size=(200, 4))
    for act in ("tanh", "relu"):
        exact, _ = bounded_forward(layers, act, X)
        l32 = [(W.astype(np.float32), b.astype(np.float32)) for W, b in layers]
        Z, bound = bounded_forward(l32, act, X.astype(np.float32))
        # the float32 weights are themselves rounded: compare with their float64 run
        ref, _ = bounded_forward(
            [(W.astype(float), b.astype(float)) for W, b in l32],
            act,
            X.astype(np.float32).astype(float),
        )
        assert np.all(np.abs(Z - ref) <= bound / 4)
        assert np.all(bound < 1e-3 * (np.abs(exact) + 1))
