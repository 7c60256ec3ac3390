"""Stored state that JupyterLab shows and saves back unchanged
(:mod:`rlbook.course.lab_state`): checked against a JavaScript JSON round trip and
in real JupyterLab driven by headless Chromium."""

from __future__ import annotations

import base64
import json
import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import nbformat
import pytest
from test_site_browser import CHROMIUM

from rlbook.course.lab_state import (
    KERNEL_DISPLAY_NAME,
    add_stored_figures,
    lab_stable,
    main,
)
from rlbook.course.pdf import chromium

ROOT = Path(__file__).resolve().parents[1]
CHAPTER = ROOT / "notebooks" / "01_rl_loop.ipynb"
VIEW = "application/vnd.jupyter.widget-view+json"
NODE = shutil.which("node") or shutil.which("nodejs")
CURRENT_TAB = "#jp-main-dock-panel .lm-TabBar-tab.lm-mod-current"


def _fixed(path: Path = CHAPTER) -> dict:
    nb = lab_stable(json.loads(path.read_text(encoding="utf-8")))
    add_stored_figures(nb)
    return nb


def _js_round_trip(text: str) -> str:
    """``text`` parsed and written again by JavaScript, as a browser does."""
    script = (
        "let s='';process.stdin.on('data',d=>s+=d).on('end',"
        "()=>process.stdout.write(JSON.stringify(JSON.parse(s))))"
    )
    return subprocess.run(
        [NODE, "-e", script], input=text, capture_output=True, text=True, check=True
    ).stdout


@pytest.mark.skipif(NODE is None, reason="no node on PATH for a JavaScript round trip")
def test_a_javascript_round_trip_changes_the_chapter_before_and_not_after():
    def saved(nb):  # the server writes what the browser sends with nbformat
        text = nbformat.writes(nbformat.from_dict(nb))
        back = nbformat.writes(nbformat.from_dict(json.loads(_js_round_trip(text))))
        return text, back

    committed = json.loads(CHAPTER.read_text(encoding="utf-8"))
    after, back = saved(_fixed())
    assert after == back
    if committed != _fixed():  # not yet fixed: JavaScript changes it (0.0 -> 0 ...)
        before, back = saved(committed)
        assert before != back


def test_the_fix_changes_nothing_nbval_compares():
    """Every output compares equal (nbval uses ==), except the added image/png
    that nbval skips; sources are untouched; the fix is idempotent."""
    old = json.loads(CHAPTER.read_text(encoding="utf-8"))
    new = _fixed()
    assert len(old["cells"]) == len(new["cells"])
    for a, b in zip(old["cells"], new["cells"], strict=True):
        assert a["source"] == b["source"]
        for x, y in zip(a.get("outputs", []), b.get("outputs", []), strict=True):
            if "image/png" in y.get("data", {}) and "image/png" not in x["data"]:
                y = {**y, "data": {k: v for k, v in y["data"].items()}}
                del y["data"]["image/png"]
            assert x == y
    assert old["metadata"]["widgets"] == new["metadata"]["widgets"]  # 1 == 1.0
    assert new["metadata"]["kernelspec"]["display_name"] == KERNEL_DISPLAY_NAME
    again = lab_stable(new)
    assert add_stored_figures(again) == 0 and again == new


def test_each_explorer_output_carries_its_saved_figure():
    nb = json.loads(CHAPTER.read_text(encoding="utf-8"))
    state = nb["metadata"]["widgets"]["application/vnd.jupyter.widget-state+json"]
    images = {
        b["data"]
        for m in state["state"].values()
        if m["model_name"] == "ImageModel"
        for b in m.get("buffers", [])
    }
    views = [
        out["data"]
        for cell in nb["cells"]
        for out in cell.get("outputs", [])
        if VIEW in out.get("data", {})
    ]
    for data in views:  # as a fresh execution leaves them: no stored figure yet
        data.pop("image/png", None)
    assert views and add_stored_figures(nb) == len(views)
    assert add_stored_figures(nb) == 0  # once is enough
    for data in views:
        assert data["image/png"] in images
        assert base64.b64decode(data["image/png"]).startswith(b"\x89PNG")
    # no saved state, nothing to add
    assert add_stored_figures({"metadata": {}, "cells": nb["cells"][:1]}) == 0


def test_the_command_rewrites_in_place_once(tmp_path, capsys):
    copy = tmp_path / CHAPTER.name
    shutil.copyfile(CHAPTER, copy)
    assert main([str(copy)]) == 0
    said = capsys.readouterr().out
    assert "1 explorer figures added" in said or said.endswith(": unchanged\n")
    assert json.loads(copy.read_text(encoding="utf-8")) == _fixed()
    assert main([str(copy)]) == 0
    assert capsys.readouterr().out.strip() == f"{CHAPTER.name}: unchanged"
    assert main([str(tmp_path / "missing.ipynb")]) == 2


