"""The observer: what a run measures, exactly, whatever the steps.

Metrics (:func:`observe`, the integrator's hook after every accepted step): taken at every
accepted step's end, at interior points of the dense output where a step is longer than
``solver.observe_dt`` and at the start of the tail window; between two observations the extrema
of each magnet's error, gap and distance to the settled reference (zero crossings of their
rates) and its crossings of the settling band and of the law's feasibility margin are located on
the dense output, so peak errors, overshoot, minimum and maximum gaps, reach and settling times
and the infeasible time do not depend on where the steps fall. Law outputs (currents, the
diagnostics, V) are sampled at those points; V's largest increase inside a constant-fault
segment is refined by Brent's method.
"""

from __future__ import annotations

import math

from . import integrate as I
from . import signals as S
from .field import _v_here, exogenous
from .integrate import NMAX, leaf
from .layout import (
    E_DONE, E_W1, E_W2, E_XD, E_XD1, E_ZG1, E_ZGD1, J_CMD_ENTRY, J_CMD_IN, J_CMD_OUT, J_DIAGMIN,
    J_ELAST, J_FLT_ENTRY, J_FLT_IN, J_FLT_OUT, J_GMAX, J_GMIN, J_IMAX, J_INFEAS, J_LIFTED, J_OVER,
    J_PEAK, J_PEAK_M, J_REACH, J_TAIL, J_W, LOCATE_TOL_S, NJ, NLOC, NOUT, NWATCH, O_HAVE, O_HIST,
    O_KEY_DONE, O_KEY_W1, O_KEY_W2, O_KREC, O_NHIST, O_ROWS, O_SEGT, O_TPREV, O_V0, O_VINC, O_VLAST,
    O_VMIN, O_VMIN_A, O_VMIN_B, O_VRES, O_VTIME, Q_V, WA_BAND, WA_DRATE, WA_ERATE, WA_FEAS, WA_GRATE,
    WA_PRATE, W_BAND_IN, W_BAND_SIDE, W_DY, W_EX, W_ICMD, W_LOC, W_MON_K, W_OUT, W_PAUX, W_PREV,
    W_PREV_K, W_PREV_Y0, W_PREV_Y1, W_QC, W_SAVE, W_TSEG, W_WB, W_YR, W_YT, W_YT2, W_YV)
from .monitoring import _mon_sample, _mon_step
from .recorder import _record, _restore_step_end

__all__ = ['observe']


# ---------------------------------------------------------------------------------------------
# Observation
# ---------------------------------------------------------------------------------------------


@leaf
def _watched(p, w, t, y, side, which):
    """One watched function of magnet ``side`` at (t, y), exogenous signals already in w:
    WA_ERATE de/dt, WA_GRATE d gap/dt, WA_BAND |x - x_s| - band, WA_DRATE d(x - x_s)/dt,
    WA_FEAS the law's feasibility margin (from its last evaluation), WA_PRATE the sign of
    d(e/x_d)/dt times x_d^2 (the peak percentage error sits there, not at de/dt = 0, when x_d
    moves)."""
    zi = 2 * side
    zg = w[W_EX + E_ZG1 + 2 * side]
    zgd = w[W_EX + E_ZGD1 + 2 * side]
    if which == WA_GRATE:
        return y[zi + 1] - zgd
    if which == WA_FEAS:
        return w[W_OUT + 2 + 2 * p.feas + side]
    if p.target_gap == 1:
        x = y[zi] - zg
        v = y[zi + 1] - zgd
    else:
        x = y[zi]
        v = y[zi + 1]
    if which == WA_ERATE:
        return v - w[W_EX + E_XD1]
    if which == WA_PRATE:
        xd = w[W_EX + E_XD]
        xd1 = w[W_EX + E_XD1]
        return (v - xd1) * xd - (x - xd) * xd1
    xs, xs1 = S.settle_reference(p, t)
    if which == WA_BAND:
        return abs(x - xs) - p.band * p.target
    return v - xs1


