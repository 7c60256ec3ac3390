"""The book sites built from the real chapters: structure, links, offline pages,
no answer in the student edition, explorers, the whole-book PDFs (one build per
test run in ``_book.book()``; the one more build that determinism needs is in
test_course_build_twice.py)."""

import functools
import json
import re
from html.parser import HTMLParser
from urllib.parse import unquote, urlsplit

import pytest
from _book import ROOT, book

from rlbook.course import chapter_info, check_cell_indices
from rlbook.course.site import SITE_MATHJAX
from rlbook.widgets import RECIPE_MIME

NOTEBOOKS = sorted((ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb"))
EDITIONS = ("student", "instructor")
WIDGET_VIEW = "application/vnd.jupyter.widget-view+json"


class Page(HTMLParser):
    """Tags with their attributes, and the text, of one HTML page."""

    def __init__(self, text):
        super().__init__(convert_charrefs=True)
        self.tags, self.chunks, self._skip = [], [], 0
        self.feed(text)
        self.text = "".join(self.chunks)

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        if tag in ("script", "style"):
            self._skip += 1

    def handle_endtag(self, tag):
        if tag in ("script", "style"):
            self._skip = max(0, self._skip - 1)

    def handle_data(self, data):
        if not self._skip:
            self.chunks.append(data)


@functools.cache
def parsed(html) -> Page:
    """The built page at ``html`` (a path), parsed once: up to five tests read each
    page, and parsing every page of both editions once takes 1-2 s. The tests
    only read what it returns."""
    return Page(html.read_text(encoding="utf-8"))


def teardown_module():
    parsed.cache_clear()


def course(path):
    return json.loads(path.read_text(encoding="utf-8"))


def src(cell):
    return "".join(cell["source"])


def pages(edition):
    """The site's pages (not the theme's template files under _static/)."""
    site = book()["out"] / edition
    return sorted(p for p in site.rglob("*.html") if "_static" not in p.parts)


def page_of(edition, path):
    return parsed(book()["out"] / edition / f"{path.stem}.html")


def answer_lines(nb, min_len=12):
    """Lines of the solution regions of a course notebook that appear nowhere else
    in it (neither in another cell nor outside the regions)."""
    lines, elsewhere = [], []
    for cell in nb["cells"]:
        parts = src(cell).split("### BEGIN SOLUTION")
        if "solution" not in cell["metadata"].get("tags", []):
            elsewhere.append(src(cell))
            continue
        elsewhere.append(parts[0])
        for region in parts[1:]:
            body, _, after = region.partition("### END SOLUTION")
            elsewhere.append(after)
            lines += [
                ln.strip() for ln in body.splitlines() if len(ln.strip()) >= min_len
            ]
    rest = "\n".join(elsewhere)
    return [ln for ln in lines if ln not in rest]


def check_output_lines(nb):
    lines = []
    for i in check_cell_indices(nb["cells"]):
        for out in nb["cells"][i].get("outputs", []):
            text = "".join(out.get("text", "")) + "".join(
                out.get("data", {}).get("text/plain", "")
            )
            lines += [ln.strip() for ln in text.splitlines() if len(ln.strip()) >= 12]
    return lines


def test_build_is_clean():
    assert book()["warnings"] == []
    out = book()["out"]
    assert sorted(p.name for p in out.iterdir()) == [
        ".rlbook-build",
        "data",
        "instructor",
        "notebooks",
        "student",
    ]


@pytest.mark.parametrize("edition", EDITIONS)
def test_site_structure(edition):
    site = book()["out"] / edition
    names = {p.name for p in site.glob("*.html")}
    assert {"index.html", "search.html", "genindex.html"} <= names
    assert {f"{p.stem}.html" for p in NOTEBOOKS} <= names
    assert (site / "searchindex.js").is_file()
    css = (site / "_static" / "rlbook.css").read_text(encoding="utf-8")
    assert "@media print" in css and "pre-wrap" in css  # printed code wraps
    # the pages keep MathJax's menu and its assistive MathML (the print drops them)
    chapter = (site / f"{NOTEBOOKS[0].stem}.html").read_text(encoding="utf-8")
    assert f"window.MathJax = {json.dumps(SITE_MATHJAX)}" in chapter
    mathjax = site / "_static" / "mathjax"
    assert (mathjax / "tex-chtml-full.js").is_file()  # MathJax 3, every TeX package
    woff = mathjax / "output" / "chtml" / "fonts" / "woff-v2"
    for font in ("AMS-Regular", "Calligraphic-Regular", "Main-Regular"):
        assert (woff / f"MathJax_{font}.woff").is_file(), font  # mathbb, mathcal


@pytest.mark.parametrize("edition", EDITIONS)
def test_front_page_lists_every_chapter_with_summary_and_runtime(edition):
    front = parsed(book()["out"] / edition / "index.html")
    text = " ".join(front.text.split())
    hrefs = [a.get("href", "") for t, a in front.tags if t == "a"]
    for path in NOTEBOOKS:
        info = chapter_info(course(path))
        summary = " ".join(re.sub(r"[`$*]", "", info["summary"]).split())[:40]
        assert info["title"] in text and f"Runs in {info['time']}." in text
        assert re.fullmatch(r"about \d+ (s|min)", info["time"]), info["time"]
        assert summary.split(" ")[2] in text  # the summary's words (math is typeset)
        assert f"{path.stem}.html" in hrefs
    assert f"{len(NOTEBOOKS)} chapters" in text
    assert f"{edition} edition" in text
    # the calibration sentence once, not on every chapter
    assert text.count("sum(range(1000000))") == 1
    for heading in ("Syllabus", "Before you start", "Install and open", "Exercises"):
        assert heading in text
    if edition == "student":
        assert "rlbook-course.zip" in hrefs and "rlbook-student.pdf" in hrefs
        assert "python -m pip install -r environment.txt" in text
    else:
        assert "../student/index.html" in hrefs and "rlbook-instructor.pdf" in hrefs
        assert "Publishing both editions" in text and "_build/student/" in text


@pytest.mark.parametrize("edition", EDITIONS)
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_chapter_page(edition, path):
    page = page_of(edition, path)
    title = chapter_info(course(path))["title"]
    heading = next(t for t, _ in page.tags if t == "title")
    assert heading and title in page.text
    raw = (book()["out"] / edition / f"{path.stem}.html").read_text(encoding="utf-8")
    assert f"<title>{title}" in raw.replace("&#8212;", "—")
    assert 'src="_static/mathjax/tex-chtml-full.js' in raw
    assert "window.MathJax" in raw and "MathJax.Hub" not in raw
    assert "require.js" not in raw and WIDGET_VIEW not in raw
    hrefs = {a.get("href", "") for t, a in page.tags if t == "a"}
    assert f"_sources/{path.stem}.ipynb" in hrefs  # the download button
    classes = " ".join(a.get("class", "") for t, a in page.tags)
    assert "prev-next" in raw or "prev" in classes  # previous / next
    assert "bd-toc" in classes or "page-toc" in classes  # in-page outline
    assert "theme-switch" in raw  # light / dark


@pytest.mark.parametrize("edition", EDITIONS)
def test_every_local_link_resolves(edition):
    site = book()["out"] / edition
    missing = []
    for html in pages(edition):
        for _tag, attrs in parsed(html).tags:
            for key in ("href", "src"):
                url = attrs.get(key)
                if not url or url.startswith(("#", "data:", "mailto:")):
                    continue
                parts = urlsplit(url)
                if parts.scheme or parts.netloc:
                    continue
                target = (html.parent / unquote(parts.path)).resolve()
                if not target.exists():
                    missing.append(f"{html.relative_to(site)}: {url}")
    assert missing == []


REMOTE = re.compile(r"^(https?:)?//", re.I)
CSS_REMOTE = re.compile(
    r"(url\(\s*['\"]?(https?:)?//|@import\s+['\"]?(url\()?\s*['\"]?(https?:)?//)"
)


@pytest.mark.parametrize("edition", EDITIONS)
def test_no_page_loads_anything_remote(edition):
    site = book()["out"] / edition
    found = []
    for html in pages(edition):
        text = html.read_text(encoding="utf-8")
        for tag, attrs in parsed(html).tags:
            urls = [attrs.get("src"), attrs.get("data"), attrs.get("poster")]
            if tag == "link":
                urls.append(attrs.get("href"))
            if tag in ("img", "source"):
                urls += [u.split()[0] for u in attrs.get("srcset", "").split(",") if u]
            found += [
                f"{html.name}: <{tag}> {u}" for u in urls if u and REMOTE.match(u)
            ]
            if CSS_REMOTE.search(attrs.get("style", "")):
                found.append(f"{html.name}: <{tag} style> remote url")
        for style in re.findall(r"<style[^>]*>(.*?)</style>", text, re.S):
            if CSS_REMOTE.search(style):
                found.append(f"{html.name}: <style> remote url")
    for css in site.rglob("*.css"):
        if CSS_REMOTE.search(
            re.sub(r"/\*.*?\*/", "", css.read_text(encoding="utf-8"), flags=re.S)
        ):
            found.append(f"{css.relative_to(site)}: remote url()")
    assert found == []


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_student_site_shows_no_answer_and_no_check_output(path):
    nb = course(path)
    site = book()["out"] / "student"
    text = page_of("student", path).text
    answers = answer_lines(nb)
    assert answers, "every chapter has exercises"
    leaks = [ln for ln in answers if ln in text]
    assert leaks == []
    checks = check_output_lines(nb)
    assert [ln for ln in checks if ln in text] == []
    assert "raise NotImplementedError" in text
    search = (site / "searchindex.js").read_text(encoding="utf-8")
    assert [ln for ln in answers if json.dumps(ln)[1:-1] in search] == []
    download = json.loads((site / "_sources" / path.name).read_text(encoding="utf-8"))
    code = "\n".join(src(c) for c in download["cells"])
    assert [ln for ln in answers if ln in code] == []
    assert all(c.get("outputs", []) == [] for c in download["cells"])


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_instructor_site_folds_the_solutions(path):
    nb = course(path)
    raw = (book()["out"] / "instructor" / f"{path.stem}.html").read_text(
        encoding="utf-8"
    )
    text = page_of("instructor", path).text
    assert all(ln in text for ln in answer_lines(nb))
    assert all(ln in text for ln in check_output_lines(nb))
    assert "### BEGIN SOLUTION" not in text and "### END SOLUTION" not in text
    n_solutions = sum("solution" in c["metadata"].get("tags", []) for c in nb["cells"])
    assert raw.count("Show solution") >= n_solutions
    assert raw.count("<details") >= n_solutions
    download = (book()["out"] / "instructor" / "_sources" / path.name).read_bytes()
    assert download == path.read_bytes()


def explorer_outputs(nb):
    return [
        out.get("data", {})
        for cell in nb["cells"]
        for out in cell.get("outputs", [])
        if WIDGET_VIEW in out.get("data", {})
    ]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_explorers_are_static_figures_or_scrubbers(path):
    outputs = explorer_outputs(course(path))
    raw = (book()["out"] / "student" / f"{path.stem}.html").read_text(encoding="utf-8")
    page = page_of("student", path)
    boxes = [
        a
        for t, a in page.tags
        if t == "div" and "rlbook-explorer" in a.get("class", "")
    ]
    assert len(boxes) == len(outputs)
    ranges = [
        a
        for t, a in page.tags
        if t == "input" and a.get("type") == "range" and "data-values" in a
    ]
    sliders = [d for d in outputs if (d.get(RECIPE_MIME) or {}).get("slider")]
    assert len(ranges) == len(sliders)
    for r, d in zip(ranges, sliders, strict=True):
        assert int(r["max"]) + 1 == len(d[RECIPE_MIME]["frames"]) >= 10
    if outputs:
        assert "data:image/png;base64," in raw and "interactive in JupyterLab" in raw


def test_student_notebooks_and_data_beside_them():
    out = book()["out"]
    for path in NOTEBOOKS:
        student = json.loads(
            (out / "notebooks" / path.name).read_text(encoding="utf-8")
        )
        assert student == json.loads(
            (out / "student" / "_sources" / path.name).read_text(encoding="utf-8")
        )
        for rel in re.findall(r"\.\./data/[\w.]+", path.read_text(encoding="utf-8")):
            assert (out / "notebooks" / rel).resolve().is_file(), rel


def _pdf_text(path):
    import shutil
    import subprocess

    if shutil.which("pdftotext") is None:
        pytest.skip("no pdftotext (Debian: apt-get install -y poppler-utils)")
    done = subprocess.run(
        ["pdftotext", "-enc", "UTF-8", str(path), "-"],
        capture_output=True,
        text=True,
        check=True,
    )
    return _squeeze(done.stdout)


def _squeeze(text):
    """``text`` without whitespace and hyphens: code lines may wrap at the page
    edge, and pdftotext drops a hyphen where a line broke after it."""
    return "".join(text.split()).replace("-", "")


@pytest.mark.parametrize("edition", EDITIONS)
def test_whole_book_pdf(edition):
    """The instructor's PDF is the answer key (every solution line, unfolded);
    the student's holds none of them; both start with the front page and hold
    every chapter."""
    import shutil

    pdf = book()["out"] / edition / f"rlbook-{edition}.pdf"
    if shutil.which("chromium") is None and not pdf.exists():
        pytest.skip("no chromium: the build writes no PDF")
    assert pdf.read_bytes().startswith(b"%PDF-")
    text = _pdf_text(pdf)
    # what any student notebook shows anyway (a line may recur in another chapter)
    shown_anyway = "".join(
        _squeeze(src(c))
        for p in sorted((book()["out"] / "notebooks").glob("*.ipynb"))
        for c in course(p)["cells"]
    )
    for path in NOTEBOOKS:
        title = chapter_info(course(path))["title"]
        assert _squeeze(title) in text, title
        answers = [_squeeze(ln) for ln in answer_lines(course(path))]
        shown = [ln for ln in answers if ln in text]
        if edition == "instructor":
            assert shown == answers, path.name
        else:
            assert [ln for ln in shown if ln not in shown_anyway] == [], path.name
    assert ("#YOURCODEHERE" in text) == (edition == "student")
    assert "###BEGINSOLUTION" not in text


@pytest.mark.parametrize("edition", EDITIONS)
def test_figures_have_a_description(edition):
    """Every figure's alt text says what it shows (a title or its section), not
    the image's hash."""
    bad = []
    for path in NOTEBOOKS:
        for tag, attrs in page_of(edition, path).tags:
            if tag != "img" or "rlbook-frame" in attrs.get("class", ""):
                continue
            alt = attrs.get("alt", "")
            if not alt.startswith("Figure") or re.fullmatch(r"[0-9a-f]{16,}", alt):
                bad.append(f"{path.name}: {alt!r}")
    assert bad == []
