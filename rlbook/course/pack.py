"""The student pack: one ``.zip`` a student unpacks, installs and opens offline.

It holds ``rlbook-course/`` with the student notebooks (answers stubbed, no
outputs), ``data/``, the ``rlbook`` package as a wheel (written here from the
source tree and its ``pyproject.toml``: pure Python, so no build step and no
build tools on the student's machine), an ``environment.txt`` with what running
the chapters needs, and a README with the two commands. The archive and the wheel
are byte-identical for identical inputs (sorted entries, fixed timestamps and
permissions).
"""

from __future__ import annotations

import base64
import hashlib
import io
import re
import zipfile
from pathlib import Path
from typing import Any

__all__ = ["PACK_NAME", "STUDENT_PACKAGES", "pack_files", "wheel", "write_pack"]

PACK_NAME = "rlbook-course.zip"
_TOP = "rlbook-course"
#: The lines of the project's environment.txt a student needs to run the chapters.
STUDENT_PACKAGES = (
    "numpy",
    "pandas",
    "matplotlib",
    "gymnasium",
    "ipywidgets",
    "jupyterlab",
    "ipykernel",
)
_README = """# rlbook: the course, to run on your own computer

A reinforcement-learning course as Jupyter notebooks, with the small Python
package `rlbook` they import. It runs on a laptop CPU with no network after the
install. You need Python 3.10 or newer.

In this folder (the one holding this README), ideally in a fresh virtual
environment (`python -m venv .venv`, then activate it):

    python -m pip install -r environment.txt
    python -m jupyter lab notebooks/

The first command installs the course's packages and `rlbook` from this folder;
the second opens the chapters in JupyterLab. Work through them in order and run
each one from the top. An exercise is a cell that says `raise NotImplementedError`:
write your answer there, run it, then run the check cell below it, which prints a
short success line or a hint. A chapter reads its data from `data/`, so keep the
folders side by side.

{chapters}
"""


def _environment(text: str, wheel: str) -> str:
    """The student's environment.txt: the project's lines for
    :data:`STUDENT_PACKAGES` as they are, and the ``wheel`` of rlbook."""
    keep = []
    for line in text.splitlines():
        name = re.match(r"\s*([A-Za-z0-9_.-]+)", line)
        if name and name.group(1).lower() in STUDENT_PACKAGES:
            keep.append(line)
    missing = set(STUDENT_PACKAGES) - {
        re.match(r"\s*([A-Za-z0-9_.-]+)", k).group(1).lower() for k in keep
    }
    if missing:
        raise ValueError(f"environment.txt: no line for {sorted(missing)}")
    head = [
        "# What running the chapters needs: python -m pip install -r environment.txt",
        "# (the last line installs rlbook from the wheel in this folder)",
    ]
    return "\n".join([*head, *keep, f"./{wheel}"]) + "\n"


def _source_files(root: Path) -> list[tuple[str, bytes]]:
    """The files of the ``rlbook`` package in the source tree ``root`` (no
    caches), as (path relative to ``root``, bytes), sorted."""
    files = []
    for path in sorted((root / "rlbook").rglob("*")):
        rel = path.relative_to(root)
        if path.is_file() and "__pycache__" not in rel.parts and path.suffix != ".pyc":
            files.append((rel.as_posix(), path.read_bytes()))
    return files


def _project(root: Path) -> dict[str, Any]:
    try:
        import tomllib
    except ImportError:  # Python 3.10
        from pip._vendor import tomli as tomllib
    return tomllib.loads((root / "pyproject.toml").read_text("utf-8"))["project"]


def _zip(files: list[tuple[str, bytes]]) -> bytes:
    """A zip of ``files`` (in the given order) with fixed dates and modes."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        for name, data in files:
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            archive.writestr(info, data, compresslevel=9)
    return buffer.getvalue()


def wheel(root: Path) -> tuple[str, bytes]:
    """A pure-Python wheel of the ``rlbook`` source tree ``root``: its file name
    and bytes (the metadata from ``pyproject.toml``'s ``[project]``)."""
    project = _project(root)
    name, version = project["name"], project["version"]
    info = f"{name}-{version}.dist-info"
    meta = [
        "Metadata-Version: 2.1",
        f"Name: {name}",
        f"Version: {version}",
        f"Summary: {project.get('description', '')}",
        f"Requires-Python: {project.get('requires-python', '>=3')}",
        *(f"Requires-Dist: {d}" for d in project.get("dependencies", [])),
    ]
    files = _source_files(root) + [
        (f"{info}/METADATA", ("\n".join(meta) + "\n").encode()),
        (
            f"{info}/WHEEL",
            b"Wheel-Version: 1.0\nGenerator: rlbook.course.pack\n"
            b"Root-Is-Purelib: true\nTag: py3-none-any\n",
        ),
        (f"{info}/top_level.txt", b"rlbook\n"),
    ]
    record = [
        f"{path},sha256="
        f"{base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b'=').decode()}"
        f",{len(data)}"
        for path, data in files
    ]
    record.append(f"{info}/RECORD,,")
    files.append((f"{info}/RECORD", ("\n".join(record) + "\n").encode()))
    return f"{name}-{version}-py3-none-any.whl", _zip(files)


def pack_files(
    students: dict[str, str],
    data: Path,
    root: Path,
    titles: dict[str, str],
) -> list[tuple[str, bytes]]:
    """The pack's files as (path inside ``rlbook-course/``, bytes), sorted.

    Parameters
    ----------
    students : dict
        Student notebook (its JSON text) by file stem.
    data : Path
        The ``data/`` folder the chapters read.
    root : Path
        The source tree holding ``pyproject.toml``, ``environment.txt`` and the
        ``rlbook`` package.
    titles : dict
        Chapter title by file stem, for the README's chapter list.

    Raises
    ------
    ValueError
        If ``root`` has no ``pyproject.toml``, ``environment.txt`` or ``rlbook``.
    """
    for need in ("pyproject.toml", "environment.txt", "rlbook/__init__.py"):
        if not (root / need).is_file():
            raise ValueError(
                f"the student pack needs rlbook's source tree: no {need} in {root}"
            )
    chapters = "Chapters:\n\n" + "\n".join(
        f"- `notebooks/{stem}.ipynb`: {titles.get(stem, stem)}" for stem in students
    )
    wheel_name, wheel_bytes = wheel(root)
    files = [
        ("README.md", _README.format(chapters=chapters).encode("utf-8")),
        (
            "environment.txt",
            _environment(
                (root / "environment.txt").read_text("utf-8"), wheel_name
            ).encode(),
        ),
        (wheel_name, wheel_bytes),
    ]
    for stem, text in students.items():
        files.append((f"notebooks/{stem}.ipynb", text.encode("utf-8")))
    if data.is_dir():
        for path in sorted(data.rglob("*")):
            if path.is_file():
                files.append(
                    (f"data/{path.relative_to(data).as_posix()}", path.read_bytes())
                )
    return sorted(files)


def write_pack(path: Any, files: list[tuple[str, bytes]]) -> Any:
    """Write ``files`` under ``rlbook-course/`` into the zip ``path`` (a path or a
    binary file object), the same bytes for the same files."""
    data = _zip([(f"{_TOP}/{name}", body) for name, body in files])
    if isinstance(path, (str, Path)):
        Path(path).write_bytes(data)
    else:
        path.write(data)
    return path
