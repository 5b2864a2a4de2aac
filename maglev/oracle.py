"""An independent integrator for the same closed loop: scipy ``solve_ivp`` at tight tolerance.

It integrates the kernel's own vector field (``rhs_w`` of the generated kernel, :mod:`maglev.
kernelgen`), so the oracle checks the integration, not a second copy of the physics. It starts
from the kernel's own initial state (``prepare``), stops at the kernel's own breakpoints and
applies the kernel's own discrete updates there (``segment_at``: a sampled controller's sample,
noise included), so continuous-time and sampled-data control are both covered. Contact ends it;
a magnet reaching its skids ends it as a drop if it had lifted off and is otherwise reset onto
them, as in the kernel; each located by scipy's event search.

Cost: a Python call per evaluation and a ``solve_ivp`` call per segment, so sampled control at
10 kHz costs about a second per simulated second. The oracle is for checking, not for sweeps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from . import layout as L
from .params import Scenario
from .simulate import kernel, pack

__all__ = ["OracleResult", "oracle", "oracle_trajectory", "ORACLE_RTOL", "ORACLE_ATOL_FACTOR",
           "ORACLE_METHOD"]

#: The oracle's tolerances: rtol, and its atol per state as this factor times the kernel's.
ORACLE_METHOD = "LSODA"
ORACLE_RTOL = 1e-11
ORACLE_ATOL_FACTOR = 1e-3
#: The skids' event surface sits this far above them, so that a magnet at rest on them (exactly
#: at rest_gap) is not an event at every step [m].
_SKID_OFFSET_M = 1e-12


@dataclass
class OracleResult:
    """States at the requested times (columns of ``y``, names in ``states``), the status and
    the time the run ended (a located event or the horizon)."""

    t: np.ndarray
    y: np.ndarray
    states: list[str]
    status: str
    t_end: float
    method: str
    rtol: float
    segments: int = 0
    extra: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "t":
            return self.t
        return self.y[self.states.index(name)]

    def gaps(self, sc: Scenario) -> tuple[np.ndarray, np.ndarray]:
        """Both gaps at the requested times (z_j - z_gj)."""
        k = kernel(sc)
        pk = pack(sc)
        w = np.zeros(L.NW)
        ms = np.zeros(L.NMS)
        k.prepare(pk.P, pk.L, w, ms, np.zeros(24))
        z1, z2 = self["z1"], self["z2"]
        g1 = np.empty_like(z1)
        g2 = np.empty_like(z2)
        track = k.compiled("track_at", pk.P, w, 0.0)  # the entry itself: no wrapper per time
        for i, t in enumerate(self.t):
            zg1, _, zg2, _ = track(pk.P, w, float(t))
            g1[i], g2[i] = z1[i] - zg1, z2[i] - zg2
        return g1, g2


def oracle(sc: Scenario, t_eval, method: str = ORACLE_METHOD, rtol: float = ORACLE_RTOL,
           atol_factor: float = ORACLE_ATOL_FACTOR) -> OracleResult:
    """Integrate ``sc`` with ``solve_ivp`` and return its states at ``t_eval`` (clipped to the
    horizon; only times before the run ended are returned)."""
    k = kernel(sc)
    pk = pack(sc)
    P, Lr = pk.P, pk.L
    p = P[0]
    law, plant = pk.law, pk.plant
    n = plant.n_states + law.n_states
    states = list(plant.states) + law.state_names()
    w = np.zeros(L.NW)
    ms = np.zeros(L.NMS)
    ybuf = np.zeros(24)
    k.prepare(P, Lr, w, ms, ybuf)
    y = ybuf[:n].copy()
    atol = np.asarray(p["atol"][:n], dtype=float) * atol_factor
    t_end = float(p["t_end"])
    t_eval = np.minimum(np.sort(np.asarray(t_eval, dtype=float)), t_end)
    rest, min_gap, lift_gap = float(p["rest_gap"]), float(p["min_gap"]), float(p["lift_gap"])
    dy = np.zeros(24)
    yfull = np.zeros(24)

    Lb, fns = k.law_bytes(Lr), k.fns
    rhs_w = k.compiled("rhs_w", P, Lb, w, ms, 0.0, yfull, dy, fns)  # the entry itself: no wrapper per call

    def rhs(t, yy):
        yfull[:n] = yy
        rhs_w(P, Lb, w, ms, t, yfull, dy, fns)
        return dy[:n].copy()

    # The reference at t, for the five event functions, which scipy evaluates at the same t one
    # after another: computed once per t, by the entry itself (no wrapper per call), and
    # forgotten at each segment (segment_at may move the reference's state in w).
    track = k.compiled("track_at", P, w, 0.0)
    ref = [math.nan, 0.0, 0.0]  # t, zg1, zg2 of the last track_at

    def gaps_at(t, yy):
        if t != ref[0]:
            zg1, _, zg2, _ = track(P, w, t)
            ref[:] = t, zg1, zg2
        return yy[0] - ref[1], yy[2] - ref[2]

    def contact(t, yy):
        g1, g2 = gaps_at(t, yy)
        return min(g1, g2) - min_gap

    def skid1(t, yy):
        return rest - _SKID_OFFSET_M - gaps_at(t, yy)[0]

    def skid2(t, yy):
        return rest - _SKID_OFFSET_M - gaps_at(t, yy)[1]

    def lift1(t, yy):
        return gaps_at(t, yy)[0] - lift_gap

    def lift2(t, yy):
        return gaps_at(t, yy)[1] - lift_gap

    contact.terminal = True
    contact.direction = -1.0
    for ev in (skid1, skid2):
        ev.terminal = True
        ev.direction = -1.0
    for ev in (lift1, lift2):
        ev.terminal = False
        ev.direction = -1.0
    g1, g2 = gaps_at(0.0, y)
    lifted = [g1 < lift_gap, g2 < lift_gap]

    ts, ys = [], []
    y_event = y
    status = "ok"
    t = 0.0
    segments = 0
    sampled = float(p["ts"]) > 0.0
    nd = len(law.diagnostics)
    samples: list[tuple[float, np.ndarray]] = []  # a sampled law's diagnostics at its samples
    while t < t_end:
        yfull[:n] = y
        k_before = w[L.W_SAMPLE_K]
        b = float(k.segment_at(P, Lr, w, ms, t, yfull))
        ref[0] = math.nan
        y = yfull[:n].copy()
        if sampled and w[L.W_SAMPLE_K] != k_before:
            samples.append((t, w[L.W_DIAG_S:L.W_DIAG_S + 2 * nd].copy()))
        segments += 1
        last = b >= t_end
        sel = t_eval[(t_eval >= t) & ((t_eval <= b) if last else (t_eval < b))]
        extra = not (len(sel) and sel[-1] == b)
        sol = solve_ivp(rhs, (t, b), y, method=method, rtol=rtol, atol=atol,
                        t_eval=np.append(sel, b) if extra else sel,
                        events=(contact, skid1, skid2, lift1, lift2))
        for j, ev in ((0, 3), (1, 4)):
            if len(sol.t_events[ev]):
                lifted[j] = True
        keep = len(sol.t) - 1 if (extra and sol.status == 0) else len(sol.t)
        if keep > 0:
            ts.append(np.asarray(sol.t[:keep]))
            ys.append(np.asarray(sol.y)[:, :keep])
        if not sol.success:
            status = "diverged"
            t = float(sol.t[-1]) if len(sol.t) else t
            break
        if sol.status == 1:  # a terminal event
            te = {i: sol.t_events[i][0] for i in range(3) if len(sol.t_events[i])}
            i_ev = min(te, key=te.get)
            t_ev = float(te[i_ev])
            y_ev = sol.y_events[i_ev][0].copy()
            y_event = y_ev.copy()
            if i_ev == 0:
                status, t = "contact", t_ev
                break
            side = i_ev - 1
            if lifted[side]:
                status, t = "drop", t_ev
                break
            # a magnet that never lifted off lands on its skids again: reset and go on; the
            # other one too if it lands at the same instant (as the kernel's on_event does)
            zgs = k.track_at(P, w, t_ev)
            for j in (0, 1):
                if j == side or (y_ev[2 * j] - zgs[2 * j] >= rest - L.SKID_SAME_INSTANT_M and y_ev[2 * j + 1] > 0.0):
                    if j != side and lifted[j]:
                        status = "drop"
                    y_ev[2 * j] = rest + zgs[2 * j]
                    y_ev[2 * j + 1] = min(y_ev[2 * j + 1], 0.0)
            y, t = y_ev, t_ev
            if status == "drop":
                break
            continue
        y = sol.y[:, -1].copy()
        t = b
    T = np.concatenate(ts) if ts else np.zeros(0)
    Y = np.concatenate(ys, axis=1) if ys else np.zeros((n, 0))
    if status == "ok" and not all(lifted):
        status = "no-liftoff"
    # the state where the run ended (the located event's, before any reset; the horizon's)
    extra = {"y_final": (y_event if status in ("contact", "drop") else np.asarray(y, dtype=float)).copy()}
    if sampled:
        extra["sample_times"] = np.array([s[0] for s in samples])
        extra["sample_diagnostics"] = np.array([s[1] for s in samples]).reshape(len(samples), 2 * nd)
    return OracleResult(T, Y, states, status, min(t, t_end), method, rtol, segments, extra)


def oracle_trajectory(sc: Scenario, t_eval, method: str = ORACLE_METHOD, rtol: float = ORACLE_RTOL,
                      atol_factor: float = ORACLE_ATOL_FACTOR) -> dict:
    """The oracle's states at ``t_eval`` as a dict of arrays (``t``, every state by name,
    ``status``, ``t_end``)."""
    res = oracle(sc, t_eval, method, rtol, atol_factor)
    out = {"t": res.t, "status": res.status, "t_end": res.t_end}
    for i, name in enumerate(res.states):
        out[name] = res.y[i]
    return out


