"""A small Sphinx extension for the book: extra entries in every page's download
menu (the student pack, the whole-book PDF), named by ``rlbook_downloads`` in
``conf.py`` as ``(text, file at the site's root, tooltip, icon)``; and the
citation style ``author_year_round`` for ``sphinxcontrib-bibtex``: author-year with
round brackets, "Sutton and Barto (2018)", as the chapters write it.

It also spares a build work whose result it already has: a code block highlighted
once is not highlighted again (:func:`_highlight_once`; the two editions, each
built as pages and as one page, share most of their code), and the bibliography's
plugins are looked up once (:func:`_bibtex_plugins_once`) instead of on every
citation, where each look-up reads every installed package's entry points."""

from __future__ import annotations

import logging
from collections import OrderedDict
from typing import Any

__all__ = ["setup"]


def _add_downloads(
    app: Any, pagename: str, templatename: str, context: dict, doctree: Any
) -> None:
    group = next(
        (
            b
            for b in context.get("header_buttons", [])
            if b.get("label") == "download-buttons"
        ),
        None,
    )
    if group is None:
        return
    for i, (text, target, tooltip, icon) in enumerate(app.config.rlbook_downloads):
        group["buttons"].append(
            {
                "type": "link",
                "url": context["pathto"](target, 1),
                "text": text,
                "tooltip": tooltip,
                "icon": icon,
                "label": f"rlbook-download-{i}",
            }
        )


def _register_round_brackets() -> None:
    """Register the ``author_year_round`` referencing style (once)."""
    import dataclasses

    import sphinxcontrib.bibtex.plugin as plugin
    from sphinxcontrib.bibtex.style.referencing import BracketStyle
    from sphinxcontrib.bibtex.style.referencing.author_year import (
        AuthorYearReferenceStyle,
    )

    def round_brackets() -> BracketStyle:
        return BracketStyle(left="(", right=")")

    def field() -> Any:
        return dataclasses.field(default_factory=round_brackets)

    @dataclasses.dataclass
    class RoundAuthorYear(AuthorYearReferenceStyle):
        bracket_parenthetical: BracketStyle = field()
        bracket_textual: BracketStyle = field()
        bracket_author: BracketStyle = field()
        bracket_label: BracketStyle = field()
        bracket_year: BracketStyle = field()

    plugin.register_plugin(
        "sphinxcontrib.bibtex.style.referencing",
        "author_year_round",
        RoundAuthorYear,
        force=True,
    )


#: The pybtex plugins (group, name) that the book's bibliography asks for, by name,
#: on every citation (``bibtex_default_style = "plain"``), and the
#: sphinxcontrib-bibtex referencing style it asks for on every page.
PYBTEX_PLUGINS = (
    ("pybtex.backends", "plaintext"),
    ("pybtex.style.formatting", "plain"),
    ("pybtex.style.labels", "number"),
    ("pybtex.style.names", "last"),
    ("pybtex.style.names", "plain"),
    ("pybtex.style.sorting", "author_year_title"),
)
BIBTEX_REFERENCING = (("sphinxcontrib.bibtex.style.referencing", "foot"),)


def _bibtex_plugins_once() -> None:
    """Register each of :data:`PYBTEX_PLUGINS` and :data:`BIBTEX_REFERENCING` as
    the class its entry point names, as a runtime plugin (both packages look
    there first): the entry points are read once per plugin, not once per use."""
    import pybtex.plugin
    import sphinxcontrib.bibtex.plugin as bibtex_plugin

    for group, name in PYBTEX_PLUGINS:
        klass = pybtex.plugin.find_plugin(group, name)
        pybtex.plugin.register_plugin(group, name, klass, force=True)
    for group, name in BIBTEX_REFERENCING:
        klass = bibtex_plugin.find_plugin(group, name)
        bibtex_plugin.register_plugin(group, name, klass, force=True)


#: Highlighted code by everything its HTML depends on (:func:`_highlight_once`),
#: the most recently used last; at most :data:`HIGHLIGHT_CACHE_SIZE` entries.
_HIGHLIGHTED: OrderedDict[tuple, str] = OrderedDict()
HIGHLIGHT_CACHE_SIZE = 4096


class _Warnings(logging.Handler):
    """Counts the warnings Sphinx logs while it is attached."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.count = 0

    def emit(self, record: logging.LogRecord) -> None:
        self.count += 1


def _highlight_once(app: Any) -> None:
    """Make the builder's Pygments highlighter return a code block's HTML from
    :data:`_HIGHLIGHTED` when it has highlighted the same block before, with the
    same lexer options, formatter and formatter arguments (its style among them),
    in this Sphinx run or an earlier one in this process. A block whose
    highlighting logged a warning is not kept, so that every run that highlights
    it warns again."""
    bridge = getattr(app.builder, "highlighter", None)
    if bridge is None or getattr(bridge, "_rlbook_once", False):
        return
    highlight = bridge.highlight_block

    def highlight_block(source, lang, opts=None, force=False, location=None, **kw):
        if isinstance(source, bytes):
            source = source.decode()
        formatting = repr(sorted(bridge.formatter_args.items()))  # style and more
        key = (bridge.dest, bridge.formatter, formatting, source, lang)
        key += (repr(sorted((opts or {}).items())), force, repr(sorted(kw.items())))
        if key in _HIGHLIGHTED:
            _HIGHLIGHTED.move_to_end(key)
            return _HIGHLIGHTED[key]
        warnings = _Warnings()
        sphinx_log = logging.getLogger("sphinx")
        sphinx_log.addHandler(warnings)
        try:
            html = highlight(source, lang, opts, force, location, **kw)
        finally:
            sphinx_log.removeHandler(warnings)
        if not warnings.count:
            _HIGHLIGHTED[key] = html
            while len(_HIGHLIGHTED) > HIGHLIGHT_CACHE_SIZE:
                _HIGHLIGHTED.popitem(last=False)
        return html

    bridge.highlight_block = highlight_block
    bridge._rlbook_once = True


def setup(app: Any) -> dict[str, Any]:
    """Register ``rlbook_downloads``, the download-menu hook (after the theme's
    own buttons, priority 501), the ``author_year_round`` citation style, the
    bibliography's plugins (:func:`_bibtex_plugins_once`) and, once the builder
    exists, the highlighter that highlights a block once (:func:`_highlight_once`)."""
    _register_round_brackets()
    _bibtex_plugins_once()
    app.add_config_value("rlbook_downloads", [], "html")
    app.connect("html-page-context", _add_downloads, priority=600)
    app.connect("builder-inited", _highlight_once)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
