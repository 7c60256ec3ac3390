"""Run independent jobs in worker processes, stopping promptly on Ctrl-C (private).

Used by :func:`rlbook.rollout.train_seeds` and the ``rlbook.experiments`` runner.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Iterable
from typing import Any

from rlbook._validate import check_int

__all__ = ["parallel_map"]


def _call(job: tuple[Callable[..., Any], dict[str, Any]]) -> Any:
    fn, kwargs = job
    return fn(**kwargs)


def parallel_map(
    fn: Callable[..., Any], jobs: Iterable[dict[str, Any]], workers: int = 1
) -> list[Any]:
    """``[fn(**kw) for kw in jobs]``, in order, using ``workers`` processes.

    With ``workers == 1`` everything runs in this process (no pickling, easiest to
    debug). Otherwise ``fn`` must be picklable (a module-level function or a
    ``functools.partial`` of one). On ``KeyboardInterrupt`` or an exception in a
    job, the workers are terminated at once instead of finishing their queue, and
    the exception propagates.
    """
    workers = check_int(workers, "workers", low=1)
    jobs = list(jobs)
    if workers == 1 or len(jobs) <= 1:
        return [fn(**kw) for kw in jobs]
    ctx = mp.get_context("spawn")  # no fork of a process that holds threads/kernels
    pool = ctx.Pool(processes=min(workers, len(jobs)))
    try:
        pending = [pool.apply_async(_call, ((fn, kw),)) for kw in jobs]
        while not all(r.ready() for r in pending):  # short waits: Ctrl-C is seen
            for r in pending:
                if r.ready() and not r.successful():
                    r.get()  # re-raises the job's exception; workers terminated below
            next((r for r in pending if not r.ready()), pending[0]).wait(0.1)
        out = [r.get() for r in pending]
        pool.close()
        return out
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()
