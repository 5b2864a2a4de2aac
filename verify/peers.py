"""The peers a user could pick instead of this suite, each on the same closed loop, side by side.

Every peer integrates the same problem (one scenario: the design model eq 12 with the adaptive
law eqs 19-21) from the same initial state, stops at the same breakpoints, and is judged the same
way:

* **accuracy**: the largest difference of either gap from a tight oracle (scipy DOP853, rtol
  1e-13, atol 1e-4 x the kernel's, on the kernel's own vector field; :func:`reference`) on the
  1-ms grid over the whole horizon;
* **setting**: from the ladder :data:`RTOL_LADDER` (rtol 1e-6 ... 1e-12, each state's atol the
  scenario's own scaled by rtol / solver.rtol, so the ratios the suite chose per state are kept),
  the loosest rung whose accuracy is <= :data:`TARGET_GAP_ERROR_M`; if no rung meets it the
  tightest is timed and the dict says ``meets_target: False``;
* **time**: the median wall time of ``repeats`` runs at that setting with minimal output (the
  kernel: its metrics only; LSODA and diffrax: the end state of each segment or of the run;
  scipy: its own steps), measured apart from the accuracy run, after compilation (the machines
  are shared and noisy: medians, and the load average is recorded).

The peers:

1. :func:`peer_numbalsoda`: LSODA (numbalsoda) on the kernel's compiled vector field through a
   ``numba.cfunc``; numbalsoda takes one scalar atol, so it integrates the state divided by the
   per-state atol (u_i = y_i / atol_i with atol 1: the same weighted norm);
2. :func:`peer_scipy`: scipy ``solve_ivp`` (LSODA, DOP853) on the kernel's vector field
   (``rhs_w``), a Python call per evaluation;
3. :func:`peer_diffrax`: diffrax Tsit5 with a PID controller and the breakpoints as jump times,
   on a JAX transcription of the model (:func:`jax_model`; its vector field is tested against
   the kernel's, and its accuracy is measured like every other peer's, so a transcription
   error shows up as an error), jit-compiled before timing; and a ``jax.vmap`` batch;
4. :func:`peer_kernel`: the suite's own kernel, ``simulate(sc, record=False)`` (and, for
   reference, its compiled run alone, packed once); its batch rate through ``simulate_batch``
   on 1 thread and on all cores (:func:`kernel_batch`).

Batches (:func:`compare_batch`): the kernel's ``simulate_batch``, numbalsoda in a compiled loop
with one cfunc for every scenario (the records read through their addresses;
:func:`numbalsoda_batch`), both on 1 thread and on all cores, and diffrax under ``jax.vmap``
(:func:`diffrax_batch`), each at the setting its ladder picks on the paper's case over the same
horizon, re-checked on the batch's two extremes.

A peer whose package is missing returns ``available: False`` with how to install it; no peer
function raises for a run that fails: the dict says what went wrong. numbalsoda, jax and
diffrax are optional (``pip install -e '.[peers]'``) and imported only inside the functions
that use them.
"""

from __future__ import annotations

import json
import math
import os
import statistics
import time
import traceback
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping

import numpy as np

from maglev import field
from maglev import layout as L
from maglev.experiments import experiment, hold_scenario
from maglev.integrate import NMAX
from maglev.params import Scenario

__all__ = ["RTOL_LADDER", "TARGET_GAP_ERROR_M", "INSTALL_HINT", "Reference", "reference",
           "default_scenarios", "peer_kernel", "peer_numbalsoda", "peer_scipy", "peer_diffrax",
           "kernel_batch", "numbalsoda_batch", "diffrax_batch", "jax_model", "kernel_error",
           "numbalsoda_error", "diffrax_error", "batch_scenarios", "compare_single",
           "compare_batch", "machine_load", "rhs_evaluation_s"]

#: The tolerance ladder, loosest first.
RTOL_LADDER = (1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12)
#: Accuracy every peer's setting must meet: max |gap - oracle gap| on the 1-ms grid [m].
TARGET_GAP_ERROR_M = 1e-9
#: The oracle the peers are measured against.
ORACLE_METHOD, ORACLE_RTOL, ORACLE_ATOL_FACTOR = "DOP853", 1e-13, 1e-4
#: Its self-check: the same oracle one decade looser (their difference estimates its own error).
ORACLE_CHECK_RTOL = 1e-12

INSTALL_HINT = "pip install -e '.[peers]'"
_INSTALL = {
    "numbalsoda": f"numbalsoda is not installed: {INSTALL_HINT} (numbalsoda builds from source "
                  "and needs a Fortran compiler, Debian: apt-get install gfortran)",
    "jax": f"jax/diffrax are not installed: {INSTALL_HINT}",
    "diffrax": f"jax/diffrax are not installed: {INSTALL_HINT}",
}


# ---------------------------------------------------------------------------------------------
# Shared measurement
# ---------------------------------------------------------------------------------------------


def machine_load() -> list[float] | None:
    """The 1-, 5- and 15-minute load averages (None where the OS has none)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except (AttributeError, OSError):
        return None


def _median_time(fn: Callable[[], Any], repeats: int) -> tuple[float, list[float]]:
    times = []
    for _ in range(max(1, int(repeats))):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def _median_times_interleaved(fns: Mapping[Any, Callable[[], Any]], repeats: int) -> dict[Any, tuple[float, list[float]]]:
    """Median wall time of each function, the repeats interleaved (a, b, a, b, ...) so that a
    change of the machine's load during the measurement falls on all of them alike."""
    times: dict[Any, list[float]] = {k: [] for k in fns}
    for _ in range(max(1, int(repeats))):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t0)
    return {k: (statistics.median(v), v) for k, v in times.items()}


def _key(sc: Scenario) -> str:
    return json.dumps(sc.to_dict(), sort_keys=True, default=str)


def _grid(sc: Scenario) -> np.ndarray:
    """The recording grid k * record_dt, k = 0 .. t_end / record_dt (as the kernel records)."""
    dt = sc.solver.record_dt
    m = int(math.floor(sc.solver.t_end / dt + 1e-9)) + 1
    return np.arange(m) * dt


def _atol_scale(sc: Scenario, rtol: float) -> float:
    return rtol / sc.solver.rtol


def _atol_vector(sc: Scenario, rtol: float) -> np.ndarray:
    """Per-state atol at ``rtol``: the scenario's own (as the kernel packs it) scaled by
    rtol / solver.rtol."""
    from maglev.simulate import pack

    pk = pack(sc)
    n = pk.plant.n_states + pk.law.n_states
    return np.asarray(pk.P[0]["atol"][:n], dtype=float) * _atol_scale(sc, rtol)


def _setting(sc: Scenario, rtol: float, **extra) -> dict[str, Any]:
    from maglev.simulate import pack

    pk = pack(sc)
    names = list(pk.plant.states) + pk.law.state_names()
    atol = _atol_vector(sc, rtol)
    return {"rtol": rtol, "atol": {nm: float(a) for nm, a in zip(names, atol)}, **extra}


@dataclass
class Reference:
    """The oracle's gaps on the 1-ms grid, and how much the oracle itself can be trusted."""

    t: np.ndarray
    gap1: np.ndarray
    gap2: np.ndarray
    seconds: float
    self_check_m: float
    status: str

    def error(self, t: np.ndarray, gap1: np.ndarray, gap2: np.ndarray) -> float:
        """max |gap - oracle gap| of a peer's gaps at the grid times ``t`` (every grid time must
        be present; missing ones make the error infinite)."""
        t = np.asarray(t, dtype=float)
        idx = np.searchsorted(t, self.t)
        idx = np.minimum(idx, len(t) - 1)
        if len(t) == 0 or not np.all(np.abs(t[idx] - self.t) <= 1e-12 * np.maximum(1.0, self.t)):
            return math.inf
        d1 = np.abs(np.asarray(gap1)[idx] - self.gap1)
        d2 = np.abs(np.asarray(gap2)[idx] - self.gap2)
        e = float(max(np.max(d1), np.max(d2)))
        return e if math.isfinite(e) else math.inf

    def summary(self) -> dict[str, Any]:
        return {"method": ORACLE_METHOD, "rtol": ORACLE_RTOL, "atol_factor": ORACLE_ATOL_FACTOR,
                "grid_points": int(len(self.t)), "status": self.status, "seconds": self.seconds,
                "self_check_m": self.self_check_m,
                "self_check": f"max gap difference to the same oracle at rtol {ORACLE_CHECK_RTOL:g}"}


