"""Notebook hygiene and the student transformation (read as JSON, no kernel).

:func:`notebook_findings` reports what would trip nbval or a reader;
:func:`student_version` makes the notebook a student downloads, and
:func:`student_page` the notebook the student book shows. Both enforce the
solution-marker rule that the hygiene check reports: a cell tagged ``solution``
holds one or more ``### BEGIN SOLUTION`` / ``### END SOLUTION`` regions, properly
paired and not nested, and no other cell holds a marker.
"""

from __future__ import annotations

import copy
import json
import re
from pathlib import Path
from typing import Any

__all__ = [
    "BEGIN",
    "END",
    "KNOWN_TAGS",
    "MAX_NOTEBOOK_BYTES",
    "MIN_LEAK_CHARS",
    "check_cell_indices",
    "leak_findings",
    "notebook_findings",
    "student_page",
    "student_version",
]

KNOWN_TAGS = frozenset({"solution", "nbval-ignore-output"})
MAX_NOTEBOOK_BYTES = 2_000_000
BEGIN, END = "### BEGIN SOLUTION", "### END SOLUTION"
_STUB = "raise NotImplementedError"
_ABS_PATH = re.compile(r"(/root/|/home/|/tmp/|/work/|/Users/|[A-Z]:\\\\)")
_ADDRESS = re.compile(r"0x[0-9a-fA-F]{8,}")
_CHECK_CALL = re.compile(r"\bcheck_\w+\s*\(")


def _source(cell: dict[str, Any]) -> str:
    src = cell.get("source", "")
    return "".join(src) if isinstance(src, list) else src


def _tags(cell: dict[str, Any]) -> set[str]:
    return set(cell.get("metadata", {}).get("tags", []))


def _output_text(output: dict[str, Any]) -> str:
    parts = [output.get("text", "")]
    data = output.get("data", {})
    for key in ("text/plain", "text/html"):
        parts.append(data.get(key, ""))
    return "".join("".join(p) if isinstance(p, list) else p for p in parts)


def _strip_solution(src: str, where: str) -> str:
    """``src`` with every solution region replaced by ``raise NotImplementedError``.

    Raises
    ------
    ValueError
        Naming ``where`` when there is no region, an END without its BEGIN, a
        BEGIN inside a region, or a region left open.
    """
    out: list[str] = []
    inside, regions = False, 0
    for line in src.split("\n"):
        stripped = line.strip()
        if stripped.startswith(BEGIN):
            if inside:
                raise ValueError(f"{where}: {BEGIN!r} inside another solution region")
            inside, regions = True, regions + 1
            indent = line[: len(line) - len(line.lstrip())]
            out += [f"{indent}# YOUR CODE HERE", f"{indent}{_STUB}"]
        elif stripped.startswith(END):
            if not inside:
                raise ValueError(f"{where}: {END!r} without a {BEGIN!r} before it")
            inside = False
        elif not inside:
            out.append(line)
    if inside:
        raise ValueError(f"{where}: a solution region is not closed with {END!r}")
    if not regions:
        raise ValueError(f"{where}: tagged solution but has no {BEGIN!r} region")
    return "\n".join(out)


def notebook_paths(folder: str | Path, pattern: str, label: str) -> list[Path]:
    """The files of ``folder`` that match ``pattern``, sorted by name.

    Raises
    ------
    ValueError
        Naming ``label`` (the argument that gave the folder) when ``folder`` is not
        a folder or holds no such file.
    """
    path = Path(folder)
    if not path.is_dir():
        raise ValueError(f"{label}: {str(folder)!r} is not a folder")
    found = sorted(path.glob(pattern))
    if not found:
        raise ValueError(f"{label}: no {pattern} files in {str(folder)!r}")
    return found


def check_cell_indices(cells: list[dict[str, Any]]) -> set[int]:
    """Indices of the check cells: the code cell right after each solution cell,
    and every code cell that calls a ``check_...`` function."""
    found = set()
    for i, cell in enumerate(cells):
        if cell.get("cell_type") != "code":
            continue
        if _CHECK_CALL.search(_source(cell)) and "solution" not in _tags(cell):
            found.add(i)
        if "solution" in _tags(cell):
            nxt = next(
                (
                    j
                    for j in range(i + 1, len(cells))
                    if cells[j]["cell_type"] == "code"
                ),
                None,
            )
            if nxt is not None and "solution" not in _tags(cells[nxt]):
                found.add(nxt)
    return found


def _stub_solutions(nb: dict[str, Any], name: str) -> dict[str, Any]:
    """A deep copy of ``nb`` whose solution cells are stubbed and output-free."""
    nb = copy.deepcopy(nb)
    for i, cell in enumerate(nb.get("cells", [])):
        if cell.get("cell_type") != "code":
            continue
        src = _source(cell)
        where = f"{name} cell {i}"
        if "solution" in _tags(cell):
            cell["source"] = _strip_solution(src, where)
            cell["outputs"], cell["execution_count"] = [], None
        elif BEGIN in src or END in src:
            raise ValueError(
                f"{where}: has solution markers but is not tagged solution"
            )
    return nb