@leaf
def _locate_watch(rhs, kind, t0, h, ta, tb, fa, fb, y0, y1, K, n, c, side, which, yt):
    """A zero of watched function ``which`` between ta (value fa) and tb (value fb), by the
    integrator's Illinois bracket (:func:`maglev.integrate.illinois_update`) on the dense
    output, to LOCATE_TOL_S; returns its time (state at it left in yt)."""
    p = c[0]
    w = c[2]
    law_needed = which == WA_FEAS
    tol = LOCATE_TOL_S * max(1.0, abs(tb))
    kept = I.int64(0)
    for _ in range(60):
        if tb - ta <= tol:
            break
        tm = I.illinois_point(ta, tb, fa, fb)
        I.dense(kind, (tm - t0) / h, h, y0, y1, K, n, yt)
        if law_needed:
            rhs(tm, yt, w[W_DY:W_DY + NMAX], c)
        else:
            exogenous(p, w, tm, w[W_TSEG])
        fm = _watched(p, w, tm, yt, side, which)
        ta, tb, fa, fb, kept = I.illinois_update(ta, tb, fa, fb, tm, fm, kept)
    tm = 0.5 * (ta + tb)
    I.dense(kind, (tm - t0) / h, h, y0, y1, K, n, yt)
    rhs(tm, yt, w[W_DY:W_DY + NMAX], c)
    return tm


@leaf
def _band(ms, base, t, inside, entry, p):
    """Settling-band bookkeeping at an observation of one magnet: reach time (first entry),
    and, in the window the time falls in, whether it is inside now, ever left, last entry."""
    if t < p.t_cmd:
        return
    if inside and math.isnan(ms[base + J_REACH]):
        ms[base + J_REACH] = t - p.t_cmd
    if t < p.t_fault:
        slot_in, slot_entry, slot_out = J_CMD_IN, J_CMD_ENTRY, J_CMD_OUT
    else:
        slot_in, slot_entry, slot_out = J_FLT_IN, J_FLT_ENTRY, J_FLT_OUT
    if not inside:
        ms[base + slot_out] = 1.0
    elif entry or not (ms[base + slot_in] > 0.0):
        ms[base + slot_entry] = t
    ms[base + slot_in] = 1.0 if inside else 0.0


@leaf
def _point(t, y, c, v):
    """Update every metric with the observation (t, y) and V there (``v``, from :func:`_v_here`);
    the vector field was evaluated at (t, y) (the outputs in c belong to it). The band bookkeeping (reach, settling) changes only at
    regular observations (w[W_BAND_SIDE] = -1) and at a magnet's own located band crossing
    (w[W_BAND_SIDE] = that magnet, w[W_BAND_IN] the side it ends on: its distance to the band is
    ~0 there, so the state cannot say); at other located points (-2) it is left alone."""
    p = c[0]
    w = c[2]
    ms = c[3]
    band_side = int(w[W_BAND_SIDE])
    band_inside = w[W_BAND_IN] > 0.0
    xd = w[W_EX + E_XD]
    travel = p.x_start - p.target
    xs, _ = S.settle_reference(p, t)
    band = p.band * p.target
    ms[O_HAVE] = 1.0
    for side in range(2):
        base = side * NJ
        zi = 2 * side
        gap = y[zi] - w[W_EX + E_ZG1 + 2 * side]
        x = gap if p.target_gap == 1 else y[zi]
        e = x - xd
        ms[base + J_ELAST] = e
        ms[base + J_GMIN] = min(ms[base + J_GMIN], gap)
        ms[base + J_GMAX] = max(ms[base + J_GMAX], gap)
        if gap < p.lift_gap:
            ms[base + J_LIFTED] = 1.0
        ms[base + J_IMAX] = max(ms[base + J_IMAX], w[W_PAUX + side])
        if p.ts == 0.0:
            for d in range(p.n_diag):
                ms[base + J_DIAGMIN + d] = min(ms[base + J_DIAGMIN + d], w[W_OUT + 2 + 2 * d + side])
        if t >= p.t_fault:
            ms[base + J_PEAK] = max(ms[base + J_PEAK], 100.0 * abs(e) / xd)
            ms[base + J_PEAK_M] = max(ms[base + J_PEAK_M], abs(e))
        if t >= p.tail_start:
            ms[base + J_TAIL] = max(ms[base + J_TAIL], abs(e))
        d_s = x - xs
        crossing = side == band_side
        if band_side == -1 or crossing:
            inside = band_inside if crossing else abs(d_s) <= band
            _band(ms, base, t, inside, crossing and band_inside, p)
        if t >= p.t_cmd and t < p.t_fault and travel != 0.0:
            o = -d_s if travel > 0.0 else d_s
            ms[base + J_OVER] = max(ms[base + J_OVER], 100.0 * o / abs(travel))
    # V (eq 23) and its largest rise inside a constant-fault segment
    if p.has_v == 1:
        if math.isnan(ms[O_V0]):
            ms[O_V0] = v
        ms[O_VLAST] = v
        key_done = w[W_EX + E_DONE] if p.ref_kind == S.REF_STEP else 0.0
        if (w[W_EX + E_W1] != ms[O_KEY_W1] or w[W_EX + E_W2] != ms[O_KEY_W2]
                or key_done != ms[O_KEY_DONE]):
            ms[O_VMIN] = v
            ms[O_KEY_W1] = w[W_EX + E_W1]
            ms[O_KEY_W2] = w[W_EX + E_W2]
            ms[O_KEY_DONE] = key_done
        elif math.isfinite(v):
            inc = v - ms[O_VMIN]
            if inc > ms[O_VINC]:
                ms[O_VINC] = inc
                ms[O_VRES] = _v_resolution(t, y, c, v)
                ms[O_VTIME] = t
            ms[O_VMIN] = min(ms[O_VMIN], v)


