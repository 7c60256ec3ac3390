"""Execution time of every chapter, against an empty notebook as the baseline, and
the one source of the run times quoted in the README and the chapter headers.

Each notebook is executed in a fresh kernel with nbclient (as nbval does), from its
own folder. Prints the median of ``--repeat`` runs per notebook, its ratio to the
kernel start-up baseline measured in the same run, the course total and the
machine's calibration figure (``rlbook.timing``) at the start and at the end.
Goals on the reference machine (calibration about 25 ms): each chapter under 20 s,
the course under 2 minutes. The times are also scaled to that machine by the
calibration ratio, using the faster of the two figures (the worst case when the
machine's speed drifts during the run).

``--write`` saves the run as ``data/notebook_times.csv`` (:data:`TIMES`): one row per
notebook with its seconds, both calibrations and the seconds at the reference. It
refuses a run whose two calibrations differ by more than 20% (the machine's load
changed while it ran: its times would not be comparable).
``--apply`` rewrites, from that file alone, the README's "runs in" column, the
sentence under the table and every chapter's "**Runs in** about N seconds ..."
sentence; ``tests/test_run_times.py`` checks that they agree with it.

Run: ``python benchmarks/time_notebooks.py [--repeat 3] [--write] [--apply]``.
"""

import argparse
import re
import statistics
import time
from pathlib import Path

import nbformat
import pandas as pd

from rlbook.timing import REFERENCE_MS, calibration_ms

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
TIMES = ROOT / "data" / "notebook_times.csv"
README = ROOT / "README.md"
#: a run whose calibration moved by more than this fraction is not written
MAX_DRIFT = 0.20
COLUMNS = (
    "notebook",
    "seconds",
    "calibration_start_ms",
    "calibration_end_ms",
    "reference_s",
)

#: the chapter header's run-time sentence (up to its full stop)
HEADER = re.compile(
    r"\*\*Runs in\*\* about \d+ seconds under nbval on the reference machine "
    r"\(2 cores, where\s+`python -m timeit \"sum\(range\(1000000\)\)\"` "
    r"takes about 25 ms\), "
    r"scaled from \d+(?:\.\d+)? s measured\s+on a 2-core machine where that figure was "
    r"\d+(?:-\d+)? ms\."
)


def run(nb, cwd):
    from nbclient import NotebookClient

    start = time.perf_counter()
    NotebookClient(
        nb, timeout=600, resources={"metadata": {"path": str(cwd)}}
    ).execute()
    return time.perf_counter() - start


def header_sentence(row) -> str:
    """The "**Runs in** ..." sentence of one notebook, from its row of TIMES."""
    lo = round(min(row.calibration_start_ms, row.calibration_end_ms))
    hi = round(max(row.calibration_start_ms, row.calibration_end_ms))
    fig = f"{lo}" if lo == hi else f"{lo}-{hi}"
    return (
        f"**Runs in** about {round(row.reference_s)} seconds under nbval on the "
        "reference machine (2 cores, where\n"
        '`python -m timeit "sum(range(1000000))"` takes about 25 ms), scaled from '
        f"{round(row.seconds)} s measured\non a 2-core machine where that figure was "
        f"{fig} ms."
    )


def readme_sentence(times: pd.DataFrame) -> str:
    """The sentence under the README's chapter table."""
    lo = round(times[["calibration_start_ms", "calibration_end_ms"]].min(axis=None))
    hi = round(times[["calibration_start_ms", "calibration_end_ms"]].max(axis=None))
    total = times.reference_s.sum()
    fig = f"{lo}" if lo == hi else f"{lo}-{hi}"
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


def measure(repeat: int) -> pd.DataFrame:
    empty = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("1")])
    base = statistics.median(run(empty, NOTEBOOKS) for _ in range(repeat))
    start_ms = calibration_ms()
    print(f"calibration at the start: {start_ms:.1f} ms (reference machine ~25 ms)")
    rows = []
    for path in sorted(NOTEBOOKS.glob("[0-9][0-9]_*.ipynb")):
        times = [
            run(nbformat.read(path, as_version=4), NOTEBOOKS) for _ in range(repeat)
        ]
        rows.append((path.name, statistics.median(times)))
        print(f"  {path.name}: {rows[-1][1]:.1f} s", flush=True)
    end_ms = calibration_ms()
    print(f"calibration at the end: {end_ms:.1f} ms")
    # the machine's speed may drift during the run: scale by the faster of the two
    # figures, which gives the larger (worst-case) time at the reference
    scale = REFERENCE_MS / min(start_ms, end_ms)
    print(f"'at ref.' = seconds x {REFERENCE_MS:.0f} / {min(start_ms, end_ms):.1f}")
    print(f"{'notebook':40s} {'seconds':>8s} {'x empty':>8s} {'at ref.':>8s}")
    print(f"{'(empty notebook: kernel start-up)':40s} {base:8.1f} {1:8.1f}")
    for name, t in rows:
        flag = "" if t * scale <= 20 else "  OVER 20 s at the reference"
        print(f"{name:40s} {t:8.1f} {t / base:8.1f} {t * scale:8.1f}{flag}")
    total = sum(t for _, t in rows)
    print(
        f"{'course total':40s} {total:8.1f} {total / base:8.1f} {total * scale:8.1f}"
        + ("" if total * scale <= 120 else "  OVER 2 min at the reference")
    )
    return pd.DataFrame(
        [
            (name, round(t, 1), round(start_ms, 1), round(end_ms, 1))
            + (round(t * scale, 1),)
            for name, t in rows
        ],
        columns=COLUMNS,
    )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--write", action="store_true", help=f"save the run as {TIMES}")
    parser.add_argument(
        "--apply",
        action="store_true",
        help="rewrite the README column and the chapter headers from the saved run",
    )
    parser.add_argument(
        "--no-run", action="store_true", help="only --apply the saved run"
    )
    args = parser.parse_args()
    if not args.no_run:
        times = measure(args.repeat)
        first = times.iloc[0]
        a, b = first.calibration_start_ms, first.calibration_end_ms
        if args.write and abs(a - b) > MAX_DRIFT * min(a, b):
            raise SystemExit(
                f"not written: the calibration moved from {a:.1f} to {b:.1f} ms "
                f"(more than {MAX_DRIFT:.0%}); rerun on a steadier machine"
            )
        if args.write:
            TIMES.parent.mkdir(exist_ok=True)
            times.to_csv(TIMES, index=False, lineterminator="\n")
    if args.apply:
        apply(pd.read_csv(TIMES))


if __name__ == "__main__":
    main()
