"""Numbered equations and figures, citations and glossary links for the book.

The chapters are read raw in JupyterLab, by the nbconvert exporters and in the
student workbook, so their Markdown holds no Sphinx roles. It holds plain,
readable forms instead, which this module finds and the book build turns into
anchors and links when it stages the chapters:

- a display equation numbered ``\\tag{N.k}`` (MathJax shows "(N.k)" everywhere);
  prose refers to it as "equation (N.k)" or "equations (N.k) and (N.j)";
- a figure captioned by a paragraph ``**Figure N.k.** What it shows ...`` that
  opens the Markdown cell right after the figure's code cell (or ends the one
  right before it); prose refers to it as "Figure N.k" (Sutton & Barto's own
  figures are named with their authors on the same line and are not ours);
- a citation "(Mnih et al., 2015)", "Watkins & Dayan, 1992" or
  "Sutton & Barto (2018)", matched against ``book/references.bib``;
- a bold term that the glossary (``book/glossary.md``) defines.

In the book an equation gets the label ``eq-N-k``, a figure ``fig-N-k`` (with the
caption under it and the caption's text as its alt text), a citation links to its
entry in the bibliography (``sphinxcontrib-bibtex``) and the first bold use of a
glossary term on each page links to its definition.
"""

from __future__ import annotations

import html
import re
from pathlib import Path
from typing import Any

__all__ = [
    "BIB",
    "GLOSSARY",
    "bib_entries",
    "citations",
    "figure_captions",
    "glossary_terms",
    "references",
    "stage_markdown",
    "tags",
]

_HERE = Path(__file__).parent / "book"
#: The bibliography and the glossary the book build stages beside the chapters.
BIB = _HERE / "references.bib"
GLOSSARY = _HERE / "glossary.md"

TAG = re.compile(r"\\tag\{(\d+)\.(\d+)\}")
CAPTION = re.compile(r"\*\*Figure (\d+)\.(\d+)\.\*\*\s+(\S.*)", re.S)
# references to other books' figures and sections ("Sutton & Barto's Figure 6.5")
OTHER_BOOK = re.compile(r"(Sutton|Barto|S&B|book's|their)[^.]{0,40}$")
_NUM = r"\(?(\d+)\.(\d+)\)?"
EQ_REF = re.compile(
    r"\b([Ee]quations?) (\(\d+\.\d+\)(?:(?:,| and| or|–) \(\d+\.\d+\))*)"
)
FIG_REF = re.compile(
    r"\b(Figures?) (\d+\.\d+(?:(?:,| and| or|–) \d+\.\d+)*)\b(?![.\d]\d)"
)
# anything written like a citation, known or not
CITATION_LIKE = re.compile(
    r"(?<![\w.])((?:van )?[A-Z][a-z]+(?: et al\.| & (?:van )?[A-Z][a-z]+)?)"
    r"(?:,\s+|\s+\()((?:19|20)\d\d)\b"
)
# what a substitution must not touch: code, math, links' targets, HTML, roles
_PROTECTED = re.compile(
    r"```.*?```|`[^`\n]*`|\$\$.*?\$\$|\$[^$\n]*\$|\]\([^)\n]*\)|<[^>\n]*>", re.S
)


def _outside(text: str, fn) -> str:
    """``text`` with ``fn(part, start)`` applied to every stretch ``part`` (at
    ``start`` in ``text``) outside code, math, HTML and links' targets."""
    parts, last = [], 0
    for m in _PROTECTED.finditer(text):
        parts += [fn(text[last : m.start()], last), m.group(0)]
        last = m.end()
    return "".join([*parts, fn(text[last:], last)])


def _ours(text: str, start: int) -> bool:
    """Whether a figure reference at ``start`` is to this book's figure: no other
    book named shortly before it in its sentence."""
    before = " ".join(text[max(0, start - 80) : start].split())
    return OTHER_BOOK.search(before) is None


def bib_entries(path: str | Path = BIB) -> dict[str, tuple[str, str]]:
    """The entries of a ``.bib`` file as ``{key: (who, year)}``, ``who`` written as
    the chapters cite it: "Williams", "Watkins & Dayan" or "Mnih et al.".

    >>> bib_entries()["watkins1992"]
    ('Watkins & Dayan', '1992')
    """
    text = Path(path).read_text(encoding="utf-8")
    entries = {}
    for m in re.finditer(r"(?m)^@\w+\{([^,\s]+),(.*?)^\}", text, re.S):
        key, body = m.group(1), m.group(2)
        author = re.search(r"\bauthor\s*=\s*\{(.*?)\},?\s*$", body, re.M)
        year = re.search(r"\byear\s*=\s*\{(\d{4})\}", body)
        if not (author and year):
            raise ValueError(f"{Path(path).name}: entry {key!r} needs author and year")
        names = [a.split(",")[0].strip() for a in author.group(1).split(" and ")]
        who = names[0] if len(names) == 1 else " & ".join(names)
        who = who if len(names) < 3 else f"{names[0]} et al."
        entries[key] = (who, year.group(1))
    return entries


