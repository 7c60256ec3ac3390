"""A slider explorer whose figure lives inside the widget (chapters 1, 3, 4, 8).

Why not ``ipywidgets.interact`` with ``plt.show()``? Its output goes through an
``Output`` widget, which a notebook validator without a browser sees as stray
stdout. Here the figure is rendered to PNG and shown in an ``Image`` widget and the
key numbers in an ``HTML`` widget, so the cell's only output is the widget itself:
it redraws live in JupyterLab and is stable under nbval.

A live widget needs a kernel, which a static book page does not have. So beside the
widget view an explorer also shows a small JSON *recipe* under the MIME type
:data:`RECIPE_MIME`: the factory that made it, its JSON arguments, the slider and
the slider values worth a frame. The book build (``python -m rlbook.course build``)
calls :func:`explorer_from_recipe` and :func:`render_frames` to draw those frames, so
a one-slider explorer gets a working slider in the HTML. The recipe holds no image
bytes (PNG bytes differ between matplotlib versions; nbval compares the recipe as
text).
"""

from __future__ import annotations

import importlib
import io
from collections.abc import Callable
from typing import Any

import ipywidgets as widgets
import matplotlib
import matplotlib.image
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = [
    "RECIPE_MIME",
    "FigureExplorer",
    "explorer_from_recipe",
    "figure_png",
    "frame_values",
    "render_frames",
]

#: MIME type of the JSON recipe an explorer adds to its display data.
RECIPE_MIME = "application/vnd.rlbook.explorer+json"

#: About this many frames are rendered for a one-slider explorer in the book.
N_FRAMES = 12


def _saves_as_drawn() -> bool:
    """Whether ``savefig`` would print a figure as it draws itself: the
    ``savefig.*`` settings that change colours or crop the figure at their
    defaults."""
    rc = matplotlib.rcParams
    return (
        rc["savefig.bbox"] is None
        and not rc["savefig.transparent"]
        and all(
            isinstance(rc[k], str) and rc[k] == "auto"
            for k in ("savefig.facecolor", "savefig.edgecolor")
        )
    )


def figure_png(fig: Any, dpi: float = 80) -> bytes:
    """Render a matplotlib figure to PNG bytes (no date or version metadata).

    The bytes of ``fig.savefig(buf, format="png", dpi=dpi, metadata={"Software":
    None})``, drawn once instead of twice: for a figure with a layout engine (an
    explorer's is constrained) ``savefig`` draws it once without rendering to lay
    it out and again to render, while an Agg canvas lays it out and renders in one
    draw. With ``savefig.*`` settings that crop or recolour the figure, this is
    ``savefig`` itself. The figure keeps its canvas and dpi.
    """
    number = isinstance(dpi, (int, float)) and not isinstance(dpi, bool)
    if not (number and 0 < dpi < float("inf")):
        raise ValueError(f"dpi must be a positive number, got {dpi!r}")
    buf = io.BytesIO()
    if not _saves_as_drawn():
        fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
        return buf.getvalue()
    canvas, old_dpi = fig.canvas, fig.dpi
    agg = FigureCanvasAgg(fig)  # becomes fig's canvas until the end
    try:
        fig.dpi = dpi
        agg._is_saving = True  # as during savefig (artists may ask)
        agg.draw()
        matplotlib.image.imsave(
            buf,
            agg.buffer_rgba(),
            format="png",
            origin="upper",
            dpi=fig.dpi,
            metadata={"Software": None},
        )
    finally:
        fig.dpi = old_dpi
        fig.set_canvas(canvas)
    return buf.getvalue()


