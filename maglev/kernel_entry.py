"""The compiled kernel's entry points: integrator, events, monitors and run driver (the observer is
:mod:`maglev.observer_entry`, reached through its address), for every plant and every law.

Nothing here depends on a law or a plant: they are reached through their units' addresses
(``fns``, :mod:`maglev.abi`), and a law's parameter record arrives as bytes (``L``, one row per
trajectory: ``records.view(np.uint8)``). So this module is compiled once per installation and
cached; a new law compiles only its own unit.

numba caches a function by its own file and invalidates it only when that file changes, not when
a function it calls changes in another module. :mod:`maglev.kernelgen` therefore copies this file
verbatim into the kernel cache, under a name that carries a hash of every core source compiled
into it, and imports the copy: an edit anywhere in the core gives a new name, and nothing stale
is loaded. This file itself is never compiled in place (it is read as text, and linted, tested
and read like any other module).

Shapes: ``P`` (n,) PARAM_DTYPE records; ``L`` (n, law record bytes) uint8; ``rec`` (rows, signals)
float64, the recorded signals of the first trajectory of a call (no rows: none); ``M`` (n,
metrics) float64; ``F`` (n, N_FAIL) float64, a failed law's inputs; ``fns`` (N_FNS,) int64.
"""

import sys

import numba as nb
import numpy as np

import maglev.abi as _abi
import maglev.field as _field
import maglev.integrate as _int
import maglev.layout as _lay
import maglev.loop as _loop
import maglev.signals as _sig

# Compiled functions passed as values are reached as module attributes (a bare global dispatcher
# is lowered as a pointer to the Python object, which makes the caller uncacheable).
_this = sys.modules[__name__]


@_int.leaf
def observe(kind, t0, h, t_stop, y0, y1, K, n, c):
    """The observer (:mod:`maglev.observer_entry`, compiled apart) at its address in ``fns``."""
    if c[0].integration_only == 1:  # the bench's split: the same compiled run, nothing observed
        return 0
    lp, rec, fns = c[1], c[4], c[5]
    return _abi.call_observe(fns[_abi.F_OBSERVE], kind, t0, h, t_stop, _abi.data_address(y0), _abi.data_address(y1),
                             _abi.data_address(K), n, _abi.record_address(c[0]), _abi.data_address(lp), lp.shape[0],
                             _abi.data_address(c[2]), _abi.data_address(c[3]), _abi.data_address(rec), rec.shape[0],
                             rec.shape[1], _abi.data_address(fns))


@nb.njit(cache=True, nogil=True)
def run(P, L, rec, M, F, first, last, fns):
    """Trajectories first..last-1: metrics into M, a failed law's inputs into F; signals of the
    first into rec (if it has rows). Releases the GIL: threads run disjoint ranges of one batch
    in parallel. A record with ``integration_only`` = 1 is integrated with nothing observed (the
    solver's counts in M are valid, the metrics are not)."""
    rows = 0
    for i in range(first, last):
        sub = rec if i == first else rec[:0]
        r = _loop.run_one(_int.solve, _field.closed_loop_rhs, _field.segment, _this.observe, P[i], L[i], sub, M[i],
                          F[i], fns)
        if i == first:
            rows = r
    return rows


@nb.njit(cache=True, nogil=True)
def run_bdf(P, L, rec, M, F, first, last, fns):
    """:func:`run` with the driver that also has BDF: a batch in which any record asks for
    solver.method = bdf runs here (every other method too). A compile of its own, on the first
    such run, so that the core's ``run`` carries none of it."""
    rows = 0
    for i in range(first, last):
        sub = rec if i == first else rec[:0]
        r = _loop.run_one(_int.solve_bdf, _field.closed_loop_rhs, _field.segment, _this.observe, P[i], L[i], sub,
                          M[i], F[i], fns)
        if i == first:
            rows = r
    return rows


@nb.njit(cache=True)
def prepare(P, L, w, ms, y, fns):
    """The state, work array and observer state the kernel starts from (for an outside
    integrator: the oracle)."""
    _loop.prologue((P[0], L[0], w, ms, np.zeros((0, 1)), fns), y)


@nb.njit(cache=True)
def segment_at(P, L, w, ms, t, y, fns):
    """Start a segment at t as the kernel does (the sample due at t, if any, applied to y and
    w); returns the next breakpoint."""
    return _field.segment(t, y, (P[0], L[0], w, ms, np.zeros((0, 1)), fns))


@nb.njit(cache=True)
def rhs_w(P, L, w, ms, t, y, dy, fns):
    """The closed loop's vector field at (t, y) in the segment w was started for; the law's and
    the plant's outputs stay in w. Returns the law's failure status (0: none)."""
    c = (P[0], L[0], w, ms, np.zeros((0, 1)), fns)
    w[_lay.W_HALT] = 0.0
    _field.closed_loop_rhs(t, y, dy, c)
    return int(w[_lay.W_HALT])


@nb.njit(cache=True)
def lyapunov_at(P, L, w, t, y, fns):
    """V of the law's certificate at (t, y), after rhs_w at the same point."""
    c = (P[0], L[0], w, np.zeros(1), np.zeros((0, 1)), fns)
    p = P[0]
    w[_lay.W_TRUTH] = w[_lay.W_EX + _lay.E_W1]
    w[_lay.W_TRUTH + 1] = w[_lay.W_EX + _lay.E_W2]
    w[_lay.W_TRUTH + 2] = p.m1
    w[_lay.W_TRUTH + 3] = p.m2
    _field._exact_measurement(p, w, y)
    npl = p.n_plant
    return _field._lyapunov(c, t, w[_lay.W_MEAS:_lay.W_MEAS + 6], w[_lay.W_REF:_lay.W_REF + 3],
                           y[npl:npl + p.n_law], w[_lay.W_TRUTH:_lay.W_TRUTH + 4])


@nb.njit(cache=True)
def plant_at(P, L, w, t, tseg, y, i1, i2, dy, fns):
    """The plant's vector field at (t, y) with the coil-current commands i1, i2 (the law
    bypassed; faults and limits act as in the closed loop): for linearisations."""
    c = (P[0], L[0], w, np.zeros(1), np.zeros((0, 1)), fns)
    p = P[0]
    w[_lay.W_TSEG] = tseg
    _field.exogenous(p, w, t, tseg)
    _field._actuator(p, w, i1, i2)
    _field._deriv(c, t, y, w[_lay.W_PACT:_lay.W_PACT + 4], w[_lay.W_EX + _lay.E_ZG1:_lay.W_EX + _lay.E_ZG1 + 4],
                 dy, w[_lay.W_PAUX:_lay.W_PAUX + 4])


@nb.njit(cache=True)
def next_breakpoint(P, t):
    return _sig.next_breakpoint(P[0], t)


@nb.njit(cache=True)
def track_at(P, w, t):
    return _sig.track(P[0], w[_lay.W_TRACK:], t)
