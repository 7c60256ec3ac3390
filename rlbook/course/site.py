"""The student and instructor book sites (Sphinx + myst-nb + sphinx-book-theme).

:func:`build_site` reads the executed chapters, prepares one Sphinx source folder per
edition (the student transformation, explorers as static HTML, a generated front
page), lets Sphinx build each, and finishes with what Sphinx does not do: a local
MathJax 2 copy, the student notebooks behind each page's download button, and the
output folder replaced as a whole.
"""

from __future__ import annotations

import io
import json
import os
import re
import shutil
import tempfile
from pathlib import Path
from typing import Any

from rlbook.course.book_widgets import render_recipes, static_widget_outputs
from rlbook.course.hygiene import (
    _source,
    notebook_paths,
    student_page,
    student_version,
)

__all__ = ["EDITIONS", "MARKER", "build_site", "chapter_info", "read_notebooks"]

EDITIONS = ("student", "instructor")
#: A file every build leaves in its output folder: only such a folder is replaced.
MARKER = ".rlbook-build"
_STATIC = Path(__file__).parent / "static"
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
_BOOK = "rlbook — reinforcement learning, chapter by chapter"


def read_notebooks(folder: str | Path) -> dict[str, dict[str, Any]]:
    """The chapters ``NN_*.ipynb`` of ``folder`` as dicts, by file stem.

    Raises
    ------
    ValueError
        If ``folder`` is not a folder, holds no chapter, or a chapter does not parse
        as a notebook (naming it).
    """
    import nbformat

    paths = notebook_paths(folder, "[0-9][0-9]_*.ipynb", "notebooks")
    chapters = {}
    for path in paths:
        try:
            nb = nbformat.read(path, as_version=4)
            nbformat.validate(nb)
        except Exception as err:  # nbformat raises several unrelated types
            raise ValueError(
                f"{path.name} is not a readable notebook: {type(err).__name__}: "
                f"{str(err).splitlines()[0] if str(err) else ''}"
            ) from None
        chapters[path.stem] = json.loads(nbformat.writes(nb))
    return chapters


def chapter_info(nb: dict[str, Any]) -> dict[str, str]:
    """Title, one-line summary and run time read from a chapter's first cell.

    The summary is the first clause of "**After this chapter you can** ..."; the
    run time is the "**Runs in** ..." sentence.
    """
    head = _source(nb["cells"][0])
    title = head.lstrip().splitlines()[0].lstrip("#").strip()
    text = " ".join(head.split())
    can = re.search(r"\*\*After this chapter you can\*\*\s*(.+?)(?:\*\*|$)", text)
    summary = ""
    if can:
        summary = can.group(1).strip(" -")
        summary = re.split(r";|\. |, and (?=[a-z]+ )|\s- ", summary)[0].rstrip(" .,")
        summary = "You can " + summary + "."
    runs = re.search(r"\*\*Runs in\*\*\s*(.+?\.)(?:\s|$)", text)
    return {
        "title": title,
        "summary": summary,
        "runtime": f"Runs in {runs.group(1)}" if runs else "",
    }


def _front_page(chapters: dict[str, dict[str, Any]], edition: str) -> str:
    notes = {
        "student": (
            "Student edition. Each chapter shows its results; the exercises are left "
            "for you. Every page's download button (top right) gives its notebook "
            "with the answers removed: open it in JupyterLab, write your answer where "
            "it says `raise NotImplementedError`, and run the check cell below it."
        ),
        "instructor": (
            "Instructor edition: the chapters with their solutions, each folded under "
            '"Show solution". The student edition is built beside this one.'
        ),
    }
    lines = [
        f"# {_BOOK}",
        "",
        "A reinforcement-learning course you run on a laptop CPU with no network: "
        "from the agent–environment loop through Markov decision processes, dynamic "
        "programming and tabular Q-learning to the CS229 inverted pendulum, backed by "
        "the small tested Python package `rlbook` that the chapters import.",
        "",
        "```{container} rlbook-edition",
        notes[edition],
        "```",
        "",
        "## Chapters",
        "",
    ]
    for stem, nb in chapters.items():
        info = chapter_info(nb)
        lines += [
            "````{container} rlbook-card",
            f"**[{info['title']}]({stem}.ipynb)**",
            "",
            info["summary"],
            "",
            "```{container} rlbook-runtime",
            info["runtime"],
            "```",
            "````",
            "",
        ]
    lines += ["```{toctree}", ":hidden:", ":maxdepth: 2", "", *chapters, "```", ""]
    return "\n".join(lines)


