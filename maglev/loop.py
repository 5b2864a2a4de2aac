"""One run of the closed loop: its start (initial state, the law's first command, the plant's
initial currents) and its integration (:func:`run_one`), from the parameter record to the metric
vector.

The run is composed of rooms by job: the vector field (:mod:`maglev.field`), the events
(:mod:`maglev.events`), the observer (:mod:`maglev.observer`) with its recorder
(:mod:`maglev.recorder`) and monitors (:mod:`maglev.monitoring`), over one declared layout
(:mod:`maglev.layout`). Everything is compiled once into the kernel's core
(:mod:`maglev.kernel_entry`, cached by :mod:`maglev.kernelgen`).
"""

from __future__ import annotations

import math

import numpy as np

from . import events as EV
from . import field as F
from . import integrate as I
from . import signals as S
from .abi import NDIAG_MAX
from .events import EVENT_ATOL_FACTOR
from .field import _control, _exact_measurement, _initialize, exogenous
from .integrate import NMAX, _jit, leaf
from .layout import (
    G_FINAL, G_GMAX, G_GMIN, G_IMAX, G_INFEAS, G_OVER, G_PEAK, G_PEAK_M, G_REACH, G_SETTLE, G_SETTLE_F,
    G_TAIL, J_CMD_ENTRY, J_CMD_IN, J_CMD_OUT, J_DIAGMIN, J_ELAST, J_FLT_ENTRY, J_FLT_IN, J_FLT_OUT,
    J_GMAX, J_GMIN, J_IMAX, J_INFEAS, J_LIFTED, J_OVER, J_PEAK, J_PEAK_M, J_REACH, J_TAIL, M_ERRCTL,
    M_LAW, M_LIFTED1, M_LIFTED2, M_MINSTEP, M_NFEV, M_NJEV, M_REJ, M_ROWS, M_STATUS, M_STEPS, M_STIFF,
    M_SWITCHES, M_T_EVENT, M_V0, M_VF, M_VINC, M_VRES, M_VTIME, NJ, NMS, NOUT, NW, N_CORE, N_EVENTS,
    N_FAIL, N_MAG, O_HAVE, O_KEY_W1, O_ROWS, O_SEGT, O_V0, O_VINC, O_VLAST, O_VMIN, O_VRES, O_VTIME,
    STATUS_DIVERGED, STATUS_NO_LIFTOFF, STATUS_OK, STATUS_STEP_LIMIT, STATUS_WALL_LIMIT, W_BAND_SIDE, W_DBUF, W_DXS, W_FAIL, W_HALT, W_HALT_T, W_HELD, W_MEAS,
    W_OUT, W_REF, W_SAMPLE_K, W_SAMPLE_NEXT, W_TRACK, W_TSEG)
from .monitoring import _mon_finish, _mon_start
from .observer import _start_point
from .recorder import _record

__all__ = ['run_one', 'prologue']


# ---------------------------------------------------------------------------------------------
# One run
# ---------------------------------------------------------------------------------------------


@leaf
def _settled(inside_at_end, ever_out, last_entry, t_from):
    """Time from t_from to the last entry into the band: 0 if it never left the band, NaN if it
    is outside at the end of the window (or the window never started)."""
    if math.isnan(inside_at_end):
        return math.nan
    if ever_out == 0.0:
        return 0.0
    if inside_at_end == 0.0:
        return math.nan
    return max(last_entry - t_from, 0.0)


@leaf
def _status(integrator_status):
    """The run's status (layout.STATUS_*) from the integrator's: its own failures are negative,
    a hook's status (> 0: on_event, observe, halted) is the run's already."""
    if integrator_status == I.STATUS_DIVERGED:
        return STATUS_DIVERGED
    if integrator_status == I.STATUS_STEP_LIMIT:
        return STATUS_STEP_LIMIT
    if integrator_status == I.STATUS_WALL_LIMIT:
        return STATUS_WALL_LIMIT
    return integrator_status


