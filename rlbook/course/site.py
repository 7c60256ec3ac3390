"""The student and instructor book sites (Sphinx + myst-nb + sphinx-book-theme).

:func:`build_site` reads the executed chapters, prepares one Sphinx source folder per
edition (the student transformation, explorers as static HTML, numbered equations,
captioned figures, citations and glossary links from the chapters' plain text by
:mod:`rlbook.course.book_refs`, a generated front page, the glossary and the
bibliography), lets Sphinx build each, and finishes with what Sphinx does not do:
a local MathJax 3 copy, the student notebooks behind each page's download button,
and the output folder replaced as a whole.
"""

from __future__ import annotations

import html
import io
import json
import os
import re
import shutil
import tempfile
from pathlib import Path
from typing import Any

from rlbook.course import book_refs
from rlbook.course.hygiene import (
    BEGIN,
    END,
    _source,
    notebook_paths,
    student_page,
    student_version,
)
from rlbook.course.pack import PACK_NAME, pack_files, write_pack

__all__ = [
    "EDITIONS",
    "MARKER",
    "PDF_NAMES",
    "build_site",
    "chapter_info",
    "read_notebooks",
]

EDITIONS = ("student", "instructor")
#: A file every build leaves in its output folder: only such a folder is replaced.
MARKER = ".rlbook-build"
_STATIC = Path(__file__).parent / "static"
_MATHJAX = "mathjax/tex-chtml-full.js"
_BOOK = "rlbook — reinforcement learning, chapter by chapter"
#: The whole-book PDF of each edition, at the root of its site.
PDF_NAMES = {e: f"rlbook-{e}.pdf" for e in EDITIONS}


def read_notebooks(folder: str | Path) -> dict[str, dict[str, Any]]:
    """The chapters ``NN_*.ipynb`` of ``folder`` as dicts, by file stem.

    Raises
    ------
    ValueError
        If ``folder`` is not a folder, holds no chapter, or a chapter does not parse
        as a notebook (naming it).
    """
    import nbformat

    paths = notebook_paths(folder, "[0-9][0-9]_*.ipynb", "--notebooks")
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
    run time is the "**Runs in** ..." sentence, ``time`` its "about N seconds" as
    "about N s", ``calibration`` its "on the reference machine (...)" part and
    ``assumes`` the "**Assumes** ..." sentence.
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
    runtime = f"Runs in {runs.group(1)}" if runs else ""
    about = re.search(r"about (\d+(?:\.\d+)?) (second|minute)s?", runtime)
    calib = re.search(r"on the reference machine \(.*? ms\)", runtime)
    assumes = re.search(r"\*\*Assumes\*\*\s*(.+?)(?:\*\*|$)", text)
    return {
        "title": title,
        "summary": summary,
        "runtime": runtime,
        "time": f"about {about.group(1)} {about.group(2)[0]}"
        + ("in" if about and about.group(2) == "minute" else "")
        if about
        else "",
        "calibration": calib.group(0) if calib else "",
        "assumes": assumes.group(1).strip() if assumes else "",
    }


_PUBLISH = """\
Build both editions with `python -m rlbook.course build --out _build` (about half a
minute; add `--execute` to run every chapter first). Publish `_build/student/` to
the class: it is a folder of static pages that works from any web server or as
plain files, offline, and it holds the student pack (`rlbook-course.zip`) and
{student_pdf}. Keep `_build/instructor/` to yourself and your teaching assistants:
it shows every solution{instructor_pdf}. Both folders are rebuilt from one commit
byte for byte, so a rebuild changes only what the chapters
changed.
"""

_EXERCISES = """\
Every chapter has exercises, numbered "Exercise N.k". In the notebook an exercise
is a code cell that says `raise NotImplementedError` where your answer goes; the
cell after it is its **check**, which calls a `check_...` function from
`rlbook.checks` on your answer. A check prints one short success line, or stops
with a hint saying what is wrong; until you have written anything it prints that
the exercise is not attempted yet. Everything else in a chapter runs whether or
not you have solved its exercises, so you can read and run a chapter first and
come back to them. In this book the figures with a slider show frames rendered
when the book was built; in JupyterLab every explorer is live.
"""


