"""Build and check the course: ``python -m rlbook.course build|check``.

``build [--notebooks notebooks] [--out _build] [--execute]`` writes, from the
executed chapters (nothing is re-executed unless ``--execute``):

* ``<out>/student/`` -- the book students read (Sphinx, myst-nb and
  sphinx-book-theme): every chapter with its outputs, each solution region replaced
  by ``raise NotImplementedError``, the outputs of solution and check cells removed;
  each page's download button gives the student notebook;
* ``<out>/instructor/`` -- the same book with the solutions, folded under
  "Show solution";
* ``<out>/notebooks/`` -- the student notebooks (answers stubbed, outputs and widget
  state cleared) and ``<out>/data/``, so their ``../data/...`` paths resolve.

Every page works offline (math from a local MathJax 2.7, explorers as frames
rendered at build time) and two builds of one commit are identical. The output
folder is replaced as a whole, so it must be new, empty or a previous build.

``check [--notebooks notebooks]`` reads the notebooks as JSON and reports what would
trip nbval or a reader (:func:`notebook_findings`); it exits with status 1 when it
finds anything. Errors (a missing folder, a notebook that does not parse, an output
folder that holds other things) print one line and exit with status 2.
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
    for f in findings:
        print(f)
    print(f"{len(findings)} findings in {len(notebooks)} notebooks")
    return 1 if findings else 0


def _build(folder: str, out: str, execute: bool) -> int:
    start = time.perf_counter()
    result = build_site(folder, out, execute=execute)
    for w in result["warnings"]:
        print(f"sphinx: {w}", file=sys.stderr)
    print(
        f"wrote {len(result['pages'])} pages to {out}/student/ and {out}/instructor/ "
        f"and the student notebooks to {out}/notebooks/ "
        f"in {time.perf_counter() - start:.1f} s"
    )
    return 0


def main(argv: list[str] | None = None) -> int:
    """Command line: ``build [--notebooks DIR] [--out DIR] [--execute]`` or
    ``check [--notebooks DIR]``; returns the exit status."""
    parser = argparse.ArgumentParser(
        prog="python -m rlbook.course", description=__doc__.split("\n")[0]
    )
    sub = parser.add_subparsers(dest="command", required=True)
    b = sub.add_parser("build", help="the student and instructor book sites")
    b.add_argument("--notebooks", default="notebooks")
    b.add_argument("--out", default="_build")
    b.add_argument(
        "--execute", action="store_true", help="run every chapter first (slow)"
    )
    c = sub.add_parser("check", help="notebook hygiene")
    c.add_argument("--notebooks", default="notebooks")
    w = sub.add_parser(
        "workbook", help="the student's workbook: python -m rlbook.course workbook DIR"
    )
    w.add_argument("dir", metavar="DIR")
    w.add_argument("--notebooks", default="notebooks")
    w.add_argument(
        "--force",
        action="store_true",
        help="replace changed notebooks, keeping a backup",
    )
    args = parser.parse_args(argv)
    if args.command == "workbook":
        from rlbook.course.workbook import run

        return run(args.dir, args.notebooks, args.force)
    try:
        if args.command == "build":
            return _build(args.notebooks, args.out, args.execute)
        return _check(args.notebooks)
    except (ValueError, RuntimeError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
