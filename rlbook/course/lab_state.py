"""Stored notebook state that JupyterLab shows and saves back unchanged.

Two things JupyterLab does to a chapter that nbconvert executed:

* **It rewrites numbers on save.** The notebook reaches the browser as JSON, where
  ``1.0`` and ``1`` are the same number, and comes back as ``1``: every
  integral float that the kernel stored (a slider's ``"max": 1.0`` in the saved
  widget state, an explorer recipe's ``"frames": [0.0, ...]``) changes on the first
  save, with no edit. :func:`lab_stable` stores them as integers, which JupyterLab
  keeps, and which compare equal to the floats a fresh kernel produces (nbval
  compares JSON outputs with ``==``). It also gives the kernelspec the display
  name that ipykernel installs, "Python 3 (ipykernel)", which JupyterLab writes
  into the notebook when it starts the kernel.
* **It shows an explorer only as text before the kernel runs.** JupyterLab renders
  a widget view only in a trusted notebook; a notebook opened from disk is not
  trusted, so it falls back to the output's ``text/plain``
  (``discount_explorer(gamma=0.9)``) although the saved widget state holds the
  figure. :func:`add_stored_figures` adds that figure to the output as
  ``image/png``, which JupyterLab shows in an untrusted notebook (nbval does not
  compare ``image/png``), while the live widget still wins once the kernel draws
  it.

``python -m rlbook.course.lab_state NOTEBOOK...`` applies both, in place (atomic
writes), and prints what changed; run it after executing a chapter.
"""

from __future__ import annotations

import copy
import difflib
import json
import sys
from pathlib import Path
from typing import Any

__all__ = ["KERNEL_DISPLAY_NAME", "add_stored_figures", "lab_stable", "main"]

#: The display name of the ``python3`` kernelspec that ipykernel installs.
KERNEL_DISPLAY_NAME = "Python 3 (ipykernel)"
_VIEW = "application/vnd.jupyter.widget-view+json"
_STATE = "application/vnd.jupyter.widget-state+json"


def _integral(value: Any) -> Any:
    """``value`` with every integral float (``1.0``) replaced by its int, as a
    JavaScript JSON round trip writes it; non-finite floats are left alone."""
    if isinstance(value, float):
        return int(value) if value.is_integer() else value
    if isinstance(value, dict):
        return {k: _integral(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_integral(v) for v in value]
    return value


def lab_stable(nb: dict[str, Any]) -> dict[str, Any]:
    """A copy of ``nb`` that JupyterLab saves back byte for byte.

    Every integral float in the notebook's JSON (widget state, JSON outputs,
    metadata) becomes an int, and a ``python3`` kernelspec gets ipykernel's
    display name. Sources and text outputs are strings and are not touched.

    Examples
    --------
    >>> nb = {"metadata": {"kernelspec": {"name": "python3", "display_name": "P"}},
    ...       "cells": [{"outputs": [{"data": {"a/b+json": {"x": [0.0, 0.5]}}}]}]}
    >>> out = lab_stable(nb)
    >>> out["cells"][0]["outputs"][0]["data"]["a/b+json"], out["metadata"]["kernelspec"]
    ({'x': [0, 0.5]}, {'name': 'python3', 'display_name': 'Python 3 (ipykernel)'})
    """
    out = _integral(copy.deepcopy(nb))
    spec = out.get("metadata", {}).get("kernelspec")
    if isinstance(spec, dict) and spec.get("name") == "python3":
        spec["display_name"] = KERNEL_DISPLAY_NAME
    return out


def _widget_png(state: dict[str, Any], model_id: str) -> str | None:
    """The base64 PNG of the first image widget under ``model_id``, if saved."""
    seen, todo = set(), [model_id]
    while todo:
        mid = todo.pop(0)
        model = state.get(mid)
        if mid in seen or not isinstance(model, dict):
            continue
        seen.add(mid)
        if model.get("model_name") == "ImageModel":
            for buf in model.get("buffers", []):
                if buf.get("encoding") == "base64" and buf.get("path") == ["value"]:
                    return buf["data"]
        children = model.get("state", {}).get("children", [])
        todo += [str(c).removeprefix("IPY_MODEL_") for c in children]
    return None


def add_stored_figures(nb: dict[str, Any]) -> int:
    """Give every widget output of ``nb`` (in place) its saved figure as
    ``image/png``; returns how many outputs gained one.

    The figure is the first ``Image`` widget under the output's model in the
    notebook's saved widget state; outputs whose model holds none, or that already
    carry an ``image/png``, are left as they are.
    """
    saved = nb.get("metadata", {}).get("widgets", {}).get(_STATE, {})
    state = saved.get("state", {})
    added = 0
    for cell in nb.get("cells", []):
        for output in cell.get("outputs", []):
            data = output.get("data", {})
            if _VIEW not in data or "image/png" in data:
                continue
            png = _widget_png(state, str(data[_VIEW].get("model_id", "")))
            if png is not None:
                data["image/png"] = png
                added += 1
    return added


def _rewrite(path: Path) -> str:
    import nbformat

    from rlbook.course.workbook import _atomic_write

    raw = path.read_text(encoding="utf-8")
    nb = lab_stable(json.loads(raw))
    figures = add_stored_figures(nb)
    text = nbformat.writes(nbformat.from_dict(nb))
    text = text if text.endswith("\n") else text + "\n"
    if text == raw:
        return f"{path.name}: unchanged"
    _atomic_write(path, text.encode("utf-8"))
    old = raw.splitlines()
    lines = sum(
        line.startswith("-") and not line.startswith("---")
        for line in difflib.unified_diff(old, text.splitlines(), lineterm="", n=0)
    )
    return f"{path.name}: {figures} explorer figures added, {lines} lines changed"


def main(argv: list[str] | None = None) -> int:
    """``python -m rlbook.course.lab_state NOTEBOOK...``: apply
    :func:`lab_stable` and :func:`add_stored_figures` in place."""
    paths = [Path(p) for p in (sys.argv[1:] if argv is None else argv)]
    if not paths:
        print("usage: python -m rlbook.course.lab_state NOTEBOOK...", file=sys.stderr)
        return 2
    for path in paths:
        try:
            print(_rewrite(path))
        except (OSError, ValueError) as err:
            print(f"error: {path}: {err}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
