"""A student who has solved nothing runs each built student notebook top to bottom.

Only the exercises' own (solution) cells may fail, and every check cell after an
unsolved exercise prints exactly one line, the "not attempted yet" line. The
notebooks run with ``allow_errors`` in the current environment's kernel, two at a
time, from the built ``notebooks/`` folder (so ``../data/`` resolves as for a
student).
"""

import functools
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import nbformat
import pytest
from _book import ROOT, book

from rlbook.course import check_cell_indices

NOTEBOOKS = sorted((ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb"))


def _run(path: str) -> dict:
    """Execute one student notebook with errors allowed; return it as a dict."""
    from nbclient import NotebookClient

    nb = nbformat.read(path, as_version=4)
    NotebookClient(
        nb,
        timeout=300,
        allow_errors=True,
        kernel_name="python3",
        resources={"metadata": {"path": str(Path(path).parent)}},
    ).execute()
    return nb


@functools.cache
def executed() -> dict:
    folder = book()["out"] / "notebooks"
    paths = [str(folder / p.name) for p in NOTEBOOKS]
    with ProcessPoolExecutor(max_workers=2) as pool:
        runs = list(pool.map(_run, paths))
    return {p.name: nb for p, nb in zip(NOTEBOOKS, runs, strict=True)}


def _lines(cell) -> list[str]:
    text = ""
    for out in cell.outputs:
        if out.output_type == "stream":
            text += out.text
        elif out.output_type in ("execute_result", "display_data"):
            text += out.get("data", {}).get("text/plain", "") + "\n"
        elif out.output_type == "error":
            text += f"{out.ename}: {out.evalue}\n"
    return [ln for ln in text.splitlines() if ln.strip()]


def _is_solution(cell) -> bool:
    return "solution" in cell.metadata.get("tags", [])


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_only_solution_cells_fail(path):
    nb = executed()[path.name]
    failed = [
        f"cell {i}: {o.ename}: {o.evalue}"[:200]
        for i, c in enumerate(nb.cells)
        if c.cell_type == "code" and not _is_solution(c)
        for o in c.outputs
        if o.output_type == "error"
    ]
    assert not failed, f"{path.name}: cells that fail:\n" + "\n".join(failed)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_check_cells_print_one_not_attempted_line(path):
    nb = executed()[path.name]
    wrong = []
    for i in sorted(check_cell_indices(nb.cells)):
        lines = _lines(nb.cells[i])
        if len(lines) != 1 or "not attempted yet" not in lines[0]:
            wrong.append(f"cell {i}: {lines[:3]}"[:200])
    assert not wrong, f"{path.name}: check cells that do not print one line:\n" + (
        "\n".join(wrong)
    )
