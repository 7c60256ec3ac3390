"""The chapter-time protocol of ``benchmarks/time_notebooks.py`` (with fake
executions and calibrations: no notebook runs here), and the run times in the
README and the chapter headers, which come from one measured run,
``data/notebook_times.csv`` (``python benchmarks/time_notebooks.py --write
--apply``)."""

from __future__ import annotations

import json
import math
import re
import sys
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import time_notebooks as tn  # noqa: E402

TIMES = tn.load_times() if tn.TIMES.exists() else None
ROWS = [] if TIMES is None else list(TIMES.itertuples())
needs_times = pytest.mark.skipif(
    TIMES is None,
    reason="data/notebook_times.csv not written yet (time_notebooks.py --write)",
)


class FakeMachine:
    """``execute`` and ``calibrate`` for :func:`tn.interleaved`: seconds per
    notebook from ``seconds`` and headline figures popped from ``figures`` (the
    numpy figure is the headline one / 5, the means of the timings 10% above the
    best), with a log of every call in order."""

    def __init__(self, seconds, figures, cpu=False):
        self.seconds = seconds
        self.figures = list(figures)
        self.cpu = cpu
        self.log = []

    def execute(self, name):
        self.log.append(name)
        value = self.seconds[name]
        value = value.pop(0) if isinstance(value, list) else value
        return (value, value * 0.8) if self.cpu else value

    def calibrate(self):
        self.log.append("cal")
        ms = self.figures.pop(0)
        return ms, ms / 5, ms * 1.1, ms / 5 * 1.1


# ------------------------------------------------------------------ the protocol
def test_round_robin_interleaves_the_repeats_across_notebooks():
    order = tn.round_robin(["a", "b", "c"], 3)
    assert [name for name, _ in order] == ["a", "b", "c"] * 3
    assert [k for _, k in order] == [0, 0, 0, 1, 1, 1, 2, 2, 2]


@pytest.mark.parametrize("repeat", [0, -1, 1.5])
def test_round_robin_rejects_a_bad_repeat(repeat):
    with pytest.raises(ValueError, match="repeat"):
        tn.round_robin(["a"], repeat)


def test_round_robin_rejects_no_names():
    with pytest.raises(ValueError, match="names"):
        tn.round_robin([], 1)


def test_scaled_uses_the_faster_of_the_two_calibrations():
    # 10 s where the figures around it were 50 and 40 ms: by the faster figure the
    # machine was 40/25 = 1.6x slower than the reference, so 10 / 1.6 s there
    assert tn.scaled(10.0, 50.0, 40.0) == pytest.approx(6.25)
    assert tn.scaled(10.0, 40.0, 50.0) == pytest.approx(6.25)
    # the mean would have given a smaller (flattering) time
    assert tn.scaled(10.0, 50.0, 40.0) > 10.0 * 25.0 / 45.0
    assert tn.scaled(3.0, 25.0, 25.0) == pytest.approx(3.0)
    assert tn.scaled(3.0, 20.0, 20.0, reference_ms=40.0) == pytest.approx(6.0)


@pytest.mark.parametrize(
    "args, word",
    [((-1.0, 20.0, 20.0), "seconds"), ((1.0, 0.0, 20.0), "positive"),
     ((1.0, 20.0, math.nan), "positive")],
)  # fmt: skip
def test_scaled_rejects_bad_input(args, word):
    with pytest.raises(ValueError, match=word):
        tn.scaled(*args)


def test_drift_is_relative_to_the_faster_figure_and_symmetric():
    assert tn.drift(20.0, 25.0) == pytest.approx(0.25)
    assert tn.drift(25.0, 20.0) == pytest.approx(0.25)
    assert tn.drift(30.0, 30.0) == 0.0