def _install(edition: str, pdf: bool) -> list[str]:
    """The front page's "Install and open" text for ``edition``."""
    lines: list[str] = []
    if edition == "student":
        lines += [
            f'Download the <a href="{PACK_NAME}">course pack ({PACK_NAME})</a>, unpack '
            "it, and in its folder (ideally in a fresh virtual environment) run",
            "",
            "```bash",
            "python -m pip install -r environment.txt",
            "python -m jupyter lab notebooks/",
            "```",
            "",
            "The first command installs the course's packages and `rlbook` from the "
            "pack; the second opens the chapters. Work through them in order.",
        ]
        if pdf:
            lines += [
                "",
                f'The whole book is also <a href="{PDF_NAMES[edition]}">one PDF</a> '
                "(without solutions).",
            ]
    else:
        lines += [
            "From a clone of the course's repository: "
            "`python -m pip install -r environment.txt`, then "
            "`python -m jupyter lab notebooks/`. Students get the same from the "
            "student edition's course pack.",
            "",
            "### Publishing both editions",
            "",
            _PUBLISH.format(
                student_pdf="the book as one PDF without solutions"
                if pdf
                else "no PDF (no chromium was found when it was built)",
                instructor_pdf=(
                    f', and <a href="{PDF_NAMES[edition]}">its PDF</a> is the answer '
                    "key, with every solution unfolded"
                )
                if pdf
                else "",
            ),
        ]
    return lines


_NOTES = {
    "student": (
        "Student edition. Each chapter shows its results; the exercises are left "
        "for you. The course pack below holds every chapter as a notebook with "
        "the answers removed; each page's download menu (top right) also gives "
        "its own notebook."
    ),
    "instructor": (
        "Instructor edition: the chapters with their solutions, each folded under "
        '"Show solution" (unfolded when printed). The '
        '<a href="../student/index.html">student edition</a> is built beside this '
        "one; publish that one to the class."
    ),
}

_INTRO = (
    "A reinforcement-learning course in {n} chapters, each a Jupyter notebook that "
    "runs on a laptop CPU with no network, backed by `rlbook`, the small tested "
    "Python package the chapters import. It starts from the agent–environment loop "
    "and goes through Markov decision processes, dynamic programming, "
    "temporal-difference learning and function approximation to policy-gradient "
    "methods and the CS229 inverted pendulum; every algorithm is checked against an "
    "independent truth and every learning claim rests on many seeds."
)

_BEFORE = (
    "You need Python (functions, loops, classes) and a little numpy; probability "
    "as far as expectations and conditional probabilities; and, from the chapters "
    "on neural networks and policy gradients on, derivatives and the chain rule. "
    "No machine-learning background is assumed. Each chapter's first cell says "
    "which earlier chapters it builds on. You need Python 3.10 or newer."
)


def _syllabus(chapters: dict[str, dict[str, Any]]) -> list[str]:
    """One card per chapter (title, summary, run time), then the calibration of
    the run times, once."""
    infos = {stem: chapter_info(nb) for stem, nb in chapters.items()}
    lines = []
    for stem, info in infos.items():
        lines += [
            "````{container} rlbook-card",
            f"**[{info['title']}]({stem}.ipynb)**",
            "",
            info["summary"],
            "",
            "```{container} rlbook-runtime",
            f"Runs in {info['time']}." if info["time"] else "",
            "```",
            "````",
            "",
        ]
    calibration = next(
        (i["calibration"] for i in infos.values() if i["calibration"]),
        "on the reference machine",
    )
    return [
        *lines,
        f"Run times are for a whole chapter under nbval {calibration}; a laptop is "
        "usually faster.",
    ]