@leaf
def prologue(c, y):
    """Everything before the integration starts: the initial state, the observer's state, the
    track's harmonics, and the law's first command (from the true state, continuous), which
    starts the plant (coil currents, frame) and fills a sampled controller's delay line."""
    p = c[0]
    w = c[2]
    ms = c[3]
    npl = p.n_plant
    nl = p.n_law
    y[0] = p.z01
    y[1] = p.v01
    y[2] = p.z02
    y[3] = p.v02
    for j in range(nl):
        y[npl + j] = p.xs0[j]
    if p.track_on == 1:
        S.track_tables(p, w[W_TRACK:])
    for side in range(2):
        base = side * NJ
        ms[base + J_GMIN] = math.inf
        ms[base + J_GMAX] = -math.inf
        ms[base + J_REACH] = math.nan
        ms[base + J_CMD_IN] = math.nan
        ms[base + J_FLT_IN] = math.nan
        for d in range(NDIAG_MAX):
            ms[base + J_DIAGMIN + d] = math.inf
    ms[O_V0] = math.nan
    ms[O_VLAST] = math.nan
    ms[O_KEY_W1] = -1.0
    ms[O_VMIN] = math.inf
    ms[O_SEGT] = -1.0
    w[W_BAND_SIDE] = -1.0
    b = S.next_breakpoint(p, 0.0)
    w[W_TSEG] = 0.5 * b
    exogenous(p, w, 0.0, w[W_TSEG])
    _exact_measurement(p, w, y)
    _control(c, 0.0, w[W_MEAS:W_MEAS + 6], w[W_REF:W_REF + 3], y[npl:npl + nl], w[W_DXS:W_DXS + nl],
             w[W_OUT:W_OUT + NOUT])
    i1 = w[W_OUT]
    i2 = w[W_OUT + 1]
    _initialize(c, y, min(max(i1, 0.0), p.i_max), min(max(i2, 0.0), p.i_max))
    w[W_HELD] = i1
    w[W_HELD + 1] = i2
    for j in range(256):
        w[W_DBUF + 2 * j] = i1
        w[W_DBUF + 2 * j + 1] = i2
    w[W_SAMPLE_NEXT] = 0.0
    w[W_SAMPLE_K] = 0.0