def test_every_execution_has_its_own_calibrations_and_they_are_shared():
    machine = FakeMachine({"a": 2.0, "b": 4.0}, [20.0, 21.0, 22.0, 21.0, 20.0])
    executions = tn.interleaved(
        ["a", "b"], machine.execute, machine.calibrate, repeat=2
    )
    # calibration, execution, calibration, ...: one right before and after each
    assert machine.log == ["cal", "a", "cal", "b", "cal", "a", "cal", "b", "cal"]
    assert [(ex.before_ms, ex.after_ms) for ex in executions] == [
        (20.0, 21.0),
        (21.0, 22.0),
        (22.0, 21.0),
        (21.0, 20.0),
    ]
    assert [ex.numpy_before_ms for ex in executions] == [4.0, 4.2, 4.4, 4.2]
    assert executions[1].reference_s == pytest.approx(4.0 * 25.0 / 21.0)
    assert all(ex.attempt == 1 for ex in executions)


def test_a_drifting_execution_is_run_again_and_the_rerun_counts():
    # a's first try sees 20 -> 30 ms (50%): run again, 30 -> 31 ms is kept
    machine = FakeMachine({"a": [9.0, 6.0], "b": 1.0}, [20.0, 30.0, 31.0, 31.0])
    executions = tn.interleaved(
        ["a", "b"], machine.execute, machine.calibrate, repeat=1, max_drift=0.1
    )
    assert machine.log == ["cal", "a", "cal", "a", "cal", "b", "cal"]
    assert [(ex.notebook, ex.attempt) for ex in executions] == [
        ("a", 1),
        ("a", 2),
        ("b", 1),
    ]
    assert [ex.seconds for ex in tn.kept(executions)] == [6.0, 1.0]
    assert tn.refusals(executions, 0.1) == []
    row = tn.summarize(executions).set_index("notebook").loc["a"]
    assert (row.runs, row.reruns, row.seconds) == (1, 1, 6.0)
    assert row.reference_s == pytest.approx(6.0 * 25 / 30, abs=0.05)
    assert (row.calibration_min_ms, row.calibration_max_ms) == (30.0, 31.0)


def test_retries_are_bounded_then_the_run_is_refused_naming_the_notebook():
    # every figure 30% from the last: 1 try + 2 retries, then give up on each
    figures = [20.0 * 1.3**i for i in range(7)]
    machine = FakeMachine({"a": 5.0, "b": 1.0}, figures)
    executions = tn.interleaved(
        ["a", "b"], machine.execute, machine.calibrate, 1, 0.2, retries=2
    )
    assert machine.log.count("a") == 3
    assert machine.log.count("b") == 3
    refused = tn.refusals(executions, 0.2)
    assert len(refused) == 2  # the last tries of "a" and "b"
    assert refused[0].startswith("a (round 1, attempt 3): calibration 33.8 ms before")
    assert "43.9 ms after (30% > 20%)" in refused[0]
    assert tn.summarize(executions).set_index("notebook").loc["a"].reruns == 2


def test_a_run_with_a_drifting_execution_is_not_written():
    # "a" sees 20 -> 20 ms; "b" 20 -> 30, 30 -> 40, 40 -> 60 ms: refused
    figures = [20.0, 20.0, 30.0, 40.0, 60.0]
    machine = FakeMachine({"a": 5.0, "b": 6.0}, figures)
    executions = tn.interleaved(
        ["a", "b"], machine.execute, machine.calibrate, 1, 0.1, 2
    )
    with pytest.raises(SystemExit, match=r"even after 2 re-runs") as refused:
        tn.check_writable(executions, 0.1, 2)
    assert "b (round 1, attempt 3): calibration 40.0 ms before, 60.0 ms after" in str(
        refused.value
    )
    assert "a (round" not in str(refused.value)
    tn.check_writable(executions[:1], 0.1, 2)  # "a" alone may be written


def test_retries_zero_runs_each_notebook_once():
    machine = FakeMachine({"a": 5.0}, [20.0, 40.0])
    executions = tn.interleaved(["a"], machine.execute, machine.calibrate, 1, 0.1, 0)
    assert len(executions) == 1
    assert len(tn.refusals(executions, 0.1)) == 1


