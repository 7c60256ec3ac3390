"""The experiments command loses nothing and fails early: the committed data/ is
protected however --out-dir names it and whichever result-changing option differs,
an experiment's files are replaced together or not at all (Ctrl-C and SIGKILL
between the renames), unwritable folders and bad counts fail before the first seed.
"""

import argparse
import hashlib
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

import rlbook
import rlbook.experiments as ex
from rlbook.experiments import Experiment, main, parse_seeds, positive_int

REPO = Path(rlbook.__file__).resolve().parents[1]


# ------------------------------------------------------------ a small experiment
def _toy_run(seed: int, variant: str, scale: int = 3, mode: str = "a"):
    a = pd.DataFrame({"variant": [variant], "seed": [seed], "x": [seed * scale]})
    b = pd.DataFrame({"variant": [variant], "seed": [seed], "mode": [mode]})
    return {"a": a, "b": b}


def _toy_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scale", type=positive_int, default=3)
    parser.add_argument("--mode", choices=("a", "b"), default="a")


TOY = Experiment(
    name="toy",
    help="a toy experiment",
    run=_toy_run,
    outputs={"a": "toy_a.csv", "b": "toy_b.csv"},
    default_seeds="0-1",
    variants=("v", "w"),
    add_options=_toy_options,
    option_names=("scale", "mode"),
)


@pytest.fixture
def repo(monkeypatch, tmp_path):
    """A fake repository whose data/ holds the toy experiment's committed files;
    the command runs from its notebooks/ folder."""
    root = tmp_path / "repo"
    (root / "notebooks").mkdir(parents=True)
    data = root / "data"
    data.mkdir()
    (data / "toy_a.csv").write_text("committed a\n")
    (data / "toy_b.csv").write_text("committed b\n")
    monkeypatch.setitem(ex.EXPERIMENTS, "toy", TOY)
    monkeypatch.setattr(ex, "DATA_DIR", data.resolve())
    monkeypatch.chdir(root / "notebooks")
    return data


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


COMMITTED = {"toy_a.csv": b"committed a\n", "toy_b.csv": b"committed b\n"}


def _refused(argv, capsys) -> str:
    with pytest.raises(SystemExit) as err:
        main(argv)
    assert err.value.code == 2
    return capsys.readouterr().err


# ------------------------------------------------------ the committed data/ stays
@pytest.mark.parametrize(
    "extra",
    [
        ["--seeds", "0"],  # other seeds
        ["--seeds", "0-2"],
        ["--variants", "v"],  # other variants
        ["--scale", "4"],  # an experiment option (a step budget ...)
        ["--mode", "b"],
        ["--seeds", "0-1", "--scale", "300"],
    ],
)
@pytest.mark.parametrize("out", ["../data", "ABS", "LINK", "../notebooks/../data"])
def test_committed_data_is_refused_for_other_options(repo, capsys, extra, out):
    if out == "ABS":
        out = str(repo)
    elif out == "LINK":
        os.symlink(repo, repo.parent / "link")
        out = "../link"
    err = _refused(["toy", "--workers", "1", "--out-dir", out, *extra], capsys)
    assert "would replace those files" in err
    assert extra[-2] in err  # the option that differs is named
    assert _files(repo) == COMMITTED


def test_committed_data_written_with_the_defaults_or_force(repo, capsys):
    assert main(["toy", "--workers", "1", "--out-dir", "../data"]) == 0
    a = pd.read_csv(repo / "toy_a.csv")
    assert a["x"].tolist() == [0, 3, 0, 3]  # variants v, w; seeds 0, 1; scale 3
    # the defaults spelled out are the defaults
    argv = ["toy", "--seeds", "0,1", "--variants", "v,w", "--scale", "3"]
    assert main([*argv, "--out-dir", str(repo), "--workers", "1"]) == 0
    argv = ["toy", "--scale", "5", "--force", "--workers", "1", "--out-dir", "../data"]
    assert main(argv) == 0
    assert pd.read_csv(repo / "toy_a.csv")["x"].tolist() == [0, 5, 0, 5]
    assert sorted(p.name for p in repo.iterdir()) == ["toy_a.csv", "toy_b.csv"]


def test_other_folders_take_any_options(repo, tmp_path, capsys):
    out = tmp_path / "elsewhere"
    argv = ["toy", "--seeds", "7", "--scale", "2", "--workers", "1"]
    assert main([*argv, "--out-dir", str(out)]) == 0
    assert pd.read_csv(out / "toy_a.csv")["x"].tolist() == [14, 14]
    assert _files(repo) == COMMITTED


# ------------------------------------------------------------ early usage errors
@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("٣", "digits 0-9"),  # an Arabic-Indic digit: int() takes it
        ("3_0", "digits 0-9"),
        ("1_000", "digits 0-9"),
        ("+3", "digits 0-9"),
        ("0x3", "digits 0-9"),
        ("3.0", "digits 0-9"),
        ("", "digits 0-9"),
        ("1,", "digits 0-9"),
        ("0-99999999", "100000000 seeds; at most 1000"),
        ("0-999,2000-2000", "1001 seeds; at most 1000"),
        ("4-2", "digits 0-9"),
        ("1,1", "distinct"),
    ],
)
def test_parse_seeds_rejects(text, match):
    with pytest.raises(ValueError, match=match):
        parse_seeds(text)


