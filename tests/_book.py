"""One build of the book per test run, shared by the site tests.

Under pytest-xdist the workers share it too: the first worker that asks builds it
into the run's shared folder (:func:`shared_folder`, made and removed by
``conftest.py``) while holding a lock; the others wait for it and read its result.
"""

import atexit
import fcntl
import functools
import os
import pickle
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).parents[1]
#: The environment variable naming the folder the workers of one run share.
SHARED = "RLBOOK_TEST_SHARED"


def shared_folder() -> Path:
    """The folder this test run's processes share (a private one if there is none,
    e.g. when this module is imported outside pytest)."""
    if not os.environ.get(SHARED):
        tmp = tempfile.mkdtemp(prefix="rlbook-tests-")
        atexit.register(shutil.rmtree, tmp, ignore_errors=True)
        os.environ[SHARED] = tmp
    return Path(os.environ[SHARED])


@contextmanager
def _locked(name: str):
    with open(shared_folder() / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def once_per_run(name: str, make):
    """``make(folder)``'s result, computed by one process of the test run into
    ``folder`` (its own, under the shared folder) and read back by the others.

    ``make``'s result must pickle. A ``make`` that raises leaves nothing behind,
    so the next process that asks tries again (and reports its own error).
    """
    result = shared_folder() / f"{name}.pickle"
    with _locked(name):
        if not result.exists():
            folder = shared_folder() / name
            shutil.rmtree(folder, ignore_errors=True)
            folder.mkdir()
            value = make(folder)
            tmp = result.with_suffix(".tmp")
            tmp.write_bytes(pickle.dumps(value))
            tmp.replace(result)
        return pickle.loads(result.read_bytes())


@functools.cache
def book() -> dict:
    """``build_site``'s result for the real chapters, built once per test run."""
    from rlbook.course import build_site  # here: conftest imports this module

    return once_per_run("book", lambda folder: build_site(ROOT / "notebooks", folder))
