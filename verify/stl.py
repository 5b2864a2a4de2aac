"""Requirements in Signal Temporal Logic: formulas, their compiled monitors, RTAMT's reference.

A formula is written as text in RTAMT's syntax (a subset) over the recorded signals of a run
(``maglev.simulate.signal_names(law)``: t, z1, z2, gap1, gap2, v1, v2, x_d, i_cmd1, ..., V,
varpi1, varpi2, z_g1, z_g2, then the law's states and diagnostics, e.g. zeta_hat1, sqrt_arg1),
the derived signal ``v_rise`` and the aliases ``feas1``, ``feas2`` (the law's feasibility
margin, ``sqrt_arg`` for the paper's law), with named constants (:data:`SYMBOLS`: the horizon
``T``, the tail window ``w``, the first fault time ``t_f``, the contact gap ``min_gap``, the
tolerances of :mod:`verify.tolerances`, the paper's reported numbers ...)::

    always[T - w : T]((abs(z1 - x_d) <= TOL_ERROR_M) and (abs(z2 - x_d) <= TOL_ERROR_M))

Grammar: ``implies``, ``or``, ``and``, ``not``; ``always`` and ``eventually``, unbounded or over
``[lo : hi]`` (seconds, expressions of constants); predicates ``e <= e``, ``e >= e`` (``<``,
``>`` alike); arithmetic ``+ - * /``, ``abs( )``, numbers. Temporal operators may not be nested
(every formula of the claims is a Boolean combination of one level of them): that is the
fragment the kernel's monitors compute.

**Semantics** (RTAMT's discrete-time robustness, evaluated at time 0): the trace is the run at
the integrator's accepted points (the default: the run's start and the end of every accepted
step, breakpoint and located event), or, with ``solver.monitor_dt = dt``, on the uniform grid
t_k = k dt, k = 0 .. K = T / dt (:mod:`maglev.monitor`). A run that stops before its horizon
(contact, drop) holds its final state to the horizon, so that "always over the tail window"
sees the magnet where it stopped. A bound [lo : hi] holds the samples whose time lies in it. ``e1 <= e2`` has robustness e2 - e1,
``and``/``or`` min/max, ``not`` minus, ``a implies b`` max(-a, b), ``always``/``eventually`` the
min/max over the samples (+inf/-inf over none). ``v_rise`` at sample k is V_k minus the least V
since its segment started (a segment: varpi1, varpi2 and, for a step reference, x_d constant):
"V does not increase inside constant-fault segments" is ``always(v_rise <= TOL_V_INCREASE)``.

**Computation.** :class:`Monitors` compiles formulas into the kernel's monitor programs
(:mod:`maglev.monitor`): the kernel evaluates each formula's atoms at the grid's samples while it
integrates, with or without recorded signals, and :func:`maglev.simulate.simulate_batch` returns
each formula's robustness as ``rho:<name>``. :func:`rtamt_robustness` evaluates the same formula
with RTAMT's offline discrete-time interpreter on the signals :func:`record` stores at the
monitors' own samples (RTAMT's time stamps are the sample numbers, each window translated into
the sample indices it holds): the reference semantics, against which
``tests/verify/test_stl.py`` checks the compiled monitors, and :func:`robustness` (numpy, the
oracle confirmation's evaluator), to 1e-9 relative. docs/verify-stl.md is the user's guide.

The code lives in three rooms, one job each: :mod:`verify.stl_parser` (the language: named
constants, syntax tree, parser and its limits), :mod:`verify.stl_compiler` (the kernel's monitor
programs) and :mod:`verify.stl_rtamt` (the reference semantics: traces, RTAMT, numpy). This
module keeps their public names importable from one place and measures the monitors' cost.
"""

from __future__ import annotations

import time
from typing import Any, Iterable, Mapping

import numpy as np

from maglev.errors import UsageError

from .stl_compiler import ROBUSTNESS_PREFIX, Monitors, check_signals, robustness_key, signals_of
from .stl_parser import (ALIASES, MAX_FORMULA_CHARS, MAX_NESTING, MAX_TREE_DEPTH, SYMBOLS, Formula, parse)
from .stl_rtamt import (RTAMT_INSTALL, Trace, _import_rtamt, oracle_trace, record, robustness, rtamt_robustness,
                        rtamt_text, trace)

__all__ = ["Formula", "parse", "Monitors", "SYMBOLS", "ALIASES", "rtamt_robustness", "rtamt_text", "trace",
           "record", "Trace", "robustness", "oracle_trace",
           "signals_of", "check_signals", "measure_monitor_cost", "ROBUSTNESS_PREFIX", "robustness_key",
           "RTAMT_INSTALL", "MAX_FORMULA_CHARS", "MAX_NESTING", "MAX_TREE_DEPTH"]


# ---------------------------------------------------------------------------------------------
# Cost
# ---------------------------------------------------------------------------------------------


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
    import statistics

    from maglev.experiments import experiment
    from maglev.simulate import default_threads, simulate_batch

    if formulas is None:
        from .requirements import space_formulas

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