@pytest.mark.parametrize(
    "kwargs, word",
    [({"max_drift": 0.0}, "max_drift"), ({"retries": -1}, "retries"),
     ({"repeat": 0}, "repeat")],
)  # fmt: skip
def test_interleaved_rejects_bad_settings(kwargs, word):
    machine = FakeMachine({"a": 1.0}, [20.0] * 5)
    with pytest.raises(ValueError, match=word):
        tn.interleaved(["a"], machine.execute, machine.calibrate, **kwargs)


def test_a_notebooks_figure_is_the_median_of_its_scaled_executions():
    # the machine halves its speed during round 2; a's executions are
    # 10 s at 20 ms, 22 s at 40 ms and 12 s at 20 ms: 12.5, 13.75 and 15 s at the
    # reference. The median of the scaled times is 13.75 s; the median raw time
    # (12 s) scaled by either figure would give 15 or 7.5 s.
    figures = [20.0, 20.0, 40.0, 40.0, 20.0, 20.0, 20.0]
    machine = FakeMachine({"a": [10.0, 22.0, 12.0], "b": 2.0}, figures)
    executions = tn.interleaved(
        ["a", "b"], machine.execute, machine.calibrate, 3, max_drift=1.5
    )
    assert [(ex.before_ms, ex.after_ms) for ex in executions if ex.notebook == "a"] == [
        (20.0, 20.0),
        (40.0, 40.0),
        (20.0, 20.0),
    ]
    row = tn.summarize(executions).set_index("notebook").loc["a"]
    assert row.reference_s == 13.8  # 13.75 s, written to 0.1 s
    assert row.seconds == 12.0
    assert (row.calibration_min_ms, row.calibration_max_ms) == (20.0, 40.0)
    assert (row.runs, row.reruns) == (3, 0)
    assert tn.disagreement(executions) == pytest.approx({"a": 0.2, "b": 0.0})
    assert tuple(tn.summarize(executions).columns) == tn.COLUMNS


def test_the_baseline_is_measured_but_not_summarized_unless_asked():
    machine = FakeMachine({tn.BASELINE: 1.0, "a": 2.0}, [20.0] * 5)
    executions = tn.interleaved(
        [tn.BASELINE, "a"], machine.execute, machine.calibrate, 2
    )
    assert list(tn.summarize(executions).notebook) == ["a"]
    assert list(tn.summarize(executions, baseline=True).notebook) == [tn.BASELINE, "a"]


def test_the_table_names_the_figures_and_what_drifted(capsys):
    figures = [20.0, 20.0, 20.0, 20.0, 20.0, 20.0, 30.0]
    seconds = {tn.BASELINE: 1.0, "01_a.ipynb": 8.0, "02_b.ipynb": [30.0, 40.0]}
    machine = FakeMachine(seconds, figures)
    executions = tn.interleaved(
        list(seconds), machine.execute, machine.calibrate, 2, 0.1, retries=0
    )
    tn.print_table(executions, 0.1)
    out = capsys.readouterr().out
    # 8 s at 20 ms: 10 s at the reference, 8.3x the baseline's 1.2 s
    assert re.search(r"^01_a\.ipynb +8\.0 +8\.3 +10\.0 +0% +20 ", out, re.M)
    assert re.search(r"^02_b\.ipynb +35\.0 .* OVER 20 s at the reference$", out, re.M)
    assert re.search(r"^course total +43\.0 +44\.8 +53\.8$", out, re.M)
    assert "sum(range) best, faster" in out
    assert "DRIFTED after every retry: 02_b.ipynb (round 2, attempt 1)" in out