def _conf(edition: str) -> str:
    settings: dict[str, Any] = {
        "project": "rlbook",
        "author": "rlbook",
        "copyright": "rlbook authors",
        "html_title": f"rlbook ({edition} edition)",
        "extensions": ["myst_nb"],
        "exclude_patterns": ["_build", "**.ipynb_checkpoints"],
        "nb_execution_mode": "off",
        "nb_ipywidgets_js": {},
        "nb_merge_streams": True,
        "nb_code_prompt_show": "Show solution",
        "nb_code_prompt_hide": "Hide solution",
        "myst_update_mathjax": False,
        "myst_enable_extensions": ["dollarmath", "amsmath"],
        "mathjax_path": _MATHJAX,
        "mathjax3_config": None,
        "mathjax2_config": {
            "tex2jax": {"processEscapes": True},
            # the hidden MathML for screen readers asks for TeX fonts by variant;
            # the package ships only STIX-Web, which the visible math uses
            "NativeMML": {
                "styles": {
                    sel: {"font-family": "inherit"} for sel in _TEX_FONT_SELECTORS
                }
            },
            "HTML-CSS": {
                "availableFonts": ["STIX-Web"],
                "preferredFont": "STIX-Web",
                "webFont": "STIX-Web",
                "imageFont": None,
            },
        },
        "html_theme": "sphinx_book_theme",
        "html_theme_options": {
            "use_download_button": True,
            "use_fullscreen_button": False,
            "show_toc_level": 2,
            "home_page_in_toc": True,
            "navigation_with_keys": True,
        },
        "html_static_path": ["_static"],
        "html_favicon": "_static/favicon.svg",
        "html_css_files": ["rlbook.css"],
        "html_js_files": ["rlbook-explorer.js"],
        "html_sourcelink_suffix": "",
        "html_copy_source": True,
        "html_last_updated_fmt": None,
        "html_permalinks_icon": "#",
        "suppress_warnings": ["myst.header", "mystnb.unknown_mime_type"],
    }
    body = "\n".join(f"{k} = {v!r}" for k, v in settings.items())
    return f"# Generated by python -m rlbook.course build\n{body}\n"


def _stage(
    src: Path,
    chapters: dict[str, dict[str, Any]],
    edition: str,
    frames: dict[str, str],
) -> None:
    import nbformat

    (src / "_static").mkdir(parents=True)
    for asset in sorted(_STATIC.iterdir()):
        shutil.copyfile(asset, src / "_static" / asset.name)
    (src / "conf.py").write_text(_conf(edition), encoding="utf-8")
    (src / "index.md").write_text(_front_page(chapters, edition), encoding="utf-8")
    for stem, nb in chapters.items():
        if edition == "student":
            page = student_page(nb, f"{stem}.ipynb")
        else:
            page = json.loads(json.dumps(nb))
            for cell in page["cells"]:
                if "solution" in cell.get("metadata", {}).get("tags", []):
                    cell["metadata"]["tags"] = [*cell["metadata"]["tags"], "hide-input"]
        static_widget_outputs(page, frames)
        nbformat.write(nbformat.from_dict(page), src / f"{stem}.ipynb")


def _sphinx(src: Path, out: Path, doctrees: Path) -> list[str]:
    """Build ``src`` into ``out``; returns Sphinx's warnings."""
    from sphinx.application import Sphinx
    from sphinx.util.console import nocolor
    from sphinx.util.docutils import docutils_namespace, patch_docutils

    nocolor()

    status, warnings = io.StringIO(), io.StringIO()
    with patch_docutils(src), docutils_namespace():
        app = Sphinx(
            str(src),
            str(src),
            str(out),
            str(doctrees),
            "html",
            status=status,
            warning=warnings,
            freshenv=True,
        )
        app.build(force_all=True)
        if app.statuscode:
            raise RuntimeError("Sphinx failed:\n" + warnings.getvalue())
    return [w for w in warnings.getvalue().splitlines() if w.strip()]


def _mathjax_tree() -> Path:
    try:
        import jupyter_server_mathjax
    except ImportError as err:
        raise RuntimeError(
            "the book needs MathJax 2.7 from the jupyter-server-mathjax package: "
            "python -m pip install -r environment.txt"
        ) from err
    static = Path(jupyter_server_mathjax.__file__).parent / "static"
    if not (static / "MathJax.js").is_file():
        raise RuntimeError(
            f"no MathJax.js in the jupyter-server-mathjax package {static}"
        )
    return static


