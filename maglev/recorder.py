"""Recorded rows: the signals of one trajectory at the recorder's times (``solver.record_dt``),
and the same row layout for a monitor's sample (:mod:`maglev.monitoring`).
"""

from __future__ import annotations

from .field import _v_here
from .integrate import NMAX, leaf
from .layout import (
    E_W1, E_W2, E_XD, E_ZG1, E_ZG2, NOUT, N_CORE_SIGNALS, O_ROWS, W_DIAG_S, W_DY, W_EX, W_ICMD, W_OUT,
    W_PAUX, W_SAVE)

__all__ = []


#: The small functions called once per recorded row or monitor sample were inlined by numba at
#: its IR level (inline="always"); that made the monitors about 40 % of the kernel's compile time
#: (each call site typed again), so they are ordinary compiled functions, which LLVM inlines
#: where it pays.
_inline = leaf


# A recorded row (and a monitor's sample, which has the same columns) in three groups, by what
# each needs evaluated first: the state alone; the exogenous signals at t (exogenous()); the
# vector field at (t, y) (commands, forces, the law's diagnostics). V (column 14) is the fourth.


@_inline
def _row_state(p, row, t, y):
    """Time, positions, velocities and the law's states."""
    row[0] = t
    row[1] = y[0]
    row[2] = y[2]
    row[5] = y[1]
    row[6] = y[3]
    for j in range(p.n_law):
        row[N_CORE_SIGNALS + j] = y[p.n_plant + j]


@_inline
def _row_exogenous(row, y, w):
    """Gaps, x_d, varpi and the track, from the exogenous signals in w."""
    row[3] = y[0] - w[W_EX + E_ZG1]
    row[4] = y[2] - w[W_EX + E_ZG2]
    row[7] = w[W_EX + E_XD]
    row[15] = w[W_EX + E_W1]
    row[16] = w[W_EX + E_W2]
    row[17] = w[W_EX + E_ZG1]
    row[18] = w[W_EX + E_ZG2]


@_inline
def _row_vector_field(p, row, w):
    """Commanded and actual currents, forces and the law's diagnostics, from the last
    evaluation of the vector field (at a sampled law's sample: its diagnostics there)."""
    row[8] = w[W_ICMD]
    row[9] = w[W_ICMD + 1]
    row[10] = w[W_PAUX]
    row[11] = w[W_PAUX + 1]
    row[12] = w[W_PAUX + 2]
    row[13] = w[W_PAUX + 3]
    src = W_DIAG_S if p.ts > 0.0 else W_OUT + 2
    for q in range(2 * p.n_diag):
        row[N_CORE_SIGNALS + p.n_law + q] = w[src + q]


@leaf
def _record(rhs, t, y, c):
    """One row of the recorded signals at (t, y) (the vector field evaluated there)."""
    p = c[0]
    w = c[2]
    ms = c[3]
    rec = c[4]
    r = int(ms[O_ROWS])
    if r >= rec.shape[0]:
        return
    rhs(t, y, w[W_DY:W_DY + NMAX], c)
    row = rec[r]
    _row_state(p, row, t, y)
    _row_exogenous(row, y, w)
    _row_vector_field(p, row, w)
    row[14] = _v_here(t, y, c)
    ms[O_ROWS] = r + 1


@leaf
def _restore_step_end(w):
    for q in range(NOUT):
        w[W_OUT + q] = w[W_SAVE + q]
    for q in range(4):
        w[W_PAUX + q] = w[W_SAVE + NOUT + q]
    w[W_ICMD] = w[W_SAVE + NOUT + 4]
    w[W_ICMD + 1] = w[W_SAVE + NOUT + 5]