@_jit
def run_one(solve, rhs, seg, obs, p, lp, rec, mout, fout, fns):
    """Integrate one trajectory with the driver ``solve`` (:func:`maglev.integrate.solve`, or
    ``solve_bdf`` for solver.method = bdf); metrics into ``mout`` (CORE_METRICS, MAGNET_METRICS per magnet,
    then the law's), signals into ``rec`` when it has rows; where the law failed (status
    law-error or law-nonfinite), the failing call's inputs into ``fout`` (meas, ref, xs: see
    W_FAIL). ``fns``: the units' entry points (maglev.abi). Returns the rows recorded."""
    npl = p.n_plant
    nl = p.n_law
    n = npl + nl
    w = np.zeros(NW)
    ms = np.zeros(NMS)
    y = np.zeros(NMAX)
    c = (p, lp, w, ms, rec, fns)
    prologue(c, y)
    if p.mon_nat > 0:
        _mon_start(p, w)
    atol = np.zeros(NMAX)
    for j in range(n):
        atol[j] = p.atol[j]
    options = np.zeros(1, dtype=I.OPTIONS_DTYPE)
    opt = options[0]  # a view: written here, read by solve while options is alive
    opt.method = p.method
    opt.rtol = p.rtol
    opt.max_steps = p.max_steps
    opt.max_wall = p.max_wall
    opt.dt = p.dt
    opt.n = n
    opt.n_events = N_EVENTS
    opt.t_end = p.t_end
    # the event functions are gaps: a dip inside a step counts from EVENT_ATOL_FACTOR x the
    # position tolerance (a magnet at rest on its skids wobbles about them by ~ that tolerance)
    opt.event_atol = EVENT_ATOL_FACTOR * atol[0]
    statistics = np.zeros(1, dtype=I.STATS_DTYPE)
    # A law that fails on its first command (it raised, or gave no finite command from a finite
    # state) fails before anything is integrated; a non-finite initial state is not the law's
    # failure (the integrator's "diverged").
    first_ok = w[W_HALT] == 0.0
    if first_ok:
        status = solve(rhs, seg, EV.events, EV.event_rates, EV.on_event, obs, F.halted, c, y, 0.0,
                       atol, options, statistics)
    else:
        status = int(w[W_HALT])
        statistics[0].min_step = math.inf
    status = _status(status)
    t_final = statistics[0].t
    if w[W_HALT] != 0.0:  # the law's failure: where it failed, and the failing call's inputs
        for j in range(min(N_FAIL, fout.shape[0])):
            fout[j] = w[W_FAIL + j]
    if ms[O_HAVE] == 0.0 and first_ok:  # no step was accepted: observe where the run stands
        _start_point(rhs, t_final, y, c)
    if status == STATUS_OK and p.wants_lift == 1 and (ms[J_LIFTED] == 0.0 or ms[NJ + J_LIFTED] == 0.0):
        status = STATUS_NO_LIFTOFF
    # the last recorded row: the final state, wherever the run ended
    if rec.shape[0] > 0:
        r = int(ms[O_ROWS])
        if r == 0 or rec[r - 1, 0] < t_final:
            _record(rhs, t_final, y, c)
    # -- metrics ----------------------------------------------------------------------------
    mout[M_STATUS] = status
    mout[M_T_EVENT] = w[W_HALT_T] if w[W_HALT] != 0.0 else t_final
    mout[M_LIFTED1] = ms[J_LIFTED]
    mout[M_LIFTED2] = ms[NJ + J_LIFTED]
    mout[M_V0] = ms[O_V0]
    mout[M_VF] = ms[O_VLAST]
    mout[M_VINC] = ms[O_VINC] if p.has_v == 1 else math.nan
    mout[M_VRES] = ms[O_VRES] if p.has_v == 1 else math.nan
    mout[M_VTIME] = ms[O_VTIME] if (p.has_v == 1 and ms[O_VINC] > 0.0) else math.nan
    mout[M_STEPS] = statistics[0].accepted
    mout[M_REJ] = statistics[0].rejected
    mout[M_NFEV] = statistics[0].nfev
    mout[M_NJEV] = statistics[0].njev
    mout[M_STIFF] = statistics[0].stiff_steps
    mout[M_SWITCHES] = statistics[0].switches
    mout[M_MINSTEP] = statistics[0].min_step if statistics[0].min_step < math.inf else math.nan
    mout[M_ERRCTL] = 0.0 if p.method == I.METHOD_RK4 else 1.0
    mout[M_ROWS] = ms[O_ROWS]
    has_fault = p.t_fault < math.inf
    reached_end = status == STATUS_OK or status == STATUS_NO_LIFTOFF
    cmd_closed = reached_end or (has_fault and t_final >= p.t_fault)
    for side in range(2):
        base = side * NJ
        o = N_CORE + side * N_MAG
        mout[o + G_PEAK] = ms[base + J_PEAK] if (has_fault and t_final >= p.t_fault) else math.nan
        mout[o + G_PEAK_M] = ms[base + J_PEAK_M] if (has_fault and t_final >= p.t_fault) else math.nan
        mout[o + G_FINAL] = abs(ms[base + J_ELAST])
        mout[o + G_TAIL] = ms[base + J_TAIL] if reached_end else math.nan
        mout[o + G_GMIN] = ms[base + J_GMIN]
        mout[o + G_GMAX] = ms[base + J_GMAX]
        mout[o + G_REACH] = ms[base + J_REACH]
        mout[o + G_SETTLE] = (_settled(ms[base + J_CMD_IN], ms[base + J_CMD_OUT], ms[base + J_CMD_ENTRY], p.t_cmd)
                              if cmd_closed else math.nan)
        mout[o + G_SETTLE_F] = (_settled(ms[base + J_FLT_IN], ms[base + J_FLT_OUT], ms[base + J_FLT_ENTRY], p.t_fault)
                                if (has_fault and reached_end) else math.nan)
        mout[o + G_OVER] = ms[base + J_OVER] if (p.x_start != p.target and t_final >= p.t_cmd) else math.nan
        mout[o + G_IMAX] = ms[base + J_IMAX]
        mout[o + G_INFEAS] = ms[base + J_INFEAS]
    ns = nl // 2
    k = I.int64(M_LAW)
    for s in range(ns):
        for side in range(2):
            mout[k] = y[npl + side * ns + s]
            k += 1
    for d in range(p.n_diag):
        for side in range(2):
            v = ms[side * NJ + J_DIAGMIN + d]
            mout[k] = v if v < math.inf else math.nan
            k += 1
    if p.mon_nat > 0:  # the monitors' block (MONITOR_METRICS), after the law's metrics
        _mon_finish(rhs, t_final, y, c, mout, k)
    return int(ms[O_ROWS])
