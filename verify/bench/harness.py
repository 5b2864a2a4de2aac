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


#: The host probe: a dependent chain of loads through a random ring of this many int64 entries
#: (32 KiB, inside any L1 data cache), walked this many steps per timing (5-8 ms).
HOST_RING = 4096
HOST_STEPS = 2_000_000


def _host_chain(ring, steps):
    """Follow ``ring`` (each entry the index of the next) for ``steps`` loads, each waiting for the
    one before: the load-to-use latency of the first-level cache, and nothing of this package."""
    j = 0
    for _ in range(steps):
        j = ring[j]
    return j


_HOST = {}


def host_speed(repeats: int = 7) -> dict[str, float]:
    """The host's own speed, independent of this package's code: the median time of one load of
    :func:`_host_chain` [ns], with its repeats' spread.

    Why this loop: on the shared 2-core host the kernel's runs switch, every few seconds, between
    two speeds a factor of about 2 apart (Experiment 1 case 2 at the bench's setting, 30 windows
    of 0.5 s: 0.60-0.71 ms or 1.08-1.25 ms), with no sign in the load average, steal time, system
    time or page faults. This chain read 2.4-3.0 ns in the fast windows and 3.6-4.1 ns in the slow
    ones; a floating-point multiply chain (four logistic maps) 2.0-2.4 against 2.2-2.9 ns, too
    little to tell the two apart. :func:`verify.bench.sections.run_all` reads it before and after
    every section."""
    if "chain" not in _HOST:
        import numba
        import numpy as np

        perm = np.random.default_rng(0).permutation(HOST_RING).astype(np.int64)
        ring = np.empty_like(perm)
        ring[perm] = np.roll(perm, -1)  # one cycle through every entry, in a random order
        _HOST["ring"], _HOST["chain"] = ring, numba.njit(cache=True)(_host_chain)
        _HOST["chain"](ring, 10)
    chain, ring = _HOST["chain"], _HOST["ring"]
    _, times = median_time(lambda: chain(ring, HOST_STEPS), repeats)
    per = sorted(1e9 * t / HOST_STEPS for t in times)
    return {"ns_per_load": statistics.median(per), "fastest": per[0], "slowest": per[-1],
            "steps": HOST_STEPS, "repeats": len(per)}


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


def median_times_interleaved(fns: Mapping[Any, Callable[[], Any]], repeats: int,
                             alternate: bool = False) -> dict[Any, tuple[float, list[float]]]:
    """Median wall time of each function, the repeats interleaved (a, b, a, b, ...) so that a
    change of the machine's load during the measurement falls on all of them alike; with
    ``alternate``, every other round in the reverse order (a, b, b, a, ...), so that none is
    always first after a change. Each list holds one time per round, in round order."""
    times: dict[Any, list[float]] = {k: [] for k in fns}
    order = list(fns.items())
    for r in range(max(1, int(repeats))):
        for k, fn in (reversed(order) if alternate and r % 2 else order):
            t0 = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t0)
    return {k: (statistics.median(v), v) for k, v in times.items()}
