"""A small Sphinx extension for the book: extra entries in every page's download
menu (the student pack, the whole-book PDF), named by ``rlbook_downloads`` in
``conf.py`` as ``(text, file at the site's root, tooltip, icon)``; and the
citation style ``author_year_round`` for ``sphinxcontrib-bibtex``: author-year with
round brackets, "Sutton and Barto (2018)", as the chapters write it."""

from __future__ import annotations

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


def setup(app: Any) -> dict[str, Any]:
    """Register ``rlbook_downloads``, the download-menu hook (after the theme's
    own buttons, priority 501) and the ``author_year_round`` citation style."""
    _register_round_brackets()
    app.add_config_value("rlbook_downloads", [], "html")
    app.connect("html-page-context", _add_downloads, priority=600)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
