"""The checker conventions every chapter's exercises share."""

import numpy as np
import pytest

from rlbook.checks._common import CheckFailed, as_array, call, checker, compare


@checker("Exercise 0.1", "total")
def check_total(fn):
    got, _ = call(fn, [1.0, 2.0, 3.0], names=("xs",), time_limit=1.0)
    compare(got, 6.0, "total of [1, 2, 3]", "add every entry")
    return 1


def test_success_line(capsys):
    check_total(lambda xs: sum(xs))
    assert (
        capsys.readouterr().out == "\u2713 Exercise 0.1 (total): all 1 checks passed\n"
    )


def test_not_attempted_is_one_line(capsys):
    def todo(xs):
        raise NotImplementedError

    check_total(todo)
    out = capsys.readouterr().out
    assert out.count("\n") == 1 and "Exercise 0.1 is not attempted yet" in out


def test_label_can_be_renamed(capsys):
    check_total(lambda xs: sum(xs), exercise="Exercise 4.2")
    assert "Exercise 4.2 (total)" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("fn", "match"),
    [
        (lambda xs: sum(xs) + 1, r"largest difference 1 \(got 7, expected 6\), tol"),
        (lambda xs: None, "returned None; did you forget `return`"),
        (lambda xs: "6", "expected numbers, got the string '6'"),
        (lambda xs: [6.0, 0.0], r"expected shape \(\), got \(2,\)"),
        (lambda xs: xs[7], "your function raised IndexError"),
        (lambda xs: xs.append(1) or 7.0, "changed its input xs"),
        (42, "pass your function itself"),
    ],
)
def test_wrong_answers_get_hints(fn, match):
    with pytest.raises(CheckFailed, match=match) as err:
        check_total(fn)
    assert err.value.__cause__ is None and err.value.__suppress_context__


def test_a_loop_that_never_ends_is_stopped():
    def forever(xs):
        while True:
            pass

    with pytest.raises(CheckFailed, match="ran for more than 1 s"):
        check_total(forever)


def test_compare_reports_position_and_tolerance():
    with pytest.raises(CheckFailed, match=r"at \[1, 0\] .* tolerance 0.01"):
        compare(np.eye(2) + [[0, 0], [0.5, 0]], np.eye(2), "M", atol=0.01)


def test_compare_nan_is_a_difference():
    with pytest.raises(CheckFailed, match="got nan"):
        compare([np.nan], [1.0], "V")


def test_as_array_names_a_transpose():
    with pytest.raises(CheckFailed, match=r"got \(3, 2\) \(transposed\?\)"):
        as_array(np.zeros((3, 2)), "W", (2, 3))


def test_in_place_answers_are_visible_to_the_checker():
    table = np.zeros(3)
    result, (copy,) = call(lambda t: t.__setitem__(0, 1.0), table, mutates=True)
    assert result is None and copy[0] == 1.0 and table[0] == 0.0
