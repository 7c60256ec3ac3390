"""nbconvert exporters: ``jupyter nbconvert --to rlbook-student|rlbook-instructor``.

Both write one chapter as a self-contained HTML page (JupyterLab's look, from
nbconvert's ``lab`` template) that works offline: math is typeset by the local
MathJax 2.7 of the ``jupyter-server-mathjax`` package, written beside the page as
``mathjax/`` (one copy serves every page of an ``--output-dir``); there is no
require.js, no widget manager and no other script, stylesheet or font from the
network; every explorer is its static figure, or for a one-slider explorer the
book's scrubber over frames rendered during the conversion
(:func:`rlbook.course.book_widgets.static_widget_outputs`).

* ``rlbook-student``: the student book's page (:func:`rlbook.course.hygiene.
  student_page`): every solution region replaced by ``raise NotImplementedError``,
  the outputs of solution and check cells removed.
* ``rlbook-instructor``: the chapter as committed, solutions and check outputs
  included.

They are registered under the ``nbconvert.exporters`` entry point in
``pyproject.toml``; from Python, ``RlbookStudentExporter().from_filename(path)``
returns ``(html, resources)`` with the MathJax files in ``resources["outputs"]``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from jinja2 import DictLoader
from nbconvert.exporters import HTMLExporter
from traitlets import default

from rlbook.course.book_widgets import static_widget_outputs
from rlbook.course.hygiene import student_page

__all__ = [
    "MATHJAX_DIR",
    "RlbookInstructorExporter",
    "RlbookStudentExporter",
    "mathjax_files",
]

#: The folder, beside each page, that holds the local MathJax.
MATHJAX_DIR = "mathjax"
_STATIC = Path(__file__).parent / "static"
_TEMPLATE = "rlbook-page.html.j2"
#: MathJax 2.7 (what nbconvert's templates configure), from jupyter-server-mathjax
_MATHJAX = "mathjax/MathJax.js?config=TeX-AMS-MML_HTMLorMML-full,Safe"
_TEX_FONT_SELECTORS = [
    *(
        f'[class="MJX-tex-{v}"]'
        for v in ("oldstyle", "oldstyle-bold", "caligraphic", "caligraphic-bold")
    ),
    *(
        f'[mathvariant="{v}"]'
        for v in ("double-struck", "script", "fraktur", "bold-script", "bold-fraktur")
    ),
]


def _mathjax_tree() -> Path:
    """The MathJax 2.7 files of the ``jupyter-server-mathjax`` package."""
    try:
        import jupyter_server_mathjax
    except ImportError as err:
        raise RuntimeError(
            "the exporters need MathJax 2.7 from the jupyter-server-mathjax package: "
            "python -m pip install -r environment.txt"
        ) from err
    static = Path(jupyter_server_mathjax.__file__).parent / "static"
    if not (static / "MathJax.js").is_file():
        raise RuntimeError("no MathJax.js in the jupyter-server-mathjax package")
    return static


def _mathjax_config() -> str:
    config = {
        "tex2jax": {
            "inlineMath": [["$", "$"], ["\\(", "\\)"]],
            "displayMath": [["$$", "$$"], ["\\[", "\\]"]],
            "processEscapes": True,
            "processEnvironments": True,
        },
        "TeX": {"equationNumbers": {"autoNumber": "AMS", "useLabelIds": True}},
        "displayAlign": "center",
        "messageStyle": "none",
        # the package ships only the STIX-Web fonts
        "HTML-CSS": {
            "availableFonts": ["STIX-Web"],
            "preferredFont": "STIX-Web",
            "webFont": "STIX-Web",
            "imageFont": None,
        },
        "NativeMML": {
            "styles": {sel: {"font-family": "inherit"} for sel in _TEX_FONT_SELECTORS}
        },
    }
    return json.dumps(config, indent=1, sort_keys=True)


def _template() -> str:
    """The page: nbconvert's lab template without its remote scripts."""
    script = (_STATIC / "rlbook-explorer.js").read_text(encoding="utf-8")
    css = (_STATIC / "rlbook.css").read_text(encoding="utf-8")
    return f"""{{%- extends 'index.html.j2' -%}}
{{%- block html_head_js_requirejs -%}}{{%- endblock html_head_js_requirejs -%}}
{{% block jupyter_widgets %}}{{% endblock jupyter_widgets %}}
{{%- block html_head_js_mermaidjs -%}}{{%- endblock html_head_js_mermaidjs -%}}
{{%- block html_head_js_mathjax -%}}
<script type="text/x-mathjax-config">
MathJax.Hub.Config({_mathjax_config()});
</script>
<script src="{{{{ resources.mathjax_url }}}}"></script>
{{%- endblock html_head_js_mathjax -%}}
{{% block extra_css %}}
<style type="text/css">
{css}
</style>
<script>
{script}
</script>
{{% endblock extra_css %}}
"""


def mathjax_files() -> dict[str, bytes]:
    """Every file of the local MathJax, by its path beside the page
    (``mathjax/MathJax.js``, ...)."""
    tree = _mathjax_tree()
    return {
        f"{MATHJAX_DIR}/{p.relative_to(tree).as_posix()}": p.read_bytes()
        for p in sorted(tree.rglob("*"))
        if p.is_file()
    }


class _RlbookExporter(HTMLExporter):
    """An offline HTML page of one chapter (see :mod:`rlbook.course.exporters`)."""

    export_from_notebook = None  # not in JupyterLab's "Save and Export" menu
    edition = "instructor"

    @default("template_name")
    def _template_name_default(self) -> str:
        return "lab"

    @default("template_file")
    def _template_file_default(self) -> str:
        return _TEMPLATE

    @default("mathjax_url")
    def _mathjax_url_default(self) -> str:
        return _MATHJAX.replace("mathjax/", f"{MATHJAX_DIR}/", 1)

    @default("extra_loaders")
    def _extra_loaders_default(self) -> list[Any]:
        return [DictLoader({_TEMPLATE: _template()})]

    def _prepare(self, nb: dict[str, Any], name: str) -> dict[str, Any]:
        return json.loads(json.dumps(nb))

    def from_notebook_node(self, nb, resources=None, **kw):
        import nbformat

        resources = self._init_resources(resources)
        name = resources.get("metadata", {}).get("name", "notebook")
        page = self._prepare(json.loads(nbformat.writes(nb)), f"{name}.ipynb")
        static_widget_outputs(page)
        resources.setdefault("outputs", {}).update(mathjax_files())
        node = nbformat.reads(json.dumps(page), as_version=4)
        return super().from_notebook_node(node, resources=resources, **kw)


class RlbookStudentExporter(_RlbookExporter):
    """``--to rlbook-student``: solutions stubbed, solution and check outputs gone."""

    edition = "student"

    def _prepare(self, nb: dict[str, Any], name: str) -> dict[str, Any]:
        return student_page(nb, name)


class RlbookInstructorExporter(_RlbookExporter):
    """``--to rlbook-instructor``: the chapter with its solutions and checks."""
