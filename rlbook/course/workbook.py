"""A student's workbook: ``python -m rlbook.course workbook DIR``.

The chapters in ``notebooks/`` are the executed answer key. A workbook is the
folder a student works in: ``DIR/notebooks/NN_*.ipynb`` holds the student version of
every chapter (each solution region replaced by ``raise NotImplementedError``,
every output cleared, see :func:`rlbook.course.hygiene.student_version`) and
``DIR/data/`` a copy of the course's ``data/``, so the chapters' ``../data/...``
paths resolve exactly as they do in the course.

Running it again into the same folder adds the chapters that are missing and
refreshes ``data/``, but never replaces a notebook the student has changed: the
manifest ``DIR/.rlbook-workbook.json`` records the SHA-256 of every notebook as it
was written, and a notebook whose bytes differ is left alone (and named). With
``force`` it is replaced and the old copy kept beside it as
``NN_name.backup-K.ipynb``. Every file is written to a temporary file in its folder
and moved into place with :func:`os.replace`, so an interrupted run leaves each
notebook either as it was or as written, never half written.
"""

from __future__ import annotations

import hashlib
import json
import os
import shlex
import tempfile
from pathlib import Path
from typing import Any

from rlbook.course.hygiene import student_version

__all__ = [
    "MANIFEST",
    "check_workbook_dir",
    "open_command",
    "run",
    "write_workbook",
]

#: The file in a workbook that records what was written (name -> SHA-256).
MANIFEST = ".rlbook-workbook.json"


def _atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and :func:`os.replace`."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        if path.exists():
            mode = path.stat().st_mode & 0o7777
        else:
            umask = os.umask(0)
            os.umask(umask)
            mode = 0o666 & ~umask
        os.chmod(tmp, mode)  # mkstemp makes it private
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _inside(path: Path, folder: Path) -> bool:
    return path == folder or folder in path.parents


def check_workbook_dir(target: str | Path, notebooks: str | Path) -> Path:
    """``target`` resolved, after checking it can hold a workbook.

    Raises
    ------
    ValueError
        Naming ``DIR`` when it is a file, lies inside the course's ``notebooks``
        or ``data`` folder, or would put the workbook's notebooks on the course's
        own (the repository root).
    """
    path = Path(target)
    if path.exists() and not path.is_dir():
        raise ValueError(f"DIR: {str(target)!r} is a file, not a folder")
    resolved = path.resolve()
    course = Path(notebooks).resolve()
    if (resolved / "notebooks") == course:
        raise ValueError(
            f"DIR: {str(target)!r} is the course itself: its notebooks/ would be "
            "replaced; give a folder of your own, e.g. ~/rlbook-work"
        )
    for folder in (course, course.parent / "data"):
        if _inside(resolved, folder):
            raise ValueError(
                f"DIR: {str(target)!r} is inside the course's {folder.name}/ folder "
                "(the answer key); give a folder of your own, e.g. ~/rlbook-work"
            )
    return resolved


def open_command(target: str | Path) -> str:
    """The command that opens the workbook in JupyterLab."""
    return f"jupyter lab {shlex.quote(str(Path(target) / 'notebooks'))}"


def _read_manifest(path: Path) -> dict[str, str]:
    try:
        saved = json.loads(path.read_text(encoding="utf-8"))
        written = saved["notebooks"]
    except (OSError, ValueError, KeyError, TypeError):
        return {}
    return (
        {str(k): str(v) for k, v in written.items()}
        if isinstance(written, dict)
        else {}
    )


def _write_manifest(path: Path, written: dict[str, str]) -> None:
    body = {"written by": "python -m rlbook.course workbook", "notebooks": written}
    text = json.dumps(body, indent=1, sort_keys=True) + "\n"
    _atomic_write(path, text.encode("utf-8"))


def _backup_name(path: Path) -> Path:
    k = 1
    while (path.parent / f"{path.stem}.backup-{k}{path.suffix}").exists():
        k += 1
    return path.parent / f"{path.stem}.backup-{k}{path.suffix}"


def _student_bytes(nb: dict[str, Any], name: str) -> bytes:
    import nbformat

    text = nbformat.writes(nbformat.from_dict(student_version(nb, name)))
    return (text if text.endswith("\n") else text + "\n").encode("utf-8")


