"""Speed of value iteration on a CS229-sized model (163 states, 2 actions).

Prints, as ratios measured in the same run (medians of repeats, so machine noise
cancels):

* one value-iteration sweep of ``rlbook.dp.value_iteration`` (amortized over a fixed
  number of sweeps, and as a single one-sweep call with all its overhead) -- every
  sweep is one ``BellmanModel.optimality_backup``, the backup that ``q_from_v``, the
  Bellman operators and the chapter 8 learner share,
* one bare numpy matrix-vector product of the model, ``P.reshape(S*A, S) @ V``,
* one sweep of a per-state Python loop like the CS229 fragment's ``update_mdp_value``.

Goal: a sweep within 3x of the bare product. Run: ``python benchmarks/bench_dp.py``.
"""

import statistics
import timeit

import numpy as np

from rlbook.dp import value_iteration
from rlbook.mdp import TabularMDP

S, A, GAMMA = 163, 2, 0.995
SWEEPS = 200


def model(seed=0):
    rng = np.random.default_rng(seed)
    P = rng.random((S, A, S)) ** 8  # peaked rows, like a learned cart-pole model
    P /= P.sum(axis=2, keepdims=True)
    R = np.zeros((S, A))
    R[-1] = -1.0
    return TabularMDP(P, R, GAMMA)


def loop_sweep(P, R, V, gamma):
    """The CS229 fragment's in-place sweep, one state at a time (corrected)."""
    for i in range(S):
        sum0 = np.sum(P[i, 0, :] * V)
        sum1 = np.sum(P[i, 1, :] * V)
        V[i] = max(R[i, 0] + gamma * sum0, R[i, 1] + gamma * sum1)
    return V


def median_time(fn, number, repeat=7):
    return statistics.median(timeit.repeat(fn, number=number, repeat=repeat)) / number


def main():
    mdp = model()
    V = np.random.default_rng(1).random(S)
    P2 = mdp.P.reshape(S * A, S)
    bare = median_time(lambda: P2 @ V, 5000)
    amortized = (
        median_time(lambda: value_iteration(mdp, tol=1e-300, max_iter=SWEEPS), 5)
        / SWEEPS
    )
    single = median_time(lambda: value_iteration(mdp, tol=1e-300, max_iter=1), 500)
    loop = median_time(lambda: loop_sweep(mdp.P, mdp.R, V.copy(), GAMMA), 20)
    print(f"model: {S} states x {A} actions, gamma {GAMMA}")
    print("bare product P @ V           1.00 (reference)")
    print(f"value-iteration sweep        {amortized / bare:5.2f} x bare   (goal <= 3)")
    print(f"one-sweep value_iteration()  {single / bare:5.2f} x bare   (overhead in)")
    print(
        f"per-state Python loop sweep  {loop / bare:5.1f} x bare   "
        f"= {loop / amortized:.0f} x our sweep"
    )


if __name__ == "__main__":
    main()