# --- in real JupyterLab ----------------------------------------------------


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait(check, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if check():
            return
        time.sleep(0.3)
    raise TimeoutError(what)


def _kernel_python_version() -> str:
    """The Python version of the kernel JupyterLab starts for ``python3`` (a
    kernelspec registered elsewhere may run another interpreter than the tests)."""
    specs = subprocess.run(
        [sys.executable, "-m", "jupyter", "kernelspec", "list", "--json"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    argv = json.loads(specs)["kernelspecs"]["python3"]["spec"]["argv"]
    python = shutil.which(argv[0]) or argv[0]
    return subprocess.run(
        [python, "-c", "import platform; print(platform.python_version())"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """JupyterLab on a folder with chapter 1 as committed and as fixed, and a
    headless Chromium driving it."""
    if CHROMIUM is None:
        pytest.skip("no chromium on PATH (Debian: apt-get install -y chromium)")
    root = tmp_path_factory.mktemp("lab")
    shutil.copytree(ROOT / "data", root / "data")
    (root / "notebooks").mkdir()
    shutil.copyfile(CHAPTER, root / "notebooks" / "committed.ipynb")
    nb = _fixed()
    # JupyterLab records the running kernel's Python version when it opens a
    # notebook: the chapters carry the version that executed them, so on another
    # Python this one field changes on open whatever the widget state holds
    nb["metadata"]["language_info"]["version"] = _kernel_python_version()
    fixed = nbformat.writes(nbformat.from_dict(nb)) + "\n"
    (root / "notebooks" / "fixed.ipynb").write_text(fixed, encoding="utf-8")
    port, token = _port(), "rlbook-lab-test"
    cmd = [sys.executable, "-m", "jupyter", "lab", "--no-browser"]
    cmd += ["--ServerApp.ip=127.0.0.1", f"--ServerApp.port={port}"]
    cmd += [f"--IdentityProvider.token={token}", f"--ServerApp.root_dir={root}"]
    cmd += ["--LabApp.news_url=None", "--LabApp.extension_manager=readonly"]
    cmd += ["--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate"]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        cmd.append("--allow-root")
    env = {**os.environ, "JUPYTER_RUNTIME_DIR": str(root / ".runtime")}
    server = subprocess.Popen(
        cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    base = f"http://127.0.0.1:{port}"

    def answers():
        try:
            with urllib.request.urlopen(f"{base}/api/status?token={token}", timeout=5):
                return True
        except OSError:
            return False

    try:
        _wait(answers, 90, "jupyter lab did not answer")
        with chromium(CHROMIUM) as tools:
            yield tools, root, f"{base}/lab/tree/notebooks/{{}}?reset&token={token}"
    finally:
        server.terminate()
        try:
            server.wait(timeout=20)
        except subprocess.TimeoutExpired:
            server.kill()


def _open_and_save(tools, root, url, name):
    """Open ``name`` in JupyterLab, wait for its kernel, save with Ctrl+S; returns
    (dirty on open, [image outputs, explorer text outputs], unchanged by the save)."""
    path = root / "notebooks" / name
    before, mtime = path.read_bytes(), path.stat().st_mtime_ns
    tools.call("Page.navigate", url=url.format(name))
    _wait(
        lambda: tools.js(
            "document.querySelectorAll('.jp-Notebook .jp-Cell').length > 5 && "
            "!!document.querySelector("
            "'.jp-Notebook-ExecutionIndicator[data-status=\"idle\"]')"
        ),
        120,
        f"{name} did not open with an idle kernel",
    )
    time.sleep(3)  # let JupyterLab finish what it does on open
    dirty = tools.js(
        f"document.querySelector('{CURRENT_TAB}').classList.contains('jp-mod-dirty')"
    )
    shown = tools.js(
        "(() => { const tab = document.querySelector('" + CURRENT_TAB + "');"
        """
        const panel = document.getElementById(tab.dataset.id);
        const outs = [...panel.querySelectorAll('.jp-OutputArea-output')];
        return [
            outs.filter(o => o.querySelector('.jp-RenderedImage img')).length,
            outs.filter(o => /discount_explorer\\(gamma=/.test(o.textContent)).length,
        ];
    })()"""
    )
    tools.js("document.querySelector('.jp-Notebook').focus()")
    for kind in ("keyDown", "keyUp"):
        tools.call(
            "Input.dispatchKeyEvent",
            type=kind,
            modifiers=2,  # Ctrl
            key="s",
            code="KeyS",
            windowsVirtualKeyCode=83,
        )
    _wait(lambda: path.stat().st_mtime_ns != mtime, 30, f"{name} was not saved")
    time.sleep(1)
    return dirty, shown, path.read_bytes() == before


def test_jupyterlab_saves_the_fixed_chapter_unchanged(lab):
    """Fixed, the chapter opens clean, its explorer shows its figure before the
    kernel runs, and a save leaves it byte for byte; the chapter as committed, if
    not yet fixed, shows the explorer's text only and is rewritten by a save."""
    tools, root, url = lab
    dirty, (images, texts), unchanged = _open_and_save(tools, root, url, "fixed.ipynb")
    assert dirty is False and unchanged is True
    assert texts == 0 and images >= 1
    if json.loads(CHAPTER.read_text(encoding="utf-8")) != _fixed():  # not fixed yet
        _, (old_images, old_texts), unchanged = _open_and_save(
            tools, root, url, "committed.ipynb"
        )
        assert unchanged is False
        assert old_texts == 1 and old_images == images - 1
