"""Execution time of every chapter, against an empty notebook as the baseline, and
the one source of the run times quoted in the README and the chapter headers.

Each notebook is executed in a fresh kernel with nbclient (as nbval does), from its
own folder. The machine's speed drifts, so the calibration is not taken once for the
whole run but around every execution (the protocol):

1. The calibration (``rlbook.timing.calibration_ms``, the project's headline figure
   ``python -m timeit "sum(range(1000000))"``) is measured right before and right
   after each execution; the figure after one execution is the figure before the
   next (nothing runs between them).
2. Each execution is scaled to the reference machine (calibration 25 ms) by its own
   two neighbouring figures, using the faster of the two: ``t * 25 / min(before,
   after)``. The faster figure gives the larger time at the reference, so the
   choice can only make a chapter look slower, never faster, than the mean of the
   two would (the goals are upper bounds); the drift limit bounds that difference
   to half the limit (``mean / min = 1 + drift / 2``).
3. An execution whose two figures differ by more than ``--max-drift`` (relative to
   the faster) is run again at once, at most ``--retries`` times; if the last
   attempt still drifts, the run prints it and refuses to ``--write``, naming the
   notebook and its figures.
4. The repeats are interleaved round robin (empty notebook, ch1 ... ch9, empty
   notebook, ch1 ... ch9, ...), so a slow spell does not hit one chapter's repeats,
   and a notebook's figure is the median over its ``--repeat`` scaled executions.

Beside the headline figure each execution also records a numpy cross-check
(``rlbook.timing.numpy_calibration_ms``); with ``--repeat`` >= 2 the run prints how
steady the ratio notebook-time / calibration is for either workload (the spread of
``log(t / c)`` across a notebook's executions, pooled over notebooks: the workload
that tracks the notebooks better has the smaller spread). ``--executions FILE``
saves every execution, rejected attempts included, for that comparison across runs
(``--no-run --tracking FILE ...``); each execution also records the CPU seconds of
its kernel, compared there as a figure of its own. A calibration samples the
machine for under a second, a notebook's time integrates over up to a minute: on a
loaded machine whose speed comes in bursts neither workload tracks the notebooks
(the raw seconds are then steadier than any scaled figure), so the figures to write
come from an idle machine; the "apart" column shows how far a notebook's scaled
executions disagree.

Goals on the reference machine: each chapter under 20 s, the course under 2 minutes.

``--write`` saves the run as ``data/notebook_times.csv`` (:data:`TIMES`): one row per
notebook (:data:`COLUMNS`) with its median seconds as measured, its median seconds at
the reference, the range of the calibration figures around its executions (and of
the numpy cross-check), the number of executions kept and of re-runs.
``--apply`` rewrites, from that file alone, the README's "runs in" column, the
sentence under the table and every chapter's "**Runs in** about N seconds ..."
sentence; ``tests/test_run_times.py`` checks that they agree with it.

Run: ``python benchmarks/time_notebooks.py [--repeat 3] [--write] [--apply]``.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import resource
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

# the kernels run with one BLAS thread, as under the README's `python -m pytest`
# (tests/conftest.py sets it for every kernel nbval starts); set before numpy loads
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import nbformat  # noqa: E402
import pandas as pd  # noqa: E402

from rlbook.timing import (
    REFERENCE_MS,
    calibration_samples_ms,
    numpy_calibration_samples_ms,
)

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
TIMES = ROOT / "data" / "notebook_times.csv"
README = ROOT / "README.md"
#: an execution whose two neighbouring calibrations differ by more than this
#: fraction (of the faster) is run again
MAX_DRIFT = 0.10
#: re-runs of one execution before the run gives up on it (and refuses ``--write``)
RETRIES = 3
#: the kernel start-up baseline: executed in every round, never written
BASELINE = "(empty notebook)"
#: goals at the reference machine, in seconds
CHAPTER_GOAL_S = 20.0
COURSE_GOAL_S = 120.0
COLUMNS = (
    "notebook",
    "seconds",
    "reference_s",
    "calibration_min_ms",
    "calibration_max_ms",
    "numpy_min_ms",
    "numpy_max_ms",
    "runs",
    "reruns",
)
#: the chapter header's run-time sentence (up to its full stop)
HEADER = re.compile(
    r"\*\*Runs in\*\* about \d+ seconds under nbval on the reference machine "
    r"\(2 cores, where\s+`python -m timeit \"sum\(range\(1000000\)\)\"` "
    r"takes about 25 ms\), "
    r"scaled from \d+(?:\.\d+)? s measured\s+on a 2-core machine where that figure was "
    r"\d+(?:-\d+)? ms\."
)


# ------------------------------------------------------------------ the protocol
class Calibration(NamedTuple):
    """The figures measured at one moment: the headline figure ``ms`` (best of its
    timings, as ``python -m timeit`` prints it) and the numpy cross-check
    ``numpy_ms``, with the mean of each one's timings (``nan`` if not known)."""

    ms: float
    numpy_ms: float
    mean_ms: float = math.nan
    numpy_mean_ms: float = math.nan


