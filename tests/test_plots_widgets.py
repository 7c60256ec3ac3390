"""rlbook.plots (grid, curves) and rlbook.widgets: shapes, errors, redraws."""

import matplotlib.pyplot as plt
import numpy as np
import pytest

from rlbook.envs.gridworld import example_3_5
from rlbook.plots import (
    FROZENLAKE_ACTIONS,
    moving_average,
    plot_convergence,
    plot_learning_curve,
    plot_policy,
    plot_values,
)
from rlbook.widgets import (
    FigureExplorer,
    discount_explorer,
    figure_png,
    gridworld_gamma_explorer,
)


def test_plot_values_writes_every_unmasked_number():
    fig, ax = plt.subplots()
    mask = np.zeros(12, bool)
    mask[5] = True
    plot_values(ax, np.arange(12.0), (3, 4), mask=mask, fmt="{:.0f}")
    texts = [t.get_text() for t in ax.texts]
    assert len(texts) == 11 and "5" not in texts and "11" in texts
    plt.close(fig)


def test_plot_policy_arrow_directions():
    fig, ax = plt.subplots()
    # FrozenLake order: action 2 is RIGHT -> arrow points to larger x
    arrows = plot_policy(ax, np.array([2, 1]), (1, 2), action_deltas=FROZENLAKE_ACTIONS)
    (x0, y0), (x1, y1) = arrows[0].xy, arrows[1].xy
    assert x0 > 0 and y0 == 0  # right from cell (0, 0)
    assert x1 == 1 and y1 > 0  # down from cell (0, 1)
    mask = np.array([[True, True, False, False], [False, False, False, False]])
    assert len(plot_policy(ax, mask, (1, 2))) == 2
    plt.close(fig)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda ax: plot_values(ax, np.zeros(5), (2, 2)), "V has 5 entries but shape"),
        (lambda ax: plot_values(ax, np.zeros(4), (2,)), "shape must be"),
        (
            lambda ax: plot_policy(ax, np.array([0, 4, 0, 0]), (2, 2)),
            "actions must be in",
        ),
        (
            lambda ax: plot_policy(ax, np.zeros((4, 3)), (2, 2)),
            r"\(S,\) ints or an \(S, 4\)",
        ),
    ],
)
def test_plot_errors(call, match):
    fig, ax = plt.subplots()
    with pytest.raises(ValueError, match=match):
        call(ax)
    plt.close(fig)


def test_moving_average_and_curves():
    assert np.allclose(moving_average(np.arange(6.0), 3), [1, 2, 3, 4])
    with pytest.raises(ValueError, match="window = 9 is longer"):
        moving_average([1, 2], 9)
    with pytest.raises(ValueError, match="window must be a positive integer"):
        moving_average([1, 2], 0)
    fig, ax = plt.subplots()
    line = plot_learning_curve(ax, np.arange(50.0), 10, label="x")
    assert len(line.get_xdata()) == 41 and line.get_xdata()[0] == 10
    plot_convergence(ax, 0.9 ** np.arange(10), rate=0.9)
    plt.close(fig)


def _busy_figure(layout):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(3, 1.5), layout=layout)
    ax, right = fig.subplots(1, 2)
    ax.plot(np.sin(np.linspace(0, 6, 20)), label="sin")
    ax.set(title="a title", xlabel="$t$")
    ax.legend()
    right.imshow(np.arange(6.0).reshape(2, 3))
    right.annotate("0", (1, 1), ha="center", color="w")
    return fig


def _savefig_png(fig, dpi):
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    return buf.getvalue()


@pytest.mark.parametrize(
    "layout, dpi",
    [("constrained", 80), ("constrained", 37.5), ("tight", 100), (None, 80)],
)
def test_figure_png_is_savefigs_png_and_leaves_the_figure_alone(layout, dpi):
    fig = _busy_figure(layout)
    canvas, before = fig.canvas, fig.dpi
    pngs = [figure_png(fig, dpi) for _ in range(2)]
    assert fig.canvas is canvas and fig.dpi == before
    # a second render too: a layout engine starts from the first one's layout, so
    # savefig's second PNG of a figure may differ from its first (and so may ours)
    same = _busy_figure(layout)
    assert pngs == [_savefig_png(same, dpi) for _ in range(2)]


@pytest.mark.parametrize(
    "rc",
    [
        {"savefig.bbox": "tight"},
        {"savefig.facecolor": "0.5"},
        {"savefig.transparent": True},
    ],
)
def test_figure_png_follows_the_savefig_settings(rc):
    import matplotlib

    with matplotlib.rc_context(rc):
        png = figure_png(_busy_figure("constrained"), 80)
        assert png == _savefig_png(_busy_figure("constrained"), 80)
    assert png != figure_png(_busy_figure("constrained"), 80)


@pytest.mark.parametrize("dpi", [0, -80, "80", True, float("nan"), float("inf")])
def test_figure_png_rejects_a_bad_dpi(dpi):
    with pytest.raises(ValueError, match="dpi must be a positive number"):
        figure_png(_busy_figure(None), dpi)


