"""Streaming robustness of STL atoms: the compiled monitors, a hook of the observer.

When the parameter record carries a monitor program (``mon_nat > 0``; packed by
:mod:`maglev.monitor` from the claims' STL formulas, see verify/stl.py), the minima and maxima of
its atoms over the monitor trace are computed while the run integrates and returned in a block
after the law's metrics (:data:`maglev.layout.MONITOR_METRICS`); without one nothing runs.
"""

from __future__ import annotations

import math

from . import integrate as I
from . import signals as S
from .field import _v_here, exogenous
from .integrate import NMAX, leaf
from .layout import (
    MON_ATOMS, MON_HEAD, MON_MAX, MON_MIN, MON_NEED_EXO, MON_NEED_RHS, MON_NEED_V, MON_ROW, MON_STACK,
    MON_TERM, MOP_ABS, MOP_ADD, MOP_CONST, MOP_DIV, MOP_MIN, MOP_MUL, MOP_NEG, MOP_SIG, MOP_SUB,
    MT_C_ABSDIFF, MT_C_SIG, MT_PROG, MT_SIG_C, N_CORE_SIGNALS, N_MON_OUT, W_DY, W_MON_ACC, W_MON_HAVE,
    W_MON_K, W_MON_KEY, W_MON_N, W_MON_ROW, W_MON_STACK, W_MON_VMIN, W_MON_Y, W_TSEG)
from .recorder import _inline, _record, _row_exogenous, _row_state, _row_vector_field

__all__ = []


# ---------------------------------------------------------------------------------------------
# Monitors: streaming robustness of STL atoms (a hook of the observer)
# ---------------------------------------------------------------------------------------------
#
# A monitor program (packed by maglev.monitor from an STL formula, see verify/stl.py) is a list
# of *atoms*: an 'always' (minimum) or 'eventually' (maximum), over the samples k in [ka, kb]
# of the grid t_k = k * mon_dt (k = 0 .. mon_kend), of an arithmetic expression of one sample's
# signals. The samples are exactly those RTAMT's discrete-time semantics sees on signals
# recorded with solver.record_dt = mon_dt: sample k is the state at t_k from the dense output,
# with the segment decisions the recorder uses (the left limit at a breakpoint), and every row
# value is computed as _record computes it; a run that ends before the horizon (an event) holds
# its final state for the samples after its end (zero-order hold to the horizon). The derived
# signal v_rise is V minus its running minimum since the segment started (a segment: varpi1,
# varpi2 and, for a step reference, x_d constant). Only the signal groups the atoms need are
# evaluated (mon_need), only at samples some atom's window holds (mon_klo .. mon_khi), and
# nothing at all without monitors: the observer's per-step cost is unchanged then. At the
# accepted points a step's end is sampled inside the observer's own observation of it
# (_interval), which has just evaluated the vector field, the time-only signals and V there:
# the sample then costs the expression programs alone. An atom is evaluated as a chain of
# terms (MON_HEAD): the common predicates (a signal against a constant, the distance of two
# signals against a constant) directly, any other expression by the stack machine, whose
# dispatch per opcode cost several times the arithmetic. The per-sample functions are inlined
# (numba's IR inlining): called once per sample, their call overhead (the closure tuple c
# passed by value) was half of a sample's cost.

@_inline
def _mon_row(rhs, t, y, c, fresh, v_fresh):
    """The monitored signals of one sample at (t, y) into the monitor's row (the recorded row's
    columns, as _record computes them; only the groups mon_need asks for). ``fresh``: the
    observer has just evaluated the vector field and the time-only signals at (t, y), and V
    there is ``v_fresh`` (an accepted step's end, see _interval): nothing is evaluated again."""
    p = c[0]
    w = c[2]
    row = w[W_MON_ROW:W_MON_ROW + MON_ROW]
    need = p.mon_need
    _row_state(p, row, t, y)
    if need & MON_NEED_RHS:
        if not fresh:
            rhs(t, y, w[W_DY:W_DY + NMAX], c)
        _row_vector_field(p, row, w)
    elif need & (MON_NEED_EXO | MON_NEED_V) and not fresh:
        exogenous(p, w, t, w[W_TSEG])
    if need & (MON_NEED_EXO | MON_NEED_RHS | MON_NEED_V):
        _row_exogenous(row, y, w)
    if need & MON_NEED_V:
        row[14] = v_fresh if fresh else _v_here(t, y, c)


