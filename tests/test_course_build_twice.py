"""Two builds of the book from the same chapters are the same files: the second
build (into a previous build's folder, which it replaces) is compared with the
run's shared one, ``_book.book()``. In a file of its own so that, under
pytest-xdist, it builds on one worker while the shared build runs on another."""

from _book import ROOT, book

from rlbook.course import build_site


def test_two_builds_are_identical_and_replace_the_folder(tmp_path):
    again = tmp_path / "again"
    again.mkdir()
    (again / ".rlbook-build").write_text("rlbook course build\n", encoding="utf-8")
    (again / "stale.html").write_text("old", encoding="utf-8")
    build_site(ROOT / "notebooks", again)
    first = book()["out"]  # asked for after: another worker may be building it
    assert not (again / "stale.html").exists()
    a = {p.relative_to(first): p for p in first.rglob("*") if p.is_file()}
    b = {p.relative_to(again): p for p in again.rglob("*") if p.is_file()}
    assert sorted(a) == sorted(b)
    # every file byte for byte, the PDFs included: this build prints while the
    # shared one builds on the other worker, so the two PDFs come from a busy machine
    differ = [str(k) for k in sorted(a) if a[k].read_bytes() != b[k].read_bytes()]
    assert differ == []
    leaks = [
        str(k)
        for k in sorted(a)
        if k.suffix in (".html", ".js", ".ipynb")
        and str(first.parent) in a[k].read_text(encoding="utf-8", errors="replace")
    ]
    assert leaks == []