def test_figure_explorer_redraws_on_change():
    calls = []

    def draw(fig, a):
        calls.append(a)
        fig.add_subplot().plot([0, a])
        return f"a = {a:.1f}"

    import ipywidgets as w

    ex = FigureExplorer(draw, {"a": w.FloatSlider(value=1.0)}, title="t")
    png = ex.image.value
    assert png[:4] == b"\x89PNG" and ex.summary.value == "a = 1.0"
    ex.controls["a"].value = 3.0
    assert (
        calls == [1.0, 3.0] and ex.summary.value == "a = 3.0" and ex.image.value != png
    )
    assert repr(ex) == "t(a=3)"
    with pytest.raises(ValueError, match="controls must name at least one widget"):
        FigureExplorer(draw, {})


def test_course_explorers():
    d = discount_explorer([1, 1, -1], gamma=0.5)
    assert "G<sub>0</sub> = 1.250" in d.summary.value  # 1 + 0.5 - 0.25
    with pytest.raises(ValueError, match="rewards must be a non-empty"):
        discount_explorer([])
    with pytest.raises(ValueError, match=r"gamma must be in \[0.0, 1.0\]"):
        discount_explorer([1.0], gamma=2.0)
    g = gridworld_gamma_explorer(example_3_5(), gamma=0.9)
    assert "max v* = 24.42" in g.summary.value
    g.controls["gamma"].value = 0.5
    assert "max v* = 10.32" in g.summary.value


def test_cliff_td_explorer_trains_both_methods():
    from rlbook.widgets import cliff_td_explorer

    ex = cliff_td_explorer(runs=1, episodes=20)
    text = ex.summary.value
    assert "Q-learning: -" in text and "SARSA: -" in text
    ex.controls["epsilon"].value = 0.0
    assert ex.summary.value != text
    assert repr(ex) == "cliff_td_explorer(alpha=0.5, epsilon=0)"


def test_plots_reexports_the_shared_moving_average():
    from rlbook import plots, stats

    assert plots.moving_average is stats.moving_average


def test_explorer_recipe_is_json_and_rebuilds_the_same_figure():
    import json

    from rlbook.widgets import RECIPE_MIME, explorer_from_recipe, render_frames

    g = gridworld_gamma_explorer(example_3_5(), gamma=0.9)
    bundle = g._repr_mimebundle_()
    recipe = bundle[RECIPE_MIME]
    assert "application/vnd.jupyter.widget-view+json" in bundle
    assert json.loads(json.dumps(recipe)) == recipe  # plain JSON, no image bytes
    assert recipe["slider"] == "gamma" and 0.9 in recipe["frames"]
    assert 10 <= len(recipe["frames"]) <= 13
    assert explorer_from_recipe(recipe).image.value == g.image.value
    frames = render_frames(recipe)
    assert [v for v, _, _ in frames] == recipe["frames"]
    at = recipe["frames"].index(0.9)
    assert frames[at][1] == g.image.value and "max v* = 24.42" in frames[at][2]
    assert len({png for _, png, _ in frames}) == len(frames)


def test_multi_slider_recipe_has_one_frame():
    from rlbook.widgets import RECIPE_MIME, cliff_td_explorer, render_frames

    ex = cliff_td_explorer(runs=1, episodes=20)
    recipe = ex._repr_mimebundle_()[RECIPE_MIME]
    assert recipe["slider"] is None and recipe["frames"] == []
    assert recipe["values"] == {"alpha": 0.5, "epsilon": 0.1}
    ((value, png, text),) = render_frames(recipe)
    assert value is None and png == ex.image.value and text == ex.summary.value


def test_recipe_factory_must_be_rlbook():
    from rlbook.widgets import explorer_from_recipe

    with pytest.raises(ValueError, match="recipe factory must be 'rlbook.module"):
        explorer_from_recipe({"factory": "os:system", "kwargs": {}})


def test_discount_explorer_ends_at_the_fall():
    from rlbook.widgets import ROBOT_EPISODE

    d = discount_explorer(gamma=0.5)
    assert ROBOT_EPISODE[-1] == -1 and set(ROBOT_EPISODE[:-1]) == {1}
    ax = d.figure.axes[0]
    assert ax.get_xlim()[1] < len(ROBOT_EPISODE)  # nothing drawn after the fall
    assert any(line.get_label() == "episode ends" for line in ax.get_lines())
    with pytest.raises(ValueError, match="rewards must be finite"):
        discount_explorer([1.0, float("nan")])


def test_explorer_labels_fit_in_the_figure():
    g = gridworld_gamma_explorer(example_3_5(), gamma=0.9)
    for ex in (discount_explorer(), g):
        fig = ex.figure
        assert fig.get_layout_engine() is not None  # constrained layout
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        renderer = canvas.get_renderer()
        box = fig.bbox
        for ax in fig.axes:
            for label in (ax.xaxis.label, ax.yaxis.label, ax.title):
                if label.get_text():
                    ext = label.get_window_extent(renderer)
                    assert box.x0 - 1 <= ext.x0 and ext.x1 <= box.x1 + 1
                    assert box.y0 - 1 <= ext.y0 and ext.y1 <= box.y1 + 1
