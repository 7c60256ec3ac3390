"""``jupyter nbconvert --to rlbook-student|rlbook-instructor``: one chapter as an
offline page, through nbconvert's own command line; in headless Chromium (if it is
installed) the math is typeset by the local MathJax and nothing is requested from
anywhere else."""

from __future__ import annotations

import html
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

try:
    import tomllib
except ImportError:  # Python 3.10
    from pip._vendor import tomli as tomllib
from test_site_browser import (  # noqa: F401 (browser is a fixture)
    CHROMIUM,
    browser,
    failed_requests,
)

from rlbook.course.exporters import RlbookInstructorExporter, RlbookStudentExporter
from rlbook.course.hygiene import BEGIN, END, check_cell_indices

ROOT = Path(__file__).resolve().parents[1]
CHAPTER = ROOT / "notebooks" / "01_rl_loop.ipynb"
EXPORTERS = {
    "rlbook-student": RlbookStudentExporter,
    "rlbook-instructor": RlbookInstructorExporter,
}


def _source(cell) -> str:
    src = cell["source"]
    return "".join(src) if isinstance(src, list) else src


def _solution_lines(nb) -> list[str]:
    lines, inside = [], False
    for cell in nb["cells"]:
        for line in _source(cell).splitlines():
            if line.strip().startswith(BEGIN):
                inside = True
            elif line.strip().startswith(END):
                inside = False
            elif inside and len(line.strip()) > 12:
                lines.append(line.strip())
    return lines


def _check_texts(nb) -> list[str]:
    texts = []
    for i in check_cell_indices(nb["cells"]):
        for out in nb["cells"][i].get("outputs", []):
            text = "".join(out.get("text", "")).strip()
            if text:
                texts.append(text.splitlines()[0])
    return texts


def _text(page: str) -> str:
    """The page's visible text: tags removed, entities decoded."""
    page = re.sub(r"<(script|style)\b.*?</\1>", " ", page, flags=re.S | re.I)
    return html.unescape(re.sub(r"<[^>]+>", "", page))


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    """Chapter 1 converted by ``python -m nbconvert --to <exporter class>``, one
    output folder holding both pages."""
    out = tmp_path_factory.mktemp("nbconvert")
    for name, cls in EXPORTERS.items():
        target = f"{cls.__module__}.{cls.__name__}"
        subprocess.run(
            [sys.executable, "-m", "nbconvert", "--to", target, str(CHAPTER)]
            + ["--output-dir", str(out), "--output", name],
            check=True,
            capture_output=True,
            timeout=300,
        )
    return out


def test_the_entry_points_name_the_exporters():
    table = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    declared = table["project"]["entry-points"]["nbconvert.exporters"]
    assert set(declared) == set(EXPORTERS)
    for name, value in declared.items():
        module, _, attr = value.partition(":")
        assert getattr(__import__(module, fromlist=[attr]), attr) is EXPORTERS[name]


def test_the_installed_entry_points_reach_nbconvert():
    from importlib.metadata import entry_points

    from nbconvert.exporters import get_exporter

    names = {e.name for e in entry_points(group="nbconvert.exporters")}
    if not set(EXPORTERS) <= names:
        pytest.skip(
            "rlbook was installed before its nbconvert entry points existed: "
            "reinstall it (python -m pip install --no-deps -e .)"
        )
    for name, cls in EXPORTERS.items():
        assert get_exporter(name) is cls


@pytest.mark.parametrize("name", sorted(EXPORTERS))
def test_the_page_asks_nothing_of_the_network(pages, name):
    page = (pages / f"{name}.html").read_text(encoding="utf-8")
    refs = re.findall(
        r"""<(?:script|link|img|iframe)\b[^>]*\b(?:src|href)=["']([^"']*)""", page
    )
    refs += re.findall(r"""url\(\s*["']?([^"')]+)""", page)
    assert refs and not [r for r in refs if re.match(r"(https?:)?//", r)], refs
    for remote in (
        "require.min.js",
        "require.js",
        "unpkg.com",
        "cdnjs",
        "cdn.jsdelivr",
    ):
        assert remote not in page, remote
    scripts = re.findall(r"<script\b[^>]*\bsrc=\"([^\"]*)\"", page)
    assert scripts == ["mathjax/MathJax.js?config=TeX-AMS-MML_HTMLorMML-full,Safe"], (
        scripts
    )
    assert (pages / "mathjax" / "MathJax.js").is_file()
    assert (pages / "mathjax" / "config" / "TeX-AMS-MML_HTMLorMML-full.js").is_file()
    woff = pages / "mathjax" / "fonts" / "HTML-CSS" / "STIX-Web" / "woff"
    assert (woff / "STIXMathJax_Main-Regular.woff").is_file()