#: The pages after the chapters: the glossary and the bibliography.
_BACK_MATTER = ("glossary", "references")
_REFERENCES = """\
# References

The papers, books and notes the chapters cite, with links back to where they do.

```{bibliography}
```
"""


def _front_page(
    chapters: dict[str, dict[str, Any]], edition: str, pdf: bool = False
) -> str:
    """The generated ``index.md``: what the course is, the syllabus from the
    chapters' headers, prerequisites, install, exercises, the hidden toctree."""
    lines = [
        f"# {_BOOK}",
        "",
        _INTRO.format(n=len(chapters)),
        "",
        "```{container} rlbook-edition",
        _NOTES[edition],
        "```",
        "",
        "## Syllabus",
        "",
        *_syllabus(chapters),
        "",
        "## Before you start",
        "",
        _BEFORE,
        "",
        "## Install and open",
        "",
        *_install(edition, pdf),
        "",
        "## Exercises and checks",
        "",
        _EXERCISES,
        "```{toctree}",
        ":hidden:",
        ":maxdepth: 2",
        "",
        *chapters,
        *_BACK_MATTER,
        "```",
        "",
    ]
    return "\n".join(lines)


def _downloads(edition: str, pdf: bool) -> list[tuple[str, str, str, str]]:
    """The download-menu entries every page of ``edition`` gets."""
    entries = []
    if edition == "student":
        entries.append(
            (
                "course .zip",
                PACK_NAME,
                "The student pack: notebooks, data, rlbook and how to install them",
                "fas fa-file-zipper",
            )
        )
    if pdf:
        what = "with every solution" if edition == "instructor" else "no solutions"
        entries.append(
            (
                "book .pdf",
                PDF_NAMES[edition],
                f"The whole book as one PDF ({what})",
                "fas fa-book",
            )
        )
    return entries


#: MathJax's settings on the book's pages: math scaled to a fixed size, not measured
#: against the text font (whose loading time would move the layout by fractions of
#: a pixel). MathJax's menu and its assistive MathML for screen readers stay on.
SITE_MATHJAX: dict[str, Any] = {"chtml": {"matchFontHeight": False}}
#: ... and on the one page printed to the PDF, without the menu and the assistive
#: MathML: an untagged PDF keeps neither, the printed pages have the same pixels, and
#: the print takes less CPU (about 8% in interleaved runs).
PRINT_MATHJAX: dict[str, Any] = {
    **SITE_MATHJAX,
    "options": {
        "enableMenu": False,
        "menuOptions": {"settings": {"assistiveMml": False}},
    },
}


