"""Smoke tests of rlbook.plots.tabular: the figures draw and return their artists."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from rlbook.plots.grid import FROZENLAKE_ACTIONS  # noqa: E402
from rlbook.plots.tabular import (  # noqa: E402
    CLIFF_SHAPE,
    cliff_mask,
    plot_grid_paths,
    plot_q_table,
)


@pytest.fixture
def ax():
    fig, ax = plt.subplots()
    yield ax
    plt.close(fig)


def test_cliff_mask():
    mask = cliff_mask()
    assert mask.shape == (48,)
    assert np.flatnonzero(mask).tolist() == list(range(37, 47))


def test_plot_q_table_one_arrow_per_unique_best_action(ax):
    Q = np.zeros((16, 4))
    Q[np.arange(16), np.arange(16) % 4] = 1.0  # a unique best action everywhere
    im, arrows = plot_q_table(ax, Q, (4, 4), action_deltas=FROZENLAKE_ACTIONS)
    assert len(arrows) == 16
    np.testing.assert_allclose(im.get_array(), np.ones((4, 4)))
    numbers = [t.get_text() for t in ax.texts if t.get_text()]  # arrows have none
    assert numbers == ["1.0"] * 16
    ax.figure.canvas.draw()


def test_plot_q_table_ties_and_mask(ax):
    Q = np.zeros((48, 4))  # all tied: four arrows per shown cell
    _, arrows = plot_q_table(ax, Q, CLIFF_SHAPE, mask=cliff_mask(), fmt="")
    assert len(arrows) == 4 * (48 - 10)
    assert not [t for t in ax.texts if t.get_text()]  # fmt="" writes no numbers


def test_plot_q_table_rejects_wrong_width(ax):
    with pytest.raises(ValueError, match=r"Q must have shape \(48, 4\)"):
        plot_q_table(ax, np.zeros((48, 3)), CLIFF_SHAPE)
    with pytest.raises(ValueError, match=r"for a \(4, 12\) grid"):
        plot_q_table(ax, np.zeros((16, 4)), CLIFF_SHAPE)


def test_plot_grid_paths(ax):
    paths = {"a": [36, 24, 25, 37], "b": [36, 24]}
    lines = plot_grid_paths(ax, paths, mask=cliff_mask(), marks={36: "S", 47: "G"})
    assert [ln.get_label() for ln in lines] == ["a (3 steps)", "b (1 step)"]
    x, y = lines[0].get_data()
    np.testing.assert_allclose(np.round(x - x[0], 6), [0, 0, 1, 1])
    np.testing.assert_allclose(np.round(y - y[0], 6), [0, -1, -1, 0])
    assert [t.get_text() for t in ax.texts] == ["S", "G"]
    ax.figure.canvas.draw()


def test_plot_grid_paths_rejects_bad_state(ax):
    with pytest.raises(ValueError, match=r"path 'x' must be states in \[0, 47\]"):
        plot_grid_paths(ax, {"x": [36, 48]})


def test_mean_and_se_and_band(ax):
    from rlbook.plots.tabular import mean_and_se, plot_mean_band

    runs = np.array([[0.0, 2.0, 4.0], [2.0, 2.0, 0.0], [4.0, 2.0, 2.0]])
    mean, se = mean_and_se(runs)
    np.testing.assert_allclose(mean, [2.0, 2.0, 2.0])
    np.testing.assert_allclose(se, [2.0 / np.sqrt(3), 0.0, 2.0 / np.sqrt(3)])
    line = plot_mean_band(ax, np.arange(3), runs, label="m", color="tab:red")
    np.testing.assert_allclose(line.get_ydata(), mean)
    assert len(ax.collections) == 1  # the band
    with pytest.raises(ValueError, match=r"at least 2 runs"):
        mean_and_se([[1.0, 2.0]])
    with pytest.raises(ValueError, match=r"x has shape \(2,\)"):
        plot_mean_band(ax, np.arange(2), runs)


# ------------------------------------------------------------ plots.grid
def test_plot_values_rejects_a_scalar(ax):
    from rlbook.plots.grid import plot_values

    with pytest.raises(ValueError, match=r"V must be an array with one entry per cell"):
        plot_values(ax, 3.0, (2, 2))
    with pytest.raises(ValueError, match=r"mask must be an array"):
        plot_values(ax, np.zeros(4), (2, 2), mask=True)


def test_plot_values_shared_scale_and_terminal_cells(ax):
    from rlbook.plots.grid import plot_values

    im = plot_values(
        ax, np.arange(4.0), (2, 2), vmin=-10, vmax=10, terminal=[1, 0, 0, 1]
    )
    assert im.norm.vmin == -10 and im.norm.vmax == 10
    hatched = [p for p in ax.patches if p.get_hatch() == "//"]
    assert [p.get_xy() for p in hatched] == [(-0.5, -0.5), (0.5, 0.5)]


def test_gridworld_arrows_use_the_environment_deltas():
    from rlbook.envs.gridworld import ACTION_DELTAS
    from rlbook.plots.grid import CLIFFWALKING_ACTIONS, GRIDWORLD_ACTIONS

    assert GRIDWORLD_ACTIONS is ACTION_DELTAS and CLIFFWALKING_ACTIONS is ACTION_DELTAS
