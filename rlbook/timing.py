"""The machine calibration figure printed beside every reported time (benchmarks,
experiments, chapter headers).

Times from two machines are only comparable with each machine's speed beside them.
The course's reference machine (2 cores, like a free hosted notebook) takes about
25 ms for ``python -m timeit "sum(range(1000000))"``; :func:`calibration_ms` measures
the same figure in-process, so a time ``t`` measured where the figure is ``c`` scales
to about ``t * 25 / c`` on the reference machine.

:func:`numpy_calibration_ms` is a second, numpy-bound workload (the shapes of the
course's DQN network) that benchmarks may print beside the headline figure as a
cross-check; it has no reference value of its own and does not replace
:func:`calibration_ms` in any scaling.
"""

from __future__ import annotations

import timeit

import numpy as np

__all__ = [
    "REFERENCE_MS",
    "calibration_ms",
    "calibration_samples_ms",
    "calibration_line",
    "numpy_calibration_ms",
    "numpy_calibration_samples_ms",
]

#: ``sum(range(1000000))`` on the reference machine, idle, in milliseconds
REFERENCE_MS = 25.0


def calibration_ms(repeat: int = 5) -> float:
    """Best of ``repeat`` timings of ``sum(range(1000000))``, in milliseconds (what
    ``python -m timeit "sum(range(1000000))"`` prints as its best loop)."""
    return min(calibration_samples_ms(repeat))


def calibration_samples_ms(repeat: int = 5) -> list[float]:
    """The ``repeat`` timings behind :func:`calibration_ms` (each the mean of 5
    loops of ``sum(range(1000000))``), in milliseconds, in the order taken."""
    if not isinstance(repeat, int) or repeat < 1:
        raise ValueError(f"repeat must be a positive int, got {repeat!r}")
    times = timeit.repeat("sum(range(1000000))", number=5, repeat=repeat)
    return [t / 5 * 1e3 for t in times]


def numpy_calibration_ms(repeat: int = 5) -> float:
    """Best of ``repeat`` timings of a small numpy loop, in milliseconds
    (:func:`numpy_calibration_samples_ms`)."""
    return min(numpy_calibration_samples_ms(repeat))


def numpy_calibration_samples_ms(repeat: int = 5) -> list[float]:
    """``repeat`` timings of a small numpy loop, in milliseconds.

    The loop runs 200 steps of :math:`x \\leftarrow 0.01\\,\\max(xW, 0) + a` with
    float32 ``x``, ``W`` and ``a`` of shape ``(64, 64)``: a matmul, a ReLU and an
    elementwise update, the work of one hidden layer of the course's DQN on a
    batch of 64. It is a cross-check beside :func:`calibration_ms` (pure Python),
    not a replacement: notebooks are numpy work plus interpreter work.

    Parameters
    ----------
    repeat : int
        Timings to take (each is the mean of 5 loops).

    Returns
    -------
    list of float, length ``repeat``
        Milliseconds per loop of 200 steps, in the order taken.

    Examples
    --------
    >>> samples = numpy_calibration_samples_ms(repeat=2)
    >>> len(samples), min(samples) > 0.0
    (2, True)
    """
    if not isinstance(repeat, int) or repeat < 1:
        raise ValueError(f"repeat must be a positive int, got {repeat!r}")
    rng = np.random.default_rng(0)
    a = rng.standard_normal((64, 64)).astype(np.float32)
    w = (rng.standard_normal((64, 64)) / 8).astype(np.float32)
    step = np.float32(0.01)

    def loop() -> float:
        x = a
        for _ in range(200):
            y = x @ w
            np.maximum(y, 0.0, out=y)
            x = y * step + a
        return float(x[0, 0])

    return [t / 5 * 1e3 for t in timeit.repeat(loop, number=5, repeat=repeat)]


def calibration_line() -> str:
    """``'calibration: sum(range(1000000)) = 31.2 ms (reference machine ~25 ms)'``."""
    return (
        f"calibration: sum(range(1000000)) = {calibration_ms():.1f} ms "
        f"(reference machine ~{REFERENCE_MS:.0f} ms)"
    )
