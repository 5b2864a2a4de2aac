"""LSODA compiled in numba (numbalsoda) as a peer (peer 1 of :mod:`verify.bench.peers`), on the
kernel's own compiled vector field through a ``numba.cfunc``.

numbalsoda takes one scalar atol, so it integrates the state divided by the per-state atol
(u_i = y_i / atol_i with atol 1: the same weighted norm). A compiled segment loop drives it
between the kernel's breakpoints; a batch runs the same loop over the scenarios' records, on
threads over disjoint ranges. numbalsoda is optional (``pip install -e '.[peers]'``, built from
source with a Fortran compiler): imported only where it is used.
"""

from __future__ import annotations

import os
import threading
import time
from typing import Any, Iterable

import numba as nb
import numpy as np

from maglev import field
from maglev import layout as L
from maglev.integrate import NMAX
from maglev.params import Scenario
from maglev.simulate import kernel, pack, signal_names

from ..harness import median_times_interleaved
from .common import (
    RTOL_LADDER,
    atol_vector,
    failed_result,
    gaps_of,
    reference,
    timed_peer,
    unavailable,
)

__all__ = ["peer_numbalsoda", "numbalsoda_batch", "numbalsoda_error", "lsoda_solve"]


# The cfunc's data buffer: the kernel's work array w, the observer state ms, then scratch y, dy
# and the per-state scale (atol_i) of the integrated variables u = y / scale, then a counter of
# the evaluations.
_B_W = 0
_B_MS = L.NW
_B_Y = _B_MS + L.NMS
_B_DY = _B_Y + NMAX
_B_S = _B_DY + NMAX
_B_NFEV = _B_S + NMAX
_B_PADDR = _B_NFEV + 1  # the addresses of the parameter records the cfunc reads
_B_LADDR = _B_PADDR + 1
_NBUF = _B_LADDR + 1

_LSODA_CFUNCS: dict[tuple, Any] = {}
_LSODA_DRIVER: list = []


def _lsoda_cfunc(sc: Scenario):
    """A numba cfunc with numbalsoda's signature calling the kernel's ``rhs``: u -> du with
    u = y / scale. The scenario's parameter records are read through their addresses in the
    data buffer (:data:`_B_PADDR`, :data:`_B_LADDR`), so one cfunc serves every scenario of the
    same (plant, law), a single run's and a batch's alike (compiled once per process)."""
    k = kernel(sc)
    pk = pack(sc)
    key = (tuple(k.fns), pk.P.dtype.descr.__repr__(), pk.L.dtype.descr.__repr__())
    hit = _LSODA_CFUNCS.get(key)
    if hit is not None:
        return hit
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
    k = kernel(sc)
    pk = pack(sc)
    P, Lr = pk.P, k.law_bytes(pk.L)
    n = pk.plant.n_states + pk.law.n_states
    addr = _lsoda_cfunc(sc).address
    drive = _lsoda_driver()
    prepare, segment_at, fns = k.core.prepare, k.core.segment_at, k.fns
    scale = atol_vector(sc, rtol)
    g = np.zeros(0) if grid is None else np.asarray(grid, dtype=float)
    rtol, t_end, mxstep = float(rtol), float(sc.solver.t_end), int(mxstep)

    def run():
        buf = np.zeros(_NBUF)
        y = np.zeros(NMAX)
        prepare(P, Lr, buf[_B_W:_B_W + L.NW], buf[_B_MS:_B_MS + L.NMS], y, fns)
        buf[_B_S:_B_S + n] = scale
        buf[_B_PADDR] = float(P.ctypes.data)  # P and Lr live as long as this closure
        buf[_B_LADDR] = float(Lr.ctypes.data)
        out = np.full((len(g), n), np.nan)
        ok, segs = drive(segment_at, P, Lr, fns, buf, y, n, addr, rtol, t_end, g, out, mxstep)
        if not ok:
            raise RuntimeError("LSODA failed (istate <= 0)")
        return out, y[:n].copy(), int(segs), int(buf[_B_NFEV])

    return run


def lsoda_solve(sc: Scenario, rtol: float, grid: np.ndarray | None = None, mxstep: int = 10_000_000):
    """LSODA over the horizon: (states at the grid times (rows), final state, segments)."""
    return _lsoda_runner(sc, rtol, grid, mxstep)()[:3]


def numbalsoda_batch(scenarios: list[Scenario], rtol: float, threads: Iterable[int] | None = None,
                     repeats: int = 3) -> dict[str, Any]:
    """Batch rate of LSODA (numbalsoda) on the kernel's vector field, one trajectory after
    another in a compiled loop (final states only), on each thread count (threads run disjoint
    ranges), in trajectory-seconds per second."""
    peer = "numbalsoda LSODA batch (compiled loop)"
    try:
        import numbalsoda  # noqa: F401
    except ImportError:
        return {**unavailable(peer, "", "numbalsoda"), "scenario": None}
    try:
        pk = pack(scenarios)
        k = kernel(scenarios[0])
        n = pk.plant.n_states + pk.law.n_states
        scale = atol_vector(scenarios[0], rtol)
        if any(not np.array_equal(atol_vector(s, rtol), scale) for s in scenarios[1:]):
            raise ValueError("the batch's scenarios differ in their tolerances")
        addr = _lsoda_cfunc(scenarios[0]).address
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
        timed = median_times_interleaved({nt: (lambda nt=nt: run(nt)) for nt in threads}, repeats)
        rates = {str(nt): {"threads": nt, "time_s": timed[nt][0], "times_s": timed[nt][1],
                           "traj_seconds_per_s": traj_s / timed[nt][0], "failed_runs": int(failed[nt])}
                 for nt in threads}
        # the batch's trajectories are the single runs': check one end state against the single form
        _, y_single, _ = lsoda_solve(scenarios[-1], rtol)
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
    Y, _, _ = lsoda_solve(sc, rtol, ref.t)
    g1, g2 = gaps_of(sc, ref.t, Y[:, 0], Y[:, 2])
    return ref.error(ref.t, g1, g2)


def peer_numbalsoda(sc: Scenario, name: str = "", repeats: int = 7, ladder: Iterable[float] = RTOL_LADDER) -> dict[str, Any]:
    """LSODA (numbalsoda) on the kernel's compiled vector field, segment by segment."""
    peer = "numbalsoda LSODA (kernel's rhs via cfunc)"
    try:
        import numbalsoda  # noqa: F401
    except ImportError:
        return unavailable(peer, name, "numbalsoda")
    try:
        def accuracy(rtol):
            return numbalsoda_error(sc, rtol)

        t0 = time.perf_counter()
        _lsoda_cfunc(sc)
        lsoda_solve(sc, RTOL_LADDER[0])
        compile_s = time.perf_counter() - t0
        return timed_peer(peer, sc, name, accuracy, lambda r: _lsoda_runner(sc, r), repeats, ladder,
                           setting_extra={"atol_form": "scalar 1 on u = y / atol_i (numbalsoda takes one atol)"},
                           stats=lambda r: dict(zip(("segments", "rhs_evaluations"), _lsoda_runner(sc, r)()[2:])),
                           compile_s=compile_s, timed="the compiled segment loop, t_eval = segment ends")
    except Exception as exc:  # noqa: BLE001
        return failed_result(peer, name, exc)