@leaf
def _v_resolution(t, y, c, v):
    """How much V can move for state errors within the integration tolerance at (t, y): the sum
    over the states of |V(y + tol_i e_i) - V(y)|, tol_i = atol_i + rtol |y_i| (forward
    differences; the exogenous signals in c belong to t). A rise of V smaller than a few times
    this is not resolved by the integration."""
    p = c[0]
    w = c[2]
    n = p.n_plant + p.n_law
    yv = w[W_YV:W_YV + NMAX]
    for j in range(n):
        yv[j] = y[j]
    total = 0.0
    for j in range(n):
        tol = p.atol[j] + p.rtol * abs(y[j])
        yv[j] = y[j] + tol
        total += abs(_v_here(t, yv, c) - v)
        yv[j] = y[j]
    return total


@leaf
def _law_value(p, w, q, v):
    """Refined law output q at the last evaluation: a current, a diagnostic, or V (given)."""
    if q < 2:
        return w[W_PAUX + q]
    if q == Q_V:
        return v
    return w[W_OUT + q]


@leaf
def _q_at(rhs, kind, t0, h, y0, y1, K, n, c, q, t, yt):
    """Law output q at time t on the dense output of this step or of the previous one (NaN if
    t is in neither); the vector field is left at (t, yt)."""
    w = c[2]
    if t >= t0:
        I.dense(kind, (t - t0) / h, h, y0, y1, K, n, yt)
    else:
        pt0 = w[W_PREV + 1]
        ph = w[W_PREV + 2]
        if not (ph > 0.0 and t >= pt0 - 1e-12 * max(1.0, abs(pt0))):
            return math.nan
        I.dense(int(w[W_PREV]), (t - pt0) / ph, ph, w[W_PREV_Y0:W_PREV_Y0 + NMAX],
                w[W_PREV_Y1:W_PREV_Y1 + NMAX], w[W_PREV_K:W_PREV_K + 7 * NMAX], n, yt)
    rhs(t, yt, w[W_DY:W_DY + NMAX], c)
    v = _v_here(t, yt, c) if q == Q_V else 0.0
    return _law_value(c[0], w, q, v)


_GOLD = 0.3819660112501051