_REFERENCES: dict[str, Reference] = {}


def reference(sc: Scenario) -> Reference:
    """The tight oracle of ``sc`` on the 1-ms grid (cached per scenario)."""
    k = _key(sc)
    ref = _REFERENCES.get(k)
    if ref is not None:
        return ref
    from maglev.oracle import oracle

    grid = _grid(sc)
    t0 = time.perf_counter()
    res = oracle(sc, grid, method=ORACLE_METHOD, rtol=ORACLE_RTOL, atol_factor=ORACLE_ATOL_FACTOR)
    seconds = time.perf_counter() - t0
    g1, g2 = res.gaps(sc)
    chk = oracle(sc, grid, method=ORACLE_METHOD, rtol=ORACLE_CHECK_RTOL, atol_factor=ORACLE_ATOL_FACTOR)
    c1, c2 = chk.gaps(sc)
    m = min(len(g1), len(c1))
    self_check = float(max(np.max(np.abs(g1[:m] - c1[:m])), np.max(np.abs(g2[:m] - c2[:m])))) if m else math.inf
    ref = Reference(np.asarray(res.t), g1, g2, seconds, self_check, res.status)
    _REFERENCES[k] = ref
    return ref


def _gaps_of(sc: Scenario, t: np.ndarray, z1: np.ndarray, z2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """z_j - z_gj at the times t (the kernel's track)."""
    from maglev.simulate import kernel, pack

    pk = pack(sc)
    if int(pk.P[0]["track_on"]) == 0:
        return np.asarray(z1, dtype=float).copy(), np.asarray(z2, dtype=float).copy()
    k = kernel(sc)
    w = np.zeros(L.NW)
    k.prepare(pk.P, pk.L, w, np.zeros(L.NMS), np.zeros(NMAX))
    g1 = np.empty(len(t))
    g2 = np.empty(len(t))
    for i, ti in enumerate(t):
        zg1, _, zg2, _ = k.track_at(pk.P, w, float(ti))
        g1[i], g2[i] = z1[i] - zg1, z2[i] - zg2
    return g1, g2


def _ladder(accuracy: Callable[[float], float], ladder: Iterable[float]) -> tuple[float, float, list[dict]]:
    """Walk the ladder loosest first: the first rung whose error meets the target (or the
    tightest), its error, and every rung tried."""
    tried = []
    chosen, err_chosen = None, math.inf
    for rtol in ladder:
        try:
            err = float(accuracy(rtol))
            note = None
        except Exception as exc:  # noqa: BLE001 - a rung that fails is reported, not raised
            err, note = math.inf, f"{type(exc).__name__}: {exc}"
        row = {"rtol": rtol, "max_gap_error_m": err}
        if note:
            row["note"] = note
        tried.append(row)
        chosen, err_chosen = rtol, err
        if err <= TARGET_GAP_ERROR_M:
            break
    return chosen, err_chosen, tried


def _result(peer: str, sc_name: str, **fields) -> dict[str, Any]:
    out = {"peer": peer, "scenario": sc_name, "available": True, "note": "", "setting": None,
           "time_s": math.nan, "max_gap_error_m": math.nan, "meets_target": False,
           "target_gap_error_m": TARGET_GAP_ERROR_M}
    out.update(fields)
    return out


def _unavailable(peer: str, sc_name: str, module: str) -> dict[str, Any]:
    return _result(peer, sc_name, available=False, note=_INSTALL.get(module, f"{module} is not installed: {INSTALL_HINT}"))


def _failed(peer: str, sc_name: str, exc: BaseException, **fields) -> dict[str, Any]:
    tb = traceback.format_exception_only(type(exc), exc)[-1].strip()
    return _result(peer, sc_name, note=f"failed: {tb}", error=tb, **fields)


def _timed_peer(peer: str, sc: Scenario, name: str, accuracy: Callable[[float], float],
                runner: Callable[[float], Callable[[], Any]], repeats: int, ladder: Iterable[float],
                setting_extra: Mapping[str, Any] | None = None, stats: Callable[[float], dict] | None = None,
                **fields) -> dict[str, Any]:
    """The common pattern: ladder on accuracy, then the median time at the chosen rung of
    ``runner(rtol)()`` (``runner`` does the setup that is not timed: packing, lookups)."""
    rtol, err, tried = _ladder(accuracy, ladder)
    if rtol is None:
        return _result(peer, name, note="empty tolerance ladder", **fields)
    run = runner(rtol)
    run()  # warm (compilation, caches) before timing
    t_med, times = _median_time(run, repeats)
    meets = err <= TARGET_GAP_ERROR_M
    note = "" if meets else (f"no rung of the ladder (down to rtol {rtol:g}) meets "
                             f"{TARGET_GAP_ERROR_M:g} m; timed at the tightest")
    out = _result(peer, name, setting=_setting(sc, rtol, **(setting_extra or {})), time_s=t_med,
                  times_s=times, max_gap_error_m=err, meets_target=meets, note=note, ladder=tried,
                  ms_per_simulated_second=1e3 * t_med / sc.solver.t_end, **fields)
    out["_run"] = run  # for the interleaved timing of compare_single (not part of the report)
    if stats is not None:
        try:
            out["solver_stats"] = stats(rtol)
        except Exception as exc:  # noqa: BLE001
            out["solver_stats"] = {"error": str(exc)}
    return out


def default_scenarios() -> dict[str, Scenario]:
    """The comparison's scenarios: Experiment 1 case 2 and the held-at-12-mm benchmark."""
    return {"experiment1_case2": experiment(1, 2), "hold": hold_scenario()}


def _breakpoints(sc: Scenario) -> list[float]:
    """The kernel's breakpoints in (0, t_end)."""
    from maglev.simulate import kernel, pack

    k = kernel(sc)
    pk = pack(sc)
    t_end = sc.solver.t_end
    out, t = [], 0.0
    while True:
        b = float(k.next_breakpoint(pk.P, t))
        if not b > t or b >= t_end:
            return out
        out.append(b)
        t = b


# ---------------------------------------------------------------------------------------------
# 4. The suite's own kernel
# ---------------------------------------------------------------------------------------------


def _kernel_scenario(sc: Scenario, rtol: float) -> Scenario:
    f = _atol_scale(sc, rtol)
    a = sc.atol
    upd = {"solver.rtol": rtol}
    for name in ("position", "velocity", "zeta", "current", "filter", "law"):
        upd[f"solver.atol.{name}"] = getattr(a, name) * f
    return sc.with_updates(upd)


def _kernel_run_only_fn(sc: Scenario) -> Callable[[], Any]:
    """The compiled run alone (packed once, no result dicts), warmed: what the integration
    and the observer cost, comparable with the compiled peers' loops."""
    from maglev.simulate import kernel, metric_names, pack, signal_names

    pk = pack(sc)
    k = kernel(sc)
    rec = np.zeros((0, len(signal_names(pk.law))))
    M = np.zeros((1, len(metric_names(pk.law))))
    k.run(pk.P, pk.L, rec, M, 0, 1)
    return lambda: k.run(pk.P, pk.L, rec, M, 0, 1)


def _kernel_integration_only_fn(sc: Scenario) -> tuple[Callable[[], Any], dict[str, float]]:
    """The compiled integration alone (the kernel's own steps, an observer that does nothing),
    warmed, and its solver counts (the same as the full run's: the observer never changes a
    step)."""
    from maglev.simulate import flat_metrics, kernel, metric_names, pack

    pk = pack(sc)
    k = kernel(sc)
    names = metric_names(pk.law)
    M = np.zeros((1, len(names)))
    k.run_integration_only(pk.P, pk.L, M)
    flat = flat_metrics(M[0], names, sc)
    return (lambda: k.run_integration_only(pk.P, pk.L, M),
            {key: flat[key] for key in ("steps", "rejected_steps", "rhs_evaluations")})


_RHS_LOOPS: dict[int, Callable] = {}


def rhs_evaluation_s(sc: Scenario, n: int = 200_000, repeats: int = 5) -> float:
    """One evaluation of the kernel's vector field ``rhs`` at the scenario's initial state, in a
    compiled loop of ``n`` calls (the median of ``repeats`` loops), in seconds: the unit every
    solver here pays per evaluation (numbalsoda calls the same ``rhs``), so that a single run's
    time can be read as evaluations x this + the solver's own work."""
    import numba as nb

    from maglev.simulate import kernel, pack, signal_names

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
    return _median_time(lambda: loop(pk.P, Lb, w, ms, y, n, nsig, k.fns), repeats)[0] / n


def kernel_error(sc: Scenario, rtol: float) -> float:
    """The kernel's max gap error against the oracle at ``rtol`` (atol scaled)."""
    from maglev.simulate import simulate

    ref = reference(sc)
    r = simulate(_kernel_scenario(sc, rtol), record=True)
    if r.status != "ok":
        raise RuntimeError(f"status {r.status}")
    s = r.signals
    return ref.error(s["t"], s["gap1"], s["gap2"])


def peer_kernel(sc: Scenario, name: str = "", repeats: int = 7, ladder: Iterable[float] = RTOL_LADDER) -> dict[str, Any]:
    """The suite's kernel (Tsit5/Rodas4 auto-switching): ``simulate(sc, record=False)`` timed,
    accuracy from ``simulate(sc, record=True)``."""
    from maglev.simulate import simulate

    peer = "maglev-ftc kernel (Tsit5/Rodas4 auto)"
    try:
        def accuracy(rtol):
            return kernel_error(sc, rtol)

        def runner(rtol):
            sc2 = _kernel_scenario(sc, rtol)
            return lambda: simulate(sc2, record=False)

        def stats(rtol):
            f = simulate(_kernel_scenario(sc, rtol), record=False).flat
            return {k: f[k] for k in ("steps", "rejected_steps", "rhs_evaluations", "jacobian_evaluations",
                                      "stiff_steps", "method_switches")}

        out = _timed_peer(peer, sc, name, accuracy, runner, repeats, ladder, stats=stats,
                          timed="simulate(sc, record=False): pack + run, metrics only")
        ksc = _kernel_scenario(sc, out["setting"]["rtol"])
        out["_run_only"] = _kernel_run_only_fn(ksc)
        out["_integration_only"], out["integration_only_stats"] = _kernel_integration_only_fn(ksc)
        out["time_s_run_only"] = _median_time(out["_run_only"], repeats)[0]
        out["time_s_integration_only"] = _median_time(out["_integration_only"], repeats)[0]
        out["rhs_evaluation_s"] = rhs_evaluation_s(ksc)
        out["default_setting"] = {"rtol": sc.solver.rtol,
                                  "max_gap_error_m": accuracy(sc.solver.rtol)}
        return out
    except Exception as exc:  # noqa: BLE001
        return _failed(peer, name, exc)


def batch_scenarios(n: int, t_end: float, base: Scenario | None = None) -> list[Scenario]:
    """Experiment 1 case 2 over ``t_end`` with varpi_1 in [0.3, 1.0] (n values)."""
    base = (base or experiment(1, 2)).with_updates({"solver.t_end": t_end})
    return [base.with_updates({"fault_left.degree": float(d)}) for d in np.linspace(0.3, 1.0, n)]


def kernel_batch(scenarios: list[Scenario], rtol: float | None = None, threads: Iterable[int] | None = None,
                 repeats: int = 3) -> dict[str, Any]:
    """Batch rate of ``simulate_batch`` (metrics only) on each thread count (repeats
    interleaved), in trajectory-seconds per second."""
    from maglev.simulate import simulate_batch

    peer = "maglev-ftc kernel simulate_batch"
    try:
        if rtol is not None:
            scenarios = [_kernel_scenario(s, rtol) for s in scenarios]
        cores = os.cpu_count() or 1
        threads = sorted(set(threads or (1, cores)))
        traj_s = sum(s.solver.t_end for s in scenarios)
        failed = {k: sum(m["status"] != "ok" for m in simulate_batch(scenarios, n_threads=k)) for k in threads}
        timed = _median_times_interleaved(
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


# ---------------------------------------------------------------------------------------------
# 1. numbalsoda: LSODA compiled, on the kernel's vector field
# ---------------------------------------------------------------------------------------------

# The cfunc's data buffer: the kernel's work array w, the observer state ms, then scratch y, dy
# and the per-state scale (atol_i) of the integrated variables u = y / scale, then a counter of
# the evaluations.
_B_W = 0
_B_MS = L.NW
_B_Y = _B_MS + L.NMS
_B_DY = _B_Y + NMAX
_B_S = _B_DY + NMAX
_B_NFEV = _B_S + NMAX
_B_PADDR = _B_NFEV + 1  # the parameter records' addresses (the batch's cfunc reads them)
_B_LADDR = _B_PADDR + 1
_NBUF = _B_LADDR + 1

_LSODA_CFUNCS: dict[str, Any] = {}
_LSODA_DRIVER: list = []


def _lsoda_cfunc(sc: Scenario):
    """A numba cfunc with numbalsoda's signature calling the kernel's ``rhs`` with this
    scenario's parameter records captured as constants (compiled per scenario, not cached)."""
    key = _key(sc)
    hit = _LSODA_CFUNCS.get(key)
    if hit is not None:
        return hit
    import numba as nb
    from numbalsoda import lsoda_sig

    from maglev.simulate import kernel, pack, signal_names

    k = kernel(sc)
    pk = pack(sc)
    P, Lr = pk.P, k.law_bytes(pk.L)
    fns = k.fns
    n = pk.plant.n_states + pk.law.n_states
    nsig = len(signal_names(pk.law))
    rhs = field.closed_loop_rhs
    B_W, B_MS, B_Y, B_DY, B_S, NBUF, NW, NMS, NM = _B_W, _B_MS, _B_Y, _B_DY, _B_S, _NBUF, L.NW, L.NMS, NMAX
    B_NFEV = _B_NFEV

    @nb.cfunc(lsoda_sig, error_model="numpy")
    def f(t, u, du, data):
        buf = nb.carray(data, (NBUF,))
        w = buf[B_W:B_W + NW]
        ms = buf[B_MS:B_MS + NMS]
        y = buf[B_Y:B_Y + NM]
        dy = buf[B_DY:B_DY + NM]
        s = buf[B_S:B_S + NM]
        rec = nb.carray(data, (0, nsig))  # no rows: the kernel records nothing here
        for j in range(n):
            y[j] = u[j] * s[j]
        rhs(t, y, dy, (P[0], Lr[0], w, ms, rec, fns))
        for j in range(n):
            du[j] = dy[j] / s[j]
        buf[B_NFEV] += 1.0

    _LSODA_CFUNCS[key] = f
    return f


def _lsoda_cfunc_by_address(sc: Scenario):
    """Like :func:`_lsoda_cfunc`, but the parameter records are read through their addresses in
    the data buffer: one cfunc for every scenario of the same (plant, law), for batches."""
    from maglev.simulate import kernel, pack, signal_names

    k = kernel(sc)
    pk = pack(sc)
    key = ("by-address", tuple(k.fns), pk.P.dtype.descr.__repr__(), pk.L.dtype.descr.__repr__())
    hit = _LSODA_CFUNCS.get(key)
    if hit is not None:
        return hit
    import numba as nb
    from numbalsoda import address_as_void_pointer, lsoda_sig

    PD, LSIZE = pk.P.dtype, pk.L.dtype.itemsize
    fns = k.fns
    n = pk.plant.n_states + pk.law.n_states
    nsig = len(signal_names(pk.law))
    rhs = field.closed_loop_rhs
    B_W, B_MS, B_Y, B_DY, B_S, NBUF, NW, NMS, NM = _B_W, _B_MS, _B_Y, _B_DY, _B_S, _NBUF, L.NW, L.NMS, NMAX
    B_NFEV, B_PADDR, B_LADDR = _B_NFEV, _B_PADDR, _B_LADDR

    @nb.cfunc(lsoda_sig, error_model="numpy")
    def f(t, u, du, data):
        buf = nb.carray(data, (NBUF,))
        pa = nb.carray(address_as_void_pointer(np.int64(buf[B_PADDR])), (1,), dtype=PD)
        la = nb.carray(address_as_void_pointer(np.int64(buf[B_LADDR])), (1, LSIZE), dtype=np.uint8)
        w = buf[B_W:B_W + NW]
        ms = buf[B_MS:B_MS + NMS]
        y = buf[B_Y:B_Y + NM]
        dy = buf[B_DY:B_DY + NM]
        s = buf[B_S:B_S + NM]
        rec = nb.carray(data, (0, nsig))
        for j in range(n):
            y[j] = u[j] * s[j]
        rhs(t, y, dy, (pa[0], la[0], w, ms, rec, fns))
        for j in range(n):
            du[j] = dy[j] / s[j]
        buf[B_NFEV] += 1.0

    _LSODA_CFUNCS[key] = f
    return f


def _lsoda_driver():
    """The compiled segment loop (built once, on first use)."""
    if _LSODA_DRIVER:
        return _LSODA_DRIVER[0]
    import numba as nb
    from numbalsoda import lsoda

    B_W, B_MS, B_S, NW, NMS = _B_W, _B_MS, _B_S, L.NW, L.NMS

    @nb.njit
    def drive(segment_at, P, Lr, fns, buf, y, n, funcptr, rtol, t_end, grid, out, mxstep):
        """From (0, y) to t_end, segment by segment between the kernel's breakpoints; the states
        at the grid times into out (rows), y holds the final state. Returns (ok, segments)."""
        w = buf[B_W:B_W + NW]
        ms = buf[B_MS:B_MS + NMS]
        s = buf[B_S:B_S + n]
        t = 0.0
        gi = 0
        ng = len(grid)
        segs = 0
        u0 = np.empty(n)
        while t < t_end:
            b = segment_at(P, Lr, w, ms, t, y, fns)
            segs += 1
            last = b >= t_end
            # grid times in [t, b) (and b itself in the last segment)
            while gi < ng and grid[gi] <= t:
                if grid[gi] == t:
                    for j in range(n):
                        out[gi, j] = y[j]
                gi += 1
            g0 = gi
            while gi < ng and (grid[gi] < b or (last and grid[gi] <= b)):
                gi += 1
            m = gi - g0
            at_b = m > 0 and grid[gi - 1] == b
            nt = 1 + m + (0 if at_b else 1)
            te = np.empty(nt)
            te[0] = t
            for q in range(m):
                te[1 + q] = grid[g0 + q]
            if not at_b:
                te[nt - 1] = b
            for j in range(n):
                u0[j] = y[j] / s[j]
            usol, ok = lsoda(funcptr, u0, te, data=buf, rtol=rtol, atol=1.0, mxstep=mxstep)
            if not ok:
                return False, segs
            for q in range(m):
                for j in range(n):
                    out[g0 + q, j] = usol[1 + q, j] * s[j]
            for j in range(n):
                y[j] = usol[nt - 1, j] * s[j]
            t = b
        return True, segs

    B_PADDR, B_LADDR, NBUF, NM = _B_PADDR, _B_LADDR, _NBUF, NMAX

    @nb.njit(nogil=True)
    def drive_batch(prepare, segment_at, P, Lr, fns, n, funcptr, scale, rtol, t_end, mxstep, first, last, Y):
        """Trajectories first..last-1, one after another (the cfunc reads row i's records
        through their addresses); final states into Y[i]. Returns the number that failed.
        Releases the GIL: threads may run disjoint ranges."""
        failed = 0
        grid = np.zeros(0)
        out = np.zeros((0, n))
        for i in range(first, last):
            buf = np.zeros(NBUF)
            y = np.zeros(NM)
            Pi = P[i:i + 1]
            Li = Lr[i:i + 1]
            prepare(Pi, Li, buf[B_W:B_W + NW], buf[B_MS:B_MS + NMS], y, fns)
            for j in range(n):
                buf[B_S + j] = scale[j]
            buf[B_PADDR] = float(Pi.ctypes.data)
            buf[B_LADDR] = float(Li.ctypes.data)
            ok, _ = drive(segment_at, Pi, Li, fns, buf, y, n, funcptr, rtol, t_end[i], grid, out, mxstep)
            if not ok:
                failed += 1
            for j in range(n):
                Y[i, j] = y[j]
        return failed

    _LSODA_DRIVER.append(drive)
    _LSODA_DRIVER.append(drive_batch)
    return drive


def _lsoda_runner(sc: Scenario, rtol: float, grid: np.ndarray | None = None, mxstep: int = 10_000_000):
    """A function running LSODA over the horizon (from the kernel's initial state, through its
    breakpoints) and returning (states at the grid times (rows), final state, segments); the
    setup (packing, the cfunc, the compiled loop) is done here, once."""
    from maglev.simulate import kernel, pack

    k = kernel(sc)
    pk = pack(sc)
    P, Lr = pk.P, k.law_bytes(pk.L)
    n = pk.plant.n_states + pk.law.n_states
    addr = _lsoda_cfunc(sc).address
    drive = _lsoda_driver()
    prepare, segment_at, fns = k.core.prepare, k.core.segment_at, k.fns
    scale = _atol_vector(sc, rtol)
    g = np.zeros(0) if grid is None else np.asarray(grid, dtype=float)
    rtol, t_end, mxstep = float(rtol), float(sc.solver.t_end), int(mxstep)

    def run():
        buf = np.zeros(_NBUF)
        y = np.zeros(NMAX)
        prepare(P, Lr, buf[_B_W:_B_W + L.NW], buf[_B_MS:_B_MS + L.NMS], y, fns)
        buf[_B_S:_B_S + n] = scale
        out = np.full((len(g), n), np.nan)
        ok, segs = drive(segment_at, P, Lr, fns, buf, y, n, addr, rtol, t_end, g, out, mxstep)
        if not ok:
            raise RuntimeError("LSODA failed (istate <= 0)")
        return out, y[:n].copy(), int(segs), int(buf[_B_NFEV])

    return run


def _lsoda_solve(sc: Scenario, rtol: float, grid: np.ndarray | None = None, mxstep: int = 10_000_000):
    """LSODA over the horizon: (states at the grid times (rows), final state, segments)."""
    return _lsoda_runner(sc, rtol, grid, mxstep)()[:3]


def numbalsoda_batch(scenarios: list[Scenario], rtol: float, threads: Iterable[int] | None = None,
                     repeats: int = 3) -> dict[str, Any]:
    """Batch rate of LSODA (numbalsoda) on the kernel's vector field, one trajectory after
    another in a compiled loop (final states only), on each thread count (threads run disjoint
    ranges), in trajectory-seconds per second."""
    import threading

    peer = "numbalsoda LSODA batch (compiled loop)"
    try:
        import numbalsoda  # noqa: F401
    except ImportError:
        return {**_unavailable(peer, "", "numbalsoda"), "scenario": None}
    try:
        from maglev.simulate import kernel, pack

        pk = pack(scenarios)
        k = kernel(scenarios[0])
        n = pk.plant.n_states + pk.law.n_states
        scale = _atol_vector(scenarios[0], rtol)
        if any(not np.array_equal(_atol_vector(s, rtol), scale) for s in scenarios[1:]):
            raise ValueError("the batch's scenarios differ in their tolerances")
        addr = _lsoda_cfunc_by_address(scenarios[0]).address
        _lsoda_driver()
        drive_batch = _LSODA_DRIVER[1]
        t_end = np.array([s.solver.t_end for s in scenarios], dtype=float)
        N = len(scenarios)
        Y = np.zeros((N, n))
        args = (k.core.prepare, k.core.segment_at, pk.P, k.law_bytes(pk.L), k.fns, n, addr, scale, float(rtol), t_end,
                10_000_000)

        def run(n_threads):
            failed = [0]
            if n_threads <= 1:
                failed[0] = drive_batch(*args, 0, N, Y)
                return failed[0]
            chunk = -(-N // n_threads)
            lock = threading.Lock()

            def work(a):
                f = drive_batch(*args, a, min(N, a + chunk), Y)
                with lock:
                    failed[0] += f

            ths = [threading.Thread(target=work, args=(a,)) for a in range(0, N, chunk)]
            for th in ths:
                th.start()
            for th in ths:
                th.join()
            return failed[0]

        t0 = time.perf_counter()
        drive_batch(*args, 0, min(N, 2), Y)
        compile_s = time.perf_counter() - t0
        cores = os.cpu_count() or 1
        threads = sorted(set(threads or (1, cores)))
        traj_s = float(np.sum(t_end))
        failed = {nt: run(nt) for nt in threads}
        timed = _median_times_interleaved({nt: (lambda nt=nt: run(nt)) for nt in threads}, repeats)
        rates = {str(nt): {"threads": nt, "time_s": timed[nt][0], "times_s": timed[nt][1],
                           "traj_seconds_per_s": traj_s / timed[nt][0], "failed_runs": int(failed[nt])}
                 for nt in threads}
        # the batch's trajectories are the single runs': check one end state against the single form
        _, y_single, _ = _lsoda_solve(scenarios[-1], rtol)
        out = {"peer": peer, "available": True, "note": "", "trajectories": N, "simulated_seconds": traj_s,
               "setting": {"rtol": rtol}, "by_threads": rates, "cores": cores, "compile_s": compile_s,
               "final_state_vs_single_run_max_abs": float(np.max(np.abs(Y[-1] - y_single)))}
        if len(threads) > 1:
            out["scaling_all_vs_1"] = rates[str(threads[0])]["time_s"] / rates[str(threads[-1])]["time_s"]
        return out
    except Exception as exc:  # noqa: BLE001
        return {"peer": peer, "available": True, "note": f"failed: {exc}", "error": str(exc)}


def numbalsoda_error(sc: Scenario, rtol: float) -> float:
    """numbalsoda's max gap error against the oracle at ``rtol`` (atol scaled)."""
    ref = reference(sc)
    Y, _, _ = _lsoda_solve(sc, rtol, ref.t)
    g1, g2 = _gaps_of(sc, ref.t, Y[:, 0], Y[:, 2])
    return ref.error(ref.t, g1, g2)


def peer_numbalsoda(sc: Scenario, name: str = "", repeats: int = 7, ladder: Iterable[float] = RTOL_LADDER) -> dict[str, Any]:
    """LSODA (numbalsoda) on the kernel's compiled vector field, segment by segment."""
    peer = "numbalsoda LSODA (kernel's rhs via cfunc)"
    try:
        import numbalsoda  # noqa: F401
    except ImportError:
        return _unavailable(peer, name, "numbalsoda")
    try:
        def accuracy(rtol):
            return numbalsoda_error(sc, rtol)

        t0 = time.perf_counter()
        _lsoda_cfunc(sc)
        _lsoda_solve(sc, RTOL_LADDER[0])
        compile_s = time.perf_counter() - t0
        return _timed_peer(peer, sc, name, accuracy, lambda r: _lsoda_runner(sc, r), repeats, ladder,
                           setting_extra={"atol_form": "scalar 1 on u = y / atol_i (numbalsoda takes one atol)"},
                           stats=lambda r: dict(zip(("segments", "rhs_evaluations"), _lsoda_runner(sc, r)()[2:])),
                           compile_s=compile_s, timed="the compiled segment loop, t_eval = segment ends")
    except Exception as exc:  # noqa: BLE001
        return _failed(peer, name, exc)


# ---------------------------------------------------------------------------------------------
# 2. scipy solve_ivp on the kernel's vector field
# ---------------------------------------------------------------------------------------------


def _scipy_solve(sc: Scenario, method: str, rtol: float, grid: np.ndarray | None = None):
    """solve_ivp segment by segment; returns (states at the grid times (rows), final state,
    evaluations)."""
    from scipy.integrate import solve_ivp

    from maglev.simulate import kernel, pack

    k = kernel(sc)
    pk = pack(sc)
    P, Lr = pk.P, pk.L
    n = pk.plant.n_states + pk.law.n_states
    w = np.zeros(L.NW)
    ms = np.zeros(L.NMS)
    yfull = np.zeros(NMAX)
    k.prepare(P, Lr, w, ms, yfull)
    y = yfull[:n].copy()
    atol = _atol_vector(sc, rtol)
    dy = np.zeros(NMAX)
    ybuf = np.zeros(NMAX)
    rhs_w, Lb, fns = k.core.rhs_w, k.law_bytes(Lr), k.fns  # the compiled entry itself: no wrapper per call

    def rhs(t, yy):
        ybuf[:n] = yy
        rhs_w(P, Lb, w, ms, t, ybuf, dy, fns)
        return dy[:n].copy()

    t_end = float(sc.solver.t_end)
    g = np.zeros(0) if grid is None else np.asarray(grid, dtype=float)
    out = np.full((len(g), n), np.nan)
    t = 0.0
    nfev = 0
    while t < t_end:
        yfull[:n] = y
        b = float(k.segment_at(P, Lr, w, ms, t, yfull))
        y = yfull[:n].copy()
        last = b >= t_end
        sel = np.nonzero((g >= t) & ((g <= b) if last else (g < b)))[0]
        sol = solve_ivp(rhs, (t, b), y, method=method, rtol=rtol, atol=atol,
                        t_eval=g[sel] if len(sel) else None, dense_output=False)
        if not sol.success:
            raise RuntimeError(f"solve_ivp {method}: {sol.message}")
        nfev += int(sol.nfev)
        if len(sel):
            out[sel] = np.asarray(sol.y).T
            if g[sel[-1]] == b:
                y = np.asarray(sol.y[:, -1]).copy()
            else:  # the segment's end was not among the outputs: integrate the last bit
                tail = solve_ivp(rhs, (float(g[sel[-1]]), b), np.asarray(sol.y[:, -1]), method=method,
                                 rtol=rtol, atol=atol)
                y = np.asarray(tail.y[:, -1]).copy()
        else:
            y = np.asarray(sol.y[:, -1]).copy()
        t = b
    return out, y, nfev


def peer_scipy(sc: Scenario, method: str = "LSODA", name: str = "", repeats: int = 3,
               ladder: Iterable[float] = RTOL_LADDER) -> dict[str, Any]:
    """scipy ``solve_ivp`` (``method``) on the kernel's vector field, segment by segment."""
    peer = f"scipy solve_ivp {method} (kernel's rhs_w)"
    try:
        ref = reference(sc)
        grid = ref.t

        def accuracy(rtol):
            Y, _, _ = _scipy_solve(sc, method, rtol, grid)
            g1, g2 = _gaps_of(sc, grid, Y[:, 0], Y[:, 2])
            return ref.error(grid, g1, g2)

        def stats(rtol):
            return {"rhs_evaluations": _scipy_solve(sc, method, rtol)[2]}

        return _timed_peer(peer, sc, name, accuracy, lambda r: (lambda: _scipy_solve(sc, method, r)), repeats, ladder,
                           stats=stats, timed="solve_ivp per segment, t_eval = None (its own steps)")
    except Exception as exc:  # noqa: BLE001
        return _failed(peer, name, exc)


# ---------------------------------------------------------------------------------------------
# 3. diffrax on a JAX transcription
# ---------------------------------------------------------------------------------------------

#: Numeric fields the transcription reads from the closed loop's and the law's parameter records.
_P_FIELDS = ("kap1", "kap2", "g_eq1", "g_eq2", "ks_half1", "ks_half2", "inv_m1", "inv_m2", "rest_gap",
             "x_start", "target", "t_cmd", "t_lift", "fd1", "ft1", "fstuck1", "fd2", "ft2", "fstuck2",
             "i_max", "z01", "v01", "z02", "v02")
_L_FIELDS = ("c", "k", "lam", "ng_eq1", "ng_eq2", "nks_half1", "nks_half2", "ninv_kap1", "ninv_kap2",
             "zeta_min", "zeta_max", "i_max")


def _jax():
    """jax with float64 on the CPU (ImportError if jax is missing)."""
    import jax

    jax.config.update("jax_enable_x64", True)
    try:
        jax.config.update("jax_platforms", "cpu")
    except Exception:  # noqa: BLE001 - already initialised: the platform stays as it is
        pass
    return jax


def _structure(sc: Scenario) -> tuple:
    """The scenario's discrete choices the transcription is specialised for (static under jit);
    ValueError for what it does not transcribe."""
    from maglev.simulate import pack

    pk = pack(sc)
    p = pk.P[0]
    why = []
    if pk.plant.name != "simplified":
        why.append(f"plant {pk.plant.name!r} (only the design model eq 12)")
    if pk.law.name != "adaptive":
        why.append(f"law {pk.law.name!r} (only the adaptive law eqs 19-21)")
    if int(p["ref_kind"]) not in (0, 1):
        why.append("reference kind sine (only lift-off and step)")
    for j in (1, 2):
        if int(p[f"fk{j}"]) not in (0, 1):
            why.append(f"fault {j} not abrupt")
    if float(p["ts"]) > 0.0:
        why.append("sampled-data control")
    if int(p["track_on"]) != 0:
        why.append("track irregularities")
    if why:
        raise ValueError("the JAX transcription does not cover: " + "; ".join(why))
    return (int(p["ref_kind"]), int(p["fk1"]), int(p["fk2"]), int(p["fault_current"]),
            int(pk.L[0]["adaptation"]))


def _jax_params(sc: Scenario) -> dict[str, float]:
    from maglev.simulate import pack

    pk = pack(sc)
    p, lp = pk.P[0], pk.L[0]
    out = {f"p_{f}": float(p[f]) for f in _P_FIELDS}
    out.update({f"l_{f}": float(lp[f]) for f in _L_FIELDS})
    out["xs01"], out["xs02"] = float(p["xs0"][0]), float(p["xs0"][1])
    return out


def jax_model(structure: tuple):
    """The closed loop as JAX functions, for one ``structure`` (see :func:`_structure`):
    ``(vector_field(t, y, params), initial_state(params))``.

    A transcription of what the kernel integrates for the design model: eq (12) with the landing
    skids (maglev/plants.py ``design_deriv``), the actuator (commands clipped to [0, i_max], the
    fault on the force or on the current, the stuck offset), the adaptive law eqs (19)-(21)
    with the zero command where the square root's argument is not positive
    (maglev/laws/adaptive.py), the quintic lift-off or step reference and abrupt faults
    (maglev/signals.py), a flat track. Decisions the kernel takes on the segment's side (fault
    onset, step) are taken on t: diffrax steps to just before and just after every jump time,
    so no evaluation lies on one.
    """
    _jax()
    import jax.numpy as jnp

    ref_kind, fk1, fk2, fault_current, projection = structure

    def quintic(tau):
        tc = jnp.clip(tau, 0.0, 1.0)
        t2 = tc * tc
        return (t2 * tc * (10.0 + tc * (-15.0 + 6.0 * tc)), 30.0 * t2 * (1.0 - tc) * (1.0 - tc),
                60.0 * tc * (1.0 - tc) * (1.0 - 2.0 * tc))

    def reference(p, t):
        x0 = p["p_x_start"]
        if ref_kind == 1:  # step
            return jnp.where(t >= p["p_t_cmd"], p["p_target"], x0), 0.0 * t, 0.0 * t
        T = p["p_t_lift"]
        b, bd, bdd = quintic((t - p["p_t_cmd"]) / T)
        bd = bd / T
        bdd = bdd / (T * T)
        d = p["p_target"] - x0
        return x0 + b * d, bd * d, bdd * d

    def fault(kind, j, p, t):
        if kind == 0:
            return 1.0 + 0.0 * t, 0.0 * t
        on = t >= p[f"p_ft{j}"]
        return jnp.where(on, p[f"p_fd{j}"], 1.0), jnp.where(on, p[f"p_fstuck{j}"], 0.0)

    def law_one(lp, g_eq, ks_half, inv_kap, x, v, x_other, gap, zh, xd, xd1, xd2):
        c, k, lam = lp["l_c"], lp["l_k"], lp["l_lam"]
        e = x - xd
        ed = v - xd1
        s = c * e + ed
        gamma = k * s + c * ed + g_eq + ks_half * (x_other - x) - xd2
        arg = gap * gap * zh * gamma * inv_kap
        pos = arg > 0.0
        i = jnp.where(pos, jnp.sqrt(jnp.where(pos, arg, 1.0)), 0.0)
        rate = lam * s * gamma
        if projection == 1:
            frozen = ((arg < 0.0) | (i >= lp["l_i_max"]) | ((zh <= lp["l_zeta_min"]) & (rate < 0.0))
                      | ((zh >= lp["l_zeta_max"]) & (rate > 0.0)))
            rate = jnp.where(frozen, 0.0, rate)
        return i, rate

    def skid(p, gap, v, a):
        rest = (gap >= p["p_rest_gap"]) & (v >= 0.0)
        return jnp.where(rest, 0.0, v), jnp.where(rest, jnp.minimum(a, 0.0), a)

    def vector_field(t, y, p):
        z1, v1, z2, v2, zh1, zh2 = y[0], y[1], y[2], y[3], y[4], y[5]
        xd, xd1, xd2 = reference(p, t)
        w1, s1 = fault(fk1, 1, p, t)
        w2, s2 = fault(fk2, 2, p, t)
        gap1, gap2 = z1, z2  # flat track: z_g = 0, and the gap is the controlled variable
        i1, r1 = law_one(p, p["l_ng_eq1"], p["l_nks_half1"], p["l_ninv_kap1"], z1, v1, z2, gap1, zh1, xd, xd1, xd2)
        i2, r2 = law_one(p, p["l_ng_eq2"], p["l_nks_half2"], p["l_ninv_kap2"], z2, v2, z1, gap2, zh2, xd, xd1, xd2)
        i_max = p["p_i_max"]
        i1 = jnp.minimum(jnp.maximum(i1, 0.0), i_max)
        i2 = jnp.minimum(jnp.maximum(i2, 0.0), i_max)
        if fault_current == 1:
            ia1, ia2 = jnp.maximum(w1 * i1 + s1, 0.0), jnp.maximum(w2 * i2 + s2, 0.0)
            e1, e2 = 1.0, 1.0
        else:
            ia1, ia2 = jnp.maximum(i1 + s1, 0.0), jnp.maximum(i2 + s2, 0.0)
            e1, e2 = w1, w2
        q1 = ia1 / gap1
        q2 = ia2 / gap2
        F1 = e1 * p["p_kap1"] * q1 * q1
        F2 = e2 * p["p_kap2"] * q2 * q2
        a1 = p["p_g_eq1"] - F1 * p["p_inv_m1"] + p["p_ks_half1"] * (z2 - z1)
        a2 = p["p_g_eq2"] - F2 * p["p_inv_m2"] + p["p_ks_half2"] * (z1 - z2)
        dz1, dv1 = skid(p, gap1, v1, a1)
        dz2, dv2 = skid(p, gap2, v2, a2)
        return jnp.stack([dz1, dv1, dz2, dv2, r1, r2])

    def initial_state(p):
        return jnp.stack([p["p_z01"], p["p_v01"], p["p_z02"], p["p_v02"], p["xs01"], p["xs02"]])

    return vector_field, initial_state


_DIFFRAX_FNS: dict[tuple, Any] = {}


def _diffrax_fn(structure: tuple, t_end: float, jump_ts: tuple, grid: bool, batched: bool,
                max_steps: int = 2_000_000):
    """A jit-compiled diffrax solve ``fn(params, rtol, atol[, ts])`` -> (states at ts or the
    final state, accepted steps, rejected steps, success); under ``jax.vmap`` over the
    parameters when ``batched``. The tolerances are traced: one compilation serves the ladder."""
    key = (structure, t_end, jump_ts, grid, batched, max_steps)
    fn = _DIFFRAX_FNS.get(key)
    if fn is not None:
        return fn
    jax = _jax()
    import diffrax
    import jax.numpy as jnp

    vf, y0_of = jax_model(structure)
    term = diffrax.ODETerm(vf)
    jumps = jnp.asarray(jump_ts, dtype=jnp.float64) if jump_ts else None

    def controller(rtol, atol):
        pid = diffrax.PIDController(rtol=rtol, atol=atol)
        if jumps is None:
            return pid
        if hasattr(diffrax, "ClipStepSizeController"):
            return diffrax.ClipStepSizeController(pid, jump_ts=jumps)
        return diffrax.PIDController(rtol=rtol, atol=atol, jump_ts=jumps)  # diffrax < 0.7

    def solve(params, rtol, atol, saveat):
        sol = diffrax.diffeqsolve(term, diffrax.Tsit5(), t0=0.0, t1=t_end, dt0=None, y0=y0_of(params),
                                  args=params, stepsize_controller=controller(rtol, atol), saveat=saveat,
                                  max_steps=max_steps, throw=False)
        return (sol.ys, sol.stats["num_accepted_steps"], sol.stats["num_rejected_steps"],
                sol.result == diffrax.RESULTS.successful)

    if grid:
        def one(params, rtol, atol, ts):
            return solve(params, rtol, atol, diffrax.SaveAt(ts=ts))
        fn = jax.jit(jax.vmap(one, in_axes=(0, None, None, None)) if batched else one)
    else:
        def one(params, rtol, atol):
            return solve(params, rtol, atol, diffrax.SaveAt(t1=True))
        fn = jax.jit(jax.vmap(one, in_axes=(0, None, None)) if batched else one)
    _DIFFRAX_FNS[key] = fn
    return fn


def _diffrax_setup(sc: Scenario) -> tuple:
    return _structure(sc), float(sc.solver.t_end), tuple(_breakpoints(sc))


def _tols(sc: Scenario, rtol: float):
    import jax.numpy as jnp

    return jnp.asarray(rtol, dtype=jnp.float64), jnp.asarray(_atol_vector(sc, rtol))


def _jnp_params(scs: list[Scenario]) -> dict:
    """The transcription's parameters: scalars for one scenario, stacked for several."""
    import jax.numpy as jnp

    rows = [_jax_params(s) for s in scs]
    if len(rows) == 1:
        return {k: jnp.asarray(v) for k, v in rows[0].items()}
    return {k: jnp.asarray([r[k] for r in rows]) for k in rows[0]}


def _diffrax_runner(sc: Scenario, rtol: float, grid: np.ndarray | None = None):
    """A function running the jitted diffrax solve over the horizon and returning the states
    (rows: at the grid times, or the final state), accepted and rejected steps; the arguments
    are built here, once."""
    _jax()
    import jax.numpy as jnp

    fn = _diffrax_fn(*_diffrax_setup(sc), grid is not None, False)
    args = (_jnp_params([sc]), *_tols(sc, rtol)) + ((jnp.asarray(grid),) if grid is not None else ())

    def run():
        ys, acc, rej, ok = fn(*args)
        ys = np.asarray(ys.block_until_ready())
        if not bool(ok):
            raise RuntimeError("diffrax did not finish (max_steps reached or a step failed)")
        return ys, int(acc), int(rej)

    return run


def _diffrax_run(sc: Scenario, rtol: float, grid: np.ndarray | None = None) -> tuple[np.ndarray, int, int]:
    return _diffrax_runner(sc, rtol, grid)()


def diffrax_error(sc: Scenario, rtol: float) -> float:
    """diffrax's max gap error against the oracle at ``rtol`` (atol scaled)."""
    ref = reference(sc)
    ys, _, _ = _diffrax_run(sc, rtol, ref.t)
    return ref.error(ref.t, ys[:, 0], ys[:, 2])


def peer_diffrax(sc: Scenario, name: str = "", repeats: int = 7, ladder: Iterable[float] = RTOL_LADDER) -> dict[str, Any]:
    """diffrax Tsit5 + PID controller, the breakpoints as jump times, on the JAX transcription
    (jit-compiled before timing)."""
    peer = "diffrax Tsit5 + PIDController (JAX transcription, jit)"
    try:
        _jax()
        import diffrax  # noqa: F401
    except ImportError as exc:
        return _unavailable(peer, name, "diffrax" if "diffrax" in str(exc) else "jax")
    try:
        _structure(sc)
    except ValueError as exc:
        return _result(peer, name, note=str(exc), supported=False)
    try:
        def accuracy(rtol):
            return diffrax_error(sc, rtol)

        def stats(rtol):
            _, acc, rej = _diffrax_run(sc, rtol)
            return {"steps": acc, "rejected_steps": rej}

        t0 = time.perf_counter()
        _diffrax_run(sc, RTOL_LADDER[0])
        compile_s = time.perf_counter() - t0
        import jax

        return _timed_peer(peer, sc, name, accuracy, lambda r: _diffrax_runner(sc, r), repeats, ladder, stats=stats,
                           setting_extra={"jump_ts": list(_breakpoints(sc))},
                           compile_s_first_rung=compile_s, jax_version=jax.__version__,
                           diffrax_version=diffrax.__version__, devices=[str(d) for d in jax.devices()],
                           timed="the jitted solve (compiled before timing), SaveAt(t1=True)")
    except Exception as exc:  # noqa: BLE001
        return _failed(peer, name, exc)


def diffrax_batch(scenarios: list[Scenario], rtol: float, repeats: int = 3) -> dict[str, Any]:
    """Rate of a ``jax.vmap`` batch over the scenarios (they may differ in parameters only, not
    in structure or breakpoints), in trajectory-seconds per second."""
    peer = "diffrax Tsit5 vmap batch"
    try:
        _jax()
        import diffrax  # noqa: F401
    except ImportError as exc:
        return {**_unavailable(peer, "", "diffrax" if "diffrax" in str(exc) else "jax"), "scenario": None}
    try:
        setups = {_diffrax_setup(s) for s in scenarios}
        if len(setups) != 1 or len({tuple(_atol_vector(s, rtol)) for s in scenarios}) != 1:
            raise ValueError("the batch's scenarios differ in structure, tolerances, horizon or breakpoints")
        fn = _diffrax_fn(*setups.pop(), False, True)
        params = _jnp_params(scenarios)
        rt, at = _tols(scenarios[0], rtol)
        t0 = time.perf_counter()
        res = fn(params, rt, at)
        res[0].block_until_ready()
        compile_s = time.perf_counter() - t0
        ok = np.asarray(res[3])

        def run():
            fn(params, rt, at)[0].block_until_ready()

        t_med, times = _median_time(run, repeats)
        traj_s = sum(s.solver.t_end for s in scenarios)
        return {"peer": peer, "available": True, "note": "" if ok.all() else f"{int((~ok).sum())} runs failed",
                "trajectories": len(scenarios), "simulated_seconds": traj_s,
                "setting": {"rtol": rtol}, "time_s": t_med, "times_s": times, "compile_s": compile_s,
                "traj_seconds_per_s": traj_s / t_med, "failed_runs": int((~ok).sum()),
                "steps_max": int(np.max(np.asarray(res[1]))), "steps_mean": float(np.mean(np.asarray(res[1])))}
    except Exception as exc:  # noqa: BLE001
        return {"peer": peer, "available": True, "note": f"failed: {exc}", "error": str(exc)}


# ---------------------------------------------------------------------------------------------
# Side by side
# ---------------------------------------------------------------------------------------------


def _named(scenarios) -> dict[str, Scenario]:
    if scenarios is None:
        return default_scenarios()
    if isinstance(scenarios, Scenario):
        return {"scenario": scenarios}
    if isinstance(scenarios, Mapping):
        return dict(scenarios)
    return {f"scenario{i}": s for i, s in enumerate(scenarios)}


def _versions() -> dict[str, str | None]:
    out = {}
    for mod in ("numpy", "scipy", "numba", "numbalsoda", "jax", "jaxlib", "diffrax"):
        try:
            from importlib.metadata import version

            out[mod] = version(mod)
        except Exception:  # noqa: BLE001
            out[mod] = None
    return out


def _with_load(fn: Callable[[], dict]) -> dict:
    before = machine_load()
    out = fn()
    out["load_avg_before"] = before
    out["load_avg_after"] = machine_load()
    return out


#: The single-run ratios against numbalsoda are medians over this many rounds; a round times
#: the kernel (simulate, compiled run, integration alone) and numbalsoda in turn, each the
#: median of INTERLEAVED_BLOCK calls at its chosen setting (the first call of a block warms the
#: caches the one before it used). Timed in one block per peer, one after the other, a slow
#: minute of the shared machine fell on one peer and moved the ratio by half: numbalsoda /
#: kernel on the hold read 0.36, 0.47 and 0.67 in three runs of the same code. scipy is timed
#: in its own block: one call allocates enough to trigger the garbage collector in the next
#: peer's call (interleaved call by call, the kernel's simulate() read 0.64 ms for 0.17).
INTERLEAVED_ROUNDS = 15
INTERLEAVED_BLOCK = 5


def _interleaved(peers: list[dict[str, Any]], rounds: int, block: int = INTERLEAVED_BLOCK) -> dict[str, Any] | None:
    """The kernel's three figures and numbalsoda in turn, ``rounds`` times, each the median of
    ``block`` calls; the medians of each one's times and of the ratios round by round."""
    by = {p["peer"]: p for p in peers if p.get("_run") is not None}
    kern = next((p for name, p in by.items() if name.startswith("maglev-ftc")), None)
    if kern is None:
        return None
    fns: dict[str, Callable[[], Any]] = {"kernel": kern["_run"], "kernel_run_only": kern["_run_only"],
                                         "kernel_integration_only": kern["_integration_only"]}
    for name, p in by.items():
        if name.startswith("numbalsoda"):
            fns[name] = p["_run"]
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(max(1, rounds)):
        for k, fn in fns.items():
            times[k].append(_median_time(fn, block)[0])
    ratios = {}
    for name in fns:
        if name.startswith("kernel"):
            continue
        for base in ("kernel", "kernel_run_only", "kernel_integration_only"):
            r = sorted(a / b for a, b in zip(times[name], times[base]))
            ratios[f"{name} / {base}"] = {"median": statistics.median(r), "min_max": [r[0], r[-1]]}
    return {"rounds": rounds, "block": block, "median_time_s": {k: statistics.median(v) for k, v in times.items()},
            "ratios": ratios}


def compare_single(scenarios=None, repeats: int = 7, ladder: Iterable[float] = RTOL_LADDER,
                   scipy_repeats: int | None = None, rounds: int = INTERLEAVED_ROUNDS) -> dict[str, Any]:
    """Every peer on every scenario (default :func:`default_scenarios`) in this process, as a
    JSON-ready dict. ``scipy_repeats`` (default min(repeats, 3)): scipy is slow. Besides each
    peer's own median, ``interleaved`` holds the kernel and numbalsoda timed in turn over
    ``rounds`` rounds (:func:`_interleaved`), and the ratios' medians over the rounds."""
    from maglev.output import provenance, to_jsonable

    ladder = tuple(ladder)
    sr = min(repeats, 3) if scipy_repeats is None else scipy_repeats
    doc: dict[str, Any] = {"target_gap_error_m": TARGET_GAP_ERROR_M, "ladder_rtol": list(ladder),
                           "atol_rule": "each state's atol = the scenario's solver.atol.* x rtol / solver.rtol",
                           "repeats": repeats, "scipy_repeats": sr, "load_avg_start": machine_load(),
                           "versions": _versions(), "scenarios": []}
    for name, sc in _named(scenarios).items():
        t0 = time.perf_counter()
        try:
            ref = reference(sc).summary()
        except Exception as exc:  # noqa: BLE001
            ref = {"error": str(exc)}
        ref["wall_s_with_self_check"] = time.perf_counter() - t0
        peers = [
            _with_load(lambda: peer_kernel(sc, name, repeats, ladder)),
            _with_load(lambda: peer_numbalsoda(sc, name, repeats, ladder)),
            _with_load(lambda: peer_scipy(sc, "LSODA", name, sr, ladder)),
            _with_load(lambda: peer_scipy(sc, "DOP853", name, sr, ladder)),
            _with_load(lambda: peer_diffrax(sc, name, repeats, ladder)),
        ]
        inter = _interleaved(peers, rounds) if rounds > 0 else None
        for p in peers:
            for key in [k for k in p if k.startswith("_")]:
                del p[key]
        k_time = peers[0].get("time_s", math.nan)
        k_run = peers[0].get("time_s_run_only", math.nan)
        for p in peers:
            t = p.get("time_s", math.nan)
            ok = math.isfinite(t)
            p["time_vs_kernel"] = t / k_time if (ok and k_time and math.isfinite(k_time)) else math.nan
            p["time_vs_kernel_run_only"] = t / k_run if (ok and k_run and math.isfinite(k_run)) else math.nan
        doc["scenarios"].append({"name": name, "t_end_s": sc.solver.t_end, "breakpoints": _breakpoints(sc),
                                 "reference": ref, "peers": peers, "interleaved": inter})
    doc["load_avg_end"] = machine_load()
    doc["provenance"] = provenance()
    return to_jsonable(doc)


def compare_batch(n: int = 1000, t_end: float = 15.0, repeats: int = 3,
                  ladder: Iterable[float] = RTOL_LADDER, threads: Iterable[int] | None = None) -> dict[str, Any]:
    """Batch rates side by side: n variants of Experiment 1 case 2 over ``t_end`` with
    varpi_1 in [0.3, 1.0]; the kernel's ``simulate_batch`` and numbalsoda's compiled loop on 1
    thread and on all cores, and diffrax under ``jax.vmap``. Each peer's setting is the loosest rung meeting the target on
    the paper's case (varpi_1 = 0.5 over the same horizon); its accuracy at that setting is
    re-measured on the batch's two extremes (varpi_1 = 0.3 and 1.0)."""
    from maglev.output import provenance, to_jsonable

    ladder = tuple(ladder)
    scs = batch_scenarios(n, t_end)
    base = experiment(1, 2).with_updates({"solver.t_end": t_end})
    probes = [scs[0], scs[-1]] if n > 1 else [scs[0]]
    doc: dict[str, Any] = {"trajectories": n, "t_end_s": t_end, "fault_degrees": [0.3, 1.0],
                           "target_gap_error_m": TARGET_GAP_ERROR_M, "repeats": repeats,
                           "load_avg_start": machine_load(), "cores": os.cpu_count(),
                           "versions": _versions(), "peers": []}

    def spot(err_fn, rtol):
        try:
            return max(err_fn(s, rtol) for s in probes)
        except Exception as exc:  # noqa: BLE001
            return f"failed: {exc}"

    def kernel_part():
        rtol, err, tried = _ladder(lambda r: kernel_error(base, r), ladder)
        out = kernel_batch(scs, rtol, threads, repeats)
        out.update({"setting_from": {"rtol": rtol, "max_gap_error_m": err, "ladder": tried},
                    "max_gap_error_m_extremes": spot(kernel_error, rtol)})
        return out

    def diffrax_part():
        try:
            _jax()
            import diffrax  # noqa: F401
        except ImportError as exc:
            return _unavailable("diffrax Tsit5 vmap batch", "", "diffrax" if "diffrax" in str(exc) else "jax")
        rtol, err, tried = _ladder(lambda r: diffrax_error(base, r), ladder)
        out = diffrax_batch(scs, rtol, repeats)
        out.update({"setting_from": {"rtol": rtol, "max_gap_error_m": err, "ladder": tried},
                    "max_gap_error_m_extremes": spot(diffrax_error, rtol)})
        return out

    def numbalsoda_part():
        try:
            import numbalsoda  # noqa: F401
        except ImportError:
            return _unavailable("numbalsoda LSODA batch (compiled loop)", "", "numbalsoda")
        rtol, err, tried = _ladder(lambda r: numbalsoda_error(base, r), ladder)
        out = numbalsoda_batch(scs, rtol, threads, repeats)
        out.update({"setting_from": {"rtol": rtol, "max_gap_error_m": err, "ladder": tried},
                    "max_gap_error_m_extremes": spot(numbalsoda_error, rtol)})
        return out

    doc["peers"].append(_with_load(kernel_part))
    doc["peers"].append(_with_load(numbalsoda_part))
    doc["peers"].append(_with_load(diffrax_part))
    doc["load_avg_end"] = machine_load()
    doc["provenance"] = provenance()
    return to_jsonable(doc)