def citations(text: str) -> list[tuple[str, str]]:
    """Every citation-like ``(who, year)`` in Markdown ``text``, outside code and
    math, in order.

    >>> citations("TRPO (Schulman et al., 2015) and Sutton & Barto (2018).")
    [('Schulman et al.', '2015'), ('Sutton & Barto', '2018')]
    """
    found: list[tuple[str, str]] = []

    def collect(part: str, start: int) -> str:
        found.extend((m.group(1), m.group(2)) for m in CITATION_LIKE.finditer(part))
        return part

    _outside(text, collect)
    return found


def tags(text: str) -> list[tuple[int, int]]:
    """The ``\\tag{N.k}`` numbers of the display equations in ``text``, in order."""
    return [
        (int(n), int(k))
        for block in re.findall(r"\$\$(.*?)\$\$", text, re.S)
        for n, k in TAG.findall(block)
    ]


def references(text: str) -> list[tuple[str, int, int]]:
    """Every ``("equation" | "figure", N, k)`` the prose of ``text`` refers to.

    >>> references("By equations (3.1) and (3.2), as Figure 3.4 shows.")
    [('equation', 3, 1), ('equation', 3, 2), ('figure', 3, 4)]
    >>> references("Sutton & Barto's Figure 6.5")
    []
    """
    found: list[tuple[int, str, int, int]] = []

    def collect(part: str, start: int) -> str:
        for pattern, kind in ((EQ_REF, "equation"), (FIG_REF, "figure")):
            for m in pattern.finditer(part):
                if kind == "figure" and not _ours(text, start + m.start()):
                    continue
                found.extend(
                    (start + m.start(2) + n.start(), kind, int(n[1]), int(n[2]))
                    for n in re.finditer(_NUM, m[2])
                )
        return part

    _outside(text, collect)
    return [(kind, n, k) for _, kind, n, k in sorted(found)]


def glossary_terms(path: str | Path = GLOSSARY) -> list[str]:
    """The terms the glossary defines (the unindented lines of its ``glossary``
    block), lower case, in order."""
    text = Path(path).read_text(encoding="utf-8")
    block = re.search(r"```\{glossary\}\n(.*?)\n```", text, re.S)
    if block is None:
        raise ValueError(f"{Path(path).name} has no glossary block")
    return [
        ln.strip().lower()
        for ln in block.group(1).splitlines()
        if ln.strip() and not ln[0].isspace() and not ln.startswith(":")
    ]


def _link_references(part: str, ours) -> str:
    """Equation and figure references in ``part`` as ``{ref}`` roles; ``ours(i)``
    says whether a figure reference at ``part[i]`` is to this book's figure."""

    def eq(m: re.Match) -> str:
        nums = re.sub(r"\((\d+)\.(\d+)\)", r"{ref}`(\1.\2) <eq-\1-\2>`", m[2])
        return f"{m[1]} {nums}"

    def fig(m: re.Match) -> str:
        if not ours(m.start()):
            return m.group(0)
        if re.fullmatch(r"\d+\.\d+", m[2]):
            n, k = m[2].split(".")
            return f"{{ref}}`{m[1]} {n}.{k} <fig-{n}-{k}>`"
        nums = re.sub(r"(\d+)\.(\d+)", r"{ref}`\1.\2 <fig-\1-\2>`", m[2])
        return f"{m[1]} {nums}"

    return EQ_REF.sub(eq, FIG_REF.sub(fig, part))


_WHO = CITATION_LIKE.pattern.split("(?:,")[0]
TEXTUAL = re.compile(_WHO + r"\s+\(((?:19|20)\d\d)\)")
PARENTHETICAL = re.compile(_WHO + r",\s+((?:19|20)\d\d)\b")


def _cite(part: str, keys: dict[tuple[str, str], str]) -> str:
    """Known citations in ``part`` as roles: "Name (2015)" as ``{cite:t}``, and
    "Name, 2015" (inside the prose's own parentheses) as ``{cite:alp}``."""

    def role(kind: str):
        def one(m: re.Match) -> str:
            key = keys.get((m[1], m[2]))
            return m.group(0) if key is None else f"{{cite:{kind}}}`{key}`"

        return one

    return PARENTHETICAL.sub(role("alp"), TEXTUAL.sub(role("t"), part))


def _glossary_links(part: str, terms: list[str], used: set[str]) -> str:
    """The first bold use on a page of each glossary term (or its plural) as a
    link to its definition; ``used`` collects the terms linked so far."""

    def one(m: re.Match) -> str:
        words = " ".join(m.group(1).split())
        for term in (words.lower(), words.lower().removesuffix("s")):
            if term in terms and term not in used:
                used.add(term)
                return f"**{{term}}`{words} <{term}>`**"
        return m.group(0)

    return re.sub(r"\*\*([^*`$]+?)\*\*", one, part)


