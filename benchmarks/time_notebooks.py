"""Execution time of every chapter, against an empty notebook as the baseline.

Each notebook is executed in a fresh kernel with nbclient (as nbval does), from its
own folder. Prints the median of ``--repeat`` runs per notebook, its ratio to the
kernel start-up baseline measured in the same run, the course total and the
machine's calibration figure (``rlbook.timing``) at the start and at the end.
Goals on the reference machine (calibration about 25 ms): each chapter under 30 s,
the course under 4 minutes. The times are also scaled to that machine by the
calibration ratio, using the faster of the two figures (the worst case when the
machine's speed drifts during the run).

Run: ``python benchmarks/time_notebooks.py [--repeat 3]``.
"""

import argparse
import statistics
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient

from rlbook.timing import REFERENCE_MS, calibration_ms

NOTEBOOKS = Path(__file__).parents[1] / "notebooks"


def run(nb, cwd):
    start = time.perf_counter()
    NotebookClient(
        nb, timeout=600, resources={"metadata": {"path": str(cwd)}}
    ).execute()
    return time.perf_counter() - start


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1)
    args = parser.parse_args()
    empty = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("1")])
    base = statistics.median(run(empty, NOTEBOOKS) for _ in range(args.repeat))
    start_ms = calibration_ms()
    print(f"calibration at the start: {start_ms:.1f} ms (reference machine ~25 ms)")
    rows = []
    for path in sorted(NOTEBOOKS.glob("[0-9][0-9]_*.ipynb")):
        times = [
            run(nbformat.read(path, as_version=4), NOTEBOOKS)
            for _ in range(args.repeat)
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
        flag = "" if t * scale <= 30 else "  OVER 30 s at the reference"
        print(f"{name:40s} {t:8.1f} {t / base:8.1f} {t * scale:8.1f}{flag}")
    total = sum(t for _, t in rows)
    print(
        f"{'course total':40s} {total:8.1f} {total / base:8.1f} {total * scale:8.1f}"
        + ("" if total * scale <= 240 else "  OVER 4 min at the reference")
    )


if __name__ == "__main__":
    main()