def _place(
    path: Path, new: bytes, recorded: str | None, force: bool
) -> tuple[str, str]:
    """Write one notebook unless the student changed it; ``(what, backup)``."""
    if not path.exists():
        _atomic_write(path, new)
        return "added", ""
    current = path.read_bytes()
    if current == new:
        return "unchanged", ""
    if recorded is not None and _sha(current) == recorded:
        _atomic_write(path, new)
        return "updated", ""
    if not force:
        return "kept", ""
    backup = _backup_name(path)
    _atomic_write(backup, current)
    _atomic_write(path, new)
    return "replaced", backup.name


def _copy_data(source: Path, target: Path) -> int:
    count = 0
    for src in sorted(p for p in source.rglob("*") if p.is_file()):
        dest = target / src.relative_to(source)
        dest.parent.mkdir(parents=True, exist_ok=True)
        data = src.read_bytes()
        if not dest.is_file() or dest.read_bytes() != data:
            _atomic_write(dest, data)
        count += 1
    return count


def write_workbook(
    target: str | Path, notebooks: str | Path = "notebooks", *, force: bool = False
) -> dict[str, Any]:
    """Write (or bring up to date) the student workbook in ``target``.

    ``target/notebooks/`` receives the student version of every chapter of
    ``notebooks`` and ``target/data/`` a copy of the ``data/`` folder beside
    ``notebooks``. A notebook the student changed since it was written is left
    alone unless ``force``, which replaces it after keeping a backup.

    Returns
    -------
    dict
        ``{"added": [...], "updated": [...], "unchanged": [...], "kept": [...],
        "replaced": [(name, backup name), ...], "data": number of data files}``.

    Raises
    ------
    ValueError
        For a ``target`` that :func:`check_workbook_dir` refuses, a ``notebooks``
        folder without chapters or a chapter that breaks the solution-marker rule.
    OSError
        When ``target`` cannot be written.
    """
    from rlbook.course.site import read_notebooks

    root = check_workbook_dir(target, notebooks)
    chapters = read_notebooks(notebooks)
    pages = {
        f"{s}.ipynb": _student_bytes(nb, f"{s}.ipynb") for s, nb in chapters.items()
    }
    (root / "notebooks").mkdir(parents=True, exist_ok=True)
    manifest = root / MANIFEST
    written = _read_manifest(manifest)
    result: dict[str, Any] = {
        k: [] for k in ("added", "updated", "unchanged", "kept", "replaced")
    }
    for name, new in pages.items():
        what, backup = _place(root / "notebooks" / name, new, written.get(name), force)
        result[what].append((name, backup) if what == "replaced" else name)
        if what != "kept":
            written[name] = _sha(new)
            _write_manifest(manifest, written)
    data = Path(notebooks).resolve().parent / "data"
    result["data"] = _copy_data(data, root / "data") if data.is_dir() else 0
    return result


def run(target: str, notebooks: str = "notebooks", force: bool = False) -> int:
    """``python -m rlbook.course workbook DIR``: write it, say what happened and
    how to open it; returns the exit status (2 with one line for bad input).

    Without a ``notebooks`` folder in the working directory, the chapters are read
    from the course this package is installed from (an editable install)."""
    import sys

    beside = Path(__file__).resolve().parents[2] / "notebooks"
    if notebooks == "notebooks" and not Path(notebooks).is_dir() and beside.is_dir():
        notebooks = str(beside)  # run elsewhere: the course this package came with
    try:
        result = write_workbook(target, notebooks, force=force)
    except (ValueError, OSError) as err:
        reason = err.strerror if isinstance(err, OSError) and err.strerror else err
        where = (
            f" ({err.filename})" if isinstance(err, OSError) and err.filename else ""
        )
        print(f"error: cannot write the workbook: {reason}{where}", file=sys.stderr)
        return 2
    for name in result["kept"]:
        print(
            f"kept {name}: you changed it, so it was not replaced "
            "(--force replaces it and keeps your copy as a backup)"
        )
    for name, backup in result["replaced"]:
        print(f"replaced {name}; your copy is {backup}")
    counts = ", ".join(
        f"{len(result[k])} {k}" for k in ("added", "updated", "unchanged") if result[k]
    )
    print(
        f"workbook {target}: {counts or 'no new'} chapters in notebooks/, "
        f"{result['data']} files in data/"
    )
    print(f"open it with: {open_command(target)}")
    return 0
