"""scipy ``solve_ivp`` as a peer (peer 2 of :mod:`verify.bench.peers`): LSODA or DOP853 on the
kernel's compiled vector field (``rhs_w``, the entry itself), a Python call per evaluation,
segment by segment between the kernel's breakpoints.
"""

from __future__ import annotations

from typing import Any, Iterable

import numpy as np
from scipy.integrate import solve_ivp

from maglev import layout as L
from maglev.integrate import NMAX
from maglev.params import Scenario
from maglev.simulate import kernel, pack

from .common import (
    RTOL_LADDER,
    atol_vector,
    failed_result,
    gaps_of,
    reference,
    timed_peer,
)

__all__ = ["peer_scipy", "scipy_solve"]


def scipy_solve(sc: Scenario, method: str, rtol: float, grid: np.ndarray | None = None):
    """solve_ivp segment by segment; returns (states at the grid times (rows), final state,
    evaluations)."""
    k = kernel(sc)
    pk = pack(sc)
    P, Lr = pk.P, pk.L
    n = pk.plant.n_states + pk.law.n_states
    w = np.zeros(L.NW)
    ms = np.zeros(L.NMS)
    yfull = np.zeros(NMAX)
    k.prepare(P, Lr, w, ms, yfull)
    y = yfull[:n].copy()
    atol = atol_vector(sc, rtol)
    dy = np.zeros(NMAX)
    ybuf = np.zeros(NMAX)
    Lb, fns = k.law_bytes(Lr), k.fns
    rhs_w = k.compiled("rhs_w", P, Lb, w, ms, 0.0, ybuf, dy, fns)  # the entry itself: no wrapper per call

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
            Y, _, _ = scipy_solve(sc, method, rtol, grid)
            g1, g2 = gaps_of(sc, grid, Y[:, 0], Y[:, 2])
            return ref.error(grid, g1, g2)

        def stats(rtol):
            return {"rhs_evaluations": scipy_solve(sc, method, rtol)[2]}

        return timed_peer(peer, sc, name, accuracy, lambda r: (lambda: scipy_solve(sc, method, r)), repeats, ladder,
                           stats=stats, timed="solve_ivp per segment, t_eval = None (its own steps)")
    except Exception as exc:  # noqa: BLE001
        return failed_result(peer, name, exc)
