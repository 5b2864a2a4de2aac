"""What the study runner costs over the batch kernel it drives: the ``runner`` section of
``maglev-ftc bench``.

The runner (:mod:`studies.runner`) spreads chunks of scenarios over joblib workers, each chunk
run by the kernel's :func:`~maglev.simulate.simulate_batch` on one thread. Its throughput is
compared with the bare batch kernel on all cores (the core's GIL-free threads) over the same
scenarios, and its scaling from one job to two is measured; goals from issue 6.
"""

from __future__ import annotations

import os
import statistics
import time
from typing import Any

import numpy as np
import psutil

from maglev import Scenario
from maglev.simulate import simulate_batch
from studies.runner import evaluate, resolve_n_jobs

__all__ = ["benchmark"]


def benchmark(n_samples: int = 2000, t_end: float = 15.0, repeats: int = 3) -> dict[str, Any]:
    """Throughput of :func:`studies.runner.evaluate` against the bare batch kernel, and its 2-job/1-job scaling.

    ``kernel_s``: :func:`maglev.simulate.simulate_batch` on all cores (the core's GIL-free threads) of
    the same scenarios; ``runner_s``: :func:`studies.runner.evaluate` with all cores; ``runner_1job_s`` and
    ``runner_2job_s`` for the scaling. Workers are warmed up (compiled kernel loaded) first, so
    the figures are steady-state throughput. Goals from issue 6: ratio >= 0.8, scaling >= 1.8.
    Each figure is the median of ``repeats`` interleaved pairs (kernel, runner; 1 job, 2 jobs),
    with the pairs' spread: a single pair read 1.56 and 2.25 for the same code on this machine.
    ``kernel_scaling_2_over_1`` is the bare kernel's own (1 thread / 2 threads of
    ``simulate_batch``) on the same scenarios in the same rounds: what the machine allowed two
    workers at that moment (on a shared host two cores do not always give twice one), so that
    ``scaling_vs_kernel`` (runner scaling / kernel scaling) is the runner's own share.
    Wall-clock figures need an otherwise idle machine (``load_average_1min`` is reported);
    ``cpu_efficiency`` (kernel CPU seconds / runner CPU seconds, workers included) measures the
    runner's overhead even on a busy one.
    """
    if n_samples < 1 or not t_end > 0 or repeats < 1:
        raise ValueError("benchmark needs n_samples >= 1, t_end > 0 and repeats >= 1")
    base = Scenario().with_updates({"solver.t_end": float(t_end), "fault_left.kind": "abrupt",
                                    "fault_left.time": min(5.0, 0.5 * t_end),
                                    "reference.t_command": min(2.0, 0.2 * t_end)})
    rng = np.random.default_rng(0)
    degrees = rng.uniform(0.2, 1.0, n_samples)
    scs = [base.with_updates({"fault_left.degree": float(d)}) for d in degrees]
    cores = resolve_n_jobs(None)
    # warm-up: compile/load the (plant, law) kernel here and in the loky workers
    simulate_batch(scs[: min(8, n_samples)])
    evaluate(scs[: min(4 * cores, n_samples)], n_jobs=cores, chunk_size=1)

    def kernel_timed(threads=cores):
        t, c = time.perf_counter(), _cpu_seconds()
        simulate_batch(scs, n_threads=threads)
        return time.perf_counter() - t, _cpu_seconds() - c

    def timed(jobs):
        t, c = time.perf_counter(), _cpu_seconds()
        evaluate(scs, n_jobs=jobs)
        return time.perf_counter() - t, _cpu_seconds() - c

    kern, run, one, two, k1, k2 = [], [], [], [], [], []
    for _ in range(repeats):
        kern.append(kernel_timed())
        run.append(timed(cores))
        one.append(timed(1)[0])
        two.append(timed(2)[0] if cores >= 2 else float("nan"))
        k1.append(kernel_timed(1)[0])
        k2.append(kernel_timed(2)[0] if cores >= 2 else float("nan"))
    kernel_s, kernel_cpu = (statistics.median(x) for x in zip(*kern))
    runner_s, runner_cpu = (statistics.median(x) for x in zip(*run))
    throughput = sorted(k[0] / r[0] for k, r in zip(kern, run))
    scaling = sorted(a / b for a, b in zip(one, two))
    kernel_scaling = sorted(a / b for a, b in zip(k1, k2))
    relative = sorted((a / b) / (c / d) for a, b, c, d in zip(one, two, k1, k2))
    traj_s = n_samples * t_end
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return {
        "n_samples": n_samples, "t_end_s": t_end, "cores": cores, "load_average_1min": load,
        "repeats": repeats, "kernel_s": kernel_s, "runner_s": runner_s,
        "kernel_traj_s_per_s": traj_s / kernel_s, "runner_traj_s_per_s": traj_s / runner_s,
        "throughput_ratio": statistics.median(throughput), "throughput_pairs_min_max": [throughput[0], throughput[-1]],
        "throughput_goal": 0.8,
        # CPU seconds (this process and its worker processes): the overhead, independent of
        # how busy the machine is; the wall-clock ratios above are only meaningful when idle
        "kernel_cpu_s": kernel_cpu, "runner_cpu_s": runner_cpu,
        "cpu_efficiency": kernel_cpu / runner_cpu if runner_cpu > 0 else float("nan"),
        "runner_1job_s": statistics.median(one), "runner_2job_s": statistics.median(two),
        "scaling_2_over_1": statistics.median(scaling) if cores >= 2 else float("nan"),
        "scaling_pairs_min_max": [scaling[0], scaling[-1]] if cores >= 2 else None, "scaling_goal": 1.8,
        "kernel_1thread_s": statistics.median(k1), "kernel_2thread_s": statistics.median(k2),
        "kernel_scaling_2_over_1": statistics.median(kernel_scaling) if cores >= 2 else float("nan"),
        "scaling_vs_kernel": statistics.median(relative) if cores >= 2 else float("nan"),
    }


def _cpu_seconds() -> float:
    """CPU time of this process and all its live children (the loky workers)."""
    me = psutil.Process()
    total = sum(me.cpu_times()[:2])
    for child in me.children(recursive=True):
        try:
            total += sum(child.cpu_times()[:2])
        except psutil.Error:
            pass
    return total