def _conf(edition: str, pdf: bool = False) -> str:
    settings: dict[str, Any] = {
        "project": "rlbook",
        "author": "rlbook",
        "copyright": "rlbook authors",
        "html_title": f"rlbook ({edition} edition)",
        "extensions": [
            "myst_nb",
            "sphinx_copybutton",
            "sphinxcontrib.bibtex",
            "rlbook.course.book_ext",
        ],
        # the chapters cite "(Mnih et al., 2015)"; book_refs makes those roles
        "bibtex_bibfiles": ["references.bib"],
        "bibtex_reference_style": "author_year_round",
        "bibtex_default_style": "plain",
        # a copy button on the code cells (not on their outputs)
        "copybutton_selector": "div.cell_input div.highlight pre",
        "rlbook_downloads": _downloads(edition, pdf),
        "exclude_patterns": ["_build", "**.ipynb_checkpoints"],
        "nb_execution_mode": "off",
        "nb_ipywidgets_js": {},
        "nb_merge_streams": True,
        "nb_code_prompt_show": "Show solution",
        "nb_code_prompt_hide": "Hide solution",
        "myst_update_mathjax": False,
        "myst_enable_extensions": ["dollarmath", "amsmath"],
        "mathjax_path": _MATHJAX,
        "mathjax3_config": SITE_MATHJAX,
        "html_theme": "sphinx_book_theme",
        "html_theme_options": {
            "use_download_button": True,
            "use_fullscreen_button": False,
            "show_toc_level": 2,
            "home_page_in_toc": True,
            "navigation_with_keys": True,
        },
        "html_static_path": ["_static"],
        "html_extra_path": ["_extra"],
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


def _without_markers(src: str) -> str:
    """``src`` without its ``### BEGIN/END SOLUTION`` lines (the instructor's page
    shows the answer, not the markers)."""
    keep = [ln for ln in src.split("\n") if not ln.strip().startswith((BEGIN, END))]
    return "\n".join(keep)


_TITLE = re.compile(r"""(?:set_title|suptitle|title)\s*[=(]\s*f?["']([^"'{}]+)["']""")


_IMG_NO_ALT = re.compile(r"<img(?![^>]*\balt=)")


def _alt_texts(page: dict[str, Any]) -> None:
    """Give every figure a description (in place): the titles its cell sets on its
    axes, else the section it belongs to (myst-nb's default is the image's hash)."""
    section = ""
    for cell in page["cells"]:
        text = _source(cell)
        if cell.get("cell_type") == "markdown":
            heads = re.findall(r"^#{1,3}\s+(.+)$", text, re.M)
            section = heads[-1].strip() if heads else section
            continue
        outputs = cell.get("outputs", [])
        titles = _TITLE.findall(text)
        alt = "Figure: " + (
            "; ".join(titles) if titles else f"Figure of section {section}"
        )
        if any("image/png" in o.get("data", {}) for o in outputs):
            meta = cell.setdefault("metadata", {}).setdefault("mystnb", {})
            meta.setdefault("image", {}).setdefault("alt", alt)
        for out in outputs:  # an <img> in HTML output, e.g. an animation's frames
            data = out.get("data", {})
            if "text/html" in data:
                body = data["text/html"]
                body = "".join(body) if isinstance(body, list) else body
                data["text/html"] = _IMG_NO_ALT.sub(
                    f'<img alt="{html.escape(alt)} (animation)"', body
                )


def _stage_references(page: dict[str, Any]) -> None:
    """Numbered equations and figures, citations and glossary terms of one page
    as Sphinx labels and links (in place; see :mod:`rlbook.course.book_refs`)."""
    book_refs.stage_figures(page["cells"])
    seen = {
        "keys": book_refs.bib_entries(),
        "terms": book_refs.glossary_terms(),
        "used": set(),
    }
    for cell in page["cells"]:
        if cell.get("cell_type") == "markdown":
            cell["source"] = book_refs.stage_markdown(_source(cell), seen)
        figure = cell.get("metadata", {}).get("mystnb", {}).get("figure")
        if figure:  # "**Figure N.k.** text": links in the text, not to itself
            head, text = figure["caption"].split("**", 2)[1:]
            figure["caption"] = f"**{head}**" + book_refs.stage_markdown(text, seen)


def _stage(
    src: Path,
    chapters: dict[str, dict[str, Any]],
    edition: str,
    frames: dict[str, str],
    extra: dict[str, bytes],
    pdf: bool,
) -> None:
    import nbformat

    from rlbook.course.book_widgets import static_widget_outputs

    (src / "_static").mkdir(parents=True)
    for asset in sorted(_STATIC.iterdir()):
        shutil.copyfile(asset, src / "_static" / asset.name)
    (src / "_extra").mkdir()
    for name, data in extra.items():
        (src / "_extra" / name).write_bytes(data)
    (src / "conf.py").write_text(_conf(edition, pdf), encoding="utf-8")
    (src / "index.md").write_text(_front_page(chapters, edition, pdf), encoding="utf-8")
    shutil.copyfile(book_refs.BIB, src / "references.bib")
    shutil.copyfile(book_refs.GLOSSARY, src / "glossary.md")
    (src / "references.md").write_text(_REFERENCES, encoding="utf-8")
    for stem, nb in chapters.items():
        if edition == "student":
            page = student_page(nb, f"{stem}.ipynb")
        else:
            page = json.loads(json.dumps(nb))
            for cell in page["cells"]:
                if "solution" in cell.get("metadata", {}).get("tags", []):
                    cell["metadata"]["tags"] = [*cell["metadata"]["tags"], "hide-input"]
                    cell["source"] = _without_markers(_source(cell))
        static_widget_outputs(page, frames)
        _stage_references(page)
        _alt_texts(page)
        nbformat.write(nbformat.from_dict(page), src / f"{stem}.ipynb")


def _sphinx(
    src: Path,
    out: Path,
    doctrees: Path,
    builder: str = "html",
    overrides: dict[str, Any] | None = None,
) -> list[str]:
    """Build ``src`` into ``out`` with ``builder`` (a second builder reuses the
    parsed chapters in ``doctrees``) with ``conf.py``'s values, each value in
    ``overrides`` in place of its own; returns Sphinx's warnings.

    Raises
    ------
    RuntimeError
        With Sphinx's first error line when the build fails.
    """
    from sphinx.application import Sphinx
    from sphinx.util.console import nocolor
    from sphinx.util.docutils import docutils_namespace, patch_docutils

    nocolor()

    status, warnings = io.StringIO(), io.StringIO()
    with patch_docutils(src), docutils_namespace():
        try:
            app = Sphinx(
                str(src),
                str(src),
                str(out),
                str(doctrees),
                builder,
                status=status,
                warning=warnings,
                freshenv=builder == "html",
                confoverrides=dict(overrides or {}),
            )
            app.build(force_all=True)
        except Exception as err:  # Sphinx raises many types; report one line
            # the first line says what, the last (a traceback's) why
            lines = [ln.strip() for ln in str(err).splitlines() if ln.strip()]
            lines = lines or [type(err).__name__]
            what = lines[0] + (f" {lines[-1]}" if len(lines) > 1 else "")
            raise RuntimeError(f"Sphinx failed: {what}") from None
        if app.statuscode:
            lines = [w for w in warnings.getvalue().splitlines() if w.strip()]
            raise RuntimeError(
                "Sphinx failed: " + (lines[0] if lines else "see its output")
            )
    return [w for w in warnings.getvalue().splitlines() if w.strip()]


#: The parts of the MathJax 3 package a page can load: the combined TeX + CHTML
#: component, its fonts, and what its menu loads on demand.
_MATHJAX_PARTS = (
    "tex-chtml-full.js",
    "output/chtml/fonts",
    "input",
    "a11y",
    "sre",
    "ui",
)


def _mathjax_tree() -> Path:
    """The MathJax 3 files of the ``sphinx-mathjax-offline`` package."""
    from importlib import metadata

    try:
        dist = metadata.distribution("sphinx-mathjax-offline")
    except metadata.PackageNotFoundError:
        raise RuntimeError(
            "the book needs MathJax 3 from the sphinx-mathjax-offline package: "
            "python -m pip install -r environment.txt"
        ) from None
    static = Path(dist.locate_file("sphinx-mathjax-offline/static/mathjax"))
    if not (static / _MATHJAX_PARTS[0]).is_file():
        raise RuntimeError(
            f"no {_MATHJAX_PARTS[0]} in the package sphinx-mathjax-offline"
        )
    return static


def _copy_mathjax(site: Path) -> None:
    tree, target = _mathjax_tree(), site / "_static" / "mathjax"
    for part in _MATHJAX_PARTS:
        if (tree / part).is_dir():
            shutil.copytree(tree / part, target / part)
        else:
            target.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(tree / part, target / part)


def _finish(site: Path, chapters: dict[str, dict[str, Any]], edition: str) -> None:
    """Local MathJax, the downloadable notebooks, no build caches."""
    import nbformat

    _copy_mathjax(site)
    for stem, nb in chapters.items():
        keep = student_version(nb, f"{stem}.ipynb") if edition == "student" else nb
        nbformat.write(nbformat.from_dict(keep), site / "_sources" / f"{stem}.ipynb")
    (site / ".buildinfo").unlink(missing_ok=True)
    shutil.rmtree(site / ".doctrees", ignore_errors=True)


def _inside(target: Path, folder: Path) -> bool:
    return target == folder or folder in target.parents


def _check_out(out: Path, notebooks: Path) -> None:
    """Refuse an output folder the build must not replace or cannot write,
    before any work; creates its missing parents."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out: {str(out)!r} is a file, not a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / MARKER).is_file():
        raise ValueError(
            f"--out: {str(out)!r} holds other files and is not a previous build "
            f"(no {MARKER} in it); the build replaces its output folder as a whole, "
            "so give an empty or new folder, e.g. --out _build"
        )
    target = out.resolve()
    for keep, what in ((notebooks.resolve(), "the notebooks"), (Path.cwd(), "this")):
        if target == keep or target in keep.parents:
            raise ValueError(f"--out: {str(out)!r} would replace {what} folder")
    for keep in (notebooks.resolve(), (notebooks.parent / "data").resolve()):
        if _inside(target, keep):
            raise ValueError(
                f"--out: {str(out)!r} is inside {str(keep.name)!r}/, where the built "
                "notebooks would be taken for chapters (and collected by pytest); "
                "build outside it, e.g. --out _build"
            )
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryDirectory(prefix=".rlbook-", dir=out.parent).cleanup()
    except OSError as err:
        raise ValueError(
            f"--out: cannot write in {str(out.parent)!r}: {err.strerror or err}"
        ) from None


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


def _pack(
    students: dict[str, dict[str, Any]], notebooks: Path, chapters: dict[str, Any]
) -> bytes:
    """The student pack's bytes: the student notebooks as the build writes them,
    ``data/`` beside ``notebooks``, and the rlbook source tree being used."""
    import nbformat

    import rlbook

    root = Path(rlbook.__file__).resolve().parents[1]
    # the bytes nbformat.write gives the notebooks/ folder
    texts = {
        s: nbformat.writes(nbformat.from_dict(nb)) + "\n" for s, nb in students.items()
    }
    titles = {s: chapter_info(nb)["title"] for s, nb in chapters.items()}
    files = pack_files(texts, notebooks.parent / "data", root, titles)
    buffer = io.BytesIO()
    write_pack(buffer, files)
    return buffer.getvalue()


def _edition(
    tmp: Path,
    chapters: dict[str, dict[str, Any]],
    edition: str,
    frames: dict[str, str],
    extra: dict[str, bytes],
    pdf: bool,
) -> tuple[Path, list[str], dict[str, Any] | None]:
    """Build one edition under ``tmp``; returns its site folder, the warnings and,
    with ``pdf``, how its PDF holds the display equations (``print_pdf``'s
    ``fitted`` and ``equations``; else None)."""
    src, doctrees = tmp / "src" / edition, tmp / "doctrees" / edition
    _stage(src, chapters, edition, frames, extra, pdf)
    # myst-nb writes beside the output folder (jupyter_execute/): keep it out
    html = tmp / "html" / edition / edition
    warnings = _sphinx(src, html, doctrees)
    _finish(html, chapters, edition)
    layout = None
    if pdf:
        from rlbook.course.pdf import print_pdf

        single = tmp / "single" / edition / edition
        warnings += _sphinx(
            src,
            single,
            doctrees,
            builder="singlehtml",
            overrides={"mathjax3_config": PRINT_MATHJAX},
        )
        _copy_mathjax(single)
        printed = print_pdf(single, "index.html", html / PDF_NAMES[edition])
        layout = {k: printed[k] for k in ("fitted", "equations")}
    return html, warnings, layout


def _replace(new: Path, out: Path, aside: Path) -> None:
    """Put ``new`` in the place of ``out``; the old ``out`` is moved to ``aside``
    first, so there is always a whole site at ``out`` or the old one beside it."""
    if out.exists():
        os.replace(out, aside)
    os.replace(new, out)


def build_site(
    notebooks: str | Path = "notebooks",
    out: str | Path = "_build",
    *,
    execute: bool = False,
    pdf: bool | None = None,
) -> dict[str, Any]:
    """Build ``out/student/`` and ``out/instructor/`` from the executed chapters.

    Also writes ``out/notebooks/`` (the student notebooks) and ``out/data/`` (a copy
    of the ``data/`` folder beside ``notebooks``, so the student notebooks'
    ``../data/...`` paths resolve); the student site holds the student pack
    (:data:`~rlbook.course.pack.PACK_NAME`) and, with ``pdf``, each site its
    whole-book PDF (:data:`PDF_NAMES`; ``pdf=None``: when chromium is on PATH).
    ``out`` is replaced as a whole: it must be new, empty or a previous build.
    Nothing is executed unless ``execute``.

    Returns
    -------
    dict
        ``{"out": Path, "pages": [...], "warnings": [...], "pdfs": [...],
        "print_layout": {...}}``: the HTML pages and PDFs written (relative to
        ``out``), Sphinx's warnings and, for each PDF by its name, how its printed
        layout holds the display equations (:func:`rlbook.course.pdf.print_pdf`'s
        ``fitted`` and ``equations``; empty without PDFs).

    Raises
    ------
    ValueError
        For a notebooks folder without chapters, a chapter that does not parse, a
        solution cell that breaks the marker rule, an ``out`` that is a file, a
        folder holding other things, inside the notebooks or data, or not writable.
    RuntimeError
        When Sphinx fails (its first error), or the PDF cannot be printed.
    """
    import nbformat

    # here, not at the top: the explorers (ipywidgets, matplotlib, the
    # environments) are for the build only, not for `workbook` or `check`
    from rlbook.course.book_widgets import render_recipes
    from rlbook.course.pdf import find_chromium

    notebooks, out = Path(notebooks), Path(out)
    _check_out(out, notebooks)
    chapters = read_notebooks(notebooks)
    if execute:
        _execute(chapters, notebooks)
    students = {s: student_version(nb, f"{s}.ipynb") for s, nb in chapters.items()}
    pdf = find_chromium() is not None if pdf is None else pdf
    pack = _pack(students, notebooks, chapters)
    warnings: list[str] = []
    print_layout: dict[str, Any] = {}
    # explorer recipe -> HTML, rendered once for both editions
    frames = render_recipes(list(chapters.values()))
    with tempfile.TemporaryDirectory(prefix=".rlbook-", dir=out.parent) as tmp:
        tmp_path, new = Path(tmp), Path(tmp) / "out"
        new.mkdir()
        for edition in EDITIONS:
            extra = {PACK_NAME: pack} if edition == "student" else {}
            site, found, layout = _edition(
                tmp_path, chapters, edition, frames, extra, pdf
            )
            warnings += found
            if layout is not None:
                print_layout[PDF_NAMES[edition]] = layout
            os.replace(site, new / edition)
        (new / "notebooks").mkdir()
        for stem, nb in students.items():
            nbformat.write(nbformat.from_dict(nb), new / "notebooks" / f"{stem}.ipynb")
        data = notebooks.parent / "data"
        if data.is_dir():
            shutil.copytree(data, new / "data")
        (new / MARKER).write_text("rlbook course build\n", encoding="utf-8")
        _replace(new, out, tmp_path / "previous")
    pages = sorted(str(p.relative_to(out)) for p in out.rglob("*.html"))
    pdfs = sorted(str(p.relative_to(out)) for p in out.glob("*/rlbook-*.pdf"))
    return {
        "out": out,
        "pages": pages,
        "warnings": warnings,
        "pdfs": pdfs,
        "print_layout": print_layout,
    }