@leaf
def _brent(rhs, kind, t0, h, y0, y1, K, n, c, q, sgn, a, x, b, fx_raw, yt):
    """The extremum of law output q (sgn = +1: a minimum, -1: a maximum) in the bracket (a, b)
    around the sample x, by Brent's method (parabolic steps where the output is smooth, golden
    sections where it is not); returns (its time, its value)."""
    fx = sgn * fx_raw
    w_ = x
    v = x
    fw = fx
    fv = fx
    d = 0.0
    e = 0.0
    best_t = x
    best_f = fx
    for _ in range(40):
        xm = 0.5 * (a + b)
        tol1 = 1e-10 * abs(x) + 1e-12
        tol2 = 2.0 * tol1
        if abs(x - xm) <= tol2 - 0.5 * (b - a):
            break
        if abs(e) > tol1:
            r = (x - w_) * (fx - fv)
            qq = (x - v) * (fx - fw)
            pp = (x - v) * qq - (x - w_) * r
            qq = 2.0 * (qq - r)
            if qq > 0.0:
                pp = -pp
            qq = abs(qq)
            etemp = e
            e = d
            if abs(pp) >= abs(0.5 * qq * etemp) or pp <= qq * (a - x) or pp >= qq * (b - x):
                e = (a - x) if x >= xm else (b - x)
                d = _GOLD * e
            else:
                d = pp / qq
                u = x + d
                if u - a < tol2 or b - u < tol2:
                    d = tol1 if xm - x >= 0.0 else -tol1
        else:
            e = (a - x) if x >= xm else (b - x)
            d = _GOLD * e
        u = x + d if abs(d) >= tol1 else x + (tol1 if d >= 0.0 else -tol1)
        fu = sgn * _q_at(rhs, kind, t0, h, y0, y1, K, n, c, q, u, yt)
        if not math.isfinite(fu):
            break
        if fu < best_f:
            best_f = fu
            best_t = u
        if fu <= fx:
            if u >= x:
                a = x
            else:
                b = x
            v = w_
            fv = fw
            w_ = x
            fw = fx
            x = u
            fx = fu
        else:
            if u < x:
                a = u
            else:
                b = u
            if fu <= fw or w_ == x:
                v = w_
                fv = fw
                w_ = u
                fw = fu
            elif fu <= fv or v == x or v == w_:
                v = u
                fv = fu
    return best_t, sgn * best_f


