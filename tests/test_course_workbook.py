"""``python -m rlbook.course workbook DIR``: the student's own copy of the course."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import nbformat
import pytest

from rlbook.course import main
from rlbook.course.hygiene import BEGIN
from rlbook.course.workbook import MANIFEST, open_command, write_workbook

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
CHAPTERS = sorted(p.name for p in NOTEBOOKS.glob("[0-9][0-9]_*.ipynb"))


@pytest.fixture(scope="module")
def course(tmp_path_factory) -> Path:
    """A copy of the course (two short chapters and data/) the tests may change."""
    root = tmp_path_factory.mktemp("course")
    (root / "notebooks").mkdir()
    for name in CHAPTERS[:2]:
        shutil.copyfile(NOTEBOOKS / name, root / "notebooks" / name)
    shutil.copytree(ROOT / "data", root / "data")
    return root / "notebooks"


def test_workbook_holds_every_chapter_stubbed_and_the_data(tmp_path, capsys):
    assert main(["workbook", str(tmp_path / "wb"), "--notebooks", str(NOTEBOOKS)]) == 0
    out = capsys.readouterr().out
    assert f"open it with: {open_command(tmp_path / 'wb')}" in out
    assert f"{len(CHAPTERS)} added" in out
    written = sorted(p.name for p in (tmp_path / "wb" / "notebooks").glob("*.ipynb"))
    assert written == CHAPTERS
    for name in CHAPTERS:
        nb = json.loads((tmp_path / "wb" / "notebooks" / name).read_text("utf-8"))
        text = json.dumps(nb)
        assert BEGIN not in text and "all checks passed" not in text.lower(), name
        assert "widgets" not in nb["metadata"], name
        code = [c for c in nb["cells"] if c["cell_type"] == "code"]
        assert all(c["outputs"] == [] and c["execution_count"] is None for c in code)
        solutions = [c for c in code if "solution" in c["metadata"].get("tags", [])]
        assert solutions and all(
            "raise NotImplementedError" in "".join(c["source"]) for c in solutions
        ), name
    for data in (ROOT / "data").iterdir():
        assert (tmp_path / "wb" / "data" / data.name).read_bytes() == data.read_bytes()
    assert (tmp_path / "wb" / MANIFEST).is_file()


def test_an_unsolved_chapter_runs_in_the_workbook(tmp_path):
    """Chapter 1 executed in the workbook: no cell but an exercise may raise (and
    only NotImplementedError), and its check cells say "not attempted yet"."""
    from nbconvert.preprocessors import ExecutePreprocessor

    write_workbook(tmp_path, NOTEBOOKS)
    path = tmp_path / "notebooks" / CHAPTERS[0]
    nb = nbformat.read(path, as_version=4)
    ExecutePreprocessor(
        timeout=300, allow_errors=True, kernel_name="python3"
    ).preprocess(nb, {"metadata": {"path": str(path.parent)}})
    failed = {
        i: o["ename"]
        for i, c in enumerate(nb.cells)
        if c.cell_type == "code"
        for o in c.outputs
        if o.output_type == "error"
    }
    solutions = {
        i for i, c in enumerate(nb.cells) if "solution" in c.metadata.get("tags", [])
    }
    assert set(failed) <= solutions, failed
    assert set(failed.values()) <= {"NotImplementedError"}, failed
    printed = "".join(
        o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs
    )
    assert "not attempted yet" in printed


def test_a_second_run_keeps_the_students_edit_and_adds_missing(
    course, tmp_path, capsys
):
    wb = tmp_path / "wb"
    first, second = CHAPTERS[:2]
    write_workbook(wb, course)
    mine = wb / "notebooks" / first
    nb = json.loads(mine.read_text("utf-8"))
    nb["cells"][1]["source"] = "# my answer\n"
    edited = json.dumps(nb, indent=1) + "\n"
    mine.write_text(edited, encoding="utf-8")
    (wb / "notebooks" / second).unlink()
    (wb / "data" / "tabular_runs.csv").write_text("stale\n", encoding="utf-8")
    assert main(["workbook", str(wb), "--notebooks", str(course)]) == 0
    out = capsys.readouterr().out
    assert mine.read_text("utf-8") == edited
    assert f"kept {first}: you changed it" in out and "1 added" in out
    assert (wb / "notebooks" / second).is_file()
    assert (wb / "data" / "tabular_runs.csv").read_bytes() == (
        course.parent / "data" / "tabular_runs.csv"
    ).read_bytes()
    assert not list((wb / "notebooks").glob("*.backup-*"))
    assert not [p for p in wb.rglob("*") if p.name.endswith(".tmp")]


def test_force_replaces_a_changed_notebook_and_keeps_a_backup(course, tmp_path, capsys):
    wb = tmp_path / "wb"
    first = CHAPTERS[0]
    write_workbook(wb, course)
    fresh = (wb / "notebooks" / first).read_bytes()
    (wb / "notebooks" / first).write_bytes(fresh.replace(b"NotImplementedError", b"X"))
    assert main(["workbook", str(wb), "--notebooks", str(course), "--force"]) == 0
    assert "backup-1.ipynb" in capsys.readouterr().out
    assert (wb / "notebooks" / first).read_bytes() == fresh
    backup = wb / "notebooks" / first.replace(".ipynb", ".backup-1.ipynb")
    assert backup.read_bytes() == fresh.replace(b"NotImplementedError", b"X")
    # a second --force with nothing changed replaces nothing
    assert write_workbook(wb, course, force=True)["replaced"] == []


def test_an_updated_course_replaces_an_untouched_notebook(course, tmp_path):
    wb = tmp_path / "wb"
    write_workbook(wb, course)
    changed = tmp_path / "course2" / "notebooks"
    shutil.copytree(course, changed)
    shutil.copytree(course.parent / "data", changed.parent / "data")
    path = changed / CHAPTERS[0]
    nb = json.loads(path.read_text("utf-8"))
    nb["cells"][0]["source"] = "# A new title\n"
    path.write_text(json.dumps(nb), encoding="utf-8")
    result = write_workbook(wb, changed)
    assert result["updated"] == [CHAPTERS[0]] and result["kept"] == []
    assert "A new title" in (wb / "notebooks" / CHAPTERS[0]).read_text("utf-8")


@pytest.mark.parametrize(
    "where",
    ["file", "inside notebooks", "inside data", "the course", "under a file"],
)
def test_bad_dir_is_one_line_and_status_2(course, tmp_path, capsys, where):
    (tmp_path / "a_file").write_text("x", encoding="utf-8")
    target = {
        "file": tmp_path / "a_file",
        "inside notebooks": course / "mine",
        "inside data": course.parent / "data" / "mine",
        "the course": course.parent,
        "under a file": tmp_path / "a_file" / "wb",
    }[where]
    before = sorted(p.name for p in course.iterdir())
    assert main(["workbook", str(target), "--notebooks", str(course)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert sorted(p.name for p in course.iterdir()) == before


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize(("front", "page"), [("lab", "lab"), ("notebook", "tree")])
def test_jupyter_lab_and_jupyter_notebook_start(tmp_path, front, page):
    """Both front ends start on a workbook: the server answers its API and serves
    the front end's page; stopped within a bounded time."""
    import os
    import subprocess
    import sys
    import time
    import urllib.request

    write_workbook(tmp_path / "wb", NOTEBOOKS)
    port, token = _free_port(), "rlbook-test-token"
    env = {**os.environ, "JUPYTER_RUNTIME_DIR": str(tmp_path / "runtime")}
    cmd = [sys.executable, "-m", "jupyter", front, "--no-browser"]
    cmd += ["--ServerApp.ip=127.0.0.1", f"--ServerApp.port={port}"]
    cmd += [f"--IdentityProvider.token={token}", "--ServerApp.port_retries=0"]
    cmd += [f"--ServerApp.root_dir={tmp_path / 'wb' / 'notebooks'}"]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        cmd.append("--allow-root")  # containers often run as root
    proc = subprocess.Popen(
        cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    base = f"http://127.0.0.1:{port}"
    try:
        deadline, status = time.monotonic() + 90, None
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                with urllib.request.urlopen(
                    f"{base}/api/status?token={token}", timeout=5
                ) as r:
                    status = json.loads(r.read())
                break
            except OSError:
                time.sleep(0.5)
        if status is None:
            proc.terminate()
            tail = proc.communicate(timeout=20)[1].strip().splitlines()[-3:]
            pytest.fail(f"jupyter {front} did not answer: {tail}")
        with urllib.request.urlopen(f"{base}/api/contents?token={token}") as r:
            names = {c["name"] for c in json.loads(r.read())["content"]}
        assert set(CHAPTERS) <= names
        with urllib.request.urlopen(f"{base}/{page}?token={token}", timeout=10) as r:
            assert r.status == 200 and b"<html" in r.read().lower()
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


def test_written_files_keep_ordinary_permissions(tmp_path):
    import os

    write_workbook(tmp_path, NOTEBOOKS)
    umask = os.umask(0)
    os.umask(umask)
    for path in [*(tmp_path / "notebooks").iterdir(), tmp_path / MANIFEST]:
        assert path.stat().st_mode & 0o777 == 0o666 & ~umask, path


def test_an_interrupted_run_leaves_every_notebook_whole(course, tmp_path, monkeypatch):
    """Interrupted at its second move into place, the workbook holds one whole
    notebook, no half-written one and no temporary file; a rerun completes it."""
    import os

    import rlbook.course.workbook as workbook

    real, calls = os.replace, []

    def interrupted(src, dst):
        calls.append(dst)
        if len(calls) == 3:  # notebook, manifest, then the second notebook
            raise KeyboardInterrupt
        real(src, dst)

    monkeypatch.setattr(workbook.os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_workbook(tmp_path / "wb", course)
    monkeypatch.setattr(workbook.os, "replace", real)
    present = sorted((tmp_path / "wb" / "notebooks").iterdir())
    assert [p.name for p in present] == [CHAPTERS[0]]
    nbformat.validate(nbformat.read(present[0], as_version=4))
    assert not [p for p in (tmp_path / "wb").rglob("*") if p.name.endswith(".tmp")]
    result = write_workbook(tmp_path / "wb", course)
    assert result["unchanged"] == [CHAPTERS[0]] and result["added"] == [CHAPTERS[1]]


def test_run_elsewhere_it_finds_the_course_it_came_with(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["workbook", "wb"]) == 0
    assert "open it with: jupyter lab wb/notebooks" in capsys.readouterr().out
    assert sorted(p.name for p in (tmp_path / "wb" / "notebooks").iterdir()) == CHAPTERS


def test_the_workbook_and_check_commands_do_not_load_the_explorers():
    """A student's first command imports what it uses: not the explorers'
    ipywidgets and matplotlib, which only the build needs (about 3 s of CPU)."""
    import subprocess
    import sys

    code = (
        "import sys, rlbook.course, rlbook.course.workbook; "
        "print(sorted(m for m in ('ipywidgets', 'matplotlib', 'gymnasium', "
        "'rlbook.widgets') if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.strip() == "[]"