@dataclass(frozen=True)
class Execution:
    """One execution of one notebook with the calibrations right before and right
    after it; ``attempt`` counts from 1 within its round."""

    notebook: str
    round: int
    attempt: int
    seconds: float
    before: Calibration
    after: Calibration
    #: CPU seconds (user + system) of the notebook's kernel process, ``nan`` if
    #: not measured: the work done, whatever share of the cores the kernel got
    cpu_seconds: float = math.nan

    @property
    def before_ms(self) -> float:
        return self.before.ms

    @property
    def after_ms(self) -> float:
        return self.after.ms

    @property
    def numpy_before_ms(self) -> float:
        return self.before.numpy_ms

    @property
    def numpy_after_ms(self) -> float:
        return self.after.numpy_ms

    @property
    def drift(self) -> float:
        """How far the headline figure moved during the execution."""
        return drift(self.before_ms, self.after_ms)

    @property
    def reference_s(self) -> float:
        """The execution's seconds scaled to the reference machine."""
        return scaled(self.seconds, self.before_ms, self.after_ms)

    def record(self) -> dict:
        """The execution as one flat row (:func:`save_executions`)."""
        fields = ("notebook", "round", "attempt", "seconds", "cpu_seconds")
        row = {k: getattr(self, k) for k in fields}
        for when in ("before", "after"):
            for field, value in getattr(self, when)._asdict().items():
                row[f"{when}_{field}"] = value
        return row

    @classmethod
    def from_record(cls, row: dict) -> Execution:
        """The inverse of :meth:`record`."""
        when = {
            w: Calibration(*(float(row[f"{w}_{f}"]) for f in Calibration._fields))
            for w in ("before", "after")
        }
        return cls(
            str(row["notebook"]),
            int(row["round"]),
            int(row["attempt"]),
            float(row["seconds"]),
            when["before"],
            when["after"],
            float(row.get("cpu_seconds", math.nan)),
        )


def drift(before_ms: float, after_ms: float) -> float:
    """``|before - after| / min(before, after)``: the relative move of a figure."""
    if not (before_ms > 0 and after_ms > 0):
        raise ValueError(
            f"calibrations must be positive, got before_ms={before_ms!r}, "
            f"after_ms={after_ms!r}"
        )
    return abs(before_ms - after_ms) / min(before_ms, after_ms)


def scaled(
    seconds: float,
    before_ms: float,
    after_ms: float,
    reference_ms: float = REFERENCE_MS,
) -> float:
    """``seconds * reference_ms / min(before_ms, after_ms)``: an execution's time at
    the reference machine, by the faster of its two neighbouring calibrations (the
    larger, worst-case figure)."""
    if not seconds >= 0:
        raise ValueError(f"seconds must be >= 0, got {seconds!r}")
    drift(before_ms, after_ms)  # validates both figures
    return seconds * reference_ms / min(before_ms, after_ms)


def round_robin(names: Sequence[str], repeat: int) -> list[tuple[str, int]]:
    """``(name, round)`` in execution order: every name once per round, ``repeat``
    rounds (``a, b, c, a, b, c, ...``)."""
    if not isinstance(repeat, int) or repeat < 1:
        raise ValueError(f"repeat must be a positive int, got {repeat!r}")
    if not names:
        raise ValueError("names must not be empty")
    return [(name, k) for k in range(repeat) for name in names]