@leaf
def _refine(rhs, kind, t0, h, y0, y1, K, n, c, tc, yc, vc):
    """Refinement of the law outputs' extrema: where the middle of the last three regular
    observations (two in the history, (tc, yc) with its values now in c) is a local extremum, the
    extremum is found between the outer two by Brent's method on the dense output (this step's
    or the previous one's). A current's or a diagnostic's extremum is counted at once (their
    metrics do not depend on the order of observations); V's is returned as a time for the
    caller to observe in time order (-1: none); and whether the vector field was evaluated
    elsewhere.

    Only a *resolved* extremum is searched for: the middle sample must stand out from the
    farther of its neighbours by more than solver.rtol times the output's magnitude, and for V
    also by more than V's resolution at (tc, yc) (:func:`_v_resolution`, what V can move for
    state errors within the tolerance). Below that the samples' differences are integration
    noise (at an equilibrium the currents differ in their last bits, V by 1e-29), the search
    could only gain about as much as the bump (a parabola through the three samples peaks at
    most a quarter of it above the middle for even spacing), and a search on noise ran Brent's
    full 40 evaluations: in the hold scenario that was over half of the kernel's time."""
    p = c[0]
    w = c[2]
    ms = c[3]
    t_v = -1.0
    evaluated = False
    if ms[O_NHIST] < 2.0:
        return t_v, evaluated
    yt = w[W_YT2:W_YT2 + NMAX]
    nq = 2 + 2 * p.n_diag
    # the values at tc, before any evaluation elsewhere overwrites the outputs they come from
    for qi in range(nq + 1):
        q = Q_V if qi == nq else qi
        w[W_QC + q] = _law_value(p, w, q, vc)
    for qi in range(nq + 1):
        q = Q_V if qi == nq else qi
        if q == Q_V and p.has_v == 0:
            continue
        if q != Q_V and p.ts > 0.0:
            continue  # held commands and sampled diagnostics are piecewise constant
        h0 = O_HIST + 4 * q
        ta, fa, tb, fb = ms[h0], ms[h0 + 1], ms[h0 + 2], ms[h0 + 3]
        fc = w[W_QC + q]
        if not (math.isfinite(fa) and math.isfinite(fb) and math.isfinite(fc)) or not (ta < tb < tc):
            continue
        is_max = fb >= fa and fb >= fc and (fb > fa or fb > fc)
        is_min = fb <= fa and fb <= fc and (fb < fa or fb < fc)
        if q < 2 and not is_max:
            continue
        if 2 <= q < Q_V and not is_min:
            continue
        if q == Q_V and not (is_max or is_min):
            continue
        # an extremum the samples do not resolve is not searched for (see the docstring)
        bump = (fb - min(fa, fc)) if is_max else (max(fa, fc) - fb)
        if bump <= p.rtol * max(abs(fa), abs(fb), abs(fc)):
            continue
        if q == Q_V:
            if evaluated:  # an earlier search moved the vector field: back to (tc, yc)
                rhs(tc, yc, w[W_DY:W_DY + NMAX], c)
            res = _v_resolution(tc, yc, c, vc)
            _v_here(tc, yc, c)  # the measurement back at (tc, yc)
            if bump <= res:
                continue
        if q == Q_V and is_max:
            # V's peaks only matter as rises: in this interval the caller observes it in time
            # order; in the previous one it is a rise above the running minimum as it was then
            ts, f = _brent(rhs, kind, t0, h, y0, y1, K, n, c, q, -1.0, ta, tb, tc, fb, yt)
            evaluated = True
            if ts > tb:
                t_v = ts
            elif math.isfinite(f) and f - ms[O_VMIN_A] > ms[O_VINC]:
                ms[O_VINC] = f - ms[O_VMIN_A]
                f = _q_at(rhs, kind, t0, h, y0, y1, K, n, c, q, ts, yt)  # the state at ts
                ms[O_VRES] = _v_resolution(ts, yt, c, f)
                ms[O_VTIME] = ts
            continue
        ts, f = _brent(rhs, kind, t0, h, y0, y1, K, n, c, q, 1.0 if is_min else -1.0, ta, tb, tc, fb, yt)
        evaluated = True
        if q < 2:
            ms[q * NJ + J_IMAX] = max(ms[q * NJ + J_IMAX], f)
        elif q < Q_V:
            d = (q - 2) // 2
            side = (q - 2) % 2
            ms[side * NJ + J_DIAGMIN + d] = min(ms[side * NJ + J_DIAGMIN + d], f)
        elif math.isfinite(f):
            ms[O_VMIN] = min(ms[O_VMIN], f)
    return t_v, evaluated


@leaf
def _push_history(p, w, ms, tc, vc):
    ms[O_VMIN_A] = ms[O_VMIN_B]
    ms[O_VMIN_B] = ms[O_VMIN]
    nq = 2 + 2 * p.n_diag
    for qi in range(nq + 1):
        q = Q_V if qi == nq else qi
        h0 = O_HIST + 4 * q
        ms[h0] = ms[h0 + 2]
        ms[h0 + 1] = ms[h0 + 3]
        ms[h0 + 2] = tc
        ms[h0 + 3] = _law_value(p, w, q, vc)
    ms[O_NHIST] = min(ms[O_NHIST] + 1.0, 2.0)


@leaf
def _watch_all(p, w, t, y, out):
    for side in range(2):
        for q in range(NWATCH):
            if q == WA_FEAS and (p.feas < 0 or p.ts > 0.0):
                out[side * NWATCH + q] = 1.0
            else:
                out[side * NWATCH + q] = _watched(p, w, t, y, side, q)


@leaf
def _start_point(rhs, t, y, c):
    """Observe (t, y) with the current segment's decisions, as the new previous observation
    (the run's start, the right limit at a breakpoint, or after an event reset)."""
    p = c[0]
    w = c[2]
    ms = c[3]
    wb = w[W_WB:W_WB + 2 * NWATCH]
    rhs(t, y, w[W_DY:W_DY + NMAX], c)
    _watch_all(p, w, t, y, wb)
    v = _v_here(t, y, c)
    _point(t, y, c, v)
    for side in range(2):
        for q in range(NWATCH):
            ms[side * NJ + J_W + q] = wb[side * NWATCH + q]
    ms[O_TPREV] = t
    ms[O_SEGT] = w[W_TSEG]
    ms[O_NHIST] = 0.0  # no refinement across a segment's start
    _push_history(p, w, ms, t, v)