def stage_markdown(text: str, page: dict[str, Any]) -> str:
    """The book's version of one Markdown cell: numbered equations get a label,
    references and citations become links, glossary terms link to the glossary.

    ``page`` holds ``keys`` (:func:`bib_entries`), ``terms`` (:func:`glossary_terms`)
    and ``used``, the terms already linked on this page (updated).
    """

    def label(m: re.Match) -> str:
        found = TAG.search(m.group(0))
        if found is None:
            return m.group(0)
        return f"\n\n{m[1]}(eq-{found[1]}-{found[2]})=\n{m.group(0)}"

    text = re.sub(r"(?ms)^([ \t]*)\$\$.*?\$\$", label, text)
    keys = {who_year: key for key, who_year in page["keys"].items()}

    def plain(part: str, start: int) -> str:
        out = _link_references(part, lambda i: _ours(text, start + i))
        out = _cite(out, keys)
        return _glossary_links(out, page["terms"], page["used"])

    return _outside(text, plain)


def _image_kind(cell: dict[str, Any] | None) -> str:
    """The kind of figure a code cell shows: "image" (an image output), "html" (an
    HTML output with images: an explorer's frames, an animation) or ""."""
    outputs = (cell or {}).get("outputs", [])
    datas = [o.get("data", {}) for o in outputs]
    if any("image/png" in d or "image/svg+xml" in d for d in datas):
        return "image"
    html = ("".join(d.get("text/html", "")) for d in datas)
    return "html" if any("<img" in h for h in html) else ""


def _has_figure(cell: dict[str, Any] | None) -> bool:
    return bool(_image_kind(cell))


def _plain_text(markdown: str) -> str:
    """Markdown as one line of text for an ``alt`` attribute."""
    text = re.sub(r"\$([^$]*)\$", r"\1", markdown)
    text = re.sub(r"[*`]|\\(?=[a-zA-Z])", "", text)
    return " ".join(text.split())


def _markdown_source(cell: dict[str, Any]) -> str:
    src = cell["source"]
    return src if isinstance(src, str) else "".join(src)


def figure_captions(cells: list[dict[str, Any]]) -> list[tuple[int, int, int, str]]:
    """The captioned figures of a chapter's cells: ``(cell index of the figure,
    N, k, caption)``, in order, and where each caption paragraph sits.

    A caption is a paragraph ``**Figure N.k.** ...`` that opens the Markdown cell
    right after a code cell with an image output, or ends the one right before.
    """
    found = []
    for i, cell in enumerate(cells):
        if cell.get("cell_type") != "markdown":
            continue
        src = _markdown_source(cell)
        paras = [p for p in re.split(r"\n\s*\n", src.strip()) if p.strip()]
        if not paras:
            continue
        before = cells[i - 1] if i > 0 else None
        after = cells[i + 1] if i + 1 < len(cells) else None
        first, last = CAPTION.match(paras[0]), CAPTION.match(paras[-1])
        if first and _has_figure(before):
            found.append((i - 1, int(first[1]), int(first[2]), paras[0]))
        elif last and _has_figure(after):
            found.append((i + 1, int(last[1]), int(last[2]), paras[-1]))
    return found


def stage_figures(cells: list[dict[str, Any]]) -> None:
    """Give every captioned figure (in place) its label ``fig-N-k``, its caption
    under it and the caption's text as alt text.

    An image output gets them as ``mystnb`` figure metadata, and its caption
    paragraph leaves the Markdown; an explorer (HTML frames) keeps the paragraph,
    styled as a caption and preceded by the label, and its frames get the alt.
    """
    for index, n, k, caption in figure_captions(cells):
        alt = _plain_text(caption)  # "Figure N.k. What it shows ..."
        figure = cells[index]
        near = [cells[j] for j in (index + 1, index - 1) if 0 <= j < len(cells)]
        (home,) = [
            c
            for c in near
            if c.get("cell_type") == "markdown" and caption in _markdown_source(c)
        ][:1]
        src = _markdown_source(home)
        if _image_kind(figure) == "image":
            meta = figure.setdefault("metadata", {}).setdefault("mystnb", {})
            meta["figure"] = {"caption": caption, "name": f"fig-{n}-{k}"}
            meta["image"] = {"alt": alt}
            home["source"] = src.replace(caption, "", 1).strip("\n")
            continue
        boxed = f"(fig-{n}-{k})=\n```{{container}} rlbook-caption\n{caption}\n```"
        home["source"] = src.replace(caption, boxed, 1)
        for out in figure.get("outputs", []):
            data = out.get("data", {})
            if "text/html" in data:
                body = "".join(data["text/html"])
                body = re.sub(  # an explorer's frame: "<name> at gamma = 0.50"
                    r'(<img[^>]*\balt=")[^"]*? at ([^"]*)"',
                    lambda m, alt=alt: f'{m[1]}{html.escape(alt)} This frame: {m[2]}."',
                    body,
                )
                data["text/html"] = re.sub(
                    r"<img(?![^>]*\balt=)", f'<img alt="{html.escape(alt)}"', body
                )
