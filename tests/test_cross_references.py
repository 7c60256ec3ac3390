"""Every "chapter N", "§N.k", "section N.k" and "Exercise N.k" in the notebooks points
at a chapter, section or exercise that exists, so a renumbering leaves none behind."""

import json
import re
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).parents[1] / "notebooks").glob("[0-9][0-9]_*.ipynb"))

# references to other books ("Sutton & Barto chapter 6", "S&B §6.5") are not ours
OTHER_BOOK = re.compile(
    r"(Sutton|Barto|S&B|Bertsekas|Puterman|Szepesv|book's|their|its)[^.\n]{0,40}$"
)
CHAPTERS = re.compile(r"\b[Cc]hapters?((?:\s*(?:,|and|or|–|-|to)?\s*\d+\b(?![.,]\d))+)")
SECTION = re.compile(r"(?:§\s?|\b[Ss]ections? )(\d+)\.(\d+)")
EXERCISE = re.compile(r"\bExercises? (\d+)\.(\d+)")


def _cells(path):
    return [
        "".join(c["source"]) if isinstance(c["source"], list) else c["source"]
        for c in json.loads(path.read_text())["cells"]
    ]


def _contents():
    chapters, sections, exercises = set(), set(), set()
    for path in NOTEBOOKS:
        n = int(path.name[:2])
        chapters.add(n)
        for src in _cells(path):
            sections |= {
                (n, int(k)) for k in re.findall(rf"(?m)^#+\s*{n}\.(\d+)\b", src)
            }
            exercises |= {
                (n, int(k))
                for k in re.findall(
                    rf"(?m)^(?:#+\s*|\*\*|[-*] \*\*)Exercise {n}\.(\d+)", src
                )
            }
    return chapters, sections, exercises


def _references(path):
    for src in _cells(path):
        for line in src.splitlines():
            for pattern, kind in (
                (CHAPTERS, "chapter"),
                (SECTION, "section"),
                (EXERCISE, "exercise"),
            ):
                for m in pattern.finditer(line):
                    if OTHER_BOOK.search(line[: m.start()]):
                        continue
                    if kind == "chapter":
                        for num in re.findall(r"\d+", m.group(1)):
                            yield kind, (int(num),), m.group(0)
                    else:
                        yield kind, (int(m.group(1)), int(m.group(2))), m.group(0)


def test_chapter_files_are_numbered_in_order_and_titled_so():
    numbers = [int(p.name[:2]) for p in NOTEBOOKS]
    assert numbers == list(range(1, len(NOTEBOOKS) + 1))
    for path in NOTEBOOKS:
        title = _cells(path)[0].splitlines()[0]
        assert title.startswith(f"# Chapter {int(path.name[:2])} "), (path.name, title)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_every_reference_exists(path):
    chapters, sections, exercises = _contents()
    known = {
        "chapter": {(c,) for c in chapters},
        "section": sections,
        "exercise": exercises,
    }
    dangling = sorted(
        {text for kind, key, text in _references(path) if key not in known[kind]}
    )
    assert not dangling, f"{path.name} refers to what does not exist: {dangling}"


def test_the_checker_can_fail():
    chapters, sections, _ = _contents()
    assert (99,) not in {(c,) for c in chapters} and (1, 99) not in sections
    refs = list(_references(NOTEBOOKS[0]))
    assert refs, "the first chapter refers to no other chapter: the pattern is broken"