def student_version(nb: dict[str, Any], name: str = "notebook") -> dict[str, Any]:
    """The notebook a student works in: solutions stubbed, every output cleared.

    Every ``### BEGIN SOLUTION`` ... ``### END SOLUTION`` region of a cell tagged
    ``solution`` becomes ``raise NotImplementedError``; every output, execution
    count and the saved widget state are cleared, so no stored result gives an
    answer away. ``nb`` itself is not changed.

    Raises
    ------
    ValueError
        Naming ``name`` and the cell when a solution cell breaks the marker rule.
    """
    student = _stub_solutions(nb, name)
    student.get("metadata", {}).pop("widgets", None)
    for cell in student["cells"]:
        if cell.get("cell_type") == "code":
            cell["outputs"], cell["execution_count"] = [], None
    return student


def student_page(nb: dict[str, Any], name: str = "notebook") -> dict[str, Any]:
    """The notebook the student book shows: solutions stubbed, the outputs of
    solution and check cells removed, every other output kept."""
    page = _stub_solutions(nb, name)
    for i in check_cell_indices(page["cells"]):
        page["cells"][i]["outputs"] = []
    return page


def _structure_findings(name: str, cells: list[dict[str, Any]]) -> list[str]:
    found = []
    if (
        not cells
        or cells[0].get("cell_type") != "markdown"
        or not _source(cells[0]).lstrip().startswith("# ")
    ):
        found.append(f"{name}: the first cell must be a Markdown '# title'")
    counts = [c.get("execution_count") for c in cells if c.get("cell_type") == "code"]
    if any(c is None for c in counts):
        found.append(
            f"{name}: {sum(c is None for c in counts)} code cells not executed"
        )
    ran = [c for c in counts if c is not None]
    if ran != list(range(1, len(ran) + 1)):
        found.append(f"{name}: execution counts {ran[:8]} are not 1, 2, 3, ...")
    return found


def _cell_findings(where: str, cell: dict[str, Any]) -> list[str]:
    found = []
    tags = _tags(cell)
    if tags - KNOWN_TAGS:
        found.append(f"{where}: unknown tags {sorted(tags - KNOWN_TAGS)}")
    if cell.get("cell_type") != "code":
        return found
    src = _source(cell)
    if "solution" in tags:
        try:
            _strip_solution(src, where)
        except ValueError as err:
            found.append(str(err))
    elif BEGIN in src or END in src:
        found.append(f"{where}: has {BEGIN} but is not tagged solution")
    for out in cell.get("outputs", []):
        if out.get("output_type") == "error":
            found.append(f"{where}: stored error {out.get('ename')}")
        if out.get("name") == "stderr":
            found.append(f"{where}: stderr output")
        text = _output_text(out)
        if _ABS_PATH.search(text):
            found.append(f"{where}: an absolute path in the output")
        if _ADDRESS.search(text):
            found.append(f"{where}: a memory address in the output")
    return found


#: A solution line shorter than this (``break``, ``return x``) is no answer.
MIN_LEAK_CHARS = 12


def _solution_lines(src: str) -> list[str]:
    """The stripped lines, of at least :data:`MIN_LEAK_CHARS` characters, inside
    the solution regions of ``src``."""
    lines, inside = [], False
    for line in src.split("\n"):
        stripped = line.strip()
        if stripped.startswith(BEGIN):
            inside = True
        elif stripped.startswith(END):
            inside = False
        elif inside and len(stripped) >= MIN_LEAK_CHARS:
            lines.append(stripped)
    return lines


def leak_findings(name: str, cells: list[dict[str, Any]]) -> list[str]:
    """Solution lines that a student sees anyway: a line of a solution region
    (at least :data:`MIN_LEAK_CHARS` characters) found in a Markdown cell or in
    an output the student book keeps (not of a solution or check cell)."""
    solutions = [
        (i, line)
        for i, cell in enumerate(cells)
        if "solution" in _tags(cell)
        for line in _solution_lines(_source(cell))
    ]
    if not solutions:
        return []
    hidden = check_cell_indices(cells)
    found = []
    for i, cell in enumerate(cells):
        if cell.get("cell_type") == "markdown":
            texts = [_source(cell)]
        elif i in hidden or "solution" in _tags(cell):
            continue
        else:
            texts = [_output_text(o) for o in cell.get("outputs", [])]
        visible = "\n".join(texts)
        found += [
            f"{name} cell {i}: shows the solution line {line!r} of cell {j}"
            for j, line in solutions
            if line in visible
        ]
    return found


def notebook_findings(path: str | Path) -> list[str]:
    """Hygiene problems of one notebook file, as readable strings (empty if clean):
    size, first cell, execution order, stored errors and stderr, unknown tags,
    solution markers, absolute paths and memory addresses in outputs, solution
    lines shown in Markdown or in a kept output (:func:`leak_findings`)."""
    path = Path(path)
    found: list[str] = []
    size = path.stat().st_size
    if size > MAX_NOTEBOOK_BYTES:
        found.append(f"{path.name}: {size / 1e6:.1f} MB, over the 2 MB limit")
    try:
        nb = json.loads(path.read_text(encoding="utf-8"))
        cells = nb["cells"]
    except (OSError, ValueError, KeyError, TypeError) as err:
        return found + [f"{path.name}: not a readable notebook ({err!r})"]
    found += _structure_findings(path.name, cells)
    for i, cell in enumerate(cells):
        found += _cell_findings(f"{path.name} cell {i}", cell)
    return found + leak_findings(path.name, cells)
