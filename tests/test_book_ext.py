"""The book's Sphinx extension spares work whose result it has
(:mod:`rlbook.course.book_ext`): a code block is highlighted once, and the
bibliography's plugins are looked up once."""

import logging
from types import SimpleNamespace

import pytest
from sphinx.highlighting import PygmentsBridge

from rlbook.course import book_ext


def _app_with_counted_highlighter():
    bridge = PygmentsBridge("html", "sphinx")
    calls = []
    original = bridge.highlight_block

    def counted(*args, **kwargs):
        calls.append(args[:2])
        return original(*args, **kwargs)

    bridge.highlight_block = counted
    app = SimpleNamespace(builder=SimpleNamespace(highlighter=bridge))
    book_ext._highlight_once(app)
    return bridge, calls


@pytest.fixture(autouse=True)
def _empty_cache():
    book_ext._HIGHLIGHTED.clear()
    yield
    book_ext._HIGHLIGHTED.clear()


def test_a_block_is_highlighted_once_and_gives_the_same_html():
    bridge, calls = _app_with_counted_highlighter()
    fresh = PygmentsBridge("html", "sphinx")
    code = "def f(x):\n    return x + 1\n"
    first = bridge.highlight_block(code, "python", location=("a", 1))
    again = bridge.highlight_block(code, "python", location=("b", 7))
    assert first == again == fresh.highlight_block(code, "python")
    assert calls == [(code, "python")]
    book_ext._highlight_once(
        SimpleNamespace(builder=SimpleNamespace(highlighter=bridge))
    )
    bridge.highlight_block(code, "python")  # wrapped once, still one call
    assert len(calls) == 1


def test_what_the_html_depends_on_is_part_of_the_key():
    bridge, calls = _app_with_counted_highlighter()
    code = "x = 1\n"
    plain = bridge.highlight_block(code, "python")
    numbered = bridge.highlight_block(code, "python", linenos=True)
    assert bridge.highlight_block(code, "none") != plain
    assert bridge.highlight_block(code, "python", opts={"stripnl": False}) == plain
    assert numbered != plain and "linenos" in numbered
    assert len(calls) == 4
    cached = len(book_ext._HIGHLIGHTED)
    other = PygmentsBridge("html", "friendly")  # another style: its own entry
    book_ext._highlight_once(
        SimpleNamespace(builder=SimpleNamespace(highlighter=other))
    )
    other.highlight_block(code, "python")
    assert len(book_ext._HIGHLIGHTED) == cached + 1


def test_a_block_that_warns_warns_every_time():
    bridge, calls = _app_with_counted_highlighter()
    seen = []
    handler = logging.Handler(logging.WARNING)
    handler.emit = seen.append
    sphinx_log = logging.getLogger("sphinx")
    sphinx_log.addHandler(handler)
    try:
        for _ in range(2):
            bridge.highlight_block("x = $y\n", "python")  # $ is a lexing error
    finally:
        sphinx_log.removeHandler(handler)
    assert len(calls) == 2 and len(seen) == 2
    assert book_ext._HIGHLIGHTED == {}


def test_the_bibliography_plugins_need_no_entry_point_once_registered(monkeypatch):
    import importlib.metadata

    import pybtex.plugin
    import sphinxcontrib.bibtex.plugin as bibtex_plugin

    def named(group, name):
        (entry,) = importlib.metadata.entry_points(group=group, name=name)
        return entry.load()

    expected = {
        pair: named(*pair)
        for pair in book_ext.PYBTEX_PLUGINS + book_ext.BIBTEX_REFERENCING
    }
    book_ext._bibtex_plugins_once()

    def no_scan(**kwargs):
        raise AssertionError(f"entry points read again: {kwargs}")

    monkeypatch.setattr(pybtex.plugin, "entry_points", no_scan)
    monkeypatch.setattr(bibtex_plugin, "_entry_points", no_scan)
    for group, name in book_ext.PYBTEX_PLUGINS:
        found = pybtex.plugin.find_plugin(group, name)
        assert found is expected[group, name], (group, name)
    for group, name in book_ext.BIBTEX_REFERENCING:
        assert bibtex_plugin.find_plugin(group, name) is expected[group, name]


def test_the_cache_keeps_the_most_recent_blocks(monkeypatch):
    monkeypatch.setattr(book_ext, "HIGHLIGHT_CACHE_SIZE", 2)
    bridge, calls = _app_with_counted_highlighter()
    for code in ("a = 1\n", "b = 2\n", "a = 1\n", "c = 3\n", "a = 1\n", "b = 2\n"):
        bridge.highlight_block(code, "python")
    # "b" fell out when "c" came in; "a", used most recently, stayed
    assert [c for c, _ in calls] == ["a = 1\n", "b = 2\n", "c = 3\n", "b = 2\n"]
    assert len(book_ext._HIGHLIGHTED) == 2