@leaf
def _add_point(w, n_loc, t, code):
    """Insert (t, code) into the interval's located points, kept sorted by time."""
    if n_loc >= NLOC:
        return n_loc
    i = n_loc
    while i > 0 and w[W_LOC + 2 * (i - 1)] > t:
        w[W_LOC + 2 * i] = w[W_LOC + 2 * (i - 1)]
        w[W_LOC + 2 * i + 1] = w[W_LOC + 2 * (i - 1) + 1]
        i -= 1
    w[W_LOC + 2 * i] = t
    w[W_LOC + 2 * i + 1] = code
    return n_loc + 1


@leaf
def _interval(rhs, kind, t0, h, ta, tb, y0, y1, K, n, c, yb, wb, at_stop):
    """From the previous observation (ta, values in ms) to the one at (tb, yb) with watched
    values wb: locate each sign change of a watched function in between, refine the law
    outputs' extrema, observe all those points in time order (the running minimum of V and the
    band's entries and exits depend on the order), account the infeasible time, then observe tb.
    The vector field is at (tb, yb) on entry and on return. ``at_stop``: tb is the observed
    step's end, the monitors' sample at the accepted points (taken here, where the vector
    field's outputs, the time-only signals and V at (tb, yb) are all at hand)."""
    p = c[0]
    w = c[2]
    ms = c[3]
    yt = w[W_YT2:W_YT2 + NMAX]
    n_loc = I.int64(0)
    moved = False  # whether the vector field was evaluated away from (tb, yb)
    for side in range(2):
        base = side * NJ
        for q in range(NWATCH):
            fa = ms[base + J_W + q]
            fb = wb[side * NWATCH + q]
            if not (math.isfinite(fa) and math.isfinite(fb)):
                continue
            if (fa > 0.0) == (fb > 0.0):
                if q == WA_FEAS and p.feas >= 0 and p.ts == 0.0 and fa < 0.0 and fb < 0.0:
                    ms[base + J_INFEAS] += tb - ta
                continue
            if (q == WA_ERATE or q == WA_GRATE or q == WA_DRATE) and max(abs(fa), abs(fb)) < p.rate_floor:
                continue
            if q == WA_PRATE and max(abs(fa), abs(fb)) < p.rate_floor * p.target:
                continue
            tc = _locate_watch(rhs, kind, t0, h, ta, tb, fa, fb, y0, y1, K, n, c, side, q, yt)
            moved = True
            if q == WA_FEAS and p.feas >= 0 and p.ts == 0.0:
                ms[base + J_INFEAS] += (tb - tc) if fb <= 0.0 else (tc - ta)
            # code: 1 + side * NWATCH + q, negative when the crossing ends on the non-positive side
            code = 1.0 + side * NWATCH + q
            n_loc = _add_point(w, n_loc, tc, -code if fb <= 0.0 else code)
    # refinements of the law outputs' extrema (V's, if in this interval, join the ordered points)
    if moved:
        rhs(tb, yb, w[W_DY:W_DY + NMAX], c)
    vb = _v_here(tb, yb, c)
    if at_stop and p.mon_nat > 0 and p.mon_dt == 0.0:
        _mon_sample(rhs, tb, yb, c, tb, True, vb)
    tv, evaluated = _refine(rhs, kind, t0, h, y0, y1, K, n, c, tb, yb, vb)
    if ta < tv < tb:
        n_loc = _add_point(w, n_loc, tv, 0.0)
    for k in range(n_loc):
        tc = w[W_LOC + 2 * k]
        code = w[W_LOC + 2 * k + 1]
        I.dense(kind, (tc - t0) / h, h, y0, y1, K, n, yt)
        rhs(tc, yt, w[W_DY:W_DY + NMAX], c)
        q_code = int(abs(code)) - 1
        w[W_BAND_SIDE] = -2.0
        if code != 0.0 and q_code % NWATCH == WA_BAND:
            w[W_BAND_SIDE] = q_code // NWATCH
            w[W_BAND_IN] = 1.0 if code < 0.0 else 0.0
        _point(tc, yt, c, _v_here(tc, yt, c))
        w[W_BAND_SIDE] = -1.0
    if n_loc > 0 or evaluated:  # the vector field was evaluated elsewhere: back to (tb, yb)
        rhs(tb, yb, w[W_DY:W_DY + NMAX], c)
    _point(tb, yb, c, vb)
    _push_history(p, w, ms, tb, vb)
    for side in range(2):
        for q in range(NWATCH):
            ms[side * NJ + J_W + q] = wb[side * NWATCH + q]
    ms[O_TPREV] = tb


