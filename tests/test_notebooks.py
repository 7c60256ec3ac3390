"""The chapters read as JSON (no kernel): hygiene, structure, README listing.

The student transformation and the book build are tested in test_course*.py."""

import json
import re
from pathlib import Path

import pytest

from rlbook.course import notebook_findings

ROOT = Path(__file__).parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb"))


def cells_of(path):
    return json.loads(path.read_text(encoding="utf-8"))["cells"]


def source(cell):
    return "".join(cell["source"])


def test_there_are_chapters():
    assert len(NOTEBOOKS) >= 3


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_is_clean(path):
    assert notebook_findings(path) == []


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_structure(path):
    cells = cells_of(path)
    intro = source(cells[0])
    assert re.match(r"# Chapter \d+ — ", intro), "title line: '# Chapter N — ...'"
    assert "**After this chapter you can**" in intro and "**Assumes**" in intro
    assert re.search(r"\*\*Runs in\*\* about \d+ seconds", intro)
    assert any(
        "## Takeaways" in source(c) for c in cells if c["cell_type"] == "markdown"
    )
    code = [c for c in cells if c["cell_type"] == "code"]
    assert "import" in source(code[0]) and "SEED" in source(code[1])
    solutions = [
        i for i, c in enumerate(cells) if "solution" in c["metadata"].get("tags", [])
    ]
    assert len(solutions) >= 2, "at least two exercises with checks"
    for i in solutions:
        assert "check" in source(cells[i + 1]), (
            f"cell {i + 1} should check exercise cell {i}"
        )


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_is_listed_in_readme(path):
    assert path.name in (ROOT / "README.md").read_text(encoding="utf-8")
