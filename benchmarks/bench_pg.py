"""Benchmark of chapter 6's learners on CartPole-v1 (issue 10, item 2).

    python benchmarks/bench_pg.py [--seeds 0-4] [--variants reinforce,actor_critic]

For each variant and seed: wall time, the counted steps and the greedy evaluations
of the protocol (:func:`rlbook.evaluation.two_views`: 100 episodes on
``eval_seeds(seed)``, at the early stop and after the full budget), then the
median and the bars (REINFORCE: 5/5 solved, median <= 30 s on the reference machine;
actor-critic: >= 4/5, median <= 60 s). Also:

* env steps to solve beside chapter 5's DQN, read from ``data/dqn_summary.csv`` when
  that file exists;
* where the time goes: a bare ``env.step`` loop (and through
  :class:`rlbook.rollout.FastStep`, as the learners step), acting (sampling the
  softmax policy), and the per-episode update, batched (one ``X^T [w (E - Pi)]``
  product) against the same gradient accumulated step by step in plain numpy, as
  one would write it by hand (and, for reference, through ``grad_log_prob``, which
  checks its inputs on every call);
* BLAS threads (threadpoolctl, when installed): one thread against the default on
  the update's tiny matrices.

Each run trains to the full budget (both views), so its wall time is not what an
early-stopping learner costs: compare learners' times with
``benchmarks/bench_learners.py``, which interleaves them. Times depend on the
machine and its load: the calibration figure
``python -m timeit "sum(range(1000000))"`` (about 25 ms on the 2-core reference
machine) is printed beside them.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import timeit
from pathlib import Path

import gymnasium as gym
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rlbook.experiments import parse_seeds  # noqa: E402
from rlbook.experiments.pg import run_variant  # noqa: E402
from rlbook.pg import (  # noqa: E402
    LinearSoftmaxPolicy,
    PolicyGradientAgent,
    returns_to_go,
)
from rlbook.rollout import FastStep  # noqa: E402
from rlbook.timing import REFERENCE_MS, calibration_ms  # noqa: E402

BARS = {"reinforce": (5, 30.0), "actor_critic": (4, 60.0)}


def per_step_costs(n: int = 20_000) -> dict[str, float]:
    """Microseconds per step: bare env.step, acting, and the update per step of an
    episode, batched and unbatched (a 200-step episode)."""
    env = gym.make("CartPole-v1")
    agent = PolicyGradientAgent(LinearSoftmaxPolicy(4, 2), seed=0)
    pi = agent.policy

    def bare():
        env.reset(seed=0)
        for i in range(n):
            _, _, term, trunc, _ = env.step(i % 2)
            if term or trunc:
                env.reset()

    def fast():  # the same steps past the wrappers, as the learners take them
        f = FastStep(env)
        f.reset(seed=0)
        for i in range(n):
            _, _, term, trunc, _ = f.step(i % 2)
            if term or trunc:
                f.reset()

    out = {"env.step": timeit.timeit(bare, number=1) / n * 1e6}
    out["FastStep(env).step"] = timeit.timeit(fast, number=1) / n * 1e6
    obs, _ = env.reset(seed=0)
    out["choose_action"] = (
        timeit.timeit(lambda: agent.choose_action(obs), number=n) / n * 1e6
    )
    rng = np.random.default_rng(0)
    T = 200
    X = rng.normal(size=(T, 4))
    acts = rng.integers(2, size=T)
    w = returns_to_go(np.ones(T), 0.99)
    reps = 200
    batched = timeit.timeit(lambda: pi.grad_log_prob(X, acts, w), number=reps)

    def looped():
        # what one writes by hand step by step: no input checks, plain numpy
        W, b = pi.params["W"], pi.params["b"]
        gW, gb = np.zeros_like(W), np.zeros_like(b)
        for t in range(T):
            z = X[t] @ W + b
            p = np.exp(z - z.max())
            d = -p / p.sum()
            d[acts[t]] += 1.0
            d *= w[t]
            gW += np.outer(X[t], d)
            gb += d
        return {"W": gW, "b": gb}

    def looped_checked():
        # the same through the public method, which checks its inputs every call
        g = {k: np.zeros_like(p) for k, p in pi.params.items()}
        for t in range(T):
            gt = pi.grad_log_prob(X[t], acts[t], w[t : t + 1])
            for k in g:
                g[k] += gt[k]
        return g

    want = pi.grad_log_prob(X, acts, w)
    for f in (looped, looped_checked):  # all three compute the same gradient
        got = f()
        assert all(np.allclose(got[k], want[k], rtol=1e-10, atol=1e-10) for k in want)
    loops = max(1, reps // 20)
    loop = timeit.timeit(looped, number=loops) / loops * reps
    checked = timeit.timeit(looped_checked, number=loops) / loops * reps
    out["update (batched)"] = batched / reps / T * 1e6
    out["update (step by step)"] = loop / reps / T * 1e6
    out["update (step by step, checked)"] = checked / reps / T * 1e6
    return out


def blas_threads() -> str:
    try:
        from threadpoolctl import threadpool_info, threadpool_limits
    except ImportError:
        return "threadpoolctl not installed: BLAS threads not measured"
    pi = LinearSoftmaxPolicy(4, 2)
    rng = np.random.default_rng(0)
    X, a, w = rng.normal(size=(500, 4)), rng.integers(2, size=500), rng.normal(size=500)
    info = threadpool_info()
    n = max((i.get("num_threads", 1) for i in info), default=1)
    t_default = min(timeit.repeat(lambda: pi.grad_log_prob(X, a, w), number=500))
    with threadpool_limits(limits=1):
        t_one = min(timeit.repeat(lambda: pi.grad_log_prob(X, a, w), number=500))
    return (
        f"BLAS threads: default {n} -> {t_default / 500 * 1e6:.1f} us per "
        f"500-step update, 1 thread -> {t_one / 500 * 1e6:.1f} us "
        f"(ratio {t_default / t_one:.2f})"
    )


def dqn_steps() -> dict[int, tuple[int, float, bool]] | None:
    path = ROOT / "data" / "dqn_summary.csv"
    if not path.exists():
        return None
    import pandas as pd

    df = pd.read_csv(path)
    if "variant" in df:
        names = list(dict.fromkeys(df["variant"]))
        # chapter 5's defaults are the variant "double_dqn"
        default = next((v for v in ("double_dqn", "default") if v in names), names[0])
        df = df[df["variant"] == default]
    return {
        int(r.seed): (int(r.total_env_steps), bool(r.solved_stop))
        for r in df.itertuples()
    }


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="0-4")
    ap.add_argument("--variants", default="reinforce,actor_critic")
    args = ap.parse_args()
    seeds = parse_seeds(args.seeds)
    cal = calibration_ms()
    print(f"calibration: sum(range(1000000)) = {cal:.1f} ms (reference ~25 ms)")
    results = {}
    for variant in args.variants.split(","):
        rows = []
        print(f"\n{variant}")
        print(" seed   wall_s  env_steps  total_steps  eval(100)  solved")
        for s in seeds:
            start = time.perf_counter()
            row, _ = run_variant(variant, s)
            row["wall_s"] = time.perf_counter() - start
            rows.append(row)
            print(
                f"{s:5d} {row['wall_s']:8.2f} {row['env_steps']:10d} "
                f"{row['total_env_steps']:12d} {row['stop_eval_return']:10.1f}  "
                f"{row['solved_stop']}",
                flush=True,
            )
        solved = sum(r["solved_stop"] for r in rows)
        med = statistics.median(r["wall_s"] for r in rows)
        med_steps = statistics.median(r["total_env_steps"] for r in rows)
        line = (
            f"  solved {solved}/{len(rows)}, median {med:.2f} s, {med_steps:.0f} steps"
        )
        if variant in BARS:
            need, limit = BARS[variant]
            scaled = med * REFERENCE_MS / cal
            line += (
                f"; bar {need}/5 and <= {limit:.0f} s on the reference machine "
                f"(this median scaled by 25/{cal:.0f} ms: {scaled:.2f} s)"
            )
        print(line)
        results[variant] = rows
    dqn = dqn_steps()
    print("\ntotal env steps (training + checks + evaluation) at the early stop:")
    if dqn is None:
        print("  data/dqn_summary.csv not found: no DQN column")
    header = " seed" + "".join(f"{v:>16s}" for v in results) + ("   dqn" if dqn else "")
    print(header)
    for i, s in enumerate(seeds):
        cells = "".join(f"{results[v][i]['total_env_steps']:16d}" for v in results)
        extra = f"{dqn[s][0]:8d}" if dqn and s in dqn else ""
        print(f"{s:5d}{cells}{extra}")
    print("\nper-step costs (us):")
    for k, v in per_step_costs().items():
        print(f"  {k:32s} {v:8.2f}")
    print(blas_threads())
    print(f"calibration again: {calibration_ms():.1f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