def _plain(value: Any) -> Any:
    """``value`` as plain JSON types (numpy scalars and arrays become Python)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return round(float(value), 10)
    if value is None or isinstance(value, str):
        return value
    raise TypeError(f"recipe arguments must be JSON values, got {type(value).__name__}")


def frame_values(control: Any, n: int = N_FRAMES) -> list[Any]:
    """About ``n`` values of a slider, evenly spread over its range on its step
    grid; the one nearest the current value is replaced by the current value."""
    low, high, step = control.min, control.max, control.step
    grid = np.linspace(low, high, n)
    if step:
        grid = low + np.round((grid - low) / step) * step
    grid = np.clip(grid, low, high)
    grid[np.argmin(np.abs(grid - control.value))] = control.value
    if isinstance(control, widgets.IntSlider):
        return sorted({int(round(v)) for v in grid})
    return sorted({round(float(v), 6) for v in grid})


class FigureExplorer(widgets.VBox):
    """Sliders above a figure that ``draw`` redraws whenever a slider moves.

    Parameters
    ----------
    draw : callable
        ``draw(fig, **values) -> str``: draws on the (cleared) matplotlib ``Figure``
        for the current slider values and returns a short HTML/text summary of the
        key numbers, shown under the figure.
    controls : dict
        Name -> ipywidgets control (``FloatSlider``, ``IntSlider``, ``Dropdown`` ...);
        the names are passed to ``draw`` as keyword arguments.
    figsize : tuple
        Figure size in inches. The figure uses matplotlib's constrained layout, so
        axis labels and titles are never cut off.
    title : str
        Shown in the text representation.
    recipe : dict, optional
        ``{"factory": "module:function", "kwargs": {...}}``: how to make this
        explorer again from JSON values, for the book build (see the module
        docstring). Without it the book shows the figure stored with the notebook.
    """

    def __init__(
        self,
        draw: Callable[..., str],
        controls: dict[str, widgets.Widget],
        *,
        figsize: tuple[float, float] = (6.0, 4.0),
        title: str = "explorer",
        dpi: int = 80,
        recipe: dict[str, Any] | None = None,
    ) -> None:
        if not controls:
            raise ValueError("controls must name at least one widget")
        self._draw = draw
        self.controls = dict(controls)
        self._dpi = dpi
        self._title = title
        self._recipe = None
        if recipe is not None:
            self._recipe = {
                "factory": str(recipe["factory"]),
                "kwargs": _plain(recipe.get("kwargs", {})),
            }
        self.figure = Figure(figsize=figsize, layout="constrained")
        self.image = widgets.Image(format="png")
        self.summary = widgets.HTML()
        for control in self.controls.values():
            control.observe(self._on_change, names="value")
        super().__init__(
            [widgets.HBox(list(self.controls.values())), self.image, self.summary]
        )
        self.redraw()

    @property
    def values(self) -> dict[str, Any]:
        """The current value of every control."""
        return {name: c.value for name, c in self.controls.items()}

    def redraw(self) -> str:
        """Redraw for the current values; returns the summary text."""
        self.figure.clear()
        text = self._draw(self.figure, **self.values)
        self.image.value = figure_png(self.figure, self._dpi)
        self.summary.value = text or ""
        return self.summary.value

    def _on_change(self, change: Any) -> None:
        self.redraw()

    @property
    def recipe(self) -> dict[str, Any] | None:
        """The JSON recipe the book build uses (None without a factory)."""
        if self._recipe is None:
            return None
        sliders = [
            name
            for name, c in self.controls.items()
            if isinstance(c, (widgets.FloatSlider, widgets.IntSlider))
        ]
        one = sliders[0] if len(self.controls) == 1 and sliders else None
        return {
            **self._recipe,
            "title": self._title,
            "values": _plain(self.values),
            "slider": one,
            "frames": frame_values(self.controls[one]) if one else [],
        }

    def _repr_mimebundle_(self, **kwargs: Any) -> dict[str, Any]:
        data = super()._repr_mimebundle_(**kwargs)
        recipe = self.recipe
        if data is not None and recipe is not None:
            data[RECIPE_MIME] = recipe
        return data

    def __repr__(self) -> str:
        vals = ", ".join(
            f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}"
            for k, v in self.values.items()
        )
        return f"{self._title}({vals})"


def explorer_from_recipe(recipe: dict[str, Any]) -> FigureExplorer:
    """Make the explorer a recipe describes, at the recipe's slider values."""
    module, _, name = str(recipe.get("factory", "")).partition(":")
    if not module.startswith("rlbook.") or not name:
        raise ValueError(
            f"recipe factory must be 'rlbook.module:function', got {module!r}"
        )
    factory = getattr(importlib.import_module(module), name)
    explorer = factory(**recipe.get("kwargs", {}))
    for key, value in recipe.get("values", {}).items():
        explorer.controls[key].value = value
    return explorer


def render_frames(recipe: dict[str, Any]) -> list[tuple[Any, bytes, str]]:
    """``(value, png, summary)`` for every frame of a recipe: one per slider value
    of a one-slider explorer, else the single frame at the recipe's values."""
    explorer = explorer_from_recipe(recipe)
    slider = recipe.get("slider")
    if not slider:
        return [(None, explorer.image.value, explorer.summary.value)]
    frames = []
    control = explorer.controls[slider]
    for value in recipe["frames"]:
        control.value = value  # redraws when the value changes
        # the control's value: a float slider's 1.0 even if the JSON says 1
        frames.append((control.value, explorer.image.value, explorer.summary.value))
    return frames
