"""The closed loop's vector field: a plant and a law composed into one right-hand side.

:func:`closed_loop_rhs` composes, at a time t and state y = (plant states, law states):

1. the exogenous signals (:mod:`maglev.signals`): x_d and its derivatives, z_g, varpi, stuck;
2. the law (its compiled unit, called through its address: :mod:`maglev.abi`): in continuous
   time it is evaluated at every stage and its states (zeta_hat for the paper's law) are
   integrated; in sampled-data control (``control.rate_hz``) it runs at the sample instants only
   (they are breakpoints: :func:`segment` applies it there), its states advance by forward Euler
   and the plant sees its held, possibly delayed, command;
3. the actuator: commands clipped to [0, i_max], the fault on the force (eq 18) or on the current
   (eq 14), the stuck offset;
4. the plant (its unit, eq 12 or eq 9: :mod:`maglev.plants`).

A law that raises, or returns a non-finite command or state rate from finite inputs, halts the
run (:func:`halted`, the integrator's hook) with the status law-error or law-nonfinite; the
failing call's inputs are kept for the report. :func:`_v_here` evaluates the law's certificate
V (eq 23 for the paper's law) at a point.
"""

from __future__ import annotations

import math

from . import abi as A
from . import signals as S
from .integrate import leaf
from .layout import (
    E_DONE, E_S1, E_S2, E_W1, E_W2, E_XD, E_XD1, E_XD2, E_ZG1, E_ZG2, E_ZGD1, E_ZGD2, J_DIAGMIN,
    J_INFEAS, NJ, NOUT, STATUS_LAW_ERROR, STATUS_LAW_NONFINITE, W_DBUF, W_DIAG_S, W_DXS, W_EX, W_FAIL,
    W_HALT, W_HALT_T, W_HELD, W_ICMD, W_MEAS, W_OUT, W_PACT, W_PAUX, W_REF, W_SAMPLE_K, W_SAMPLE_NEXT,
    W_TRACK, W_TRUTH, W_TSEG, W_VEST, W_XPREV)

__all__ = ['closed_loop_rhs', 'segment', 'exogenous', 'halted']


# ---------------------------------------------------------------------------------------------
# The units: the law and the plant, called through their addresses (maglev.abi)
# ---------------------------------------------------------------------------------------------


@leaf
def _halt(c, status, t, meas, ref, xs):
    """The law failed at t: the first failure is kept (status, time, the call's inputs), and
    the integrator ends the run at its last accepted state (see :func:`halted`)."""
    w = c[2]
    if w[W_HALT] != 0.0:
        return
    w[W_HALT] = status
    w[W_HALT_T] = t
    for j in range(A.N_MEAS):
        w[W_FAIL + j] = meas[j]
    for j in range(A.N_REF):
        w[W_FAIL + A.N_MEAS + j] = ref[j]
    for j in range(xs.shape[0]):
        w[W_FAIL + A.N_MEAS + A.N_REF + j] = xs[j]


@leaf
def _control(c, t, meas, ref, xs, dxs, out):
    """The law's command at t (its unit's control): a law that raises, or returns a command
    or a state rate that is not finite from finite inputs, halts the run. A command whose square
    is not finite (|i| > 1.3e154 A, e.g. 1e308) counts as not finite: the force, ~i^2, cannot
    be, and the run would end later in the integrator's step limit with the law's fault unnamed."""
    st = A.call_control(c[5][A.F_CONTROL], t, A.data_address(meas), A.data_address(ref),
                        A.data_address(c[1]), A.data_address(xs), A.data_address(dxs),
                        A.data_address(out), xs.shape[0])
    if st != 0:
        _halt(c, STATUS_LAW_ERROR, t, meas, ref, xs)
        return
    if math.isfinite(out[0] * out[0]) and math.isfinite(out[1] * out[1]):
        ok = True
        for j in range(xs.shape[0]):
            ok = ok and math.isfinite(dxs[j])
        if ok:
            return
    inputs_finite = True
    for j in range(A.N_MEAS):
        inputs_finite = inputs_finite and math.isfinite(meas[j])
    for j in range(xs.shape[0]):
        inputs_finite = inputs_finite and math.isfinite(xs[j])
    if inputs_finite:
        _halt(c, STATUS_LAW_NONFINITE, t, meas, ref, xs)


@leaf
def _lyapunov(c, t, meas, ref, xs, truth):
    """V of the law's certificate (NaN where it raised)."""
    return A.call_lyapunov(c[5][A.F_LYAPUNOV], t, A.data_address(meas), A.data_address(ref),
                           A.data_address(c[1]), A.data_address(xs), A.data_address(truth),
                           xs.shape[0])


