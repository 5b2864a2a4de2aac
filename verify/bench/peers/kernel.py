"""The suite's own kernel as a peer (peer 4 of :mod:`verify.bench.peers`): ``simulate(sc,
record=False)`` (the Tsit5/Rodas4 auto-switching integrator, eq 12 closed by eqs 19-21 for the
paper's case), its compiled run alone and its integration alone, one ``rhs`` evaluation in a
compiled loop, and its batch rate through ``simulate_batch`` on 1 thread and on all cores.
"""

from __future__ import annotations

import os
from typing import Any, Callable, Iterable

import numba as nb
import numpy as np

from maglev import field
from maglev import layout as L
from maglev.integrate import NMAX
from maglev.params import Scenario
from maglev.simulate import (
    flat_metrics,
    kernel,
    metric_names,
    pack,
    signal_names,
    simulate,
    simulate_batch,
)

from ..harness import median_time, median_times_interleaved
from .common import RTOL_LADDER, atol_scale, failed_result, reference, timed_peer

__all__ = ["peer_kernel", "kernel_batch", "kernel_error", "rhs_evaluation_s", "kernel_scenario"]


def kernel_scenario(sc: Scenario, rtol: float) -> Scenario:
    f = atol_scale(sc, rtol)
    a = sc.atol
    upd = {"solver.rtol": rtol}
    for name in ("position", "velocity", "zeta", "current", "filter", "law"):
        upd[f"solver.atol.{name}"] = getattr(a, name) * f
    return sc.with_updates(upd)


def _kernel_run_only_fn(sc: Scenario) -> Callable[[], Any]:
    """The compiled run alone (packed once, no result dicts), warmed: what the integration
    and the observer cost, comparable with the compiled peers' loops."""
    pk = pack(sc)
    k = kernel(sc)
    rec = np.zeros((0, len(signal_names(pk.law))))
    M = np.zeros((1, len(metric_names(pk.law))))
    k.run(pk.P, pk.L, rec, M, 0, 1)
    return lambda: k.run(pk.P, pk.L, rec, M, 0, 1)


def _kernel_integration_only_fn(sc: Scenario) -> tuple[Callable[[], Any], dict[str, float]]:
    """The compiled integration alone (the kernel's own steps: the same compiled run with the
    observer skipped, :meth:`maglev.kernelgen.Kernel.integration_only`), warmed, and its solver
    counts (the same as the full run's: the observer never changes a step)."""
    pk = pack(sc)
    k = kernel(sc)
    names = metric_names(pk.law)
    M = np.zeros((1, len(names)))
    P1 = k.integration_only(pk.P)  # flagged once: timed like the run alone, record for record
    rec = np.zeros((0, len(signal_names(pk.law))))
    k.run(P1, pk.L, rec, M, 0, 1)
    flat = flat_metrics(M[0], names, sc)
    return (lambda: k.run(P1, pk.L, rec, M, 0, 1),
            {key: flat[key] for key in ("steps", "rejected_steps", "rhs_evaluations")})


_RHS_LOOPS: dict[str, Callable] = {}


def rhs_evaluation_s(sc: Scenario, n: int = 200_000, repeats: int = 5) -> float:
    """One evaluation of the kernel's vector field ``rhs`` at the scenario's initial state, in a
    compiled loop of ``n`` calls (the median of ``repeats`` loops), in seconds: the unit every
    solver here pays per evaluation (numbalsoda calls the same ``rhs``), so that a single run's
    time can be read as evaluations x this + the solver's own work."""
    k = kernel(sc)
    pk = pack(sc)
    nsig = len(signal_names(pk.law))
    loop = _RHS_LOOPS.get("rhs")
    if loop is None:
        rhs = field.closed_loop_rhs

        @nb.njit
        def loop(P, Lb, w, ms, y, calls, nsig, fns):
            dy = np.zeros(y.shape[0])
            rec = np.zeros((0, nsig))
            acc = 0.0
            for i in range(calls):  # the time moves, so that no call can be hoisted
                rhs(1e-3 + i * 1e-12, y, dy, (P[0], Lb[0], w, ms, rec, fns))
                acc += dy[0]
            return acc

        _RHS_LOOPS["rhs"] = loop
    w, ms, y = np.zeros(L.NW), np.zeros(L.NMS), np.zeros(NMAX)
    k.prepare(pk.P, pk.L, w, ms, y)
    Lb = k.law_bytes(pk.L)
    loop(pk.P, Lb, w, ms, y, 10, nsig, k.fns)  # compiled before timing
    return median_time(lambda: loop(pk.P, Lb, w, ms, y, n, nsig, k.fns), repeats)[0] / n