@pytest.mark.parametrize("name", sorted(EXPORTERS))
def test_each_explorer_is_its_figure(pages, name):
    page = (pages / f"{name}.html").read_text(encoding="utf-8")
    nb = json.loads(CHAPTER.read_text(encoding="utf-8"))
    explorers = sum(
        "application/vnd.jupyter.widget-view+json" in out.get("data", {})
        for cell in nb["cells"]
        for out in cell.get("outputs", [])
    )
    assert explorers > 0
    assert page.count('<div class="rlbook-explorer"') == explorers
    frames = re.findall(r"<img\b[^>]*>", page)
    assert [f for f in frames if "rlbook-frame" in f and "data:image/png;base64," in f]
    assert "widget-view+json" not in page and "widget-state+json" not in page


def test_the_student_page_has_no_solution_and_no_check_output(pages):
    nb = json.loads(CHAPTER.read_text(encoding="utf-8"))
    solutions, checks = _solution_lines(nb), _check_texts(nb)
    assert solutions and checks
    student = _text((pages / "rlbook-student.html").read_text(encoding="utf-8"))
    instructor = _text((pages / "rlbook-instructor.html").read_text(encoding="utf-8"))
    assert [line for line in solutions if line in student] == []
    assert [line for line in checks if line in student] == []
    assert "raise NotImplementedError" in student
    assert BEGIN not in student and END not in student
    # the instructor's page keeps them
    assert [line for line in solutions if line not in instructor] == []
    assert [line for line in checks if line not in instructor] == []


# --- in headless Chromium --------------------------------------------------


@pytest.fixture(scope="module")
def served(pages):
    from rlbook.course.pdf import serve

    with serve(pages) as url:
        yield url


def open_page(tools, url):
    """Load ``url``, wait until MathJax 2.7 (what the exporters' pages load) has
    finished; return the failed requests."""
    tools.events.clear()
    tools.call("Page.navigate", url=url)
    tools.wait_for("Page.loadEventFired")
    if tools.js("!!document.querySelector('script[src*=\"MathJax.js\"]')"):
        deadline = time.monotonic() + 60
        while not tools.js("!!(window.MathJax && MathJax.Hub)"):
            assert time.monotonic() < deadline, f"MathJax did not start on {url}"
            time.sleep(0.2)
        deadline = time.monotonic() + 30
        while not tools.js(
            "MathJax.Hub.queue.pending === 0 && MathJax.Hub.queue.running === 0 && "
            "document.querySelectorAll('.MathJax_Processing').length === 0 && "
            "!!document.querySelector('.MathJax, .MathJax_Display')"
        ):
            assert time.monotonic() < deadline, f"MathJax did not finish on {url}"
            time.sleep(0.3)
    return failed_requests(tools, url)


@pytest.fixture(scope="module")
def chromium(request):
    """The book's browser test's DevTools client (one headless Chromium)."""
    if CHROMIUM is None:
        pytest.skip("no chromium on PATH (Debian: apt-get install -y chromium)")
    return request.getfixturevalue("browser"), open_page


@pytest.mark.parametrize("name", sorted(EXPORTERS))
def test_math_is_typeset_offline_in_chromium(served, chromium, name):
    tools, open_page = chromium
    failed = open_page(tools, f"{served}{name}.html")
    assert [f for f in failed if not f.endswith("/favicon.ico: HTTP 404")] == []
    typeset = tools.js("document.querySelectorAll('.MathJax, .MathJax_Display').length")
    errors = tools.js("document.querySelectorAll('.MathJax_Error, .merror').length")
    raw = tools.js(
        "[...document.querySelectorAll('.jp-MarkdownOutput')]"
        ".filter(m => /\\$|\\\\\\(|\\\\\\[/.test(m.innerText)).length"
    )
    frame = tools.js(
        "(() => { const f = [...document.querySelectorAll('.rlbook-frame')]"
        ".find(f => !f.hidden); return f ? f.naturalWidth : 0; })()"
    )
    assert typeset > 10 and errors == 0 and raw == 0, (typeset, errors, raw)
    assert frame > 0
    # the scrubber moves to another frame
    shown = "[...document.querySelectorAll('.rlbook-frame')].findIndex(f => !f.hidden)"
    before = tools.js(shown)
    tools.js(
        "(() => { const s = document.querySelector('.rlbook-explorer input');"
        "s.value = String((Number(s.value) + 3) % (Number(s.max) + 1));"
        "s.dispatchEvent(new Event('input', {bubbles: true})); })()"
    )
    assert tools.js(shown) != before >= 0