def interleaved(
    names: Sequence[str],
    execute: Callable[[str], float],
    calibrate: Callable[[], Sequence[float]],
    repeat: int = 3,
    max_drift: float = MAX_DRIFT,
    retries: int = RETRIES,
    report: Callable[[Execution], None] | None = None,
) -> list[Execution]:
    """Execute ``names`` round robin with a calibration around every execution.

    ``execute(name)`` returns the seconds of one execution (or ``(seconds,
    cpu_seconds)``); ``calibrate()`` returns
    the fields of a :class:`Calibration` (``(headline_ms, numpy_ms)`` at least).
    An execution whose headline figures drift by more than ``max_drift`` is run
    again, at most ``retries`` times. Returns every
    execution, rejected attempts included (see :func:`kept`).
    """
    if not max_drift > 0:
        raise ValueError(f"max_drift must be > 0, got {max_drift!r}")
    if not isinstance(retries, int) or retries < 0:
        raise ValueError(f"retries must be an int >= 0, got {retries!r}")
    order = round_robin(names, repeat)
    executions = []
    before = Calibration(*calibrate())
    for name, k in order:
        for attempt in range(1, retries + 2):
            seconds = execute(name)
            after = Calibration(*calibrate())
            if isinstance(seconds, tuple):
                wall, cpu = seconds
                ex = Execution(name, k, attempt, wall, before, after, cpu)
            else:
                ex = Execution(name, k, attempt, seconds, before, after)
            executions.append(ex)
            before = after
            if report is not None:
                report(ex)
            if ex.drift <= max_drift:
                break
    return executions


def kept(executions: Sequence[Execution]) -> list[Execution]:
    """The last attempt of every ``(notebook, round)``: the executions a run's
    figures come from."""
    last: dict[tuple[str, int], Execution] = {}
    for ex in executions:
        key = (ex.notebook, ex.round)
        if key not in last or ex.attempt > last[key].attempt:
            last[key] = ex
    return list(last.values())


def refusals(executions: Sequence[Execution], max_drift: float = MAX_DRIFT) -> list:
    """One line per kept execution that still drifts by more than ``max_drift``
    (empty: the run may be written)."""
    return [
        f"{ex.notebook} (round {ex.round + 1}, attempt {ex.attempt}): calibration "
        f"{ex.before_ms:.1f} ms before, {ex.after_ms:.1f} ms after "
        f"({ex.drift:.0%} > {max_drift:.0%}), {ex.seconds:.1f} s"
        for ex in kept(executions)
        if ex.drift > max_drift
    ]


def summarize(executions: Sequence[Execution], baseline: bool = False) -> pd.DataFrame:
    """One row per notebook (:data:`COLUMNS`; the :data:`BASELINE` row only if
    ``baseline``, it is never written) from the kept
    executions: medians of the measured and of the scaled seconds, ranges of the
    calibrations around them, executions kept and re-runs."""
    rows = []
    names = dict.fromkeys(
        ex.notebook for ex in executions if baseline or ex.notebook != BASELINE
    )
    for name in names:
        mine = [ex for ex in kept(executions) if ex.notebook == name]
        headline = [ms for ex in mine for ms in (ex.before_ms, ex.after_ms)]
        numpy = [ms for ex in mine for ms in (ex.numpy_before_ms, ex.numpy_after_ms)]
        attempts = sum(ex.notebook == name for ex in executions)
        rows.append(
            (
                name,
                round(statistics.median(ex.seconds for ex in mine), 1),
                round(statistics.median(ex.reference_s for ex in mine), 1),
                round(min(headline), 1),
                round(max(headline), 1),
                round(min(numpy), 2),
                round(max(numpy), 2),
                len(mine),
                attempts - len(mine),
            )
        )
    return pd.DataFrame(rows, columns=list(COLUMNS))


def disagreement(executions: Sequence[Execution]) -> dict[str, float]:
    """``max / min - 1`` of each notebook's kept scaled executions: how far its
    repeats disagree at the reference (0 for a notebook executed once)."""
    scaled_s: dict[str, list[float]] = {}
    for ex in kept(executions):
        scaled_s.setdefault(ex.notebook, []).append(ex.reference_s)
    return {name: max(v) / min(v) - 1 for name, v in scaled_s.items()}