def kernel_error(sc: Scenario, rtol: float) -> float:
    """The kernel's max gap error against the oracle at ``rtol`` (atol scaled)."""
    ref = reference(sc)
    r = simulate(kernel_scenario(sc, rtol), record=True)
    if r.status != "ok":
        raise RuntimeError(f"status {r.status}")
    s = r.signals
    return ref.error(s["t"], s["gap1"], s["gap2"])


def peer_kernel(sc: Scenario, name: str = "", repeats: int = 7, ladder: Iterable[float] = RTOL_LADDER) -> dict[str, Any]:
    """The suite's kernel (Tsit5/Rodas4 auto-switching): ``simulate(sc, record=False)`` timed,
    accuracy from ``simulate(sc, record=True)``."""
    peer = "maglev-ftc kernel (Tsit5/Rodas4 auto)"
    try:
        def accuracy(rtol):
            return kernel_error(sc, rtol)

        def runner(rtol):
            sc2 = kernel_scenario(sc, rtol)
            return lambda: simulate(sc2, record=False)

        def stats(rtol):
            f = simulate(kernel_scenario(sc, rtol), record=False).flat
            return {k: f[k] for k in ("steps", "rejected_steps", "rhs_evaluations", "jacobian_evaluations",
                                      "stiff_steps", "method_switches")}

        out = timed_peer(peer, sc, name, accuracy, runner, repeats, ladder, stats=stats,
                          timed="simulate(sc, record=False): pack + run, metrics only")
        ksc = kernel_scenario(sc, out["setting"]["rtol"])
        out["_run_only"] = _kernel_run_only_fn(ksc)
        out["_integration_only"], out["integration_only_stats"] = _kernel_integration_only_fn(ksc)
        out["time_s_run_only"] = median_time(out["_run_only"], repeats)[0]
        out["time_s_integration_only"] = median_time(out["_integration_only"], repeats)[0]
        out["rhs_evaluation_s"] = rhs_evaluation_s(ksc)
        out["default_setting"] = {"rtol": sc.solver.rtol,
                                  "max_gap_error_m": accuracy(sc.solver.rtol)}
        return out
    except Exception as exc:  # noqa: BLE001
        return failed_result(peer, name, exc)


def kernel_batch(scenarios: list[Scenario], rtol: float | None = None, threads: Iterable[int] | None = None,
                 repeats: int = 3) -> dict[str, Any]:
    """Batch rate of ``simulate_batch`` (metrics only) on each thread count (repeats
    interleaved), in trajectory-seconds per second."""
    peer = "maglev-ftc kernel simulate_batch"
    try:
        if rtol is not None:
            scenarios = [kernel_scenario(s, rtol) for s in scenarios]
        cores = os.cpu_count() or 1
        threads = sorted(set(threads or (1, cores)))
        traj_s = sum(s.solver.t_end for s in scenarios)
        failed = {k: sum(m["status"] != "ok" for m in simulate_batch(scenarios, n_threads=k)) for k in threads}
        timed = median_times_interleaved(
            {k: (lambda k=k: simulate_batch(scenarios, n_threads=k)) for k in threads}, repeats)
        rates = {str(k): {"threads": k, "time_s": timed[k][0], "times_s": timed[k][1],
                          "traj_seconds_per_s": traj_s / timed[k][0], "failed_runs": int(failed[k])}
                 for k in threads}
        out = {"peer": peer, "available": True, "note": "", "trajectories": len(scenarios),
               "simulated_seconds": traj_s, "setting": {"rtol": scenarios[0].solver.rtol},
               "by_threads": rates, "cores": cores}
        if len(threads) > 1:
            out["scaling_all_vs_1"] = rates[str(threads[0])]["time_s"] / rates[str(threads[-1])]["time_s"]
        return out
    except Exception as exc:  # noqa: BLE001
        return {"peer": peer, "available": True, "note": f"failed: {exc}", "error": str(exc)}