@leaf
def observe(rhs, kind, t0, h, t_stop, y0, y1, K, n, c):
    """The integrator's observation hook for the accepted step [t0, t0 + h] (see module doc)."""
    p = c[0]
    w = c[2]
    ms = c[3]
    rec = c[4]
    t1 = t0 + h
    end_is_step_end = t_stop >= t1
    if end_is_step_end:  # the outputs at the step's end, before evaluations overwrite them
        for q in range(NOUT):
            w[W_SAVE + q] = w[W_OUT + q]
        for q in range(4):
            w[W_SAVE + NOUT + q] = w[W_PAUX + q]
        w[W_SAVE + NOUT + 4] = w[W_ICMD]
        w[W_SAVE + NOUT + 5] = w[W_ICMD + 1]
    # A new segment (the run's start, a breakpoint, an event reset): observe its start first,
    # with its own decisions (the right limit of whatever jumped there).
    if w[W_TSEG] != ms[O_SEGT]:
        _start_point(rhs, t0, y0, c)
    # recorded rows in [t0, t_stop] (unless the monitors record their own samples)
    if rec.shape[0] > 0 and p.mon_rec == 0:
        yr = w[W_YR:W_YR + NMAX]
        while ms[O_ROWS] < rec.shape[0]:
            tr = ms[O_KREC] * p.record_dt
            if tr > t_stop:
                break
            if tr >= t0:
                I.dense(kind, (tr - t0) / h, h, y0, y1, K, n, yr)
                _record(rhs, tr, yr, c)
            ms[O_KREC] += 1.0
    # monitors: their grid's samples in [t0, t_stop], or the run's start at the accepted points
    # (a hook; nothing without monitors, nothing after the start at the accepted points, whose
    # step ends _interval samples: the call alone cost a third of a sample)
    if p.mon_nat > 0 and (p.mon_dt > 0.0 or w[W_MON_K] == 0.0):
        _mon_step(rhs, kind, t0, h, t_stop, y0, y1, K, n, c)
    # observation points in (t0, t_stop]: a uniform grid no coarser than observe_dt, the tail
    # window's start, and t_stop itself
    span = t_stop - t0
    m = 1
    if span > p.observe_dt:
        m = int(math.ceil(span / p.observe_dt))
    tail = p.tail_start
    wb = w[W_WB:W_WB + 2 * NWATCH]
    yb = w[W_YT:W_YT + NMAX]
    ta = ms[O_TPREV]
    for i in range(1, m + 1):
        tb = t_stop if i == m else t0 + span * i / m
        for rep in range(2):
            if rep == 0:
                if not (ta < tail < tb):
                    continue
                tq = tail
            else:
                tq = tb
            if tq >= t1 and end_is_step_end:
                for j in range(n):
                    yb[j] = y1[j]
                exogenous(p, w, tq, w[W_TSEG])
                _restore_step_end(w)
            else:
                I.dense(kind, (tq - t0) / h, h, y0, y1, K, n, yb)
                rhs(tq, yb, w[W_DY:W_DY + NMAX], c)
            _watch_all(p, w, tq, yb, wb)
            _interval(rhs, kind, t0, h, ta, tq, y0, y1, K, n, c, yb, wb, rep == 1 and i == m)
            ta = tq
    # this step's dense output, for refinements that fall into it from the next step
    w[W_PREV] = kind
    w[W_PREV + 1] = t0
    w[W_PREV + 2] = h
    for j in range(n):
        w[W_PREV_Y0 + j] = y0[j]
        w[W_PREV_Y1 + j] = y1[j]
    for i in range(7):
        for j in range(n):
            w[W_PREV_K + i * NMAX + j] = K[i * NMAX + j]
    return 0
