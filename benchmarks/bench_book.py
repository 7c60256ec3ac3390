"""Build time, size and page-typesetting time of the two book editions.

Prints, with the machine's calibration figure (``rlbook.timing``) measured before
and after:

* the time of ``build_site`` for both editions together, with the whole-book PDFs
  and without them (``pdf=False``, what ``build --no-pdf`` does),
* each edition's size (every file under ``_build/<edition>/``, the PDF and the
  student pack included) and its PDF's size and page count (``pdfinfo``),
* the time to a typeset chapter page for chapters 3, 6 and 7 of the student site
  in headless Chromium: from ``Page.navigate`` until MathJax's startup promise has
  resolved (:data:`rlbook.course.pdf.MATH_DONE`), the median of ``--repeat``
  loads, each in the same browser with its cache cleared.

Nothing is executed: the chapters' stored outputs are built as they are. The
chapters are read from ``notebooks/`` beside this folder; the builds go to a
temporary folder. Needs Debian's ``chromium`` and ``pdfinfo`` (poppler-utils).

Run: ``python benchmarks/bench_book.py [--repeat 3]``.
"""

import argparse
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

from rlbook.course import build_site
from rlbook.course.pdf import MATH_DONE, chromium, serve
from rlbook.timing import REFERENCE_MS, calibration_ms

ROOT = Path(__file__).resolve().parents[1]
CHAPTERS = ("03", "06", "07")


def megabytes(folder):
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file()) / 1e6


def pages(pdf):
    info = subprocess.run(
        ["pdfinfo", str(pdf)], capture_output=True, text=True, check=True
    ).stdout
    lines = [line.split() for line in info.splitlines()]
    return int(next(words[1] for words in lines if words[:1] == ["Pages:"]))


def timed_build(out, pdf):
    start = time.perf_counter()
    build_site(ROOT / "notebooks", out, pdf=pdf)
    return time.perf_counter() - start


def typeset_times(site, repeat):
    """Seconds from navigation to MathJax done, per chapter (median of loads)."""
    times = {}
    with serve(site) as base, chromium() as tools:
        for number in CHAPTERS:
            page = next(site.glob(f"{number}_*.html")).name
            runs = []
            for _ in range(repeat):
                tools.call("Network.clearBrowserCache")
                tools.call("Page.navigate", url="about:blank")
                start = time.perf_counter()
                tools.call("Page.navigate", url=base + page)
                if not tools.js(MATH_DONE):
                    raise RuntimeError(f"MathJax did not start on {page}")
                runs.append(time.perf_counter() - start)
            times[page] = statistics.median(runs)
    return times


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="page loads per chapter")
    args = parser.parse_args()
    if shutil.which("chromium") is None or shutil.which("pdfinfo") is None:
        raise SystemExit("needs chromium and pdfinfo (Debian: chromium poppler-utils)")
    before = calibration_ms()
    with tempfile.TemporaryDirectory(prefix="rlbook-bench-") as tmp:
        out = Path(tmp) / "book"
        no_pdf = timed_build(out, pdf=False)
        with_pdf = timed_build(out, pdf=True)
        rows = []
        for edition in ("student", "instructor"):
            pdf = out / edition / f"rlbook-{edition}.pdf"
            rows.append(
                f"  {edition:<10} {megabytes(out / edition):6.1f} MB site, "
                f"PDF {pdf.stat().st_size / 1e6:4.1f} MB, {pages(pdf)} pages"
            )
        typeset = typeset_times(out / "student", args.repeat)
    after = calibration_ms()
    print(f"calibration before: sum(range(1000000)) = {before:.1f} ms")
    print(f"build, both editions, without PDFs: {no_pdf:6.1f} s")
    print(f"build, both editions, with PDFs:    {with_pdf:6.1f} s")
    print("size of each edition:")
    print("\n".join(rows))
    print(f"time to a typeset chapter page (median of {args.repeat} loads):")
    for page, seconds in typeset.items():
        print(f"  {page:<36} {seconds:5.2f} s")
    print(f"calibration after:  sum(range(1000000)) = {after:.1f} ms")
    scale = REFERENCE_MS / min(before, after)
    print(
        f"(times scale to the reference machine, ~{REFERENCE_MS:.0f} ms, "
        f"by about x{scale:.2f})"
    )


if __name__ == "__main__":
    main()