@_inline
def _nan_min(a, b):
    """min with NaN propagating (numpy's minimum)."""
    if a != a or b != b:
        return math.nan
    return a if a <= b else b


@_inline
def _mon_eval(prog, start, length, row, stack):
    """Value of the program prog[start : start + 2 length] (opcode pairs) on one sample's row."""
    sp = 0
    for i in range(length):
        op = int(prog[start + 2 * i])
        arg = prog[start + 2 * i + 1]
        if op == MOP_SIG:
            stack[sp] = row[int(arg)]
            sp += 1
        elif op == MOP_CONST:
            stack[sp] = arg
            sp += 1
        elif op == MOP_ABS:
            stack[sp - 1] = abs(stack[sp - 1])
        elif op == MOP_NEG:
            stack[sp - 1] = -stack[sp - 1]
        else:
            a = stack[sp - 2]
            b = stack[sp - 1]
            sp -= 1
            if op == MOP_ADD:
                stack[sp - 1] = a + b
            elif op == MOP_SUB:
                stack[sp - 1] = a - b
            elif op == MOP_MUL:
                stack[sp - 1] = a * b
            elif op == MOP_DIV:
                stack[sp - 1] = a / b
            elif op == MOP_MIN:
                stack[sp - 1] = _nan_min(a, b)
            else:
                stack[sp - 1] = -_nan_min(-a, -b)
    return stack[0]


@_inline
def _mon_term(prog, q, row, stack):
    """Value of the term packed from prog[q] on (see MON_HEAD) on one sample's row."""
    kind = prog[q]
    if kind == MT_SIG_C:
        return row[int(prog[q + 1])] - prog[q + 3]
    if kind == MT_C_SIG:
        return prog[q + 3] - row[int(prog[q + 1])]
    if kind == MT_C_ABSDIFF:
        return prog[q + 3] - abs(row[int(prog[q + 1])] - row[int(prog[q + 2])])
    return _mon_eval(prog, q + 2, int(prog[q + 1]), row, stack)


@_inline
def _mon_next(prog, q):
    """Where the term after the one at prog[q] starts."""
    return q + (2 + 2 * int(prog[q + 1]) if prog[q] == MT_PROG else MON_TERM)


@_inline
def _mon_apply(p, w, k_lo, k_hi):
    """One sample (its row in the monitor's row) for the grid samples k_lo..k_hi (one sample, or
    the held final state for every sample after the run's end): the derived v_rise, then every
    atom whose window meets [k_lo, k_hi]."""
    row = w[W_MON_ROW:W_MON_ROW + MON_ROW]
    nsig = N_CORE_SIGNALS + p.n_law + 2 * p.n_diag
    if p.mon_vrise == 1:
        v = row[14]
        kx = row[7] if p.ref_kind == S.REF_STEP else 0.0
        if (w[W_MON_HAVE] == 0.0 or row[15] != w[W_MON_KEY] or row[16] != w[W_MON_KEY + 1]
                or kx != w[W_MON_KEY + 2]):
            w[W_MON_VMIN] = v
            w[W_MON_KEY] = row[15]
            w[W_MON_KEY + 1] = row[16]
            w[W_MON_KEY + 2] = kx
            w[W_MON_HAVE] = 1.0
        else:
            w[W_MON_VMIN] = _nan_min(w[W_MON_VMIN], v)
        row[nsig] = v - w[W_MON_VMIN]
    prog = p.mon_prog
    stack = w[W_MON_STACK:W_MON_STACK + MON_STACK]
    o = 0
    for a in range(p.mon_nat):
        if prog[o + 1] <= k_hi and k_lo <= prog[o + 2]:
            q = o + MON_HEAD
            v = _mon_term(prog, q, row, stack)
            for i in range(1, int(prog[o + 4])):
                q = _mon_next(prog, q)
                u = _mon_term(prog, q, row, stack)
                v = _nan_min(v, u) if prog[o + 3] == MOP_MIN else -_nan_min(-v, -u)
            acc = w[W_MON_ACC + a]
            if v != v or acc != acc:
                w[W_MON_ACC + a] = math.nan
            elif (prog[o] == MON_MIN and v < acc) or (prog[o] == MON_MAX and v > acc):
                w[W_MON_ACC + a] = v
        o += int(prog[o + 5])
    w[W_MON_N] += 1.0