def test_tracking_prefers_the_workload_that_moves_with_the_notebooks():
    # the machine slows down 1.5x for round 2: the notebook and the numpy figure
    # slow down with it, the headline figure slows 2x; the kernel's CPU seconds
    # do not move at all
    def ex(k, seconds, headline, numpy):
        cal = tn.Calibration(headline, numpy, headline, numpy)
        return tn.Execution("a", k, 1, seconds, cal, cal, cpu_seconds=9.0)

    executions = [
        ex(0, 10.0, 20.0, 4.0),
        ex(1, 15.0, 40.0, 6.0),
        ex(2, 10.0, 20.0, 4.0),
    ]
    spread = tn.tracking(executions)
    assert spread["kernel CPU seconds"] == 0.0
    assert spread["numpy best, faster"] == pytest.approx(0.0, abs=1e-12)
    assert spread["numpy mean, mean"] == pytest.approx(0.0, abs=1e-12)
    assert spread["raw seconds"] > 0.1
    assert spread["sum(range) best, faster"] > 0.1
    assert math.isnan(tn.tracking(executions[:1])["raw seconds"])


def test_executions_round_trip_through_their_file(tmp_path):
    machine = FakeMachine({"a": [3.0, 4.0]}, [20.0, 30.0, 30.0], cpu=True)
    executions = tn.interleaved(["a"], machine.execute, machine.calibrate, 1, 0.1)
    assert [ex.cpu_seconds for ex in executions] == [pytest.approx(2.4), 3.2]
    path = tmp_path / "executions.csv"
    tn.save_executions(executions, path)
    assert tn.read_executions([path]) == executions
    both = tn.read_executions([path, path])
    assert [ex.round for ex in tn.kept(both)] == [0, 1]


def test_a_file_with_other_columns_is_refused(tmp_path):
    path = tmp_path / "times.csv"
    path.write_text("notebook,seconds\n01_x.ipynb,2.7\n", encoding="utf-8")
    with pytest.raises(ValueError, match="columns"):
        tn.load_times(path)


def test_the_sentences_follow_the_row():
    row = pd.Series(
        {"notebook": "01_x.ipynb", "seconds": 12.4, "reference_s": 19.6,
         "calibration_min_ms": 16.6, "calibration_max_ms": 16.8}
    )  # fmt: skip
    sentence = tn.header_sentence(row)
    assert sentence.startswith("**Runs in** about 20 seconds under nbval")
    assert sentence.endswith(
        "scaled from 12 s measured\non a 2-core machine where that figure was 17 ms."
    )
    assert tn.HEADER.fullmatch(sentence)
    times = pd.DataFrame([row, row])
    assert "about 0.7 minutes there." in tn.readme_sentence(times)


# ------------------------------------------------------------ the committed run
@needs_times
def test_every_chapter_was_timed_in_the_run():
    chapters = sorted(p.name for p in tn.NOTEBOOKS.glob("[0-9][0-9]_*.ipynb"))
    assert sorted(TIMES.notebook) == chapters
    assert tuple(TIMES.columns) == tn.COLUMNS


@needs_times
@pytest.mark.parametrize("row", ROWS, ids=[row.notebook for row in ROWS])
def test_header_quotes_the_run(row):
    nb = json.loads((tn.NOTEBOOKS / row.notebook).read_text(encoding="utf-8"))
    header = "".join(nb["cells"][0]["source"])
    assert tn.header_sentence(row) in header


@needs_times
@pytest.mark.parametrize("row", ROWS, ids=[row.notebook for row in ROWS])
def test_readme_column_quotes_the_run(row):
    text = tn.README.read_text(encoding="utf-8")
    line = re.search(r"^\| \[`" + re.escape(row.notebook) + r"`\].*$", text, re.M)
    assert line is not None
    assert line.group(0).endswith(f"| ~{round(row.reference_s)} s |")


@needs_times
def test_readme_sentence_quotes_the_run():
    assert tn.readme_sentence(TIMES) in tn.README.read_text(encoding="utf-8")


@needs_times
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