def tracking(executions: Sequence[Execution]) -> dict[str, float]:
    """How steadily notebook time follows each calibration workload.

    For every kept execution ``log(t / c)`` with ``c`` one of: nothing (raw time);
    the headline figure (best of its timings) or the numpy figure, the faster or
    the mean of the two around the execution; the mean of either one's timings,
    the mean of the two around it; and, as a measure of its own, ``log`` of the
    kernel's CPU seconds. Minus its notebook's mean; pooled standard deviation
    over notebooks with >= 2 executions. Smaller is steadier (``nan`` when no
    notebook ran twice or a figure is missing).
    """

    def faster(field):
        return lambda ex: min(getattr(ex.before, field), getattr(ex.after, field))

    def mean(field):
        return lambda ex: (getattr(ex.before, field) + getattr(ex.after, field)) / 2

    divisors = {
        "raw seconds": lambda ex: 1.0,
        "kernel CPU seconds": lambda ex: ex.seconds / ex.cpu_seconds,
        "sum(range) best, faster": faster("ms"),
        "sum(range) best, mean": mean("ms"),
        "sum(range) mean, mean": mean("mean_ms"),
        "numpy best, faster": faster("numpy_ms"),
        "numpy best, mean": mean("numpy_ms"),
        "numpy mean, mean": mean("numpy_mean_ms"),
    }
    groups: dict[str, list[Execution]] = {}
    for ex in kept(executions):
        groups.setdefault(ex.notebook, []).append(ex)
    groups = {k: v for k, v in groups.items() if len(v) >= 2}
    dof = sum(len(v) - 1 for v in groups.values())
    spread = {}
    for label, divisor in divisors.items():
        squares = 0.0
        for group in groups.values():
            logs = [math.log(ex.seconds / divisor(ex)) for ex in group]
            centre = sum(logs) / len(logs)
            squares += sum((v - centre) ** 2 for v in logs)
        spread[label] = math.sqrt(squares / dof) if dof else math.nan
    return spread


# ------------------------------------------------------------ files and headers
def load_times(path: Path | None = None) -> pd.DataFrame:
    """:data:`TIMES` (or ``path``), checked to have :data:`COLUMNS`."""
    times = pd.read_csv(TIMES if path is None else path)
    if tuple(times.columns) != COLUMNS:
        raise ValueError(
            f"{TIMES.name if path is None else path}: columns {tuple(times.columns)}, "
            f"expected {COLUMNS}"
        )
    return times


def figure_range(lo_ms: float, hi_ms: float) -> str:
    """``'17'`` or ``'17-19'``: a range of calibration figures in whole ms."""
    lo, hi = round(lo_ms), round(hi_ms)
    return f"{lo}" if lo == hi else f"{lo}-{hi}"


def header_sentence(row) -> str:
    """The "**Runs in** ..." sentence of one notebook, from its row of TIMES."""
    fig = figure_range(row.calibration_min_ms, row.calibration_max_ms)
    return (
        f"**Runs in** about {round(row.reference_s)} seconds under nbval on the "
        "reference machine (2 cores, where\n"
        '`python -m timeit "sum(range(1000000))"` takes about 25 ms), scaled from '
        f"{round(row.seconds)} s measured\non a 2-core machine where that figure was "
        f"{fig} ms."
    )


def readme_sentence(times: pd.DataFrame) -> str:
    """The sentence under the README's chapter table."""
    fig = figure_range(times.calibration_min_ms.min(), times.calibration_max_ms.max())
    total = times.reference_s.sum()
    return (
        "Run times are under nbval on the reference machine: 2 cores, where\n"
        '`python -m timeit "sum(range(1000000))"` takes about 25 ms (a free hosted '
        "notebook is\nsimilar). They come from one run of "
        "`python benchmarks/time_notebooks.py`\n(`data/notebook_times.csv`), on a "
        f"2-core machine where that figure was {fig} ms,\nscaled by the ratio; "
        f"the whole course runs in about {total / 60:.1f} minutes there."
    )