def test_parse_seeds_at_the_cap():
    assert len(parse_seeds("0-999")) == 1000
    assert parse_seeds(" 2 - 3 , 9 ") == [2, 3, 9]


@pytest.mark.parametrize(
    "argv",
    [
        ["--scale", "0"],
        ["--scale", "-5"],
        ["--scale", "2.5"],
        ["--scale", "1_0"],
        ["--workers", "0"],
        ["--workers", "-1"],
    ],
)
def test_counts_must_be_positive_integers(repo, tmp_path, capsys, argv):
    err = _refused(["toy", "--out-dir", str(tmp_path), *argv], capsys)
    assert "must be an integer >= 1" in err


@pytest.mark.parametrize(
    "steps, message",
    [
        ("0", "must be an integer >= 1"),
        ("-5", "must be an integer >= 1"),
        ("2.5", "must be an integer >= 1"),
        ("300", "ends before the first gradient step"),
    ],
)
def test_dqn_total_steps_is_checked_while_parsing(tmp_path, capsys, steps, message):
    err = _refused(["dqn", "--total-steps", steps, "--out-dir", str(tmp_path)], capsys)
    assert message in err and "Traceback" not in err


@pytest.mark.parametrize("text", ["1", "300", "50000"])
def test_positive_int_accepts(text):
    assert positive_int(text) == int(text)


@pytest.mark.parametrize("kind", ["parent_is_file", "proc", "sys", "is_file"])
def test_unwritable_out_dir_fails_before_the_first_seed(
    repo, tmp_path, capsys, monkeypatch, kind
):
    (tmp_path / "file").write_text("x")
    out = {
        "parent_is_file": tmp_path / "file" / "sub",
        "proc": Path("/proc/rlbook-out"),
        "sys": Path("/sys/rlbook-out"),
        "is_file": tmp_path / "file",
    }[kind]
    ran = []
    monkeypatch.setattr(ex, "parallel_map", lambda *a, **k: ran.append(1))
    err = _refused(["toy", "--seeds", "0", "--out-dir", str(out)], capsys)
    assert f"--out-dir {out}" in err
    assert not ran


def test_list_prints_every_experiment(capsys):
    with pytest.raises(SystemExit) as err:
        main(["--list"])
    assert err.value.code == 0
    out = capsys.readouterr().out
    for name, exp in ex.EXPERIMENTS.items():
        assert f"{name}: {exp.help}" in out
        assert ", ".join(exp.outputs.values()) in out


# ------------------------------------------------- files replaced together or not
def _interrupt_at(monkeypatch, call: int, exc: type[BaseException]):
    """Make the ``call``-th rename of the swap (1: the journal, 2: the first
    file, ...) raise ``exc``."""
    calls = []
    real = ex._rename

    def rename(src, dst):
        calls.append(dst)
        if len(calls) == call:
            raise exc("interrupted")
        real(src, dst)

    monkeypatch.setattr(ex, "_rename", rename)


@pytest.mark.parametrize(
    ("call", "exc", "new"),
    [
        (1, KeyboardInterrupt, False),  # before the commit point: rolled back
        (2, KeyboardInterrupt, True),  # after it: rolled forward
        (3, KeyboardInterrupt, True),
        (1, OSError, False),
        (2, OSError, True),
    ],
)
def test_interrupted_swap_leaves_a_matching_pair(tmp_path, monkeypatch, call, exc, new):
    old = {"toy_a.csv": pd.DataFrame({"v": [1]}), "toy_b.csv": pd.DataFrame({"v": [1]})}
    ex.replace_files(old, tmp_path, "toy")
    _interrupt_at(monkeypatch, call, exc)
    frames = {k: pd.DataFrame({"v": [2, 2]}) for k in old}
    with pytest.raises(exc):
        ex.replace_files(frames, tmp_path, "toy")
    want = 2 if new else 1
    for name in old:
        assert pd.read_csv(tmp_path / name)["v"].tolist() == [want] * (1 + new)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["toy_a.csv", "toy_b.csv"]


_KILLER = """
import os, signal, sys
import rlbook.experiments as ex
real, calls = ex._rename, []
def rename(src, dst):
    calls.append(dst)
    if len(calls) == int(sys.argv[2]):
        os.kill(os.getpid(), signal.SIGKILL)
    real(src, dst)
ex._rename = rename
sys.exit(ex.main(["cs229", "--seeds", "5", "--workers", "1", "--out-dir", sys.argv[1]]))
"""


