"""Wall time of chapters 5, 6 and 7's learners, measured in one interleaved run.

    python benchmarks/bench_learners.py [--seeds 0-2] [--out data/bench_learners.csv]

Times taken in different runs, on a machine whose load changes, cannot be compared
(one calibration per run does not correct a load that swings within it). So this
benchmark times every learner in the same run, interleaved (seed 0 of each learner,
then seed 1 of each, ...), and measures the calibration figure
``sum(range(1000000))`` (about 25 ms on the reference machine) right before and
right after each training run. A run whose two calibrations differ by more than 20%
is flagged: the load changed while it ran, and its time is not comparable.

Each learner trains with its defaults (early stop on: a check of 100 greedy
episodes with mean return >= 475), exactly what a chapter runs. The table has, per
run: the seconds, both calibrations, the flag, the seconds scaled to the reference
machine (``seconds * 25 / mean calibration``), and the counted steps
(``env_steps``, ``eval_steps``, ``total_env_steps``). The summary per learner uses
the unflagged runs only. ``--out`` writes the table as CSV (the committed
``data/bench_learners.csv``, which chapters 6 and 9 quote).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import gymnasium as gym
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rlbook.dqn import train_dqn  # noqa: E402
from rlbook.experiments import parse_seeds, write_csv_atomic  # noqa: E402
from rlbook.pg import train_actor_critic, train_reinforce  # noqa: E402
from rlbook.ppo import train_ppo  # noqa: E402
from rlbook.timing import REFERENCE_MS, calibration_ms  # noqa: E402

#: learner -> how to train it with its defaults on CartPole-v1
LEARNERS = {
    "dqn (Double DQN)": lambda seed: train_dqn(gym.make("CartPole-v1"), seed=seed),
    "reinforce": lambda seed: train_reinforce(gym.make("CartPole-v1"), seed=seed),
    "actor_critic": lambda seed: train_actor_critic(gym.make("CartPole-v1"), seed=seed),
    "ppo": lambda seed: train_ppo(gym.make("CartPole-v1"), seed=seed),
}
#: a run whose calibration moved by more than this fraction is flagged
MAX_DRIFT = 0.20
COLUMNS = (
    "learner",
    "seed",
    "wall_s",
    "calibration_before_ms",
    "calibration_after_ms",
    "flagged",
    "reference_s",
    "env_steps",
    "eval_steps",
    "total_env_steps",
)


def time_one(name: str, seed: int) -> dict:
    """Train ``name`` with ``seed`` between two calibrations."""
    before = calibration_ms()
    start = time.perf_counter()
    run = LEARNERS[name](seed)
    wall = time.perf_counter() - start
    after = calibration_ms()
    a = run.history.attrs
    drift = abs(after - before) / min(after, before)
    return {
        "learner": name,
        "seed": seed,
        "wall_s": round(wall, 2),
        "calibration_before_ms": round(before, 1),
        "calibration_after_ms": round(after, 1),
        "flagged": bool(drift > MAX_DRIFT),
        "reference_s": round(wall * REFERENCE_MS / ((before + after) / 2), 2),
        "env_steps": int(a["env_steps"]),
        "eval_steps": int(a["eval_steps"]),
        "total_env_steps": int(a["total_env_steps"]),
    }


def summary(table: pd.DataFrame) -> str:
    lines = []
    for name, g in table.groupby("learner", sort=False):
        ok = g[~g["flagged"]]
        if ok.empty:
            lines.append(f"{name}: every run flagged, no comparable time")
            continue
        lines.append(
            f"{name}: median {statistics.median(ok['wall_s']):.1f} s here, "
            f"{statistics.median(ok['reference_s']):.1f} s on the reference "
            f"machine ({len(ok)}/{len(g)} runs unflagged)"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0-2")
    ap.add_argument("--learners", default=",".join(LEARNERS))
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    names = [n.strip() for n in args.learners.split(",")]
    unknown = [n for n in names if n not in LEARNERS]
    if unknown:
        ap.error(f"--learners must be names from {', '.join(LEARNERS)}: {unknown}")
    rows = []
    for seed in parse_seeds(args.seeds):
        for name in names:  # interleaved: every learner meets the same load
            rows.append(time_one(name, seed))
            r = rows[-1]
            print(
                f"{name:18s} seed {seed}: {r['wall_s']:7.2f} s, calibration "
                f"{r['calibration_before_ms']:.1f} -> {r['calibration_after_ms']:.1f}"
                f" ms{'  FLAGGED' if r['flagged'] else ''}",
                flush=True,
            )
    table = pd.DataFrame(rows, columns=COLUMNS)
    print(summary(table))
    if args.out is not None:
        write_csv_atomic(table, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
