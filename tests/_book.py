"""One build of the book per test session, shared by the site tests."""

import atexit
import functools
import shutil
import tempfile
from pathlib import Path

from rlbook.course import build_site

ROOT = Path(__file__).parents[1]


@functools.cache
def book() -> dict:
    """``build_site``'s result for the real chapters, built once per session."""
    tmp = Path(tempfile.mkdtemp(prefix="rlbook-book-"))
    atexit.register(shutil.rmtree, tmp, ignore_errors=True)
    return build_site(ROOT / "notebooks", tmp / "book")