def apply(times: pd.DataFrame) -> None:
    """Rewrite the README and the chapter headers from ``times``."""
    text = README.read_text(encoding="utf-8")
    for row in times.itertuples():
        pattern = re.compile(
            r"(^\| \[`" + re.escape(row.notebook) + r"`\].*\| )~\d+ s( \|)$", re.M
        )
        text, n = pattern.subn(rf"\g<1>~{round(row.reference_s)} s\g<2>", text)
        if n != 1:
            raise ValueError(f"README has no run-time cell for {row.notebook}")
    text, n = re.subn(
        r"Run times are under nbval on the reference machine:.*?there\.",
        readme_sentence(times).replace("\\", "\\\\"),
        text,
        flags=re.S,
    )
    if n != 1:
        raise ValueError("README has no run-time sentence under the chapter table")
    README.write_text(text, encoding="utf-8")
    for row in times.itertuples():
        path = NOTEBOOKS / row.notebook
        nb = nbformat.read(path, as_version=4)
        cell = nb.cells[0]
        new, n = HEADER.subn(header_sentence(row), cell.source)
        if n != 1:
            raise ValueError(f"{row.notebook}: no '**Runs in**' sentence to replace")
        if new != cell.source:
            cell.source = new
            nbformat.write(nb, path)


# ------------------------------------------------------------------- the run
def run(nb, cwd) -> tuple[float, float]:
    """Seconds to execute ``nb`` in a fresh kernel from ``cwd``, and the CPU seconds
    of that kernel (a child process, counted once it has exited and been reaped)."""
    from nbclient import NotebookClient

    def children_cpu():
        usage = resource.getrusage(resource.RUSAGE_CHILDREN)
        return usage.ru_utime + usage.ru_stime

    cpu = children_cpu()
    start = time.perf_counter()
    NotebookClient(
        nb, timeout=600, resources={"metadata": {"path": str(cwd)}}
    ).execute()
    return time.perf_counter() - start, children_cpu() - cpu


def execute(name: str) -> tuple[float, float]:
    """Seconds and kernel CPU seconds to execute the chapter ``name`` (or the empty
    baseline)."""
    if name == BASELINE:
        nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("1")])
    else:
        nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    return run(nb, NOTEBOOKS)


def calibrate() -> Calibration:
    """The headline figure and the numpy cross-check, measured now."""
    headline = calibration_samples_ms()
    numpy = numpy_calibration_samples_ms()
    return Calibration(
        min(headline), min(numpy), statistics.mean(headline), statistics.mean(numpy)
    )


def print_execution(ex: Execution) -> None:
    print(
        f"  {ex.notebook:38s} round {ex.round + 1} try {ex.attempt}: "
        f"{ex.seconds:6.1f} s  calibration {ex.before_ms:5.1f} -> {ex.after_ms:5.1f} ms"
        f" ({ex.drift:4.0%})  numpy {ex.numpy_before_ms:5.2f} -> "
        f"{ex.numpy_after_ms:5.2f} ms  at ref. {ex.reference_s:6.1f} s"
        f"  kernel CPU {ex.cpu_seconds:5.1f} s",
        flush=True,
    )


def print_table(executions: Sequence[Execution], max_drift: float) -> None:
    every = summarize(executions, baseline=True).set_index("notebook", drop=False)
    base_ref = every.reference_s.get(BASELINE, math.nan)
    print(
        "'at ref.' = median over executions of seconds x "
        f"{REFERENCE_MS:.0f} / (faster calibration around that execution); "
        "'apart' = how far its executions disagree at the reference (max/min - 1)"
    )
    apart = disagreement(executions)
    head = ("seconds", "x empty", "at ref.", "apart", "cal. ms", "numpy ms", "runs")
    head += ("reruns",)
    print(f"{'notebook':38s}" + "".join(f" {h:>9s}" for h in head))
    for row in every.itertuples():
        flag = (
            "" if row.reference_s <= CHAPTER_GOAL_S else "  OVER 20 s at the reference"
        )
        fig = figure_range(row.calibration_min_ms, row.calibration_max_ms)
        npf = f"{row.numpy_min_ms:.1f}-{row.numpy_max_ms:.1f}"
        print(
            f"{row.notebook:38s} {row.seconds:9.1f} {row.reference_s / base_ref:9.1f} "
            f"{row.reference_s:9.1f} {apart[row.notebook]:9.0%} {fig:>9s} {npf:>9s} "
            f"{row.runs:9d} "
            f"{row.reruns:9d}{flag}"
        )
    times = every[every.notebook != BASELINE]
    total = times.reference_s.sum()
    print(
        f"{'course total':38s} {times.seconds.sum():9.1f} {total / base_ref:9.1f} "
        f"{total:9.1f}"
        + ("" if total <= COURSE_GOAL_S else "  OVER 2 min at the reference")
    )
    spread = {k: v for k, v in tracking(executions).items() if not math.isnan(v)}
    if spread:
        print("spread of log(seconds / calibration) across a notebook's executions:")
        for label, value in spread.items():
            print(f"  {label:24s} {value:.3f}")
    for line in refusals(executions, max_drift):
        print(f"DRIFTED after every retry: {line}")