@pytest.mark.parametrize("call", [1, 2])
def test_sigkill_between_the_renames_is_completed_or_undone(tmp_path, call):
    out = tmp_path / "out"
    out.mkdir()
    (out / "cs229_seeds.csv").write_text("old seeds\n")
    (out / "cs229_steps.csv").write_text("old steps\n")
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.run(
        [sys.executable, "-c", _KILLER, str(out), str(call)],
        env=env,
        capture_output=True,
        timeout=300,
    )
    assert proc.returncode == -signal.SIGKILL
    hidden = [p.name for p in out.iterdir() if p.name.startswith(".")]
    assert hidden  # the kill left the staging folder (and, after the commit, a journal)
    seeds = ex.read_csv(out / "cs229_seeds.csv", dtype=str)  # recovers first
    steps = pd.read_csv(out / "cs229_steps.csv", dtype=str)
    if call == 1:  # killed before the journal was in place: the old pair
        assert (out / "cs229_steps.csv").read_text() == "old steps\n"
        assert list(seeds.columns) == ["old seeds"]
    else:  # killed after it: the new pair, matching
        assert seeds["seed"].tolist() == ["5"]
        assert set(steps["seed"]) == {"5"}
    assert sorted(p.name for p in out.iterdir()) == [
        "cs229_seeds.csv",
        "cs229_steps.csv",
    ]


def test_next_run_completes_an_interrupted_swap(repo, tmp_path, monkeypatch):
    out = tmp_path / "out"
    _interrupt_at(monkeypatch, 2, SystemExit)  # as a kill: no clean-up ran ...
    monkeypatch.setattr(ex, "recover", lambda out_dir: [])
    with pytest.raises(SystemExit):
        main(["toy", "--seeds", "3", "--workers", "1", "--out-dir", str(out)])
    assert (out / ".toy.journal").exists()
    monkeypatch.undo()  # ... then the next run, any experiment, recovers
    monkeypatch.setitem(ex.EXPERIMENTS, "toy", TOY)
    assert main(["cs229", "--seeds", "4", "--workers", "1", "--out-dir", str(out)]) == 0
    assert pd.read_csv(out / "toy_a.csv")["seed"].tolist() == [3, 3]
    assert pd.read_csv(out / "toy_b.csv")["seed"].tolist() == [3, 3]
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


def test_stale_temporary_files_are_removed(tmp_path):
    (tmp_path / ".cs229_seeds.csv.abc123.tmp").write_text("partial")
    (tmp_path / ".toy.new").mkdir()
    (tmp_path / ".toy.new" / "toy_a.csv").write_text("partial")
    assert ex.recover(tmp_path) == []
    assert list(tmp_path.iterdir()) == []


# ------------------------------------- the real command against a repository copy
def _digest(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def repo_copy(tmp_path_factory):
    root = tmp_path_factory.mktemp("copy") / "rlbook-repo"
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    shutil.copytree(REPO / "rlbook", root / "rlbook", ignore=ignore)
    shutil.copytree(REPO / "data", root / "data")
    (root / "notebooks").mkdir()
    return root


def _command(args, cwd, root):
    env = {**os.environ, "PYTHONPATH": str(root)}
    return subprocess.run(
        [sys.executable, "-m", "rlbook.experiments", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.mark.parametrize(
    ("args", "where"),
    [
        (["cs229", "--seeds", "0-1", "--out-dir", "DATA"], "elsewhere"),
        (["cs229", "--seeds", "0-1", "--out-dir", "../data"], "notebooks"),
        (["cs229", "--seeds", "0-1"], "root"),
        (["cs229-bins", "--variants", "cs229", "--out-dir", "DATA"], "elsewhere"),
        (["dqn", "--total-steps", "3000", "--out-dir", "../data"], "notebooks"),
        (["dqn", "--total-steps", "3000"], "root"),
    ],
)
def test_command_never_replaces_the_committed_data(repo_copy, tmp_path, args, where):
    before = _digest(repo_copy / "data")
    cwd = {"elsewhere": tmp_path, "notebooks": repo_copy / "notebooks"}.get(
        where, repo_copy
    )
    args = [str(repo_copy / "data") if a == "DATA" else a for a in args]
    proc = _command(args, cwd, repo_copy)
    assert proc.returncode == 2, proc.stderr
    assert "would replace those files" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert _digest(repo_copy / "data") == before


def test_command_writes_elsewhere_from_another_folder(repo_copy, tmp_path):
    before = _digest(repo_copy / "data")
    proc = _command(
        ["cs229", "--seeds", "0", "--workers", "1", "--out-dir", "out"],
        tmp_path,
        repo_copy,
    )
    assert proc.returncode == 0, proc.stderr
    assert "wrote 1 rows" in proc.stdout
    committed = pd.read_csv(repo_copy / "data" / "cs229_seeds.csv")
    new = pd.read_csv(tmp_path / "out" / "cs229_seeds.csv")
    pd.testing.assert_frame_equal(new, committed.iloc[:1])  # the same run of seed 0
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "cs229_seeds.csv",
        "cs229_steps.csv",
    ]
    assert _digest(repo_copy / "data") == before
