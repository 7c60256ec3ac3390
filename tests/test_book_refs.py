"""Numbered equations and figures, citations and the glossary.

The chapters write them as plain text ("\\tag{3.2}", "equation (3.2)", "**Figure 5.1.**
...", "(Mnih et al., 2015)"); rlbook.course.book_refs finds them and the book build
links them. These tests check the notebooks' side (every reference resolves, numbers
are unique and in order, every figure has a caption and alt text, the bibliography and
the citations match) and, on a built site, that the links land on what they name.
``test_cross_references.py`` does the same for chapters, sections and exercises.
"""

import json
import re
from html.parser import HTMLParser
from pathlib import Path

import pytest

from rlbook.course import book_refs

ROOT = Path(__file__).parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb"))


def _cells(path):
    return json.loads(path.read_text(encoding="utf-8"))["cells"]


def _markdown(path):
    return "\n\n".join(
        "".join(c["source"]) for c in _cells(path) if c["cell_type"] == "markdown"
    )


def _chapter(path):
    return int(path.name[:2])


def _targets():
    """Every (kind, N, k) the chapters define."""
    known = set()
    for path in NOTEBOOKS:
        known |= {("equation", n, k) for n, k in book_refs.tags(_markdown(path))}
        known |= {
            ("figure", n, k) for _, n, k, _ in book_refs.figure_captions(_cells(path))
        }
    return known


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_equation_numbers_are_the_chapters_and_in_order(path):
    n = _chapter(path)
    found = book_refs.tags(_markdown(path))
    assert found == [(n, k) for k in range(1, len(found) + 1)], found


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_every_figure_is_captioned_in_order_with_real_alt_text(path):
    n, cells = _chapter(path), _cells(path)
    captions = book_refs.figure_captions(cells)
    figures = [i for i, c in enumerate(cells) if book_refs._has_figure(c)]
    assert [i for i, *_ in captions] == figures, "a figure without a caption"
    assert [(m, k) for _, m, k, _ in captions] == [
        (n, k) for k in range(1, len(captions) + 1)
    ]
    for _, _, k, caption in captions:
        alt = book_refs._plain_text(book_refs.CAPTION.match(caption)[3])
        assert len(alt.split()) >= 12, f"Figure {n}.{k}: the caption is too short"
        assert not re.fullmatch(r"[0-9a-f]{16,}", alt)
        assert re.search(r"\d", alt), f"Figure {n}.{k}: the caption has no number"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_caption_numbers_are_the_chapters_own(path):
    """Every decimal number a caption quotes appears in the chapter's outputs, code
    or other prose, so a re-executed chapter cannot leave a stale caption."""
    cells = _cells(path)
    captions = book_refs.figure_captions(cells)
    texts = []
    for c in cells:
        texts.append("".join(c["source"]))
        for o in c.get("outputs", []):
            texts += [
                "".join(o.get("text", "")),
                "".join(o.get("data", {}).get("text/plain", "")),
            ]
    corpus = "\n".join(texts)
    for *_, caption in captions:
        corpus = corpus.replace(caption, "")
    stale = [
        (n, k, x)
        for _, n, k, caption in captions
        for x in re.findall(
            r"(?<![\d.])\d+\.\d+(?![\d.])", book_refs.CAPTION.match(caption)[3]
        )
        if x not in corpus
    ]
    assert not stale, f"numbers found nowhere else in {path.name}: {stale}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_every_equation_and_figure_reference_resolves(path):
    known = _targets()
    refs = book_refs.references(_markdown(path))
    dangling = sorted(set(refs) - known)
    assert not dangling, f"{path.name} refers to what does not exist: {dangling}"


def test_most_numbered_equations_are_referred_to():
    text = "\n".join(_markdown(p) for p in NOTEBOOKS)
    used = {(n, k) for kind, n, k in book_refs.references(text) if kind == "equation"}
    tagged = set()
    for path in NOTEBOOKS:
        tagged |= set(book_refs.tags(_markdown(path)))
    assert len(used) >= len(tagged) // 2, sorted(tagged - used)
    assert {n for n, _ in used} >= {n for n, _ in tagged}, "a chapter cites none"


def test_citations_and_the_bibliography_match():
    entries = book_refs.bib_entries()
    forms = {who_year: key for key, who_year in entries.items()}
    assert len(forms) == len(entries), "two entries are cited the same way"
    cited = {}
    for path in NOTEBOOKS:
        for who_year in book_refs.citations(_markdown(path)):
            cited.setdefault(who_year, path.name)
    unknown = sorted(set(cited) - set(forms))
    assert not unknown, f"cited but not in references.bib: {unknown}"
    never = sorted(set(entries) - {forms[c] for c in cited})
    assert not never, f"in references.bib but never cited: {never}"