def check_writable(
    executions: Sequence[Execution], max_drift: float, retries: int
) -> None:
    """Raise ``SystemExit`` naming every notebook whose last attempt still drifted
    by more than ``max_drift`` (the run must not be written)."""
    refused = refusals(executions, max_drift)
    if refused:
        raise SystemExit(
            f"not written: the calibration drifted by more than {max_drift:.0%} "
            f"around {len(refused)} execution(s) even after {retries} re-runs; "
            "rerun on a steadier machine:\n  " + "\n  ".join(refused)
        )


def save_executions(executions: Sequence[Execution], path: Path) -> None:
    """Every execution (rejected attempts included) as a CSV, for :func:`tracking`
    across runs (see :func:`read_executions`)."""
    pd.DataFrame([ex.record() for ex in executions]).to_csv(
        path, index=False, lineterminator="\n"
    )


def read_executions(paths: Sequence[Path]) -> list[Execution]:
    """The executions saved by :func:`save_executions` in ``paths``; each file's
    rounds are renumbered after the previous file's so they stay distinct."""
    executions: list[Execution] = []
    for path in paths:
        offset = 1 + max((ex.round for ex in executions), default=-1)
        for rec in pd.read_csv(path).to_dict("records"):
            rec["round"] = int(rec["round"]) + offset
            executions.append(Execution.from_record(rec))
    return executions


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--repeat", type=int, default=3, help="executions of each notebook (median)"
    )
    parser.add_argument(
        "--max-drift",
        type=float,
        default=MAX_DRIFT,
        help="re-run an execution whose calibrations moved by more (a fraction)",
    )
    parser.add_argument(
        "--retries",
        type=int,
        default=RETRIES,
        help="re-runs of a drifting execution before --write is refused",
    )
    parser.add_argument("--write", action="store_true", help=f"save the run as {TIMES}")
    parser.add_argument(
        "--apply",
        action="store_true",
        help="rewrite the README column and the chapter headers from the saved run",
    )
    parser.add_argument(
        "--no-run", action="store_true", help="only --apply the saved run"
    )
    parser.add_argument(
        "--executions", type=Path, help="save every execution of the run here (CSV)"
    )
    parser.add_argument(
        "--tracking",
        type=Path,
        nargs="+",
        help="with --no-run: print the tracking spreads of saved --executions files",
    )
    args = parser.parse_args()
    if args.tracking:
        for label, value in tracking(read_executions(args.tracking)).items():
            print(f"  {label:24s} {value:.3f}")
    if not args.no_run:
        names = [BASELINE] + sorted(
            p.name for p in NOTEBOOKS.glob("[0-9][0-9]_*.ipynb")
        )
        executions = interleaved(
            names,
            execute,
            calibrate,
            args.repeat,
            args.max_drift,
            args.retries,
            report=print_execution,
        )
        if args.executions:
            save_executions(executions, args.executions)
        print_table(executions, args.max_drift)
        if args.write:
            check_writable(executions, args.max_drift, args.retries)
            TIMES.parent.mkdir(exist_ok=True)
            summarize(executions).to_csv(TIMES, index=False, lineterminator="\n")
    if args.apply:
        apply(load_times())


if __name__ == "__main__":
    main()
