"""Chapters 5, 6 and 7's learners before and after a change, interleaved (issue 19).

    python benchmarks/bench_pg_checks.py --before DIR [--seeds 0-2]
        [--variants reinforce,actor_critic,dqn,ppo] [--repeats 1]

``DIR`` is another checkout of the project (for instance ``git worktree add DIR
<commit>``). For every repeat, seed and variant the default learner
(``train_reinforce`` / ``train_actor_critic`` / ``train_dqn`` / ``train_ppo`` on
CartPole-v1 with its early-stop checks, as a reader calls it) runs once with
``DIR``'s code and once with this checkout's, each in a fresh process, the two
alternating which goes first. Each run reports its wall time (and the process's
CPU time, less sensitive to other processes' load), the time spent in its
early-stop checks (:func:`rlbook.evaluation.solved_check`), its counted steps and a
digest of its history (without the seconds: ``time_s``, ``wall_s``): the digests
must agree, since the change may make the learners faster but must not change a
single result.

Printed: one row per run, then per variant the median wall time before and after,
their ratio and the checks' share of the wall time. Absolute seconds depend on the
machine and its load: the calibration ``python -m timeit "sum(range(1000000))"``
(about 25 ms on the 2-core reference machine) is printed before and after.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rlbook.experiments import parse_seeds  # noqa: E402
from rlbook.timing import calibration_ms  # noqa: E402

#: variant -> (module, training function)
TRAIN = {
    "reinforce": ("rlbook.pg", "train_reinforce"),
    "actor_critic": ("rlbook.pg", "train_actor_critic"),
    "dqn": ("rlbook.dqn", "train_dqn"),
    "ppo": ("rlbook.ppo", "train_ppo"),
}

CHILD = r"""
import hashlib, importlib, json, sys, time
import gymnasium as gym
import pandas as pd
pg = importlib.import_module(sys.argv[1])

spent = [0.0, 0.0]
inner = pg.solved_check

def timed(*args, **kwargs):
    start, cpu = time.perf_counter(), time.process_time()
    try:
        return inner(*args, **kwargs)
    finally:
        spent[0] += time.perf_counter() - start
        spent[1] += time.process_time() - cpu

pg.solved_check = timed
train, seed = getattr(pg, sys.argv[2]), int(sys.argv[3])
env = gym.make("CartPole-v1")
start, cpu = time.perf_counter(), time.process_time()
run = train(env, seed=seed)
wall, cpu = time.perf_counter() - start, time.process_time() - cpu
h = run.history.drop(columns="time_s", errors="ignore")  # seconds differ
raw = pd.util.hash_pandas_object(h, index=True).values.tobytes()
raw += repr(sorted(i for i in run.history.attrs.items() if i[0] != "wall_s")).encode()
print(json.dumps({
    "wall_s": wall, "cpu_s": cpu, "check_s": spent[0], "check_cpu_s": spent[1],
    "env_steps": int(run.history.attrs["env_steps"]),
    "eval_steps": int(run.history.attrs["eval_steps"]),
    "digest": hashlib.sha256(raw).hexdigest()[:16],
}))
"""


def run_one(code_dir: Path, variant: str, seed: int) -> dict:
    """One training run in a fresh process importing rlbook from ``code_dir``."""
    # one BLAS thread unless asked otherwise, as chapters 5 and 7 run their learners
    env = {"OPENBLAS_NUM_THREADS": "1", **os.environ, "PYTHONPATH": str(code_dir)}
    out = subprocess.run(
        [sys.executable, "-c", CHILD, *TRAIN[variant], str(seed)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        cwd=code_dir,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--before", required=True, type=Path)
    ap.add_argument("--seeds", default="0-2")
    ap.add_argument("--variants", default="reinforce,actor_critic")
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    before = args.before.resolve()
    if not (before / "rlbook" / "pg.py").exists():
        raise SystemExit(f"--before must be a checkout of the project, got {before}")
    seeds, variants = parse_seeds(args.seeds), args.variants.split(",")
    unknown = sorted(set(variants) - set(TRAIN))
    if unknown:
        raise SystemExit(f"--variants: unknown {unknown}; choose from {sorted(TRAIN)}")
    print(f"calibration: sum(range(1000000)) = {calibration_ms():.1f} ms")
    print(
        "variant       seed  code    wall_s   cpu_s  check_s  cpu share  env_steps"
        "  eval_steps"
    )
    rows = []
    for rep in range(args.repeats):
        for si, seed in enumerate(seeds):
            for vi, variant in enumerate(variants):
                # each variant's runs alternate which code goes first (a counter
                # over all runs would fix the order per variant for an even count)
                k = rep * len(seeds) + si + vi
                order = [("before", before), ("after", ROOT)]
                for tag, code in order if k % 2 == 0 else order[::-1]:
                    r = run_one(code, variant, seed)
                    r.update(variant=variant, seed=seed, code=tag)
                    rows.append(r)
                    print(
                        f"{variant:13s} {seed:4d}  {tag:6s} {r['wall_s']:7.2f} "
                        f"{r['cpu_s']:7.2f} {r['check_s']:8.2f} "
                        f"{r['check_cpu_s'] / r['cpu_s']:6.1%} "
                        f"{r['env_steps']:10d} {r['eval_steps']:11d}",
                        flush=True,
                    )
    same = True
    for variant in variants:
        for seed in seeds:
            digests = {
                r["digest"]
                for r in rows
                if (r["variant"], r["seed"]) == (variant, seed)
            }
            same &= len(digests) == 1
    print(f"\nhistories identical before and after: {same}")
    for variant in variants:
        med = {}
        for tag in ("before", "after"):
            mine = [r for r in rows if r["variant"] == variant and r["code"] == tag]
            med[tag] = (
                statistics.median(r["wall_s"] for r in mine),
                statistics.median(r["cpu_s"] for r in mine),
                sum(r["check_s"] for r in mine) / sum(r["wall_s"] for r in mine),
                sum(r["check_cpu_s"] for r in mine) / sum(r["cpu_s"] for r in mine),
            )
        (b, b_cpu, b_sh, b_csh), (a, a_cpu, a_sh, a_csh) = med["before"], med["after"]
        print(
            f"{variant}: median wall {b:.2f} s -> {a:.2f} s (x{b / a:.2f}), CPU "
            f"{b_cpu:.2f} s -> {a_cpu:.2f} s (x{b_cpu / a_cpu:.2f}); the checks' "
            f"share of the wall time {b_sh:.0%} -> {a_sh:.0%}, of the CPU time "
            f"{b_csh:.0%} -> {a_csh:.0%}"
        )
    print(f"calibration again: {calibration_ms():.1f} ms")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
