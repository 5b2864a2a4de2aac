"""The bench's timing harness: medians of repeats, interleaved where two things are compared,
with the machine's load recorded beside them.

The machines are shared and noisy: a single timing says little, and two timed one after the
other can fall in different minutes of the machine. So every figure of ``maglev-ftc bench`` is a
median of repeats; where a ratio is reported, the repeats of its two sides are interleaved
(a, b, a, b, ...) so that a change of load falls on both alike; and the load average is written
next to each section.
"""

from __future__ import annotations

import math
import os
import statistics
import time
from typing import Any, Callable, Mapping

__all__ = ["machine_load", "load_average", "host_speed", "median_time", "median_times_interleaved"]


def machine_load() -> list[float] | None:
    """The 1-, 5- and 15-minute load averages (None where the OS has none)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except (AttributeError, OSError):
        return None


#: The host probe's iterations per timing (about 20 ms at 2.5 ns each).
HOST_ITERATIONS = 8_000_000


def _host_loop(n):
    """Four logistic maps x <- r x (1 - x), interleaved: floating-point multiplies and adds in
    independent chains, like a vector field's; nothing here depends on this package's code."""
    a, b, c, d = 0.1, 0.2, 0.3, 0.4
    for _ in range(n):
        a = 3.9 * a * (1.0 - a)
        b = 3.8 * b * (1.0 - b)
        c = 3.7 * c * (1.0 - c)
        d = 3.6 * d * (1.0 - d)
    return a + b + c + d


_HOST_LOOP = None


def host_speed(repeats: int = 7) -> dict[str, float]:
    """The host's own speed, independent of this package's code: the median time of a fixed
    compiled loop (:func:`_host_loop`), ns per iteration, and its repeats' spread. The bench
    measures it at its start and at its end, so that a reader can tell a slower machine from
    slower code: a shared host was seen to run the same kernel at half speed within the hour,
    with no sign of it in the load average."""
    global _HOST_LOOP
    if _HOST_LOOP is None:
        import numba

        _HOST_LOOP = numba.njit(cache=True)(_host_loop)
        _HOST_LOOP(10)
    _, times = median_time(lambda: _HOST_LOOP(HOST_ITERATIONS), repeats)
    per = sorted(1e9 * t / HOST_ITERATIONS for t in times)
    return {"ns_per_iteration": statistics.median(per), "fastest": per[0], "slowest": per[-1],
            "iterations": HOST_ITERATIONS, "repeats": len(per)}


def load_average() -> float:
    """The 1-minute load average (nan where the OS has none)."""
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan


def median_time(fn: Callable[[], Any], repeats: int) -> tuple[float, list[float]]:
    """The median wall time of ``repeats`` calls of ``fn`` (at least one), and every time."""
    times = []
    for _ in range(max(1, int(repeats))):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def median_times_interleaved(fns: Mapping[Any, Callable[[], Any]], repeats: int) -> dict[Any, tuple[float, list[float]]]:
    """Median wall time of each function, the repeats interleaved (a, b, a, b, ...) so that a
    change of the machine's load during the measurement falls on all of them alike."""
    times: dict[Any, list[float]] = {k: [] for k in fns}
    for _ in range(max(1, int(repeats))):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t0)
    return {k: (statistics.median(v), v) for k, v in times.items()}
