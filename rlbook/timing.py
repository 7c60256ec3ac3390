"""The machine calibration figure printed beside every reported time (benchmarks,
experiments, chapter headers).

Times from two machines are only comparable with each machine's speed beside them.
The course's reference machine (2 cores, like a free hosted notebook) takes about
25 ms for ``python -m timeit "sum(range(1000000))"``; :func:`calibration_ms` measures
the same figure in-process, so a time ``t`` measured where the figure is ``c`` scales
to about ``t * 25 / c`` on the reference machine.
"""

from __future__ import annotations

import timeit

__all__ = ["REFERENCE_MS", "calibration_ms", "calibration_line"]

#: ``sum(range(1000000))`` on the reference machine, idle, in milliseconds
REFERENCE_MS = 25.0


def calibration_ms(repeat: int = 5) -> float:
    """Best of ``repeat`` timings of ``sum(range(1000000))``, in milliseconds (what
    ``python -m timeit "sum(range(1000000))"`` prints as its best loop)."""
    return min(timeit.repeat("sum(range(1000000))", number=5, repeat=repeat)) / 5 * 1e3


def calibration_line() -> str:
    """``'calibration: sum(range(1000000)) = 31.2 ms (reference machine ~25 ms)'``."""
    return (
        f"calibration: sum(range(1000000)) = {calibration_ms():.1f} ms "
        f"(reference machine ~{REFERENCE_MS:.0f} ms)"
    )
