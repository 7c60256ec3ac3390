"""Speed of the CS229 learner against loop-style code like the assignment's.

Run from the repository root: ``python benchmarks/bench_cs229.py [--repeats N]``.

1. Value iteration on one learned model (seed 0's final counts), same tolerance 0.01,
   gamma 0.995, same warm start: ``rlbook.model_based.update_mdp_value`` against a
   corrected per-state loop shaped like the assignment's (synchronous, so both give
   the same values; the assignment's in-place variant is timed too, for reference),
   and against ``rlbook.dp.value_iteration`` on a ``TabularMDP`` built from the model.
2. A whole run: ``run_cs229(seed)`` against the same learner
   (``cs229_main_loop``) driven by loop-style versions of the five functions.

Ratios are of medians over repeats measured in this run. Goals: value iteration
>= 25x faster than the loop, a full run <= 2 s.

``--out data/cs229_timing.csv`` also writes the loop-vs-vectorized table that
chapter 8 shows (with the calibration figure of the machine that measured it).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import pandas as pd

from rlbook.dp import value_iteration
from rlbook.mdp import TabularMDP
from rlbook.model_based import (
    TIE_TOLERANCE,
    cs229_main_loop,
    initialize_mdp_data,
    run_cs229,
    update_mdp_transition_counts_reward_counts,
    update_mdp_value,
)
from rlbook.timing import calibration_line, calibration_ms


# ------------------------------------------------------- loop-style baseline
def loop_choose_action(state, mdp_data, rng):
    P, V = mdp_data["transition_probs"], mdp_data["value"]
    pi0 = np.sum(P[state, :, 0] * V)
    pi1 = np.sum(P[state, :, 1] * V)
    if abs(pi0 - pi1) <= TIE_TOLERANCE:
        return 0 if rng.random() < 0.5 else 1
    return 0 if pi0 > pi1 else 1


def loop_update_probs(mdp_data):
    """The assignment's triple loop with its errors corrected."""
    counts = mdp_data["transition_counts"]
    n = counts.shape[0]
    for i in range(n):
        for j in range(2):
            denom = np.sum(counts[i, :, j])
            if denom == 0:
                continue
            for k in range(n):
                mdp_data["transition_probs"][i, k, j] = counts[i, k, j] / denom
        if mdp_data["reward_counts"][i, 1] > 0:
            mdp_data["reward"][i] = (
                -mdp_data["reward_counts"][i, 0] / mdp_data["reward_counts"][i, 1]
            )


def loop_update_value(mdp_data, tolerance, gamma, in_place=False):
    """Per-state value iteration; synchronous unless ``in_place`` (Gauss-Seidel)."""
    P, R = mdp_data["transition_probs"], mdp_data["reward"]
    V = mdp_data["value"]
    sweeps = 0
    while True:
        sweeps += 1
        old = V.copy()
        source = V if in_place else old
        for i in range(V.size):
            sum0 = np.sum(P[i, :, 0] * source)
            sum1 = np.sum(P[i, :, 1] * source)
            V[i] = max(R[i] + gamma * sum0, R[i] + gamma * sum1)
        if np.max(np.abs(V - old)) < tolerance:
            return sweeps == 1


def dp_update_value(mdp_data, tolerance, gamma):
    """The same step through rlbook.dp (a TabularMDP built per call)."""
    P = mdp_data["transition_probs"].transpose(0, 2, 1)
    R = np.repeat(mdp_data["reward"][:, None], 2, axis=1)
    res = value_iteration(TabularMDP(P, R, gamma), tol=tolerance, V0=mdp_data["value"])
    mdp_data["value"][:] = res.V
    return res.iterations == 1


# --------------------------------------------------------------- timing
def median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None, help="write the timing table here")
    args = parser.parse_args()
    r = args.repeats
    calibration_start = calibration_ms()
    print(calibration_line())

    learned = run_cs229(args.seed)
    start = initialize_mdp_data(learned.value.size, np.random.default_rng(1))["value"]

    def fresh():
        d = learned.mdp_data()
        d["value"][:] = start  # far from the fixed point: many sweeps
        return d

    def vi(fn, **kw):
        d = fresh()
        fn(d, 0.01, 0.995, **kw)
        return d["value"]

    t_ours, v_ours = median_time(lambda: vi(update_mdp_value), 3 * r)
    t_loop, v_loop = median_time(lambda: vi(loop_update_value), r)
    t_gs, _ = median_time(lambda: vi(loop_update_value, in_place=True), r)
    t_dp, v_dp = median_time(lambda: vi(dp_update_value), 3 * r)
    assert np.allclose(v_ours, v_loop, rtol=0, atol=1e-10)
    assert np.allclose(v_ours, v_dp, rtol=0, atol=1e-10)
    print(f"value iteration on seed {args.seed}'s learned model, tol 0.01, gamma 0.995")
    print(f"  rlbook.model_based (vectorized) {1e3 * t_ours:9.2f} ms")
    print(f"  rlbook.dp.value_iteration       {1e3 * t_dp:9.2f} ms")
    print(
        f"  per-state loop, synchronous     {1e3 * t_loop:9.2f} ms"
        f"   ratio {t_loop / t_ours:6.1f}x (goal >= 25x)"
    )
    print(
        f"  per-state loop, in place (seed) {1e3 * t_gs:9.2f} ms"
        f"   ratio {t_gs / t_ours:6.1f}x"
    )

    t_fast, fast = median_time(lambda: run_cs229(args.seed), r)
    t_slow, slow = median_time(
        lambda: cs229_main_loop(
            args.seed,
            choose=loop_choose_action,
            update_counts=update_mdp_transition_counts_reward_counts,
            update_model=loop_update_probs,
            update_value=loop_update_value,
        ),
        max(1, r // 2),
    )
    t_dp_run, _ = median_time(
        lambda: cs229_main_loop(args.seed, update_value=dp_update_value), max(1, r // 2)
    )
    same = np.array_equal(fast.steps_to_failure, slow.steps_to_failure)
    print(
        f"whole run, seed {args.seed}: {fast.num_failures} failures, "
        f"{fast.total_steps} steps (loop-style run identical: {same})"
    )
    print(f"  run_cs229                        {t_fast:7.3f} s (goal <= 2 s)")
    print(f"  assignment loop, rlbook.dp VI    {t_dp_run:7.3f} s")
    print(
        f"  assignment loop, loop-style fns  {t_slow:7.3f} s"
        f"   ratio {t_slow / t_fast:6.1f}x"
    )
    if args.out:
        rows = [
            ("value iteration, one learned model", "per-state loop", t_loop),
            ("value iteration, one learned model", "vectorized (rlbook)", t_ours),
            ("whole run, seed 0", "loop-style functions", t_slow),
            ("whole run, seed 0", "run_cs229 (rlbook)", t_fast),
        ]
        table = pd.DataFrame(rows, columns=["task", "implementation", "seconds"])
        table["seconds"] = table["seconds"].map("{:.4f}".format)
        # the load of a shared machine changes during the run: both ends
        table["calibration_ms_start"] = f"{calibration_start:.1f}"
        table["calibration_ms_end"] = f"{calibration_ms():.1f}"
        table["identical"] = same
        table.to_csv(args.out, index=False)
        print(f"wrote {args.out}")
    worst = max(range(32), key=lambda s: run_cs229(s).total_steps)
    t_worst, res = median_time(lambda: run_cs229(worst), r)
    print(
        f"  run_cs229, longest of seeds 0-31 (seed {worst}, {res.total_steps} steps)"
        f" {t_worst:7.3f} s"
    )


if __name__ == "__main__":
    main()