def test_the_glossary_holds_chapter_one_terms_and_chapter_one_uses_them():
    terms = book_refs.glossary_terms()
    assert len(terms) == len(set(terms))
    ch1 = " ".join(_markdown(NOTEBOOKS[0]).split()).lower()
    bold = {m.strip() for m in re.findall(r"\*\*([^*]+)\*\*", ch1)}
    for term in (
        "reinforcement learning",
        "agent",
        "environment",
        "state",
        "action",
        "reward",
        "policy",
        "value",
        "action value",
        "return",
        "discount factor",
        "episodic",
        "transition diagram",
    ):
        assert term in terms, f"the glossary lacks {term!r}"
        assert term in bold, f"chapter 1 does not introduce **{term}**"


def test_the_finders_can_fail():
    text = (
        "See equation (3.99) and Figure 3.99, but not Sutton & Barto's Figure 6.5 "
        "nor their Figure 6.4; cited: (Nobody et al., 2001).\n\n"
        "$$ x = 1 \\tag{3.2} $$\n\n`code (3.98)` $y (3.97)$"
    )
    assert book_refs.references(text) == [("equation", 3, 99), ("figure", 3, 99)]
    assert ("equation", 3, 99) not in _targets()
    assert book_refs.citations(text) == [("Nobody et al.", "2001")]
    assert book_refs.tags(text) == [(3, 2)]
    cells = [
        {"cell_type": "code", "outputs": [{"data": {"image/png": "x"}}]},
        {"cell_type": "markdown", "source": "Not a caption."},
    ]
    assert book_refs.figure_captions(cells) == []


def test_staging_turns_plain_text_into_roles():
    page = {
        "keys": book_refs.bib_entries(),
        "terms": book_refs.glossary_terms(),
        "used": set(),
    }
    out = book_refs.stage_markdown(
        "An **agent** and an **agent** (Mnih et al., 2015), Sutton & Barto (2018); "
        "by equation (1.2) and Figure 1.1, not Sutton & Barto's Figure 3.2.\n\n"
        "$$\nG = 1 \\tag{1.2}\n$$\n",
        page,
    )
    assert out.count("{term}`agent <agent>`") == 1
    assert "{cite:alp}`mnih2015`" in out and "{cite:t}`sutton2018`" in out
    assert "equation {ref}`(1.2) <eq-1-2>`" in out
    assert "{ref}`Figure 1.1 <fig-1-1>`" in out and "Figure 3.2." in out
    assert "(eq-1-2)=\n$$" in out


class _Links(HTMLParser):
    """The ids of a page and its internal links (href, classes)."""

    def __init__(self):
        super().__init__()
        self.ids, self.links, self.alts = set(), [], []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if "id" in a:
            self.ids.add(a["id"])
        if tag == "a" and "reference internal" in a.get("class", ""):
            self.links.append(a.get("href", ""))
        if tag == "img":
            self.alts.append(a.get("alt") or "")


def _parse(page):
    parser = _Links()
    parser.feed(page.read_text(encoding="utf-8"))
    return parser


@pytest.mark.parametrize("edition", ["student", "instructor"])
def test_built_book_links_land_on_their_targets(edition):
    from _book import book

    site = book()["out"] / edition
    pages = {p.name: _parse(p) for p in site.glob("*.html")}
    missing = []
    for name, page in pages.items():
        for href in page.links:
            file, _, anchor = href.partition("#")
            target = pages.get(file or name)
            if target is None or (anchor and anchor not in target.ids):
                missing.append((name, href))
    assert not missing, missing[:10]
    for path in NOTEBOOKS:
        page = pages[f"{path.stem}.html"]
        text = _markdown(path)
        for n, k in book_refs.tags(text):
            assert f"eq-{n}-{k}" in page.ids, (path.name, n, k)
        for _, n, k, _ in book_refs.figure_captions(_cells(path)):
            assert f"fig-{n}-{k}" in page.ids, (path.name, n, k)
        assert all(
            alt and not re.fullmatch(r"[0-9a-f]{16,}", alt) for alt in page.alts
        ), path.name
    links = [h for p in pages.values() for h in p.links]
    cites = {h for h in links if h.startswith("references.html#")}
    assert len(cites) == len(book_refs.bib_entries())
    terms = {h for h in links if h.startswith("glossary.html#term-")}
    chapter1 = {h for h in pages[f"{NOTEBOOKS[0].stem}.html"].links if "#term-" in h}
    assert len(chapter1) >= 10 and chapter1 <= terms
