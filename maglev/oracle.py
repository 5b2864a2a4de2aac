"""An independent integrator for the same closed loop: scipy ``solve_ivp`` at tight tolerance.

It integrates :func:`maglev.kernel.deriv_flat` — the kernel's own vector field, so the oracle
checks the integration, not a second copy of the physics — piecewise between the kernel's
discontinuities (fault onsets, the step command, intermittent windows), each at the grid point
where the kernel places it. Contact and drop end it as they end the kernel. Continuous-time
control only: a sampled controller's zero-order hold is not an ODE.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from . import kernel as K
from .params import ParameterError, Scenario
from .simulate import pack

__all__ = ["oracle_trajectory", "breakpoints"]


def _snap(t0: float, dt: float) -> float:
    """The grid point at which the kernel (deciding at step midpoints) applies a jump at t0."""
    return math.ceil((t0 - 0.5 * dt) / dt - 1e-9) * dt


def breakpoints(sc: Scenario, dt: float) -> list[float]:
    """Times at which the closed loop's right-hand side jumps, as the kernel places them."""
    t_end = sc.solver.t_end
    times = set()
    if sc.reference.kind == "step":
        times.add(_snap(sc.reference.t_command, dt))
    for f in (sc.fault_left, sc.fault_right):
        if f.kind == "none":
            continue
        times.add(_snap(f.time, dt))
        if f.kind == "intermittent":
            t = f.time
            while t < t_end:
                times.add(_snap(t, dt))
                times.add(_snap(t + f.duty * f.period, dt))
                t += f.period
    return sorted(t for t in times if 0.0 < t < t_end)


def oracle_trajectory(sc: Scenario, t_eval: np.ndarray, method: str = "LSODA",
                      rtol: float = 1e-10, atol: float = 1e-13) -> dict[str, np.ndarray]:
    """States of ``sc`` at the times ``t_eval`` (sorted, within the horizon) by ``solve_ivp``.

    Returns ``{"t", "z1", "z2", "v1", "v2", "zeta_hat1", "zeta_hat2", "status"}``; the arrays
    stop where a contact or drop ends the run.
    """
    if sc.control.rate_hz > 0:
        raise ParameterError("control.rate_hz", "the oracle integrates continuous-time control only (set 0)")
    p = pack(sc)[0]
    dt = float(p["dt"])
    y = np.zeros(K.NX)
    y[K.Z1], y[K.Z2] = sc.initial_gaps
    y[K.V1], y[K.V2] = sc.initial.velocity1, sc.initial.velocity2
    y[K.ZH1], y[K.ZH2] = float(p["zh01"]), float(p["zh02"])
    if sc.model.plant == "full":
        aux = np.zeros(K.NAUX)
        ex = np.zeros(K.NEX)
        K.exogenous(p, 0.0, 0.5 * dt, ex)
        K.deriv(p, ex, y, np.full(2, -1.0), np.zeros(K.NX), aux)
        y[K.H] = 0.5 * (y[K.Z1] + y[K.Z2]) + sc.plant.load_mass * sc.plant.g / (2 * sc.plant.ks)
        y[K.I1], y[K.I2] = aux[K.A_IC1], aux[K.A_IC2]
        y[K.Q1], y[K.Q2] = y[K.I1] / sc.full.loop_bandwidth, y[K.I2] / sc.full.loop_bandwidth
    t_end = sc.solver.t_end
    # The kernel's n * dt may overshoot t_end by rounding: such samples are taken at t_end.
    t_eval = np.minimum(np.asarray(t_eval, dtype=float), t_end)
    edges = [0.0] + breakpoints(sc, dt) + [t_end]
    rest, min_gap = sc.plant.rest_gap, sc.solver.min_gap

    def contact(t, yy, tm):
        return min(yy[K.Z1] - _zg(p, t, 0), yy[K.Z2] - _zg(p, t, 1)) - min_gap

    def drop(t, yy, tm):
        # Crossing from above the skids down onto them: a lifted magnet falling back.
        return rest - 1e-9 - max(yy[K.Z1] - _zg(p, t, 0), yy[K.Z2] - _zg(p, t, 1))

    contact.terminal = drop.terminal = True
    drop.direction = -1.0
    ts, ys = [], []
    status = "ok"
    for a, b in zip(edges[:-1], edges[1:]):
        tm = 0.5 * (a + b)
        last = b == t_end
        sel = t_eval[(t_eval >= a) & ((t_eval <= b) if last else (t_eval < b))]

        def rhs(t, yy, tm=tm):
            dy = np.empty(K.NX)
            K.deriv_flat(p, t, tm, yy, dy)
            return dy

        # The segment's end is always evaluated: it starts the next segment.
        extra = not (len(sel) and sel[-1] == b)
        sol = solve_ivp(rhs, (a, b), y, method=method, rtol=rtol, atol=atol,
                        t_eval=np.append(sel, b) if extra else sel, events=(contact, drop), args=(tm,))
        keep = len(sol.t) - 1 if (extra and sol.status == 0) else len(sol.t)
        ts.append(sol.t[:keep])
        ys.append(sol.y[:, :keep])
        if sol.status == 1:
            status = "contact" if len(sol.t_events[0]) else "drop"
            break
        if not sol.success:
            status = "diverged"
            break
        y = sol.y[:, -1]
    T = np.concatenate(ts)
    Y = np.concatenate(ys, axis=1) if ys else np.zeros((K.NX, 0))
    return {"t": T, "z1": Y[K.Z1], "z2": Y[K.Z2], "v1": Y[K.V1], "v2": Y[K.V2],
            "zeta_hat1": Y[K.ZH1], "zeta_hat2": Y[K.ZH2], "status": status}


def _zg(p, t, side):
    z1, _, z2, _ = K.track(p, t)
    return z1 if side == 0 else z2
