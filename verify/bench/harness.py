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

__all__ = ["machine_load", "load_average", "median_time", "median_times_interleaved"]


def machine_load() -> list[float] | None:
    """The 1-, 5- and 15-minute load averages (None where the OS has none)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except (AttributeError, OSError):
        return None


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