@leaf
def _deriv(c, t, y, act, zg, dy, aux):
    """The plant's vector field (its unit's deriv) for its n_plant states."""
    p = c[0]
    A.call_deriv(c[5][A.F_DERIV], A.record_address(p), t, A.data_address(y), A.data_address(act),
                 A.data_address(zg), A.data_address(dy), A.data_address(aux), p.n_plant)


@leaf
def _initialize(c, y, i1, i2):
    """The plant's initial state beyond the positions and velocities (its unit's initialize)."""
    p = c[0]
    A.call_initialize(c[5][A.F_INITIALIZE], A.record_address(p), A.data_address(y), i1, i2, p.n_plant)


@leaf
def halted(c):
    """The integrator's halt hook: the status a failed law asked for, else 0."""
    return int(c[2][W_HALT])


# ---------------------------------------------------------------------------------------------
# The vector field
# ---------------------------------------------------------------------------------------------


@leaf
def exogenous(p, w, t, ts):
    """Time-only signals at t into the work array (decisions on the side of ts)."""
    xd, xd1, xd2, done = S.reference(p, t, ts)
    w[W_EX + E_XD] = xd
    w[W_EX + E_XD1] = xd1
    w[W_EX + E_XD2] = xd2
    w[W_EX + E_DONE] = 1.0 if done else 0.0
    zg1, zgd1, zg2, zgd2 = S.track(p, w[W_TRACK:], t)
    w[W_EX + E_ZG1] = zg1
    w[W_EX + E_ZGD1] = zgd1
    w[W_EX + E_ZG2] = zg2
    w[W_EX + E_ZGD2] = zgd2
    w1, w2, s1, s2 = S.faults(p, t, ts)
    w[W_EX + E_W1] = w1
    w[W_EX + E_W2] = w2
    w[W_EX + E_S1] = s1
    w[W_EX + E_S2] = s2
    w[W_REF] = xd
    w[W_REF + 1] = xd1
    w[W_REF + 2] = xd2


@leaf
def _exact_measurement(p, w, y):
    """The law's input from the true state (continuous-time control)."""
    zg1 = w[W_EX + E_ZG1]
    zg2 = w[W_EX + E_ZG2]
    gap1 = y[0] - zg1
    gap2 = y[2] - zg2
    if p.target_gap == 1:
        w[W_MEAS] = gap1
        w[W_MEAS + 1] = y[1] - w[W_EX + E_ZGD1]
        w[W_MEAS + 2] = gap2
        w[W_MEAS + 3] = y[3] - w[W_EX + E_ZGD2]
    else:
        w[W_MEAS] = y[0]
        w[W_MEAS + 1] = y[1]
        w[W_MEAS + 2] = y[2]
        w[W_MEAS + 3] = y[3]
    w[W_MEAS + 4] = gap1
    w[W_MEAS + 5] = gap2


@leaf
def _actuator(p, w, i1, i2):
    """Commands clipped to [0, i_max], then the fault channel (eq 14 on the current or eq 18 on
    the force) and the stuck offset, into the plant's input."""
    # NaN stays NaN (a law that breaks down makes the run diverge, it does not switch off)
    if i1 == i1:
        i1 = min(max(i1, 0.0), p.i_max)
    if i2 == i2:
        i2 = min(max(i2, 0.0), p.i_max)
    w[W_ICMD] = i1
    w[W_ICMD + 1] = i2
    w1 = w[W_EX + E_W1]
    w2 = w[W_EX + E_W2]
    s1 = w[W_EX + E_S1]
    s2 = w[W_EX + E_S2]
    if p.fault_current == 1:
        w[W_PACT] = max(w1 * i1 + s1, 0.0)
        w[W_PACT + 1] = max(w2 * i2 + s2, 0.0)
        w[W_PACT + 2] = 1.0
        w[W_PACT + 3] = 1.0
    else:
        w[W_PACT] = max(i1 + s1, 0.0)
        w[W_PACT + 1] = max(i2 + s2, 0.0)
        w[W_PACT + 2] = w1
        w[W_PACT + 3] = w2


@leaf
def closed_loop_rhs(t, y, dy, c):
    """dy/dt of the closed loop at (t, y); the law's and the plant's outputs are left in c."""
    p = c[0]
    w = c[2]
    exogenous(p, w, t, w[W_TSEG])
    npl = p.n_plant
    nl = p.n_law
    if p.ts == 0.0:
        _exact_measurement(p, w, y)
        _control(c, t, w[W_MEAS:W_MEAS + 6], w[W_REF:W_REF + 3], y[npl:npl + nl], dy[npl:npl + nl],
                 w[W_OUT:W_OUT + NOUT])
        i1 = w[W_OUT]
        i2 = w[W_OUT + 1]
    else:
        i1 = w[W_HELD]
        i2 = w[W_HELD + 1]
        for j in range(nl):
            dy[npl + j] = 0.0
    _actuator(p, w, i1, i2)
    _deriv(c, t, y, w[W_PACT:W_PACT + 4], w[W_EX + E_ZG1:W_EX + E_ZG1 + 4], dy, w[W_PAUX:W_PAUX + 4])