def _finish(site: Path, chapters: dict[str, dict[str, Any]], edition: str) -> None:
    """Local MathJax, the downloadable notebooks, no build caches."""
    import nbformat

    shutil.copytree(_mathjax_tree(), site / "_static" / "mathjax")
    for stem, nb in chapters.items():
        keep = student_version(nb, f"{stem}.ipynb") if edition == "student" else nb
        nbformat.write(nbformat.from_dict(keep), site / "_sources" / f"{stem}.ipynb")
    (site / ".buildinfo").unlink(missing_ok=True)
    shutil.rmtree(site / ".doctrees", ignore_errors=True)


def _check_out(out: Path, notebooks: Path) -> None:
    if out.exists() and not out.is_dir():
        raise ValueError(f"out: {str(out)!r} is a file, not a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / MARKER).is_file():
        raise ValueError(
            f"out: {str(out)!r} holds other files and is not a previous build "
            f"(no {MARKER} in it); the build replaces its output folder as a whole, "
            "so give an empty or new folder, e.g. --out _build"
        )
    target = out.resolve()
    for keep, what in ((notebooks.resolve(), "the notebooks"), (Path.cwd(), "this")):
        if target == keep or target in keep.parents:
            raise ValueError(f"out: {str(out)!r} would replace {what} folder")


def _execute(chapters: dict[str, dict[str, Any]], folder: Path) -> None:
    import nbformat
    from nbclient import NotebookClient

    for stem, nb in chapters.items():
        node = nbformat.from_dict(nb)
        NotebookClient(
            node,
            timeout=600,
            kernel_name="python3",
            resources={"metadata": {"path": str(folder)}},
        ).execute()
        chapters[stem] = json.loads(nbformat.writes(node))


def build_site(
    notebooks: str | Path = "notebooks",
    out: str | Path = "_build",
    *,
    execute: bool = False,
) -> dict[str, Any]:
    """Build ``out/student/`` and ``out/instructor/`` from the executed chapters.

    Also writes ``out/notebooks/`` (the student notebooks) and ``out/data/`` (a copy
    of the ``data/`` folder beside ``notebooks``, so the student notebooks'
    ``../data/...`` paths resolve). ``out`` is replaced as a whole: it must be new,
    empty or a previous build. Nothing is executed unless ``execute``.

    Returns
    -------
    dict
        ``{"out": Path, "pages": [...], "warnings": [...]}``: the HTML pages
        written (relative to ``out``) and Sphinx's warnings.

    Raises
    ------
    ValueError
        For a notebooks folder without chapters, a chapter that does not parse, a
        solution cell that breaks the marker rule, an ``out`` that is a file or a
        folder holding other things.
    """
    import nbformat

    notebooks, out = Path(notebooks), Path(out)
    _check_out(out, notebooks)
    chapters = read_notebooks(notebooks)
    if execute:
        _execute(chapters, notebooks)
    students = {s: student_version(nb, f"{s}.ipynb") for s, nb in chapters.items()}
    out.parent.mkdir(parents=True, exist_ok=True)
    warnings: list[str] = []
    # explorer recipe -> HTML, rendered once for both editions
    frames = render_recipes(list(chapters.values()))
    with tempfile.TemporaryDirectory(prefix=".rlbook-", dir=out.parent) as tmp:
        tmp_path, new = Path(tmp), Path(tmp) / "out"
        new.mkdir()
        for edition in EDITIONS:
            src = tmp_path / "src" / edition
            _stage(src, chapters, edition, frames)
            # myst-nb writes beside the output folder (jupyter_execute/): keep it
            # out of the build
            html = tmp_path / "html" / edition / edition
            warnings += _sphinx(src, html, tmp_path / "doctrees" / edition)
            _finish(html, chapters, edition)
            os.replace(html, new / edition)
        (new / "notebooks").mkdir()
        for stem, nb in students.items():
            nbformat.write(nbformat.from_dict(nb), new / "notebooks" / f"{stem}.ipynb")
        data = notebooks.parent / "data"
        if data.is_dir():
            shutil.copytree(data, new / "data")
        (new / MARKER).write_text("rlbook course build\n", encoding="utf-8")
        if out.exists():
            shutil.rmtree(out)
        os.replace(new, out)
    pages = sorted(str(p.relative_to(out)) for p in out.rglob("*.html"))
    return {"out": out, "pages": pages, "warnings": warnings}
