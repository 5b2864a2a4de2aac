"""What the kernel's compiled STL monitors cost: the ``stl`` section of ``maglev-ftc bench``.

A metrics-only Monte Carlo batch is timed with and without the monitors of the claims' formulas
(:mod:`verify.requirements`, compiled by :class:`verify.stl.Monitors`), on the integrator's
accepted points and on a uniform grid; RTAMT's own offline evaluation of the same formulas on
the recorded trace is timed beside it, for reference (docs/verify-stl.md, "What the monitors
cost").
"""

from __future__ import annotations

import statistics
import time
from typing import Any, Iterable, Mapping

import numpy as np

from maglev.errors import UsageError
from maglev.experiments import experiment
from maglev.simulate import default_threads, simulate_batch

from ..requirements import space_formulas
from ..stl_compiler import Monitors
from ..stl_rtamt import _import_rtamt, record, rtamt_robustness, trace

__all__ = ["measure_monitor_cost"]


def measure_monitor_cost(formulas: Mapping[str, str] | None = None, n: int = 600, t_end: float = 15.0,
                         repeats: int = 3, threads: int | None = None, rtamt_runs: int = 3,
                         grids: Iterable[float | None] = (None, 1e-3)) -> dict[str, Any]:
    """The cost of the compiled monitors, for ``maglev-ftc bench``: the throughput of a
    metrics-only Monte Carlo batch (``n`` Experiment 1 case 2 variants, fault degree 0.3-1, as
    the bench's batch figure runs it) without monitors and with the monitors of ``formulas``
    (default: every claim formula over the theorem space) on each trace in ``grids`` (None: the
    integrator's accepted points, the default; a number: a uniform grid of that step), medians of
    ``repeats`` interleaved runs; and, for reference, RTAMT's own cost per trajectory (its
    offline evaluation of the same formulas on the recorded trace, median of ``rtamt_runs``).
    Nothing is asserted; ratios are what to read on a shared machine."""
    if formulas is None:
        formulas = space_formulas("theorem")
    mons = Monitors(formulas)
    grids = list(grids)
    threads = threads or default_threads()
    base = experiment(1, 2).with_updates({"solver.t_end": t_end})
    degrees = np.linspace(0.3, 1.0, n)
    batches = {g: [base.with_updates({"fault_left.degree": float(d), "solver.monitor_dt": g}) for d in degrees]
               for g in grids}
    plain = [base.with_updates({"fault_left.degree": float(d)}) for d in degrees]
    simulate_batch(plain[:2], n_threads=threads)
    samples = {}
    for g, scs in batches.items():
        samples[g] = simulate_batch(scs[:1], n_threads=threads, monitors=mons)[0]["stl_samples"]
    t_off: list[float] = []
    t_on: dict = {g: [] for g in grids}
    for _ in range(repeats):
        t0 = time.perf_counter()
        simulate_batch(plain, n_threads=threads)
        t_off.append(time.perf_counter() - t0)
        for g, scs in batches.items():
            t0 = time.perf_counter()
            simulate_batch(scs, n_threads=threads, monitors=mons)
            t_on[g].append(time.perf_counter() - t0)
    off = statistics.median(t_off)
    have_rtamt = True
    try:
        _import_rtamt()
    except UsageError:
        have_rtamt = False
    modes = []
    for g in grids:
        on = statistics.median(t_on[g])
        mode = {"trace": "the integrator's accepted points" if g is None else f"uniform grid, {g:g} s",
                "monitor_dt_s": g, "samples_per_trajectory": samples[g],
                "traj_seconds_per_s_without_monitors": n * t_end / off,
                "traj_seconds_per_s_with_monitors": n * t_end / on,
                "throughput_ratio_with_over_without": off / on}
        if have_rtamt:
            res = record(batches[g][0], mons)
            tr = trace(res)
            ts = []
            for _ in range(max(1, rtamt_runs)):
                t0 = time.perf_counter()
                for f in mons.formulas.values():
                    rtamt_robustness(f, res, tr)
                ts.append(time.perf_counter() - t0)
            mode["rtamt_s_per_trajectory"] = statistics.median(ts)
        else:
            mode["rtamt_s_per_trajectory"] = None
        modes.append(mode)
    return {"trajectories": n, "t_end_s": t_end, "threads": threads, "repeats": repeats,
            "formulas": dict(formulas), "kernel_s_per_trajectory_without_monitors": off / n * threads,
            "modes": modes}

