"""Widget outputs as static HTML for the book (no kernel, no widget renderer).

An explorer's output carries a JSON recipe (:data:`rlbook.widgets.RECIPE_MIME`):
the build makes the explorer again and renders its frames, so a one-slider
explorer becomes a small scrubber over frames rendered now (``rlbook-explorer.js``)
and a multi-slider explorer its default frame with a caption. Outputs without a
recipe (notebooks executed before explorers had one, or other widgets) show the
figure and text saved in the notebook's widget state, if any, else a note.
"""

from __future__ import annotations

import base64
import html
import json
from typing import Any

from rlbook.widgets import RECIPE_MIME, render_frames

__all__ = ["WIDGET_VIEW", "render_recipes", "static_widget_outputs"]

WIDGET_VIEW = "application/vnd.jupyter.widget-view+json"
_LIVE = "interactive in JupyterLab"


def _img(png: bytes, alt: str, hidden: bool) -> str:
    data = base64.b64encode(png).decode("ascii")
    return (
        f'<img class="rlbook-frame" alt="{html.escape(alt)}"'
        f'{" hidden" if hidden else ""} src="data:image/png;base64,{data}">'
    )


def _fmt(value: Any) -> str:
    return f"{value:.2f}" if isinstance(value, float) else str(value)


def _caption(values: dict[str, Any]) -> str:
    shown = ", ".join(f"{k} = {_fmt(v)}" for k, v in values.items())
    return f'<p class="rlbook-caption">Shown at {html.escape(shown)}; {_LIVE}.</p>'


def _scrubber(recipe: dict[str, Any], frames: list[tuple[Any, bytes, str]]) -> str:
    slider = recipe["slider"]
    current = recipe["values"][slider]
    start = min(range(len(frames)), key=lambda i: abs(frames[i][0] - current))
    parts = [f'<div class="rlbook-explorer" data-start="{start}">']
    for i, (value, png, _) in enumerate(frames):
        parts.append(
            _img(png, f"{recipe['title']} at {slider} = {_fmt(value)}", i != start)
        )
    for i, (_, _, summary) in enumerate(frames):
        hidden = " hidden" if i != start else ""
        parts.append(f'<div class="rlbook-summary"{hidden}>{summary}</div>')
    values = " ".join(html.escape(_fmt(v)) for v, _, _ in frames)
    parts.append(
        f'<label class="rlbook-slider">{html.escape(slider)} = '
        f"<output>{html.escape(_fmt(frames[start][0]))}</output> "
        f'<input type="range" min="0" max="{len(frames) - 1}" step="1" '
        f'value="{start}" data-values="{values}" '
        f'aria-label="{html.escape(slider)}"></label>'
    )
    parts.append(
        f'<p class="rlbook-caption">{len(frames)} frames rendered when the book was '
        f"built; every value is {_LIVE}.</p></div>"
    )
    return "\n".join(parts)


def _from_recipe(recipe: dict[str, Any]) -> str:
    frames = render_frames(recipe)
    if recipe.get("slider"):
        return _scrubber(recipe, frames)
    _, png, summary = frames[0]
    return (
        f'<div class="rlbook-explorer">{_img(png, recipe["title"], False)}\n'
        f'<div class="rlbook-summary">{summary}</div>\n'
        f"{_caption(recipe['values'])}</div>"
    )


def _saved_state(model_id: str, state: dict[str, Any]) -> str | None:
    """The images, texts and slider values of a saved widget and its children."""
    images, texts, values = [], [], {}

    def visit(mid: str) -> None:
        model = state.get(mid)
        if model is None:
            return
        name, s = model.get("model_name", ""), model.get("state", {})
        if name == "ImageModel":
            buffers = model.get("buffers", [])
            if buffers and buffers[0].get("encoding") == "base64":
                images.append(base64.b64decode(buffers[0]["data"]))
        elif name == "HTMLModel" and s.get("value"):
            texts.append(s["value"])
        elif "Slider" in name and s.get("description"):
            values[s["description"]] = s.get("value")
        for child in s.get("children", []):
            visit(str(child).removeprefix("IPY_MODEL_"))

    visit(model_id)
    if not images and not texts:
        return None
    body = [_img(png, "explorer", False) for png in images]
    body += [f'<div class="rlbook-summary">{t}</div>' for t in texts]
    caption = _caption(values) if values else f'<p class="rlbook-caption">{_LIVE}.</p>'
    return '<div class="rlbook-explorer">' + "\n".join(body) + caption + "</div>"


def _recipe_key(recipe: dict[str, Any]) -> str:
    return json.dumps(recipe, sort_keys=True)


def render_recipes(notebooks: list[dict[str, Any]], workers: int = 2) -> dict[str, str]:
    """The HTML of every explorer recipe in ``notebooks``, by recipe key, rendered
    in ``workers`` processes (matplotlib is the build's slowest part)."""
    recipes = {
        _recipe_key(r): r
        for nb in notebooks
        for cell in nb.get("cells", [])
        for out in cell.get("outputs", [])
        if (r := out.get("data", {}).get(RECIPE_MIME)) is not None
    }
    keys = sorted(recipes)
    if workers <= 1 or len(keys) <= 1:
        return {k: _from_recipe(recipes[k]) for k in keys}
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=min(workers, len(keys))) as pool:
        html_parts = list(pool.map(_from_recipe, [recipes[k] for k in keys]))
    return dict(zip(keys, html_parts, strict=True))


def static_widget_outputs(
    nb: dict[str, Any], cache: dict[str, str] | None = None
) -> int:
    """Replace every widget output of ``nb`` (in place) by static HTML; drop the
    saved widget state. Returns the number of outputs replaced.

    ``cache`` maps a recipe (as sorted JSON) to its HTML, so that a build renders
    each explorer's frames once for both editions.
    """
    cache = {} if cache is None else cache
    meta = nb.get("metadata", {})
    saved = meta.pop("widgets", {}).get("application/vnd.jupyter.widget-state+json", {})
    state = saved.get("state", {})
    count = 0
    for cell in nb.get("cells", []):
        for out in cell.get("outputs", []):
            data = out.get("data", {})
            if WIDGET_VIEW not in data and RECIPE_MIME not in data:
                continue
            recipe = data.get(RECIPE_MIME)
            if recipe is not None:
                key = _recipe_key(recipe)
                if key not in cache:
                    cache[key] = _from_recipe(recipe)
                body = cache[key]
            else:
                mid = data[WIDGET_VIEW].get("model_id", "")
                body = _saved_state(mid, state) or (
                    f'<p class="rlbook-caption">A widget: {_LIVE}.</p>'
                )
            out["data"] = {"text/html": body, "text/plain": data.get("text/plain", "")}
            count += 1
    return count