@leaf
def _mon_start(p, w):
    """Empty accumulators (+inf for a minimum, -inf for a maximum) before the run."""
    prog = p.mon_prog
    o = 0
    for a in range(p.mon_nat):
        w[W_MON_ACC + a] = math.inf if prog[o] == MON_MIN else -math.inf
        o += int(prog[o + 5])


@_inline
def _mon_sample(rhs, t, y, c, x, fresh, v_fresh):
    """One monitor sample at (t, y), at grid index or time x; recorded too if mon_rec
    (``fresh``, ``v_fresh``: see _mon_row)."""
    p = c[0]
    _mon_row(rhs, t, y, c, fresh, v_fresh)
    _mon_apply(p, c[2], x, x)
    if p.mon_rec == 1:
        _record(rhs, t, y, c)


@leaf
def _mon_step(rhs, kind, t0, h, t_stop, y0, y1, K, n, c):
    """The monitor's samples in [t0, t_stop] of an accepted step: on the grid (mon_dt > 0, the
    recorder's rule), or (mon_dt = 0) the integrator's accepted points: here the run's start;
    the end of every observed step (a step's end, a breakpoint's left limit, a located event)
    is sampled by _interval, at its observation of t_stop."""
    p = c[0]
    w = c[2]
    ym = w[W_MON_Y:W_MON_Y + NMAX]
    if p.mon_dt == 0.0:
        if w[W_MON_K] == 0.0:  # the run's start; each step's end is sampled by _interval
            for j in range(n):
                ym[j] = y0[j]
            _mon_sample(rhs, t0, ym, c, t0, False, math.nan)
            w[W_MON_K] = 1.0
        return
    if w[W_MON_K] < p.mon_klo:  # no atom looks at the samples before mon_klo
        w[W_MON_K] = float(p.mon_klo)
    while w[W_MON_K] <= p.mon_khi:
        k = w[W_MON_K]
        tm = k * p.mon_dt
        if tm > t_stop:
            break
        if tm >= t0:
            I.dense(kind, (tm - t0) / h, h, y0, y1, K, n, ym)
            _mon_sample(rhs, tm, ym, c, k, False, math.nan)
        w[W_MON_K] = k + 1.0


@leaf
def _mon_finish(rhs, t_final, y, c, mout, k):
    """After the run: the final state held to the horizon (on the grid: for its samples after
    the run's end, if any; at the accepted points: for every window that meets [t_final,
    t_end], a repeat of the last sample when the run reached its horizon), then the monitors'
    block of the metric vector from mout[k] on (if it has the room)."""
    p = c[0]
    w = c[2]
    if p.mon_dt == 0.0:
        _mon_row(rhs, t_final, y, c, False, math.nan)
        _mon_apply(p, w, t_final, p.t_end)
    else:
        k_next = max(w[W_MON_K], float(p.mon_klo))
        if k_next <= p.mon_kend and k_next <= p.mon_khi:
            _mon_row(rhs, t_final, y, c, False, math.nan)
            _mon_apply(p, w, k_next, float(p.mon_kend))
    if mout.shape[0] >= k + N_MON_OUT:
        mout[k] = w[W_MON_N]
        for a in range(MON_ATOMS):
            mout[k + 1 + a] = w[W_MON_ACC + a] if a < p.mon_nat else math.nan
