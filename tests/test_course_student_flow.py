"""A student who has solved nothing runs each built student notebook top to bottom.

Only the exercises' own (solution) cells may fail, and every check cell after an
unsolved exercise prints exactly one line, the "not attempted yet" line. The
notebooks run with ``allow_errors`` in the current environment's kernel, two at a
time, from the built ``notebooks/`` folder (so ``../data/`` resolves as for a
student). The student pack is unpacked into an empty folder, installed into a
fresh venv and runs a chapter there.
"""

import functools
import json
import os
import re
import site
import subprocess
import sys
import zipfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import nbformat
import pytest
from _book import ROOT, book

from rlbook.course import chapter_info, check_cell_indices
from rlbook.course.pack import PACK_NAME

NOTEBOOKS = sorted((ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb"))


def _run(path: str) -> dict:
    """Execute one student notebook with errors allowed; return it as a dict."""
    from nbclient import NotebookClient

    nb = nbformat.read(path, as_version=4)
    NotebookClient(
        nb,
        timeout=300,
        allow_errors=True,
        kernel_name="python3",
        resources={"metadata": {"path": str(Path(path).parent)}},
    ).execute()
    return nb


def _seconds(path: Path) -> float:
    """The run time a chapter's header gives ("about 20 s", "about 2 min")."""
    number, unit = chapter_info(json.loads(path.read_text("utf-8")))["time"].split()[1:]
    return float(number) * (60 if unit == "min" else 1)


@functools.cache
def executed() -> dict:
    folder = book()["out"] / "notebooks"
    # the longest chapters first, so that the two kernels finish close together
    order = sorted(NOTEBOOKS, key=_seconds, reverse=True)
    paths = [str(folder / p.name) for p in order]
    with ProcessPoolExecutor(max_workers=2) as pool:
        runs = list(pool.map(_run, paths))
    return {p.name: nb for p, nb in zip(order, runs, strict=True)}


def _lines(cell) -> list[str]:
    text = ""
    for out in cell.outputs:
        if out.output_type == "stream":
            text += out.text
        elif out.output_type in ("execute_result", "display_data"):
            text += out.get("data", {}).get("text/plain", "") + "\n"
        elif out.output_type == "error":
            text += f"{out.ename}: {out.evalue}\n"
    return [ln for ln in text.splitlines() if ln.strip()]


def _is_solution(cell) -> bool:
    return "solution" in cell.metadata.get("tags", [])


def _failed_cells(nb) -> list[str]:
    """One line per error output of a code cell that is not a solution cell."""
    return [
        f"cell {i}: {o.ename}: {o.evalue}"[:200]
        for i, c in enumerate(nb.cells)
        if c.cell_type == "code" and not _is_solution(c)
        for o in c.outputs
        if o.output_type == "error"
    ]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_only_solution_cells_fail(path):
    nb = executed()[path.name]
    failed = _failed_cells(nb)
    assert not failed, f"{path.name}: cells that fail:\n" + "\n".join(failed)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_check_cells_print_one_not_attempted_line(path):
    nb = executed()[path.name]
    wrong = []
    for i in sorted(check_cell_indices(nb.cells)):
        lines = _lines(nb.cells[i])
        if len(lines) != 1 or "not attempted yet" not in lines[0]:
            wrong.append(f"cell {i}: {lines[:3]}"[:200])
    assert not wrong, f"{path.name}: check cells that do not print one line:\n" + (
        "\n".join(wrong)
    )


def _pack_root(tmp_path: Path) -> Path:
    with zipfile.ZipFile(book()["out"] / "student" / PACK_NAME) as archive:
        names = archive.namelist()
        assert all(n.startswith("rlbook-course/") for n in names)
        archive.extractall(tmp_path / "unpacked")
    return tmp_path / "unpacked" / "rlbook-course"


def test_student_pack_is_linked_from_every_page():
    site = book()["out"] / "student"
    pages = [site / "index.html", *sorted(site.glob("[0-9][0-9]_*.html"))]
    assert len(pages) == len(NOTEBOOKS) + 1
    for page in pages:
        assert f'href="{PACK_NAME}"' in page.read_text(encoding="utf-8"), page.name
    instructor = book()["out"] / "instructor" / "index.html"
    assert f'href="{PACK_NAME}"' not in instructor.read_text(encoding="utf-8")


def test_student_pack_holds_the_student_course(tmp_path):
    root = _pack_root(tmp_path)
    built = book()["out"] / "notebooks"
    assert sorted(p.name for p in (root / "notebooks").iterdir()) == [
        p.name for p in NOTEBOOKS
    ]
    for path in NOTEBOOKS:
        packed = (root / "notebooks" / path.name).read_bytes()
        assert packed == (built / path.name).read_bytes()  # stubbed, no outputs
        nb = nbformat.reads(packed.decode("utf-8"), as_version=4)
        assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code")
        for rel in re.findall(r"\.\./data/[\w.]+", packed.decode("utf-8")):
            assert (root / "notebooks" / rel).resolve().is_file(), rel
    wheels = [p.name for p in root.glob("*.whl")]
    assert wheels == ["rlbook-0.1.0-py3-none-any.whl"]
    with zipfile.ZipFile(root / wheels[0]) as whl:
        names = whl.namelist()
    assert "rlbook/__init__.py" in names and "rlbook/course/static/rlbook.css" in names
    assert not [n for n in names if "__pycache__" in n or n.endswith(".pyc")]
    readme = (root / "README.md").read_text(encoding="utf-8")
    assert "python -m pip install -r environment.txt" in readme
    assert "python -m jupyter lab notebooks/" in readme
    env = (root / "environment.txt").read_text(encoding="utf-8").splitlines()
    assert env[-1] == f"./{wheels[0]}" and any(ln.startswith("numpy") for ln in env)
    assert not any(ln.startswith(("sphinx", "pytest", "-e")) for ln in env)


def test_student_pack_installs_in_a_fresh_venv_and_runs_a_chapter(tmp_path):
    """Unpacked into an empty folder, installed with the README's command into a
    new venv (offline: the venv sees this environment's packages, but rlbook comes
    from the pack), chapter 1 runs there with only its exercises failing."""
    root = _pack_root(tmp_path)
    venv = tmp_path / "venv"
    # without a pip of its own (ensurepip's copy takes seconds): the venv's python
    # runs this environment's pip, which installs into the venv all the same
    subprocess.run(
        [
            sys.executable,
            "-m",
            "venv",
            "--system-site-packages",
            "--without-pip",
            str(venv),
        ],
        check=True,
    )
    python = str(venv / "bin" / "python")
    # --system-site-packages shows the base interpreter's packages; when the tests
    # run in a venv themselves, show that venv's too (listed after the new venv's
    # own, so rlbook still comes from the pack)
    purelib = subprocess.run(
        [python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    Path(purelib, "_outer_env.pth").write_text(
        "\n".join(site.getsitepackages()) + "\n", encoding="utf-8"
    )
    env = {
        k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "JUPYTER"))
    }
    env["PIP_NO_INDEX"] = "1"  # offline: every other requirement is already here

    def run(*args, cwd):
        done = subprocess.run(
            args, cwd=cwd, env=env, capture_output=True, text=True, timeout=600
        )
        assert done.returncode == 0, (args, done.stdout[-2000:], done.stderr[-2000:])
        return done.stdout

    run(python, "-m", "pip", "install", "-q", "-r", "environment.txt", cwd=root)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    where = run(python, "-c", "import rlbook; print(rlbook.__file__)", cwd=elsewhere)
    assert Path(where.strip()).resolve().is_relative_to(venv.resolve()), where
    run(
        python,
        "-m",
        "ipykernel",
        "install",
        "--prefix",
        str(venv),
        "--name",
        "rlbook-pack",
        cwd=elsewhere,
    )
    spec = json.loads(
        (venv / "share/jupyter/kernels/rlbook-pack/kernel.json").read_text()
    )
    assert Path(spec["argv"][0]).parent == venv / "bin"
    chapter = NOTEBOOKS[0].name
    # python -m nbconvert, not jupyter nbconvert: the `jupyter` launcher would
    # find this environment's jupyter-nbconvert (and its kernels) on PATH
    run(
        python,
        "-m",
        "nbconvert",
        "--to",
        "notebook",
        "--execute",
        "--allow-errors",
        "--ExecutePreprocessor.kernel_name=rlbook-pack",
        "--ExecutePreprocessor.timeout=300",
        "--output",
        "ran.ipynb",
        chapter,
        cwd=root / "notebooks",
    )
    nb = nbformat.read(root / "notebooks" / "ran.ipynb", as_version=4)
    assert all(c.execution_count for c in nb.cells if c.cell_type == "code")
    failed = _failed_cells(nb)
    assert failed == []
