"""The run times in the README and in the chapter headers come from one measured
run, ``data/notebook_times.csv`` (``python benchmarks/time_notebooks.py --write
--apply``)."""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import time_notebooks as tn  # noqa: E402

if not tn.TIMES.exists():  # made by: python benchmarks/time_notebooks.py --write
    pytest.skip(
        "data/notebook_times.csv not written yet (time_notebooks.py --write --apply)",
        allow_module_level=True,
    )
TIMES = pd.read_csv(tn.TIMES)


def test_every_chapter_was_timed_in_the_run():
    chapters = sorted(p.name for p in tn.NOTEBOOKS.glob("[0-9][0-9]_*.ipynb"))
    assert sorted(TIMES.notebook) == chapters
    assert tuple(TIMES.columns) == tn.COLUMNS


@pytest.mark.parametrize("row", list(TIMES.itertuples()), ids=list(TIMES.notebook))
def test_header_quotes_the_run(row):
    nb = json.loads((tn.NOTEBOOKS / row.notebook).read_text(encoding="utf-8"))
    header = "".join(nb["cells"][0]["source"])
    assert tn.header_sentence(row) in header


@pytest.mark.parametrize("row", list(TIMES.itertuples()), ids=list(TIMES.notebook))
def test_readme_column_quotes_the_run(row):
    text = tn.README.read_text(encoding="utf-8")
    line = re.search(r"^\| \[`" + re.escape(row.notebook) + r"`\].*$", text, re.M)
    assert line is not None
    assert line.group(0).endswith(f"| ~{round(row.reference_s)} s |")


def test_readme_sentence_quotes_the_run():
    assert tn.readme_sentence(TIMES) in tn.README.read_text(encoding="utf-8")


def test_apply_rewrites_an_edited_header(tmp_path, monkeypatch):
    row = TIMES.iloc[0]
    src = tn.NOTEBOOKS / row.notebook
    nb_dir = tmp_path / "notebooks"
    nb_dir.mkdir()
    text = src.read_text(encoding="utf-8")
    stale = re.sub(r"about \d+ seconds", "about 999 seconds", text, count=1)
    (nb_dir / row.notebook).write_text(stale, encoding="utf-8")
    readme = tmp_path / "README.md"
    readme.write_text(tn.README.read_text(encoding="utf-8"), encoding="utf-8")
    monkeypatch.setattr(tn, "NOTEBOOKS", nb_dir)
    monkeypatch.setattr(tn, "README", readme)
    tn.apply(TIMES.iloc[:1])
    nb = json.loads((nb_dir / row.notebook).read_text(encoding="utf-8"))
    assert tn.header_sentence(row) in "".join(nb["cells"][0]["source"])