# ---------------------------------------------------------------------------------------------
# Segments: breakpoints and the sampled controller
# ---------------------------------------------------------------------------------------------


@leaf
def _sample(t, y, c):
    """The sampled controller at its k-th instant t: measure, run the law, update its states
    (forward Euler over one period), push the command through the delay line."""
    p = c[0]
    w = c[2]
    ms = c[3]
    k = int(w[W_SAMPLE_K])
    exogenous(p, w, t, w[W_TSEG])
    for side in range(2):
        zi = 2 * side
        zg = w[W_EX + E_ZG1 + 2 * side]
        zgd = w[W_EX + E_ZGD1 + 2 * side]
        gap = y[zi] - zg
        if p.noise > 0.0:
            gap += p.noise * S.normal(p.seed, S.STREAM_NOISE1 + side, k)
        if p.quant > 0.0:
            gap = p.quant * math.floor(gap / p.quant + 0.5)
        if p.target_gap == 1:
            x = gap
            v_true = y[zi + 1] - zgd
        else:
            x = gap + zg
            v_true = y[zi + 1]
        if p.vel_deriv == 1:
            if k == 0:
                w[W_VEST + side] = v_true
            else:
                w[W_VEST + side] = (p.alpha_v * w[W_VEST + side]
                                    + (1.0 - p.alpha_v) * (x - w[W_XPREV + side]) / p.ts)
            v = w[W_VEST + side]
        else:
            v = v_true
        w[W_XPREV + side] = x
        w[W_MEAS + 2 * side] = x
        w[W_MEAS + 2 * side + 1] = v
        w[W_MEAS + 4 + side] = gap
    npl = p.n_plant
    nl = p.n_law
    _control(c, t, w[W_MEAS:W_MEAS + 6], w[W_REF:W_REF + 3], y[npl:npl + nl], w[W_DXS:W_DXS + nl],
             w[W_OUT:W_OUT + NOUT])
    slot = k % 256
    w[W_DBUF + 2 * slot] = w[W_OUT]
    w[W_DBUF + 2 * slot + 1] = w[W_OUT + 1]
    old = (k - p.delay) % 256
    w[W_HELD] = w[W_DBUF + 2 * old]
    w[W_HELD + 1] = w[W_DBUF + 2 * old + 1]
    for j in range(nl):
        y[npl + j] += p.ts * w[W_DXS + j]
    nd = p.n_diag
    for q in range(2 * nd):
        w[W_DIAG_S + q] = w[W_OUT + 2 + q]
    # the law's diagnostics and feasibility, as they are at its samples
    for side in range(2):
        base = side * NJ
        for d in range(nd):
            ms[base + J_DIAGMIN + d] = min(ms[base + J_DIAGMIN + d], w[W_OUT + 2 + 2 * d + side])
        if p.feas >= 0 and w[W_OUT + 2 + 2 * p.feas + side] < 0.0 and t < p.t_end:
            ms[base + J_INFEAS] += min(p.ts, p.t_end - t)
    w[W_SAMPLE_K] = k + 1
    w[W_SAMPLE_NEXT] = (k + 1) * p.ts


@leaf
def segment(t, y, c):
    """Start of a segment at t: its decision time, the sample due at t (if any); returns the
    next breakpoint."""
    p = c[0]
    w = c[2]
    b = S.next_breakpoint(p, t)
    w[W_TSEG] = 0.5 * (t + b)
    if p.ts > 0.0 and t >= w[W_SAMPLE_NEXT] - 1e-9 * p.ts:
        _sample(t, y, c)
    return b


@leaf
def _v_here(t, y, c):
    """V of the law's certificate at (t, y) (exogenous signals in c belong to t)."""
    p = c[0]
    w = c[2]
    if p.has_v == 0:
        return math.nan
    npl = p.n_plant
    _exact_measurement(p, w, y)
    w[W_TRUTH] = w[W_EX + E_W1]
    w[W_TRUTH + 1] = w[W_EX + E_W2]
    w[W_TRUTH + 2] = p.m1
    w[W_TRUTH + 3] = p.m2
    return _lyapunov(c, t, w[W_MEAS:W_MEAS + 6], w[W_REF:W_REF + 3], y[npl:npl + p.n_law],
                     w[W_TRUTH:W_TRUTH + 4])
