"""The shared validators: one rule for bools, NaN and infinity, named messages."""

import gymnasium as gym
import numpy as np
import pytest

from rlbook._validate import (
    check_array,
    check_bool,
    check_choice,
    check_discrete,
    check_feature_env,
    check_index,
    check_int,
    check_number,
    check_rng,
    check_seed,
    check_unit,
    check_widths,
)


@pytest.mark.parametrize("value", [True, False, np.True_, 3.0, "3", None])
def test_check_int_rejects_non_integers(value):
    with pytest.raises(ValueError, match="max_iter must be an integer"):
        check_int(value, "max_iter", low=1)


def test_check_int_accepts_numpy_ints_and_bounds():
    assert check_int(np.int64(4), "n", low=1) == 4
    assert type(check_int(np.int64(4), "n")) is int
    with pytest.raises(ValueError, match=r"n must be an integer >= 1 and <= 3, got 4"):
        check_int(4, "n", low=1, high=3)


@pytest.mark.parametrize(
    ("value", "kwargs", "match"),
    [
        (True, {}, "x must be a number, got True"),
        ("a", {}, "x must be a number"),
        (float("nan"), {}, "x must be a finite number, got nan"),
        (float("inf"), {}, "x must be a finite number, got inf"),
        (0.0, {"low": 0, "open_low": True}, "x must be > 0, got 0"),
        (2.0, {"high": 1}, "x must be <= 1, got 2"),
    ],
)
def test_check_number_errors(value, kwargs, match):
    with pytest.raises(ValueError, match=match):
        check_number(value, "x", **kwargs)


def test_check_number_allows_infinity_when_asked():
    assert check_number(float("inf"), "x", finite=False) == float("inf")
    with pytest.raises(ValueError, match="finite"):
        check_number(float("nan"), "x", finite=False)


@pytest.mark.parametrize("value", [True, -0.1, 1.1, float("nan"), "0.5"])
def test_check_unit_errors(value):
    with pytest.raises(ValueError, match="gamma must be"):
        check_unit(value, "gamma")


def test_check_unit_open_low():
    assert check_unit(1, "alpha", open_low=True) == 1.0
    with pytest.raises(ValueError, match=r"alpha must be in \(0, 1\], got 0"):
        check_unit(0.0, "alpha", open_low=True)


@pytest.mark.parametrize("value", [1, 0, "True", None])
def test_check_bool_errors(value):
    with pytest.raises(ValueError, match="done must be a bool"):
        check_bool(value, "done")


@pytest.mark.parametrize("seed", [-1, True, 1.5, "a"])
def test_check_seed_errors(seed):
    with pytest.raises(ValueError, match="seed must be an int >= 0"):
        check_seed(seed)


def test_check_seed_none():
    assert check_seed(None, allow_none=True) is None
    with pytest.raises(ValueError, match="seed must be an int >= 0, got None"):
        check_seed(None)


def test_check_rng():
    rng = np.random.default_rng(0)
    assert check_rng(rng) is rng
    with pytest.raises(ValueError, match="rng must be a numpy Generator"):
        check_rng(0)


@pytest.mark.parametrize(
    ("value", "match"),
    [(3, r"state = 3 is out of range \[0, 2\]"), (True, "state must be an integer")],
)
def test_check_index_errors(value, match):
    with pytest.raises(ValueError, match=match):
        check_index(value, 3, "state")


def test_check_choice():
    with pytest.raises(ValueError, match="init must be one of 'he', 'glorot'"):
        check_choice("xavier", "init", ("he", "glorot"))
    with pytest.raises(ValueError, match="one of"):
        check_choice(True, "flag", (1, 0))  # True == 1, but a bool is not an int


@pytest.mark.parametrize(
    ("value", "kwargs", "match"),
    [
        (3.0, {"ndim": 1}, "V must be a 1-D array, got a scalar"),
        ([[1.0, 2.0]], {"shape": (2, None)}, r"V must have shape \(2, any\), got"),
        ([1.0, np.nan], {}, r"V must be finite, got V\[1\] = nan"),
        (["a"], {}, "V must be an array of numbers"),
    ],
)
def test_check_array_errors(value, kwargs, match):
    with pytest.raises(ValueError, match=match):
        check_array(value, "V", **kwargs)


@pytest.mark.parametrize(
    ("value", "allow_empty", "match"),
    [
        ([32], False, r"hidden must be a non-empty tuple of widths, got \[32\]"),
        ((), False, "hidden must be a non-empty tuple"),
        ((32, 0), True, r"hidden\[1\] must be an integer >= 1, got 0"),
        ((True,), True, r"hidden\[0\] must be an integer >= 1, got True"),
        ((8.0,), True, r"hidden\[0\] must be an integer"),
    ],
)
def test_check_widths_errors(value, allow_empty, match):
    with pytest.raises(ValueError, match=match):
        check_widths(value, "hidden", allow_empty=allow_empty)


def test_check_widths_accepts():
    assert check_widths((np.int64(3), 4), "hidden") == (3, 4)
    assert check_widths((), "hidden", allow_empty=True) == ()


def test_env_space_checks():
    assert check_feature_env(gym.make("CartPole-v1")) == (4, 2)
    assert check_discrete(gym.spaces.Discrete(5), "space") == 5
    with pytest.raises(ValueError, match="observation_space must be a 1-D Box"):
        check_feature_env(gym.make("FrozenLake-v1"))
    with pytest.raises(ValueError, match="action_space must be gymnasium.spaces.Disc"):
        check_feature_env(gym.make("Pendulum-v1"))
    with pytest.raises(ValueError, match="space must be gymnasium.spaces.Discrete"):
        check_discrete(gym.spaces.Discrete(3, start=1), "space")
    with pytest.raises(ValueError, match="space must be gymnasium.spaces.Discrete"):
        check_discrete(None, "space")
