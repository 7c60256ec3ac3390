"""Build and check the course: ``python -m rlbook.course build|check|workbook``.

``build [--notebooks notebooks] [--out _build] [--execute] [--no-pdf]`` writes,
from the executed chapters (nothing is re-executed unless ``--execute``):

* ``<out>/student/`` -- the book students read (Sphinx, myst-nb and
  sphinx-book-theme): every chapter with its outputs, each solution region replaced
  by ``raise NotImplementedError``, the outputs of solution and check cells removed;
  each page's download menu gives the student notebook, the student pack
  (``rlbook-course.zip``: the student notebooks, ``data/``, an rlbook wheel,
  ``environment.txt`` and a README) and the whole book as one PDF;
* ``<out>/instructor/`` -- the same book with the solutions, folded under
  "Show solution" (unfolded in print and in its PDF, the answer key);
* ``<out>/notebooks/`` -- the student notebooks (answers stubbed, outputs and widget
  state cleared) and ``<out>/data/``, so their ``../data/...`` paths resolve.

Every page works offline (math from a local MathJax 3, explorers as frames
rendered at build time) and two builds of one commit are identical, byte for byte.
The PDFs
(Sphinx's single-page build printed by headless chromium) are made when chromium
is on PATH, unless ``--no-pdf``. The output folder is replaced as a whole (the old
one is moved aside first), so it must be new, empty or a previous build, and not
inside the notebooks or data folder; it is checked before any work.

``check [--notebooks notebooks]`` reads the notebooks as JSON and reports what would
trip nbval or a reader (:func:`notebook_findings`); it exits with status 1 when it
finds anything. Errors (a missing folder, a notebook that does not parse, an output
folder that holds other things, a Sphinx failure) print one line and exit with
status 2; Ctrl-C prints one line and exits with status 130.
"""

from __future__ import annotations

import argparse
import sys
import time

from rlbook.course.hygiene import (
    KNOWN_TAGS,
    MAX_NOTEBOOK_BYTES,
    check_cell_indices,
    notebook_findings,
    notebook_paths,
    student_page,
    student_version,
)
from rlbook.course.pack import PACK_NAME
from rlbook.course.site import build_site, chapter_info

__all__ = [
    "KNOWN_TAGS",
    "MAX_NOTEBOOK_BYTES",
    "build_site",
    "chapter_info",
    "check_cell_indices",
    "main",
    "notebook_findings",
    "student_page",
    "student_version",
]


def _check(folder: str) -> int:
    notebooks = notebook_paths(folder, "*.ipynb", "--notebooks")
    findings = [f for p in notebooks for f in notebook_findings(p)]
    unreadable = [f for f in findings if "not a readable notebook" in f]
    if unreadable:
        raise ValueError(unreadable[0])
    for f in findings:
        print(f)
    print(f"{len(findings)} findings in {len(notebooks)} notebooks")
    return 1 if findings else 0


def _build(folder: str, out: str, execute: bool, pdf: bool | None) -> int:
    start = time.perf_counter()
    result = build_site(folder, out, execute=execute, pdf=pdf)
    for w in result["warnings"]:
        print(f"sphinx: {w}", file=sys.stderr)
    pdfs = f", the PDFs {', '.join(result['pdfs'])}" if result["pdfs"] else ""
    print(
        f"wrote {len(result['pages'])} pages to {out}/student/ and {out}/instructor/ "
        f"(the student pack in {out}/student/{PACK_NAME}{pdfs}) "
        f"and the student notebooks to {out}/notebooks/ "
        f"in {time.perf_counter() - start:.1f} s"
    )
    return 0


_BUILD_HELP = """\
Writes OUT/student/ (the student edition, with the student pack rlbook-course.zip),
OUT/instructor/ (every solution) and OUT/notebooks/ + OUT/data/. OUT is replaced as
a whole, so it must be new, empty or a previous build; its missing parent folders
are created. Each edition also gets its whole-book PDF when chromium is on PATH."""


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m rlbook.course", description=__doc__.split("\n")[0]
    )
    sub = parser.add_subparsers(dest="command", required=True)
    b = sub.add_parser(
        "build",
        help="the student and instructor book sites",
        description=_BUILD_HELP,
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    b.add_argument(
        "--notebooks", default="notebooks", help="the folder of the chapters"
    )
    b.add_argument(
        "--out",
        default="_build",
        help="the output folder (not inside the notebooks or data folder)",
    )
    b.add_argument(
        "--execute", action="store_true", help="run every chapter first (slow)"
    )
    b.add_argument(
        "--no-pdf",
        dest="pdf",
        action="store_const",
        const=False,
        default=None,
        help="skip the whole-book PDFs (made when chromium is on PATH)",
    )
    c = sub.add_parser(
        "check",
        help="notebook hygiene",
        description="Report what would trip nbval or a reader in every notebook of "
        "--notebooks (no kernel runs); exit status 1 when there are findings, 2 "
        "when a folder or notebook cannot be read.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    c.add_argument(
        "--notebooks", default="notebooks", help="the folder of the notebooks"
    )
    w = sub.add_parser(
        "workbook",
        help="the student's workbook: python -m rlbook.course workbook DIR",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    w.add_argument("dir", metavar="DIR", help="the folder of the workbook")
    w.add_argument(
        "--notebooks", default="notebooks", help="the folder of the chapters"
    )
    w.add_argument(
        "--force",
        action="store_true",
        help="replace changed notebooks, keeping a backup",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    """Command line: ``build [--notebooks DIR] [--out DIR] [--execute] [--no-pdf]``,
    ``check [--notebooks DIR]`` or ``workbook DIR [--force]``; returns the exit
    status."""
    args = _parser().parse_args(argv)
    if args.command == "workbook":
        from rlbook.course.workbook import run

        return run(args.dir, args.notebooks, args.force)
    try:
        if args.command == "build":
            return _build(args.notebooks, args.out, args.execute, args.pdf)
        return _check(args.notebooks)
    except (ValueError, RuntimeError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: the output folder is as it was", file=sys.stderr)
        return 130
