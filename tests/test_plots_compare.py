"""Tests of rlbook.plots.compare: curves on a shared step axis, formatted tables."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402

from rlbook.plots.compare import (  # noqa: E402
    ResultTable,
    format_cells,
    plot_band,
    resample_curves,
    steps_to_reach,
)


@pytest.fixture
def ax():
    fig, ax = plt.subplots()
    yield ax
    plt.close(fig)


@pytest.fixture
def two_runs():
    # seed 3 first on purpose: runs keep their order of first appearance
    return pd.DataFrame(
        {
            "seed": [3, 3, 3, 0, 0],
            "step": [10, 25, 40, 15, 30],
            "return": [1.0, 2.0, 6.0, 10.0, 20.0],
            "length": [10, 15, 15, 15, 15],
        }
    )


def test_resample_reads_the_last_ended_episode(two_runs):
    grid = [5, 10, 24, 25, 39, 40, 100]
    got = resample_curves(two_runs, grid)
    np.testing.assert_array_equal(
        got,
        [
            [np.nan, 1, 1, 2, 2, 6, 6],  # seed 3; held after its last episode
            [np.nan, np.nan, 10, 10, 20, 20, 20],  # seed 0
        ],
    )


def test_resample_smooths_over_trailing_window(two_runs):
    got = resample_curves(two_runs, [10, 25, 40], window=2, y="return")
    # partial window at the start: the first episode alone
    np.testing.assert_allclose(got[0], [1.0, 1.5, 4.0])
    got3 = resample_curves(two_runs, [40], window=3)
    np.testing.assert_allclose(got3[:, 0], [3.0, 15.0])


def test_resample_against_a_direct_loop():
    rng = np.random.default_rng(0)
    rows = []
    for seed in range(3):
        steps = np.cumsum(rng.integers(1, 50, size=40))
        for i, (s, r) in enumerate(zip(steps, rng.normal(size=40), strict=True)):
            rows.append({"seed": seed, "episode": i, "step": s, "return": r})
    curves = pd.DataFrame(rows)
    grid = np.geomspace(1, 3000, 57)
    got = resample_curves(curves, grid, window=5)
    for i, (_, run) in enumerate(curves.groupby("seed")):
        y, st = run["return"].to_numpy(), run["step"].to_numpy()
        for j, g in enumerate(grid):
            ended = np.flatnonzero(st <= g)
            if ended.size == 0:
                assert np.isnan(got[i, j])
            else:
                k = ended[-1]
                assert got[i, j] == pytest.approx(y[max(0, k - 4) : k + 1].mean())


def test_resample_one_run_keeps_two_dimensions():
    one = pd.DataFrame({"seed": [0], "step": [5], "return": [1.0]})
    assert resample_curves(one, [1, 10]).shape == (1, 2)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"grid": [1, 2], "y": "score"}, "curves has no column 'score'"),
        ({"grid": [2, 1]}, "grid must be a non-empty, increasing 1-D array"),
        ({"grid": []}, "grid must be a non-empty, increasing 1-D array"),
        ({"grid": [[1, 2]]}, "grid must be a non-empty, increasing 1-D array"),
        ({"grid": [1, 2], "window": 0}, "window must be a positive integer, got 0"),
        ({"grid": [1, 2], "window": True}, "window must be a positive integer"),
        ({"grid": [1, 2], "window": 1.5}, "window must be a positive integer"),
    ],
)
def test_resample_rejects_bad_input(two_runs, kwargs, match):
    with pytest.raises(ValueError, match=match):
        resample_curves(two_runs, **kwargs)


def test_resample_rejects_decreasing_steps():
    bad = pd.DataFrame({"seed": [7, 7], "step": [20, 10], "return": [0.0, 1.0]})
    with pytest.raises(ValueError, match="step decreases within run seed = 7"):
        resample_curves(bad, [5, 30])


def test_steps_to_reach(two_runs):
    got = steps_to_reach(two_runs, 2.0)
    assert got.index.tolist() == [3, 0]
    assert got.tolist() == [25.0, 15.0]
    # a full window is needed: seed 3's 2-episode means are 1.5, 4.0
    assert steps_to_reach(two_runs, 2.0, window=2).tolist() == [40.0, 30.0]
    never = steps_to_reach(two_runs, 100.0, y="length")
    assert never.isna().all()


def test_steps_to_reach_rejects_bad_input(two_runs):
    with pytest.raises(ValueError, match="curves has no column 'step'"):
        steps_to_reach(two_runs.drop(columns="step"), 1.0)
    with pytest.raises(ValueError, match="window must be a positive integer"):
        steps_to_reach(two_runs, 1.0, window=-1)


def test_plot_band_draws_median_and_quartiles(ax):
    grid = np.array([1.0, 2.0, 3.0])
    values = np.array([[1.0, np.nan, 3.0], [3.0, np.nan, 5.0], [2.0, 7.0, 4.0]])
    line = plot_band(ax, grid, values, label="m", color="tab:red")
    np.testing.assert_allclose(line.get_ydata(), [2.0, 7.0, 4.0])
    assert line.get_label() == "m"
    (band,) = ax.collections
    ax.figure.canvas.draw()
    # with two runs required, the middle point (one run) is left out
    line2 = plot_band(ax, grid, values, min_runs=2)
    y = np.asarray(line2.get_ydata(), dtype=float)
    assert np.isnan(y[1]) and y[0] == 2.0


def test_plot_band_rejects_mismatched_grid(ax):
    with pytest.raises(ValueError, match="values has 3 columns but grid has 2 points"):
        plot_band(ax, [1, 2], np.zeros((2, 3)))


def test_format_cells():
    df = pd.DataFrame(
        {"share": [0.25, np.nan], "n": [1234.0, 5.0], "name": ["a", None]},
        index=["x", "y"],
    )
    out = format_cells(df, {"share": ".0%", "n": lambda v: f"{v:,.0f} steps"})
    assert out.to_dict("list") == {
        "share": ["25%", "—"],
        "n": ["1,234 steps", "5 steps"],
        "name": ["a", "—"],
    }
    assert out.index.tolist() == ["x", "y"]
    assert format_cells(df, missing="n/a").loc["y", "share"] == "n/a"


def test_format_cells_rejects_unknown_column():
    with pytest.raises(ValueError, match="formats names a column frame does not have"):
        format_cells(pd.DataFrame({"a": [1]}), {"b": ".1f"})


def test_result_table_text_and_html():
    frame = pd.DataFrame(
        {"steps": ["10", "2,000"], "note": ["a<b", "ok"]},
        index=pd.Index(["DQN", "CS229"], name="method"),
    )
    table = ResultTable(frame, caption="Results & more")
    assert str(table).splitlines() == [
        "Results & more",
        "method  steps  note",
        "DQN        10   a<b",
        "CS229   2,000    ok",
    ]
    assert repr(table) == str(table)
    html = table._repr_html_()
    assert "<caption>Results &amp; more</caption>" in html
    assert "<th>method</th><th>steps</th><th>note</th>" in html
    assert "<tr><th>DQN</th><td>10</td><td>a&lt;b</td></tr>" in html
    assert html.count("<tr>") == 3
    assert "<caption>" not in ResultTable(frame)._repr_html_()
