"""A small Sphinx extension for the book: extra entries in every page's download
menu (the student pack, the whole-book PDF), named by ``rlbook_downloads`` in
``conf.py`` as ``(text, file at the site's root, tooltip, icon)``."""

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


def setup(app: Any) -> dict[str, Any]:
    """Register ``rlbook_downloads`` and the download-menu hook (after the theme's
    own buttons, priority 501)."""
    app.add_config_value("rlbook_downloads", [], "html")
    app.connect("html-page-context", _add_downloads, priority=600)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
