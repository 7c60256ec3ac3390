"""Tests of the experiments command line and its shared runner (small: two seeds, a
temporary directory)."""

import time

import numpy as np
import pandas as pd
import pytest

import rlbook.experiments as ex
from rlbook._parallel import parallel_map
from rlbook.experiments import main, parse_seeds, write_csv_atomic
from rlbook.experiments.cs229 import CS229_COLUMNS
from rlbook.model_based import run_cs229
from rlbook.stats import moving_average


@pytest.mark.parametrize(
    ("text", "seeds"),
    [("0-3", [0, 1, 2, 3]), ("5", [5]), ("1,4,7", [1, 4, 7]), ("0-1,9", [0, 1, 9])],
)
def test_parse_seeds(text, seeds):
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize("text", ["3-1", "a-b", "", "1,1", "-2"])
def test_parse_seeds_errors(text):
    with pytest.raises(ValueError, match="seeds must"):
        parse_seeds(text)


def test_cs229_is_registered():
    assert "cs229" in ex.EXPERIMENTS
    assert ex.EXPERIMENTS["cs229"].outputs == {
        "seeds": "cs229_seeds.csv",
        "steps": "cs229_steps.csv",
    }
    assert {"cs229-bins", "cs229-errata"} <= set(ex.EXPERIMENTS)


def test_cs229_writes_csv(tmp_path, capsys):
    out = tmp_path / "sub"
    args = ["cs229", "--seeds", "2-3", "--workers", "2", "--out-dir", str(out)]
    assert main(args) == 0
    assert "wrote 2 rows" in capsys.readouterr().out
    rows = pd.read_csv(out / "cs229_seeds.csv")
    assert tuple(rows.columns) == CS229_COLUMNS
    assert rows["seed"].tolist() == [2, 3]
    for _, row in rows.iterrows():
        res = run_cs229(int(row["seed"]))  # independent of the worker processes
        assert int(row["failures"]) == res.num_failures
        assert bool(row["converged"]) == res.converged
        assert int(row["total_steps"]) == res.total_steps
        final = moving_average(res.log_steps, 30)[-1]
        assert float(row["final_smoothed_log_steps"]) == pytest.approx(final, abs=1e-4)
        flat = int(row["flattened_at"])
        assert 30 <= flat <= res.num_failures
        assert int(row["failures_after_flat"]) == res.num_failures - flat
        assert int(row["vi_sweeps_total"]) == int(np.sum(res.vi_sweeps))
        m = moving_average(res.log_steps, 30)
        assert int(row["peak_at"]) == int(np.argmax(m)) + 30


def test_cs229_bins_writes_both_variants(tmp_path, capsys):
    from rlbook.envs.cartpole import StateBins

    args = ["cs229-bins", "--seeds", "2", "--out-dir", str(tmp_path)]
    assert main(args) == 0
    rows = pd.read_csv(tmp_path / "cs229_bins.csv")
    assert rows["variant"].tolist() == ["cs229", "pole_c"]
    assert int(rows["failures"][0]) == run_cs229(2).num_failures
    pole_c = run_cs229(2, bins=StateBins(x=(-0.8, 0.8)))
    assert int(rows["failures"][1]) == pole_c.num_failures


def test_bad_seeds_exit_with_usage_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as err:
        main(["cs229", "--seeds", "x", "--out-dir", str(tmp_path)])
    assert err.value.code == 2
    assert "seeds must" in capsys.readouterr().err


def test_out_dir_that_is_a_file_fails_before_running(tmp_path, capsys, monkeypatch):
    target = tmp_path / "file"
    target.write_text("x")
    ran = []
    monkeypatch.setattr(ex, "parallel_map", lambda *a, **k: ran.append(1))
    with pytest.raises(SystemExit):
        main(["cs229", "--seeds", "0", "--out-dir", str(target)])
    assert "is a file" in capsys.readouterr().err
    assert not ran


def test_write_is_atomic(tmp_path, monkeypatch):
    path = tmp_path / "out.csv"
    write_csv_atomic(pd.DataFrame({"a": [1]}), path)

    def broken(self, *args, **kwargs):
        raise OSError("No space left on device")

    monkeypatch.setattr(pd.DataFrame, "to_csv", broken)
    with pytest.raises(OSError, match="No space"):
        write_csv_atomic(pd.DataFrame({"a": [2, 3]}), path)
    assert path.read_text() == "a\n1\n"  # the old file is intact
    assert [p.name for p in tmp_path.iterdir()] == ["out.csv"]  # no temporary left


def _slow_or_fail(i):
    if i == 0:
        raise RuntimeError("job 0 failed")
    time.sleep(30)
    return i


def test_parallel_map_stops_workers_at_once():
    start = time.perf_counter()
    with pytest.raises(RuntimeError, match="job 0 failed"):
        parallel_map(_slow_or_fail, [{"i": i} for i in range(4)], workers=2)
    assert time.perf_counter() - start < 20  # the sleeping workers were terminated


def test_parallel_map_keeps_order():
    jobs = [{"x": -3}, {"x": 2}, {"x": -1}]
    assert parallel_map(_absolute, jobs, workers=1) == [3, 2, 1]
    assert parallel_map(_absolute, jobs, workers=2) == [3, 2, 1]


def _absolute(x):
    return abs(x)


def test_written_files_are_readable_by_everyone(tmp_path):
    import os
    import stat

    path = tmp_path / "out.csv"
    old = os.umask(0o022)
    try:
        write_csv_atomic(pd.DataFrame({"a": [1]}), path)
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644
