"""Error-controlled integration of a compiled vector field, apart from any physics.

The solver never sees the model (diffrax's rule): :func:`solve` gets the vector field and four
hooks as compiled functions, and a context ``c`` it passes through untouched. Everything here is
numerics:

* **Tsit5**, Tsitouras' 5(4) pair (Ch. Tsitouras, *Runge-Kutta pairs of order 5(4) satisfying only
  the first column simplifying assumption*, Comput. Math. Appl. 62, 2011), FSAL, with its free
  fourth-order dense output;
* **Rodas4**, the L-stable, stiffly accurate Rosenbrock method of order 4(3) (Hairer & Wanner,
  *Solving ODEs II*, 2nd ed., Sec. IV.7, coefficients of ``rodas.f``), with a forward-difference
  Jacobian and time derivative and its own third-order dense output (``rodas.f``'s ``CONTRO``,
  built from the stages, so it follows the stiff components inside a long step as the step
  itself does);
* **auto**: Tsit5, switching to Rodas4 when Hairer's stiffness estimate h |lambda| of the last two
  stages stays beyond the explicit pair's stability boundary, and back when the Rosenbrock step
  times the Jacobian's spectral radius is small enough for Tsit5 to be stable (LSODA's idea);
* **BDF**, the variable-order (1-5) NDF of Shampine & Reichelt with scipy's step and order
  policy, its Jacobian kept across steps and recomputed only when the corrector fails with it,
  the interpolating polynomial of its last points as dense output; Tsit5 takes a few steps where
  the corrector has no solution (a right-hand side that switches inside the step). Compiled into
  :func:`solve_bdf` only (see :func:`_make_solve`);
* **RK4**, classic fixed step with cubic Hermite dense output (not error-controlled: for
  comparison only);
* a PI step-size controller (Gustafsson; Hairer's DOPRI5 constants), the error measured in the
  RMS norm weighted by atol_i + rtol max(|y0_i|, |y1_i|) (Hairer, scipy ``_ivp/rk.py``);
  Hairer's initial step (``select_initial_step``);
* **breakpoints**: the integrator stops exactly at every time the hook ``seg`` announces (a jump
  of the right-hand side: fault onset, step command, sample instant ...), lets ``seg`` apply the
  discrete update there, and restarts;
* **events**: terminal or resetting zero crossings of ``events(t, y)`` (g > 0 to g <= 0) are
  located on the dense output by the Illinois method (:func:`illinois_update`, the core's one
  root finder, which the observer uses too) to ``EVENT_TOL_S``; the located time is the
  last point on the g > 0 side, so no observed value lies past the event. A function positive
  at both ends of a step may still dip through zero inside it (a graze: the gap touches
  ``min_gap`` and turns back within one step); where the cubic through its values and rates
  (``event_rates``) at the ends has a minimum inside the step below ``DIP_SEARCH_FRACTION`` of the
  lower end, the function's minimum on the dense output is searched (:func:`_dip`) and a dip
  to zero is located like a crossing. Not where both ends are within ``opt.event_atol`` of
  zero: a state resting on an event surface (a magnet on its skids) wobbles about it at the
  level of its tolerance, and every wobble would be a dip;
* **budgets**: a run that needs more than ``max_steps`` steps, or a step below ``h_min`` to meet
  the tolerance, ends with status ``STATUS_STEP_LIMIT`` and what it has; one that runs longer
  than ``max_wall_s`` seconds of wall-clock time ends with ``STATUS_WALL_LIMIT``: the
  monotonic clock is read at step attempts spaced so that about ``WALL_CHECK_S`` of wall time
  passes between two reads (every attempt for a slow vector field, at most every
  ``WALL_CHECK_STEPS`` for a fast one), so the budget holds whatever one evaluation costs; a non-finite state ends
  it with ``STATUS_DIVERGED``. None is an exception.

Hooks (all compiled; ``c`` is whatever the caller bundles):

``f(t, y, dy, c)``
    the vector field; it may leave auxiliary outputs in ``c`` (they then belong to (t, y)).
``seg(t, y, c) -> float``
    called at the start of every segment between breakpoints (and after an event reset): apply
    the discrete update due at ``t`` (it may change ``y``) and return the next breakpoint, in
    (t, t_end].
``events(t, y, c, g)``
    the event functions at (t, y) into ``g[0:n_events]``; functions of the state only.
``event_rates(t, y, dy, c, gd)``
    their time derivatives at (t, y) into ``gd[0:n_events]``, given dy = f(t, y); called right
    after that evaluation of ``f`` (so it may read the auxiliary outputs ``f`` left in ``c``). Only
    the search for dips inside a step (:func:`_dip`) uses them: a wrong rate can cost a graze,
    never invent one (a dip is an event only where the function itself is found <= 0).
``on_event(k, t, y, c) -> int``
    event k happened at (t, y): return a status > 0 to end the run there, or 0 to continue
    (after changing ``y``, a reset).
``halted(c) -> int``
    read after the vector field's evaluations of each step attempt (and at a segment's start):
    a status > 0 ends the run at the last accepted state (the vector field could not be
    evaluated there, e.g. a control law that raised), 0 goes on.
``observe(kind, t0, h, t_stop, y0, y1, K, n, c) -> int``
    an accepted step [t0, t0 + h] whose dense output (``kind``, ``y0``, ``y1``, ``K``; evaluate it
    with :func:`dense`) is valid; observe it up to ``t_stop`` (the step's end or a located
    event). When ``t_stop == t0 + h`` the vector field was last evaluated at (t0 + h, y1).
    Return a status > 0 to end the run, else 0.

Everything is compiled into the caller (``cache=False`` here; the kernels that use it are cached
as a whole, see :mod:`maglev.kernelgen`).
"""

from __future__ import annotations

import math
import time

import numba as nb
import numpy as np
from llvmlite import ir
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["NMAX", "METHOD_AUTO", "METHOD_TSIT5", "METHOD_RODAS4", "METHOD_RK4", "METHOD_BDF", "METHODS",
           "STATUS_OK", "STATUS_STEP_LIMIT", "STATUS_DIVERGED", "STATUS_WALL_LIMIT", "DENSE_TSIT5",
           "DENSE_HERMITE", "DENSE_RODAS4", "DENSE_BDF", "OPTIONS_DTYPE", "STATS_DTYPE", "WALL_CHECK_STEPS", "WALL_CHECK_S", "monotonic_s",
           "EVENT_TOL_S", "leaf", "solve", "solve_bdf", "dense", "illinois_point", "illinois_update",
           "new_options", "new_stats"]

#: Largest state dimension a kernel may have.
NMAX = 24

METHOD_AUTO, METHOD_TSIT5, METHOD_RODAS4, METHOD_RK4, METHOD_BDF = 0, 1, 2, 3, 4
METHODS = ("auto", "tsit5", "rodas4", "rk4", "bdf")

# Status codes the integrator itself produces: 0 is "ran to the end", its own failures are
# negative; a hook's status (> 0) ends the run and is returned as it is. The caller names them
# (maglev.loop maps these to its own).
STATUS_OK = 0
STATUS_DIVERGED = -1
STATUS_STEP_LIMIT = -2
STATUS_WALL_LIMIT = -3

DENSE_TSIT5, DENSE_HERMITE, DENSE_RODAS4, DENSE_BDF = 0, 1, 2, 3

#: The integrator's options, a record (one per run): the method (METHOD_*), rtol, the step budget,
#: the fixed step (rk4), the state's dimension, the number of events, the horizon, the wall-clock
#: budget [s] (inf: none), and the event atol (see the module docstring).
OPTIONS_DTYPE = np.dtype([("method", np.int64), ("rtol", np.float64), ("max_steps", np.float64), ("dt", np.float64),
                          ("n", np.int64), ("n_events", np.int64), ("t_end", np.float64), ("max_wall", np.float64),
                          ("event_atol", np.float64)])
#: The wall clock is read about every WALL_CHECK_S of wall time, at most every WALL_CHECK_STEPS
#: step attempts: the stride between reads doubles while reads come sooner than that and halves
#: when they come later (a read costs ~20 ns, a step 0.1-5 us with the built-in laws; a user's
#: law may take milliseconds per evaluation, and the budget must hold for it too).
WALL_CHECK_S = 1e-3
WALL_CHECK_STEPS = 256
#: What a run of the integrator did, a record: accepted and rejected steps, vector-field and
#: Jacobian evaluations, implicit steps (Rodas4's or BDF's), method switches (auto's, or BDF's
#: hand-overs to Tsit5), the smallest accepted step, the status and the time it ended at.
STATS_DTYPE = np.dtype([("accepted", np.float64), ("rejected", np.float64), ("nfev", np.float64), ("njev", np.float64),
                        ("stiff_steps", np.float64), ("switches", np.float64), ("min_step", np.float64),
                        ("status", np.int64), ("t", np.float64)])

#: Event times are located to this width of the bracket [s].
EVENT_TOL_S = 1e-12
#: An event function positive at both ends of a step is searched for a dip through zero inside
#: it when the cubic through its end values and rates has a minimum inside the step below this
#: fraction of the lower end value (a dip the cubic puts higher is not searched: at rest the gap
#: wobbles by nanometres about 12 mm, and every such step would cost a search).
DIP_SEARCH_FRACTION = 0.5
_INV_PHI = 0.6180339887498949

# PI controller (Gustafsson 1991; DOPRI5's defaults): fac = SAFETY err^-alpha err_prev^beta,
# alpha = 1/q - 0.75 beta for an error estimate of order q - 1.
SAFETY, FAC_MIN, FAC_MAX, BETA = 0.9, 0.2, 10.0, 0.04
# Stiffness switching (auto): Tsit5's real stability interval ends near -3.5; a step whose
# estimate h |lambda| exceeds STIFF_H_RHO is stability-limited. STIFF_STEPS such steps in a row
# switch to Rodas4; NONSTIFF_STEPS Rosenbrock steps in a row with h rho(J) < NONSTIFF_H_RHO
# switch back.
STIFF_H_RHO, STIFF_STEPS = 3.0, 10
NONSTIFF_H_RHO, NONSTIFF_STEPS = 2.0, 5

_SQRT_EPS = 1.4901161193847656e-08

#: The compilation flavour of everything called per stage: no NRT (the helpers only index their
#: arrays and never allocate, so numba's reference counting would be pure overhead: an atomic
#: incref/decref per array argument per call, numba issue #2345), numpy's error model.
#: Neither is callable from Python (no CPython wrapper): they are only ever called from compiled
#: code, and the wrappers were a sixth of the core's compile (95 s -> 78 s for its run, same load).
leaf = nb.njit(cache=False, fastmath=False, error_model="numpy", _nrt=False, no_cpython_wrapper=True)
_jit = nb.njit(cache=False, fastmath=False, error_model="numpy", no_cpython_wrapper=True)

#: An integer numba types as int64 from its first assignment (``n = int64(0)``). One that starts
#: as a literal (``n = 0``) and changes in a loop is typed ``Literal[int](0)`` until numba's type
#: inference has gone round the loop, and each compiled function it is passed to meanwhile is
#: compiled once more, for that literal, and thrown away: five such compiles in the core's ``run``
#: (the dense output, the event handler, the observer's points, the Illinois update, the monitors'
#: end), counted with numba's compile events.
int64 = nb.int64

# ---------------------------------------------------------------------------------------------
# Tsit5 tableau (Tsitouras 2011, Table 1; b_hat as the difference b - b_hat)
# ---------------------------------------------------------------------------------------------
C2, C3, C4, C5 = 0.161, 0.327, 0.9, 0.9800255409045097
A21 = 0.161
A31, A32 = -0.008480655492356989, 0.335480655492357
A41, A42, A43 = 2.897153057105493, -6.359448489975075, 4.3622954328695815
A51, A52, A53, A54 = 5.325864828439257, -11.748883564062828, 7.4955393428898365, -0.09249506636175525
A61, A62, A63, A64, A65 = (5.86145544294642, -12.92096931784711, 8.159367898576159,
                           -0.071584973281401, -0.028269050394068383)
B1, B2, B3, B4, B5, B6 = (0.09646076681806523, 0.01, 0.4798896504144996, 1.379008574103742,
                          -3.290069515436081, 2.324710524099774)
E1 = B1 - 0.09468075576583945
E2 = B2 - 0.009183565540343254
E3 = B3 - 0.4877705284247616
E4 = B4 - 1.234297566930479
E5 = B5 + 2.7077123499835256
E6 = B6 - 1.866628418170587
E7 = -1.0 / 66.0

# ---------------------------------------------------------------------------------------------
# Rodas4 (Hairer & Wanner; transformed variables: W = I/(h gamma) - J, stages u_i)
# ---------------------------------------------------------------------------------------------
R_GAMMA = 0.25
RA21 = 1.544
RA31, RA32 = 0.9466785280815826, 0.2557011698983284
RA41, RA42, RA43 = 3.314825187068521, 2.896124015972201, 0.9986419139977817
RA51, RA52, RA53, RA54 = 1.221224509226641, 6.019134481288629, 12.53708332932087, -0.6878860361058950
RC21 = -5.6688
RC31, RC32 = -2.430093356833875, -0.2063599157091915
RC41, RC42, RC43 = -0.1073529058151375, -9.594562251023355, -20.47028614809616
RC51, RC52, RC53, RC54 = 7.496443313967647, -10.24680431464352, -33.99990352819905, 11.70890893206160
RC61, RC62, RC63, RC64, RC65 = (8.083246795921522, -7.981132988064893, -31.52159432874371,
                                16.31930543123136, -6.058818238834054)
R_ALPHA2, R_ALPHA3, R_ALPHA4 = 0.386, 0.21, 0.63
R_GAMMA1, R_GAMMA2, R_GAMMA3, R_GAMMA4 = 0.25, -0.1043, 0.1035, -0.03620000000000023
# dense output (rodas.f, ROCOE METH=1): y(t0 + s h) = (1 - s) y0 + s (y1 + (1 - s) (D2 + s D3)),
# D2 = sum_i RD2i u_i, D3 = sum_i RD3i u_i over the first five stages
RD21, RD22, RD23, RD24, RD25 = (10.12623508344586, -7.487995877610167, -34.80091861555747,
                                -7.992771707568823, 1.025137723295662)
RD31, RD32, RD33, RD34, RD35 = (-0.6762803392801253, 6.087714651680015, 16.43084320892478,
                                24.76722511418386, -6.594389125716872)


def new_options(method: int, rtol: float, max_steps: int, dt: float, n: int, n_events: int,
                t_end: float, max_wall_s: float = math.inf, event_atol: float = 0.0) -> np.ndarray:
    """The options as a one-record array (pass ``options[0]`` to :func:`solve`)."""
    o = np.zeros(1, dtype=OPTIONS_DTYPE)
    o[0] = (method, rtol, max_steps, dt, n, n_events, t_end, max_wall_s, event_atol)
    return o


_CLOCK_MONOTONIC = time.CLOCK_MONOTONIC  # the platform's <time.h> value


@intrinsic
def _clock_monotonic(typingctx):
    """CLOCK_MONOTONIC in seconds, by a direct call of libc's clock_gettime (numba has no clock
    of its own; the call is resolved by symbol name, so the kernels that use it stay cacheable)."""
    def codegen(context, builder, signature, args):
        i64, i32, dbl = ir.IntType(64), ir.IntType(32), ir.DoubleType()
        timespec = ir.LiteralStructType([i64, i64])
        fnty = ir.FunctionType(i32, [i32, timespec.as_pointer()])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "clock_gettime")
        ts = cgutils.alloca_once(builder, timespec)
        builder.call(fn, [ir.Constant(i32, _CLOCK_MONOTONIC), ts])
        sec = builder.sitofp(builder.load(cgutils.gep_inbounds(builder, ts, 0, 0)), dbl)
        nsec = builder.sitofp(builder.load(cgutils.gep_inbounds(builder, ts, 0, 1)), dbl)
        return builder.fadd(sec, builder.fmul(nsec, ir.Constant(dbl, 1e-9)))
    return nb.types.float64(), codegen


@nb.njit(cache=False)
def monotonic_s() -> float:
    """The monotonic clock the wall-clock budget reads [s] (arbitrary origin)."""
    return _clock_monotonic()


def new_stats() -> np.ndarray:
    """Empty statistics as a one-record array (pass ``stats[0]`` to :func:`solve`)."""
    return np.zeros(1, dtype=STATS_DTYPE)


# ---------------------------------------------------------------------------------------------
# Stages
# ---------------------------------------------------------------------------------------------
# K is a flat work array: stage i of component j at K[i * NMAX + j]; stage 0 is f(t0, y0) and,
# for Tsit5, stage 6 is f(t0 + h, y1) (FSAL).


@leaf
def _tsit5(f, c, t, h, y, K, yt, y6, yn, n):
    """One Tsit5 step from (t, y) with K[0] = f(t, y): stages 1..6 into K, the result into yn,
    the sixth stage's state into y6 (for the stiffness estimate)."""
    N = NMAX
    for j in range(n):
        yt[j] = y[j] + h * A21 * K[j]
    f(t + C2 * h, yt, K[N:], c)
    for j in range(n):
        yt[j] = y[j] + h * (A31 * K[j] + A32 * K[N + j])
    f(t + C3 * h, yt, K[2 * N:], c)
    for j in range(n):
        yt[j] = y[j] + h * (A41 * K[j] + A42 * K[N + j] + A43 * K[2 * N + j])
    f(t + C4 * h, yt, K[3 * N:], c)
    for j in range(n):
        yt[j] = y[j] + h * (A51 * K[j] + A52 * K[N + j] + A53 * K[2 * N + j] + A54 * K[3 * N + j])
    f(t + C5 * h, yt, K[4 * N:], c)
    for j in range(n):
        y6[j] = y[j] + h * (A61 * K[j] + A62 * K[N + j] + A63 * K[2 * N + j] + A64 * K[3 * N + j]
                            + A65 * K[4 * N + j])
    f(t + h, y6, K[5 * N:], c)
    for j in range(n):
        yn[j] = y[j] + h * (B1 * K[j] + B2 * K[N + j] + B3 * K[2 * N + j] + B4 * K[3 * N + j]
                            + B5 * K[4 * N + j] + B6 * K[5 * N + j])
    f(t + h, yn, K[6 * N:], c)


@leaf
def _tsit5_error(h, y, yn, K, atol, rtol, n):
    N = NMAX
    acc = 0.0
    for j in range(n):
        e = h * (E1 * K[j] + E2 * K[N + j] + E3 * K[2 * N + j] + E4 * K[3 * N + j]
                 + E5 * K[4 * N + j] + E6 * K[5 * N + j] + E7 * K[6 * N + j])
        sc = atol[j] + rtol * max(abs(y[j]), abs(yn[j]))
        q = e / sc
        acc += q * q
    return math.sqrt(acc / n)


@leaf
def _tsit5_stiffness(h, K, yn, y6, n):
    """Hairer's estimate h |lambda| from the last two stages, both at t + h."""
    N = NMAX
    num = 0.0
    den = 0.0
    for j in range(n):
        d = K[6 * N + j] - K[5 * N + j]
        num += d * d
        d = yn[j] - y6[j]
        den += d * d
    if den <= 0.0:
        return 0.0
    return h * math.sqrt(num / den)


@leaf
def _rk4(f, c, t, h, y, K, yt, yn, n):
    N = NMAX
    for j in range(n):
        yt[j] = y[j] + 0.5 * h * K[j]
    f(t + 0.5 * h, yt, K[N:], c)
    for j in range(n):
        yt[j] = y[j] + 0.5 * h * K[N + j]
    f(t + 0.5 * h, yt, K[2 * N:], c)
    for j in range(n):
        yt[j] = y[j] + h * K[2 * N + j]
    f(t + h, yt, K[3 * N:], c)
    for j in range(n):
        yn[j] = y[j] + h / 6.0 * (K[j] + 2.0 * K[N + j] + 2.0 * K[2 * N + j] + K[3 * N + j])


@leaf
def _jacobian(f, c, t, y, f0, J, ft, yt, ftmp, atol, rtol, n):
    """Forward-difference Jacobian J[i, j] = df_i/dy_j and time derivative ft at (t, y).

    The increment of y_j is sqrt(eps) max(|y_j|, atol_j / rtol): the state's own scale, or the
    scale at which the tolerance would make its digits matter."""
    for j in range(n):
        yt[j] = y[j]
    for j in range(n):
        d = _SQRT_EPS * max(abs(y[j]), atol[j] / rtol)
        yt[j] = y[j] + d
        d = yt[j] - y[j]  # the increment actually represented
        f(t, yt, ftmp, c)
        for i in range(n):
            J[i * NMAX + j] = (ftmp[i] - f0[i]) / d
        yt[j] = y[j]
    dt = _SQRT_EPS * max(abs(t), 1e-3)
    f(t + dt, y, ftmp, c)
    for i in range(n):
        ft[i] = (ftmp[i] - f0[i]) / dt


@leaf
def _lu(W, piv, n):
    """In-place LU with partial pivoting (row-major, stride NMAX); False if singular."""
    for k in range(n):
        m = k
        big = abs(W[k * NMAX + k])
        for i in range(k + 1, n):
            v = abs(W[i * NMAX + k])
            if v > big:
                big = v
                m = i
        piv[k] = m
        if m != k:
            for j in range(n):
                tmp = W[k * NMAX + j]
                W[k * NMAX + j] = W[m * NMAX + j]
                W[m * NMAX + j] = tmp
        d = W[k * NMAX + k]
        if d == 0.0 or not math.isfinite(d):
            return False
        inv = 1.0 / d
        for i in range(k + 1, n):
            fac = W[i * NMAX + k] * inv
            W[i * NMAX + k] = fac
            if fac != 0.0:
                for j in range(k + 1, n):
                    W[i * NMAX + j] -= fac * W[k * NMAX + j]
    return True


@leaf
def _lu_solve(W, piv, b, n):
    for k in range(n):
        m = piv[k]
        if m != k:
            tmp = b[k]
            b[k] = b[m]
            b[m] = tmp
    for i in range(n):
        s = b[i]
        for j in range(i):
            s -= W[i * NMAX + j] * b[j]
        b[i] = s
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= W[i * NMAX + j] * b[j]
        b[i] = s / W[i * NMAX + i]


@leaf
def _spectral_radius(J, v, w, n):
    """|lambda_max| of J by a few power iterations (a magnitude, enough to decide stiffness)."""
    for i in range(n):
        v[i] = 1.0 + 0.37 * i
    lam = 0.0
    for _ in range(10):
        nv = 0.0
        nw = 0.0
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += J[i * NMAX + j] * v[j]
            w[i] = s
            nw += s * s
            nv += v[i] * v[i]
        if nw == 0.0 or nv == 0.0 or not math.isfinite(nw):
            return lam if math.isfinite(nw) else math.inf
        lam = math.sqrt(nw / nv)
        inv = 1.0 / math.sqrt(nw)
        for i in range(n):
            v[i] = w[i] * inv
    return lam


@leaf
def _rodas4(f, c, t, h, y, K, J, ft, W, piv, U, yt, ftmp, yn, n):
    """One Rodas4 step from (t, y) with K[0] = f(t, y) and J, ft the Jacobian and df/dt there.
    Stages u_1..u_6 into U (flat, stride NMAX), the result into yn; returns False if W is
    singular. The error estimate is u_6 (E = (0, 0, 0, 0, 0, 1))."""
    N = NMAX
    g = 1.0 / (R_GAMMA * h)
    for i in range(n):
        for j in range(n):
            W[i * N + j] = -J[i * N + j]
        W[i * N + i] += g
    if not _lu(W, piv, n):
        return False
    ih = 1.0 / h
    # stage 1
    for i in range(n):
        U[i] = K[i] + h * R_GAMMA1 * ft[i]
    _lu_solve(W, piv, U, n)
    # stage 2
    for i in range(n):
        yt[i] = y[i] + RA21 * U[i]
    f(t + R_ALPHA2 * h, yt, ftmp, c)
    for i in range(n):
        U[N + i] = ftmp[i] + ih * RC21 * U[i] + h * R_GAMMA2 * ft[i]
    _lu_solve(W, piv, U[N:], n)
    # stage 3
    for i in range(n):
        yt[i] = y[i] + RA31 * U[i] + RA32 * U[N + i]
    f(t + R_ALPHA3 * h, yt, ftmp, c)
    for i in range(n):
        U[2 * N + i] = ftmp[i] + ih * (RC31 * U[i] + RC32 * U[N + i]) + h * R_GAMMA3 * ft[i]
    _lu_solve(W, piv, U[2 * N:], n)
    # stage 4
    for i in range(n):
        yt[i] = y[i] + RA41 * U[i] + RA42 * U[N + i] + RA43 * U[2 * N + i]
    f(t + R_ALPHA4 * h, yt, ftmp, c)
    for i in range(n):
        U[3 * N + i] = (ftmp[i] + ih * (RC41 * U[i] + RC42 * U[N + i] + RC43 * U[2 * N + i])
                        + h * R_GAMMA4 * ft[i])
    _lu_solve(W, piv, U[3 * N:], n)
    # stage 5 (at t + h)
    for i in range(n):
        yt[i] = y[i] + RA51 * U[i] + RA52 * U[N + i] + RA53 * U[2 * N + i] + RA54 * U[3 * N + i]
    f(t + h, yt, ftmp, c)
    for i in range(n):
        U[4 * N + i] = ftmp[i] + ih * (RC51 * U[i] + RC52 * U[N + i] + RC53 * U[2 * N + i]
                                       + RC54 * U[3 * N + i])
    _lu_solve(W, piv, U[4 * N:], n)
    # stage 6 (stiffly accurate: y_6 = y_5 + u_5)
    for i in range(n):
        yt[i] = yt[i] + U[4 * N + i]
    f(t + h, yt, ftmp, c)
    for i in range(n):
        U[5 * N + i] = ftmp[i] + ih * (RC61 * U[i] + RC62 * U[N + i] + RC63 * U[2 * N + i]
                                       + RC64 * U[3 * N + i] + RC65 * U[4 * N + i])
    _lu_solve(W, piv, U[5 * N:], n)
    for i in range(n):
        yn[i] = yt[i] + U[5 * N + i]
    return True


@leaf
def _rodas4_dense(U, K, n):
    """The coefficients D2, D3 of the Rodas4 interpolant of an accepted step into K[NMAX:] and
    K[2 NMAX:] (stages the Rosenbrock step does not use)."""
    N = NMAX
    for i in range(n):
        u1, u2, u3, u4, u5 = U[i], U[N + i], U[2 * N + i], U[3 * N + i], U[4 * N + i]
        K[N + i] = RD21 * u1 + RD22 * u2 + RD23 * u3 + RD24 * u4 + RD25 * u5
        K[2 * N + i] = RD31 * u1 + RD32 * u2 + RD33 * u3 + RD34 * u4 + RD35 * u5


#: The interpolant's error is estimated at these fractions of a Rosenbrock step (see
#: _rodas4_dense_error); the quarter steps are the ones W = I/(h gamma) - J, gamma = 1/4, solves.
DENSE_CHECK_POINTS = (0.25, 0.5, 0.75)


@leaf
def _rodas4_dense_error(f, c, t, h, y, yn, K, W, piv, ym, dm, e, atol, rtol, n):
    """The error of the Rodas4 interpolant inside the step, in the step's error norm.

    The step's own estimate (u_6) controls the end point only; over a long stiff step the
    interpolant can leave the trajectory between the ends (a slow state bowing by 1e-4 of its
    value over a 15-s step). Its error e(t) = p(t) - y(t) obeys e' = J e + d(t) with the defect
    d = p' - f(t, p), e(t0) = 0. This integrates that equation by backward Euler on the quarter
    steps, (I/(h gamma) - J) e_k = e_(k-1) / (h gamma) + d(t0 + k h / 4), which is the
    factorised W the step has just used: stiff components come out as -J^-1 d (their value
    error), slow ones as the integral of their defect. Costs three evaluations of f and three
    solves. Leaves the vector field evaluated at the last check point (the caller evaluates it
    at the step's end afterwards)."""
    N = NMAX
    ig = 1.0 / (R_GAMMA * h)
    ih = 1.0 / h
    for j in range(n):
        e[j] = 0.0
    worst = 0.0
    for s in DENSE_CHECK_POINTS:
        r = 1.0 - s
        dense(int64(DENSE_RODAS4), s, h, y, yn, K, n, ym)
        f(t + s * h, ym, dm, c)
        for j in range(n):
            d2, d3 = K[N + j], K[2 * N + j]
            dp = yn[j] - y[j] + (r - s) * (d2 + s * d3) + s * r * d3  # dp/ds
            e[j] = e[j] * ig + dp * ih - dm[j]
        _lu_solve(W, piv, e, n)
        acc = 0.0
        for j in range(n):
            sc = atol[j] + rtol * max(abs(y[j]), abs(yn[j]), abs(ym[j]))
            q = e[j] / sc
            acc += q * q
        if not math.isfinite(acc):
            return math.inf  # a non-finite interpolant rejects the step (max() would drop a NaN)
        worst = max(worst, acc)
    return math.sqrt(worst / n)


@leaf
def _rodas4_error(y, yn, U, atol, rtol, n):
    acc = 0.0
    for j in range(n):
        sc = atol[j] + rtol * max(abs(y[j]), abs(yn[j]))
        q = U[5 * NMAX + j] / sc
        acc += q * q
    return math.sqrt(acc / n)


# ---------------------------------------------------------------------------------------------
# BDF: variable-order (1-5), quasi-constant step, Jacobian reused across steps
# ---------------------------------------------------------------------------------------------
# The numerical differentiation formulas of Shampine & Reichelt (*The MATLAB ODE suite*, SIAM J.
# Sci. Comput. 18, 1997), in the difference form and with the order and step policy of scipy's
# ``_ivp/bdf.py``: the solution is the interpolating polynomial of the last ``order + 1``
# points on an equal grid, held in its backward differences D[0..order] (D[0] = y_n); a step
# solves the corrector by a simplified Newton iteration with the factorised I - c J, c = h /
# alpha_k; the step is kept for ``order + 1`` steps and then chosen with the order among
# k - 1, k, k + 1 (a change rescales D to the new grid). The Jacobian is only recomputed when
# the Newton iteration fails to converge with the one it has: that reuse is what makes BDF
# cheap on a long, mildly stiff run (LSODA's and CVODE's policy).

BDF_MAX_ORDER = 5
BDF_NEWTON_MAXITER = 4
#: The corrector stops once its estimated remaining error is below this fraction of the step's
#: error tolerance (scaled norm, 1 = the tolerance). scipy takes min(0.03, sqrt(rtol)), Radau5's
#: default (Hairer & Wanner), which at the deep profile's rtol 1e-9 asks the corrector for
#: 3e-5 of a tolerance that the error test then judges to 1: two to three Newton iterations a
#: step where one or two meet the error test. 0.03 at every rtol is scipy's own ceiling and
#: the order of CVODE's test (0.1 of its error constant); measured on 24 theorem, 24
#: paper-gains and 12 full-model points at 0.1 x their tolerances (docs/core.md): 21-31 % fewer
#: evaluations, 14-19 % less time, the largest gap error against the oracle 3.8e-10 m instead
#: of 2.9e-10 m (the default method's: 5.5e-9 m).
BDF_NEWTON_TOL = 0.03
#: D holds BDF_MAX_ORDER + 3 differences (the two beyond the order serve the order choice).
BDF_ROWS = BDF_MAX_ORDER + 3
#: After this many Newton failures in a row, each with a Jacobian of the step's own start, Tsit5
#: takes BDF_FALLBACK_STEPS steps (doubling at each fallback in a row, up to
#: BDF_FALLBACK_MAX_STEPS) before BDF starts again at order 1.
BDF_FAILS_TO_FALLBACK = 2
BDF_FALLBACK_STEPS = 32
BDF_FALLBACK_MAX_STEPS = 4096


@leaf
def _bdf_kappa(k):
    """The NDF's kappa for order k (Shampine & Reichelt, Table 1; zero at order 5, where the
    NDF is the BDF)."""
    if k == 1:
        return -0.1850
    if k == 2:
        return -1.0 / 9.0
    if k == 3:
        return -0.0823
    if k == 4:
        return -0.0415
    return 0.0


@leaf
def _bdf_gamma(k):
    """gamma_k = sum_{j=1..k} 1/j."""
    g = 0.0
    for j in range(1, k + 1):
        g += 1.0 / j
    return g


@leaf
def _bdf_alpha(k):
    return (1.0 - _bdf_kappa(k)) * _bdf_gamma(k)


@leaf
def _bdf_error_const(k):
    return _bdf_kappa(k) * _bdf_gamma(k) + 1.0 / (k + 1.0)


@leaf
def _bdf_rescale(D, order, factor, R, Dt, n):
    """Re-express the differences D[0..order] of the interpolating polynomial on the grid of
    spacing ``factor`` times the current one (scipy's ``change_D``: D <- (R(factor) U)^T D, U =
    R(1), R_ij = prod_{m=1..i} (m - 1 - factor j) / m). R: 2 (order+1)^2 scratch, Dt: (order+1) n."""
    N = NMAX
    m = order + 1
    S = BDF_MAX_ORDER + 1
    # R(factor) into R[0:S*S], U = R(1) into R[S*S:2*S*S] (row i, column j at i*S + j)
    for which in range(2):
        fac = factor if which == 0 else 1.0
        base = which * S * S
        for j in range(m):
            R[base + j] = 1.0
        for i in range(1, m):
            R[base + i * S] = 0.0
            for j in range(1, m):
                R[base + i * S + j] = R[base + (i - 1) * S + j] * (i - 1.0 - fac * j) / i
    for i in range(m):
        for j in range(n):
            Dt[i * N + j] = D[i * N + j]
    for i in range(m):
        for j in range(n):
            D[i * N + j] = 0.0
        for k in range(m):
            # (R U)[k, i] = sum_l R[k, l] U[l, i]
            ru = 0.0
            for q in range(m):
                ru += R[k * S + q] * R[S * S + q * S + i]
            if ru != 0.0:
                for j in range(n):
                    D[i * N + j] += ru * Dt[k * N + j]


@leaf
def _bdf_factor(J, W, piv, cc, n):
    """W = I - cc J, factorised in place; False if singular."""
    N = NMAX
    for i in range(n):
        for j in range(n):
            W[i * N + j] = -cc * J[i * N + j]
        W[i * N + i] += 1.0
    return _lu(W, piv, n)


@leaf
def bdf_newton_tol(rtol):
    """The corrector's stopping tolerance (BDF_NEWTON_TOL; scipy's floor of 10 eps / rtol)."""
    return max(10.0 * 2.220446049250313e-16 / rtol, BDF_NEWTON_TOL)


@leaf
def _bdf_newton(f, c, t_new, ypred, cc, psi, W, piv, scale, tol, yn, d, ftmp, b, n):
    """The corrector of one BDF step: solve y - cc f(t_new, y) - psi = 0 from ypred by the
    simplified Newton iteration with the factorised W = I - cc J; y into yn, its difference from
    ypred into d. Returns (converged, evaluations); converged only with a contraction rate
    that puts the remaining error below ``tol`` (in the scaled norm), as scipy's
    ``solve_bdf_system``."""
    for j in range(n):
        yn[j] = ypred[j]
        d[j] = 0.0
    old = -1.0
    for k in range(BDF_NEWTON_MAXITER):
        f(t_new, yn, ftmp, c)
        for j in range(n):
            if not math.isfinite(ftmp[j]):
                return False, k + 1
        for j in range(n):
            b[j] = cc * ftmp[j] - psi[j] - d[j]
        _lu_solve(W, piv, b, n)
        acc = 0.0
        for j in range(n):
            q = b[j] / scale[j]
            acc += q * q
        dnorm = math.sqrt(acc / n)
        if not math.isfinite(dnorm):
            return False, k + 1
        rate = -1.0
        if old > 0.0:
            rate = dnorm / old
            if rate >= 1.0 or rate ** (BDF_NEWTON_MAXITER - k) / (1.0 - rate) * dnorm > tol:
                return False, k + 1
        for j in range(n):
            yn[j] += b[j]
            d[j] += b[j]
        if dnorm == 0.0 or (rate >= 0.0 and rate / (1.0 - rate) * dnorm < tol):
            return True, k + 1
        old = dnorm
    return False, BDF_NEWTON_MAXITER


@leaf
def _bdf_predict(D, order, ypred, psi, n):
    """The predictor (the polynomial extrapolated one step) and the corrector's constant
    psi = sum_{j=1..k} gamma_j D_j / alpha_k."""
    N = NMAX
    ia = 1.0 / _bdf_alpha(order)
    for j in range(n):
        ypred[j] = D[j]
        psi[j] = 0.0
    for i in range(1, order + 1):  # the same sums, in the same order, each gamma_i computed once
        g = _bdf_gamma(i)
        for j in range(n):
            ypred[j] += D[i * N + j]
            psi[j] += g * D[i * N + j]
    for j in range(n):
        psi[j] *= ia


@leaf
def _bdf_accept(D, order, d, n):
    """The differences after an accepted step: D^{j+1} y_n = D^j y_n - D^j y_{n-1}, with d =
    D^{k+1} y_n (scipy's update)."""
    N = NMAX
    for j in range(n):
        D[(order + 2) * N + j] = d[j] - D[(order + 1) * N + j]
        D[(order + 1) * N + j] = d[j]
    for i in range(order, -1, -1):
        for j in range(n):
            D[i * N + j] += D[(i + 1) * N + j]


@leaf
def _scaled_norm(v, fac, scale, n):
    acc = 0.0
    for j in range(n):
        q = fac * v[j] / scale[j]
        acc += q * q
    return math.sqrt(acc / n)


# ---------------------------------------------------------------------------------------------
# Dense output
# ---------------------------------------------------------------------------------------------


@leaf
def dense(kind, theta, h, y0, y1, K, n, out):
    """The state at t0 + theta h of the step whose data are (kind, y0, y1, K), into out.

    DENSE_TSIT5: Tsitouras' fourth-order interpolant from the seven stages. DENSE_RODAS4: Hairer's
    third-order Rodas4 interpolant, D2 = K[NMAX:], D3 = K[2 NMAX:]. DENSE_BDF: the BDF's own
    interpolating polynomial (its order in K[5 NMAX], its differences D_1.. in K). DENSE_HERMITE: the cubic
    Hermite interpolant of y0, y1, f0 = K[0:], f1 = K[6 NMAX:] (RK4 only: it knows nothing of
    the stages, so inside a long stiff step it can leave the trajectory)."""
    N = NMAX
    th = theta
    if kind == DENSE_TSIT5:
        t2 = th * th
        b1 = -1.0530884977290216 * th * (th - 1.3299890189751412) * (t2 - 1.4364028541716351 * th + 0.7139816917074209)
        b2 = 0.1017 * t2 * (t2 - 2.1966568338249754 * th + 1.2949852507374631)
        b3 = 2.490627285651252793 * t2 * (t2 - 2.38535645472061657 * th + 1.57803468208092486)
        b4 = -16.54810288924490272 * (th - 1.21712927295533244) * (th - 0.61620406037800089) * t2
        b5 = 47.37952196281928122 * (th - 1.203071208372362603) * (th - 0.658047292653547382) * t2
        b6 = -34.87065786149660974 * (th - 1.2) * (th - 0.666666666666666667) * t2
        b7 = 2.5 * (th - 1.0) * (th - 0.6) * t2
        for j in range(n):
            out[j] = y0[j] + h * (b1 * K[j] + b2 * K[N + j] + b3 * K[2 * N + j] + b4 * K[3 * N + j]
                                  + b5 * K[4 * N + j] + b6 * K[5 * N + j] + b7 * K[6 * N + j])
        return
    if kind == DENSE_RODAS4:
        s = 1.0 - th
        for j in range(n):
            out[j] = s * y0[j] + th * (y1[j] + s * (K[N + j] + th * K[2 * N + j]))
        return
    if kind == DENSE_BDF:
        # the BDF's interpolating polynomial through y1 and the points before it, spaced h:
        # y1 + sum_j D_j prod_{m<j} (theta - 1 + m) / (m + 1), D_j = K[(j-1) NMAX:], j <= order
        order = int(K[5 * N])
        for j in range(n):
            out[j] = y1[j]
        pr = 1.0
        for m in range(order):
            pr *= (th - 1.0 + m) / (m + 1.0)
            for j in range(n):
                out[j] += pr * K[m * N + j]
        return
    s = 1.0 - th
    h00 = (1.0 + 2.0 * th) * s * s
    h10 = th * s * s
    h01 = th * th * (3.0 - 2.0 * th)
    h11 = th * th * (th - 1.0)
    for j in range(n):
        out[j] = h00 * y0[j] + h10 * h * K[j] + h01 * y1[j] + h11 * h * K[6 * N + j]


# ---------------------------------------------------------------------------------------------
# Driver
# ---------------------------------------------------------------------------------------------


@leaf
def _norm(v, y, atol, rtol, n):
    acc = 0.0
    for j in range(n):
        q = v[j] / (atol[j] + rtol * abs(y[j]))
        acc += q * q
    return math.sqrt(acc / n)


@leaf
def _initial_step(f, c, t, y, f0, yt, ftmp, atol, rtol, n, order, h_cap):
    """Hairer's starting step (Hairer, Norsett & Wanner I, Sec. II.4)."""
    d0 = _norm(y, y, atol, rtol, n)
    d1 = _norm(f0, y, atol, rtol, n)
    if d0 < 1e-5 or d1 < 1e-5:
        h0 = 1e-6
    else:
        h0 = 0.01 * d0 / d1
    h0 = min(h0, h_cap)
    for j in range(n):
        yt[j] = y[j] + h0 * f0[j]
    f(t + h0, yt, ftmp, c)
    for j in range(n):
        ftmp[j] = ftmp[j] - f0[j]
    d2 = _norm(ftmp, y, atol, rtol, n) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / (order + 1.0))
    h = min(100.0 * h0, h1, h_cap)
    if not (h > 0.0) or not math.isfinite(h):
        h = min(1e-6, h_cap)
    return h


@leaf
def _event_value(events, c, k, kind, t, theta, h, y0, y1, K, n, yt, g):
    """Event k's function at t = t0 + theta h on the dense output of the step from t0."""
    dense(kind, theta, h, y0, y1, K, n, yt)
    events(t, yt, c, g)
    return g[k]


@leaf
def illinois_point(ta, tb, fa, fb):
    """The regula falsi point of the bracket [ta, tb] whose end values fa, fb have opposite signs;
    the midpoint where rounding puts it outside the open bracket."""
    tm = tb - fb * (tb - ta) / (fb - fa)
    if not (ta < tm < tb):
        tm = 0.5 * (ta + tb)
    return tm


@leaf
def illinois_update(ta, tb, fa, fb, tm, fm, kept):
    """The bracket after a value fm at tm: the half with the sign change. An end kept twice in a
    row has its value halved (the Illinois modification: regula falsi otherwise moves one end
    only, and converges linearly). ``kept`` is +1 after the a-side moved, -1 after the b-side,
    0 at the start; returns (ta, tb, fa, fb, kept).

    The one root finder of the core: the integrator locates its events with it
    (:func:`_locate`), the observer the zeros of its watched functions
    (``observer._locate_watch``)."""
    if (fm > 0.0) == (fa > 0.0):
        if kept == 1:
            fb *= 0.5
        return tm, tb, fm, fb, 1
    if kept == -1:
        fa *= 0.5
    return ta, tm, fa, fm, -1


@leaf
def _locate(events, c, k, kind, t0, h, ta, tb, ga, gb, y0, y1, K, n, yt, g):
    """The last time on the g_k > 0 side of event k's crossing in [ta, tb] (ga > 0 >= gb), by the
    Illinois variant of regula falsi (:func:`illinois_update`) on the dense output, to
    EVENT_TOL_S."""
    kept = int64(0)
    for _ in range(200):
        if tb - ta <= EVENT_TOL_S * max(1.0, abs(tb)):
            break
        tm = illinois_point(ta, tb, ga, gb)
        gm = _event_value(events, c, k, kind, tm, (tm - t0) / h, h, y0, y1, K, n, yt, g)
        ta, tb, ga, gb, kept = illinois_update(ta, tb, ga, gb, tm, gm, kept)
    return ta


@leaf
def _dip(events, c, k, kind, t0, h, g0, g1, d0, d1, y0, y1, K, n, yt, g):
    """Event k's function is > 0 at both ends of the accepted step [t0, t0 + h], with rates d0,
    d1 there. Where the cubic through those values and rates has a minimum inside the step below
    DIP_SEARCH_FRACTION x the lower end, search the function's minimum on the dense output by
    golden section, stopping at the first point where it is <= 0. Returns that time and value
    (a bracket [t0, t] for :func:`_locate`), or (t0 - 1, 0) when there is none."""
    hd0 = h * d0
    a = 2.0 * (g0 - g1) + hd0 + h * d1
    b = 3.0 * (g1 - g0) - 2.0 * hd0 - h * d1
    s = -1.0
    if a != 0.0:
        disc = b * b - 3.0 * a * hd0
        if disc >= 0.0:
            s = (-b + math.sqrt(disc)) / (3.0 * a)  # the root of p' where p'' = 2 sqrt(disc) >= 0
    elif b > 0.0:
        s = -hd0 / (2.0 * b)
    if not (0.0 < s < 1.0):
        return t0 - 1.0, 0.0
    if g0 + s * (hd0 + s * (b + s * a)) >= DIP_SEARCH_FRACTION * min(g0, g1):
        return t0 - 1.0, 0.0
    lo = 0.0
    hi = 1.0
    x1 = hi - _INV_PHI * (hi - lo)
    x2 = lo + _INV_PHI * (hi - lo)
    f1 = _event_value(events, c, k, kind, t0 + x1 * h, x1, h, y0, y1, K, n, yt, g)
    if f1 <= 0.0:
        return t0 + x1 * h, f1
    f2 = _event_value(events, c, k, kind, t0 + x2 * h, x2, h, y0, y1, K, n, yt, g)
    if f2 <= 0.0:
        return t0 + x2 * h, f2
    tol = EVENT_TOL_S * max(1.0, abs(t0))
    for _ in range(200):
        if (hi - lo) * h <= tol:
            break
        shrink_hi = f1 < f2
        if shrink_hi:  # the minimum is in [lo, x2]: x1 becomes the upper probe, a new x1
            hi = x2
            x2 = x1
            f2 = f1
            x1 = hi - _INV_PHI * (hi - lo)
            x = x1
        else:  # in [x1, hi]: x2 becomes the lower probe, a new x2
            lo = x1
            x1 = x2
            f1 = f2
            x2 = lo + _INV_PHI * (hi - lo)
            x = x2
        fx = _event_value(events, c, k, kind, t0 + x * h, x, h, y0, y1, K, n, yt, g)
        if fx <= 0.0:
            return t0 + x * h, fx
        if shrink_hi:
            f1 = fx
        else:
            f2 = fx
    return t0 - 1.0, 0.0


def _make_solve(WITH_BDF: bool):
    """The driver, compiled with (WITH_BDF) or without the BDF method: ``WITH_BDF`` is a
    constant of the closure, so numba prunes every branch it guards, and the driver that serves
    auto, tsit5, rodas4 and rk4 pays nothing in compile time for BDF (the BDF code made the
    core's compile ~10 s longer)."""

    @_jit
    def solve(f, seg, events, event_rates, on_event, observe, halted, c, y, t0, atol, options, statistics):
        """Integrate from (t0, y) to opt.t_end; y holds the final state on return.

        ``options`` and ``statistics`` are one-record arrays (OPTIONS_DTYPE, STATS_DTYPE: :func:`new_options`,
        :func:`new_stats`); writes the statistics and returns the status: 0 (the horizon
        was reached), an ``on_event``/``observe`` status, STATUS_DIVERGED, STATUS_STEP_LIMIT or
        STATUS_WALL_LIMIT.
        """
        opt = options[0]  # views: the arrays the caller holds keep them alive
        stats = statistics[0]
        n = int(opt.n)
        n_ev = int(opt.n_events)
        method = int(opt.method)
        rtol = opt.rtol
        max_steps = opt.max_steps
        t_end = opt.t_end
        max_wall = opt.max_wall
        ev_atol = opt.event_atol
        wall_guard = max_wall < math.inf
        wall0 = _clock_monotonic() if wall_guard else 0.0
        wall_last = wall0
        wall_stride = 1
        wall_next = 0
        N = NMAX
        K = np.zeros(7 * N)
        U = np.zeros(6 * N)
        J = np.zeros(N * N)
        W = np.zeros(N * N)
        piv = np.zeros(N, dtype=np.int64)
        ft = np.zeros(N)
        yt = np.zeros(N)
        y6 = np.zeros(N)
        ed = np.zeros(N)
        yn = np.zeros(N)
        y0 = np.zeros(N)
        ftmp = np.zeros(N)
        pv = np.zeros(N)
        pw = np.zeros(N)
        g0 = np.zeros(max(n_ev, 1))
        g1 = np.zeros(max(n_ev, 1))
        gt = np.zeros(max(n_ev, 1))
        d0 = np.zeros(max(n_ev, 1))
        d1 = np.zeros(max(n_ev, 1))
        # BDF: the differences, scratch for their rescaling, the predictor, the corrector's psi, the
        # error scale, the Newton correction and right-hand side
        # (one array, of one element in the driver without BDF: an allocation costs compile time)
        bw = np.zeros((BDF_ROWS + BDF_MAX_ORDER + 6) * N + 2 * (BDF_MAX_ORDER + 1) ** 2 if WITH_BDF else 1)
        Dm = bw[:BDF_ROWS * N]
        Dt = bw[BDF_ROWS * N:(BDF_ROWS + BDF_MAX_ORDER + 1) * N]
        o = (BDF_ROWS + BDF_MAX_ORDER + 1) * N
        bpred = bw[o:o + N]
        bpsi = bw[o + N:o + 2 * N]
        bsc = bw[o + 2 * N:o + 3 * N]
        bd = bw[o + 3 * N:o + 4 * N]
        bb = bw[o + 4 * N:o + 5 * N]
        Rs = bw[o + 5 * N:]

        stiff = method == METHOD_RODAS4
        bdf = False
        if WITH_BDF:
            bdf = method == METHOD_BDF
        else:
            if method == METHOD_BDF:
                raise ValueError("solver.method bdf runs through maglev.integrate.solve_bdf")
        bdf_order = 1
        bdf_h = 0.0  # the step the differences are spaced by
        bdf_equal = 0  # steps taken at bdf_h and bdf_order
        bdf_lu = False  # W = I - (h / alpha_k) J is factorised for bdf_h, bdf_order and J
        bdf_restart = True  # a segment starts: order 1 from (y, f(t, y))
        bdf_safety = SAFETY
        have_j = False  # a Jacobian is held (BDF keeps it across steps) ...
        j_current = False  # ... and was computed at this step's start
        converged = True
        bdf_fails = 0  # Newton failures in a row with a Jacobian of the step's own start
        explicit_left = 0  # Tsit5 steps to take before BDF is tried again ...
        explicit_run = BDF_FALLBACK_STEPS  # ... and how many the next fallback takes
        bdf_reenter = False
        newton_tol = bdf_newton_tol(rtol)
        fixed = method == METHOD_RK4
        count = 0
        t = t0
        status = STATUS_OK
        n_steps = 0
        min_step = math.inf
        err_prev = 1e-4
        rejected_last = False

        # segment start
        b = seg(t, y, c)
        f(t, y, K, c)
        stats.nfev += 1.0
        events(t, y, c, g0)
        if n_ev > 0:
            event_rates(t, y, K, c, d0)
        if fixed:
            h = opt.dt
        else:
            h = _initial_step(f, c, t, y, K, yt, ftmp, atol, rtol, n, 1.0 if bdf else (4.0 if stiff else 5.0), b - t)
            stats.nfev += 1.0
        have_jac = False
        while True:
            for j in range(n):
                if not math.isfinite(y[j]):
                    status = STATUS_DIVERGED
            hs = halted(c)
            if hs != 0:
                status = hs
                break
            if status != STATUS_OK or t >= t_end:
                break
            if n_steps >= max_steps:
                status = STATUS_STEP_LIMIT
                break
            if wall_guard and n_steps >= wall_next:
                now = _clock_monotonic()
                if now - wall0 > max_wall:
                    status = STATUS_WALL_LIMIT
                    break
                if now - wall_last < WALL_CHECK_S:
                    wall_stride = min(2 * wall_stride, WALL_CHECK_STEPS)
                else:
                    wall_stride = max(wall_stride // 2, 1)
                wall_last = now
                wall_next = n_steps + wall_stride
            # -- the step, clipped to the next breakpoint (and stretched to it past a sliver) -----
            remaining = b - t
            if not remaining > 0.0:  # a hook announced no time ahead: nothing sensible to do
                status = STATUS_STEP_LIMIT
                break
            last = h >= remaining * 0.99999
            h_prop = h
            hh = remaining if last else h
            h_min = max(1e-13, 64.0 * 2.220446049250313e-16 * abs(t))
            if hh < h_min and not last:
                status = STATUS_STEP_LIMIT
                break
            n_steps += 1
            kind = DENSE_TSIT5
            if fixed:
                _rk4(f, c, t, hh, y, K, yt, yn, n)
                stats.nfev += 3.0
                err = 0.0
                order = 4.0
                kind = DENSE_HERMITE
            elif stiff:
                if not have_jac:
                    _jacobian(f, c, t, y, K, J, ft, yt, ftmp, atol, rtol, n)
                    stats.nfev += n + 1.0
                    stats.njev += 1.0
                    have_jac = True
                ok = _rodas4(f, c, t, hh, y, K, J, ft, W, piv, U, yt, ftmp, yn, n)
                stats.nfev += 5.0
                err = _rodas4_error(y, yn, U, atol, rtol, n) if ok else math.inf
                if err <= 1.0:
                    # the end point is good enough: is the interpolant, inside the step?
                    _rodas4_dense(U, K, n)
                    err = max(err, _rodas4_dense_error(f, c, t, hh, y, yn, K, W, piv, yt, ftmp, ed,
                                                       atol, rtol, n))
                    stats.nfev += len(DENSE_CHECK_POINTS)
                order = 4.0
                kind = DENSE_RODAS4
            else:
                explicit = True
                if WITH_BDF:
                    if bdf and explicit_left == 0:
                        explicit = False
                        if bdf_restart:
                            for j in range(n):
                                Dm[j] = y[j]
                                Dm[N + j] = hh * K[j]
                            for j in range(2 * N, BDF_ROWS * N):
                                Dm[j] = 0.0
                            bdf_order = 1
                            bdf_h = hh
                            bdf_equal = 0
                            bdf_lu = False
                            bdf_restart = False
                            j_current = False
                        elif hh != bdf_h:
                            _bdf_rescale(Dm, bdf_order, hh / bdf_h, Rs, Dt, n)
                            bdf_h = hh
                            bdf_equal = 0
                            bdf_lu = False
                        t_new = b if last else t + hh
                        _bdf_predict(Dm, bdf_order, bpred, bpsi, n)
                        for j in range(n):
                            bsc[j] = atol[j] + rtol * abs(bpred[j])
                        cc = hh / _bdf_alpha(bdf_order)
                        iters = 0
                        while True:
                            if not have_j:
                                _jacobian(f, c, t, y, K, J, ft, yt, ftmp, atol, rtol, n)
                                stats.nfev += n + 1.0
                                stats.njev += 1.0
                                have_j = True
                                j_current = True
                                bdf_lu = False
                            if not bdf_lu:
                                bdf_lu = _bdf_factor(J, W, piv, cc, n)
                            converged = False
                            if bdf_lu:
                                converged, iters = _bdf_newton(f, c, t_new, bpred, cc, bpsi, W, piv, bsc, newton_tol,
                                                               yn, bd, ftmp, bb, n)
                                stats.nfev += iters
                            if converged or j_current or halted(c) != 0:
                                break
                            have_j = False  # the Newton iteration failed with an old Jacobian: a new one
                        bdf_fails = 0 if converged else bdf_fails + 1
                        if bdf_fails >= BDF_FAILS_TO_FALLBACK:
                            # No solution of the corrector near the predictor, whatever the step: the vector
                            # field is not smooth here (a magnet resting on its skids, where the support
                            # switches on the sign of v). Tsit5 only evaluates it: it takes over for a while,
                            # for twice as long at each fallback in a row, and BDF then starts again.
                            explicit_left = explicit_run
                            explicit_run = min(2 * explicit_run, BDF_FALLBACK_MAX_STEPS)
                            bdf_fails = 0
                            bdf_restart = True
                            stats.switches += 1.0
                        if converged:
                            bdf_safety = SAFETY * (2.0 * BDF_NEWTON_MAXITER + 1.0) / (2.0 * BDF_NEWTON_MAXITER + iters)
                            for j in range(n):
                                bsc[j] = atol[j] + rtol * abs(yn[j])
                            err = _scaled_norm(bd, _bdf_error_const(bdf_order), bsc, n)
                        else:
                            err = math.inf
                        order = bdf_order + 1.0
                        kind = DENSE_BDF
                if explicit:
                    _tsit5(f, c, t, hh, y, K, yt, y6, yn, n)
                    stats.nfev += 6.0
                    err = _tsit5_error(hh, y, yn, K, atol, rtol, n)
                    order = 5.0
            hs = halted(c)
            if hs != 0:  # the vector field failed in this attempt: end at the last accepted state
                status = hs
                break
            if not math.isfinite(err):
                err = math.inf
            if err > 1.0:
                # -- rejected ---------------------------------------------------------------------
                stats.rejected += 1.0
                fac = FAC_MIN if err == math.inf else max(FAC_MIN, SAFETY * err ** (-1.0 / order))
                if WITH_BDF:
                    if kind == DENSE_BDF:
                        # a Newton failure halves the step (scipy), unless Tsit5 takes over (then the
                        # step is kept for it to judge); an error too large shrinks it as usual
                        if not converged:
                            fac = 1.0 if explicit_left > 0 else 0.5
                        else:
                            fac = max(FAC_MIN, bdf_safety * err ** (-1.0 / order))
                h = hh * fac
                rejected_last = True
                if h < h_min:
                    status = STATUS_STEP_LIMIT
                    break
                continue
            # -- accepted -------------------------------------------------------------------------
            stats.accepted += 1.0
            if stiff or kind == DENSE_BDF:
                stats.stiff_steps += 1.0
            min_step = min(min_step, hh)
            t1 = b if last else t + hh
            if fixed:
                fac = 1.0
            elif err == 0.0:
                fac = FAC_MAX
            else:
                fac = SAFETY * err ** (-(1.0 / order - 0.75 * BETA)) * err_prev ** BETA
                fac = min(1.0 if rejected_last else FAC_MAX, max(FAC_MIN, fac))
            err_prev = max(err, 1e-4)
            rejected_last = False
            # f(t1, y1): Tsit5 has it (FSAL, stage 7); the others evaluate it now. Either way the
            # auxiliary outputs in c now belong to (t1, y1).
            if kind != DENSE_TSIT5:
                f(t1, yn, K[6 * N:], c)
                stats.nfev += 1.0
            bdf_reenter = False
            if WITH_BDF:
                if bdf and kind != DENSE_BDF:  # a Tsit5 step of a fallback
                    explicit_left -= 1
                    bdf_reenter = explicit_left == 0
                if kind == DENSE_BDF:
                    explicit_run = BDF_FALLBACK_STEPS  # a BDF step went through: the next fallback is short
                    bdf_equal += 1
                    j_current = False
                    _bdf_accept(Dm, bdf_order, bd, n)
                    # the accepted step's polynomial for the dense output, before any rescaling
                    for i in range(bdf_order):
                        for j in range(n):
                            K[i * N + j] = Dm[(i + 1) * N + j]
                    K[5 * N] = float(bdf_order)
                    # the next step: kept for order + 1 steps, then chosen with the order (scipy)
                    fac = 1.0
                    if bdf_equal >= bdf_order + 1:
                        e_m = math.inf
                        e_p = math.inf
                        if bdf_order > 1:
                            e_m = _scaled_norm(Dm[bdf_order * N:], _bdf_error_const(bdf_order - 1), bsc, n)
                        if bdf_order < BDF_MAX_ORDER:
                            e_p = _scaled_norm(Dm[(bdf_order + 2) * N:], _bdf_error_const(bdf_order + 1), bsc, n)
                        f_m = e_m ** (-1.0 / bdf_order)
                        f_0 = err ** (-1.0 / (bdf_order + 1.0))
                        f_p = e_p ** (-1.0 / (bdf_order + 2.0))
                        # the order among k - 1, k, k + 1 that allows the longest step (the first of
                        # equals, as numpy's argmax)
                        best = f_m
                        delta = -1
                        if f_0 > best:
                            best = f_0
                            delta = 0
                        if f_p > best:
                            best = f_p
                            delta = 1
                        bdf_order += delta
                        fac = min(FAC_MAX, bdf_safety * best)
                        _bdf_rescale(Dm, bdf_order, fac, Rs, Dt, n)
                        bdf_h = hh * fac
                        bdf_equal = 0
                        bdf_lu = False
            for j in range(n):
                y0[j] = y[j]
            finite = True
            for j in range(n):
                if not math.isfinite(yn[j]):
                    finite = False
            if not finite:
                status = STATUS_DIVERGED
                t = t1
                break
            # -- events ---------------------------------------------------------------------------
            ev_k = int64(-1)
            t_ev = t1
            if n_ev > 0:
                events(t1, yn, c, g1)
                event_rates(t1, yn, K[6 * N:], c, d1)  # f was last evaluated at (t1, y1)
                for k in range(n_ev):
                    hit = False
                    tk = t1
                    if g0[k] > 0.0 and g1[k] <= 0.0:
                        hit = True
                        tk = _locate(events, c, k, kind, t, hh, t, t1, g0[k], g1[k], y0, yn, K, n, yt, gt)
                    elif g0[k] > ev_atol and g1[k] > ev_atol:
                        # The cubic is (1-s) g0 + s g1 + s(1-s) [(1-s) A - s B], A = h d0 - dg and
                        # B = h d1 - dg: it stays above min(g0, g1) - 4/27 (|A| + |B|). Most steps
                        # (all at rest) are cleared by that bound, without _dip's call.
                        dg = g1[k] - g0[k]
                        if (4.0 / 27.0) * (abs(hh * d0[k] - dg) + abs(hh * d1[k] - dg)) > \
                                (1.0 - DIP_SEARCH_FRACTION) * min(g0[k], g1[k]):
                            tm, gm = _dip(events, c, k, kind, t, hh, g0[k], g1[k], d0[k], d1[k], y0, yn, K, n, yt, gt)
                            if tm > t:
                                hit = True
                                tk = _locate(events, c, k, kind, t, hh, t, tm, g0[k], gm, y0, yn, K, n, yt, gt)
                    if hit and (ev_k < 0 or tk < t_ev):
                        ev_k = k
                        t_ev = tk
            t_stop = t_ev if ev_k >= 0 else t1
            st = observe(kind, t, hh, t_stop, y0, yn, K, n, c)
            if st != 0:
                status = st
                if ev_k < 0:
                    for j in range(n):
                        y[j] = yn[j]
                    t = t1
                else:
                    dense(kind, (t_ev - t) / hh, hh, y0, yn, K, n, y)
                    t = t_ev
                break
            if ev_k >= 0:
                dense(kind, (t_ev - t) / hh, hh, y0, yn, K, n, y)
                t = t_ev
                st = on_event(ev_k, t, y, c)
                if st != 0:
                    status = st
                    break
                # a reset: restart the segment here
                b = seg(t, y, c)
                f(t, y, K, c)
                stats.nfev += 1.0
                events(t, y, c, g0)
                event_rates(t, y, K, c, d0)
                g0[ev_k] = min(g0[ev_k], 0.0)  # no immediate re-trigger from the event surface
                have_jac = False
                h = hh if fixed else max(hh * fac, 1e-9)
                if WITH_BDF:
                    if bdf:  # the multistep history ends here: order 1 again, from a first step
                        bdf_restart = True
                        h = _initial_step(f, c, t, y, K, yt, ftmp, atol, rtol, n, 1.0, b - t)
                        stats.nfev += 1.0
                continue
            # -- advance --------------------------------------------------------------------------
            # stiffness switching (auto)
            if method == METHOD_AUTO:
                if not stiff:
                    if _tsit5_stiffness(hh, K, yn, y6, n) > STIFF_H_RHO:
                        count += 1
                    else:
                        count = 0
                    if count >= STIFF_STEPS:
                        stiff = True
                        count = 0
                        stats.switches += 1.0
                else:
                    rho = _spectral_radius(J, pv, pw, n)
                    if rho * hh * fac < NONSTIFF_H_RHO:
                        count += 1
                    else:
                        count = 0
                    if count >= NONSTIFF_STEPS:
                        stiff = False
                        count = 0
                        stats.switches += 1.0
            for j in range(n):
                y[j] = yn[j]
                K[j] = K[6 * N + j]
            for k in range(n_ev):
                g0[k] = g1[k]
                d0[k] = d1[k]
            have_jac = False
            t = t1
            if fixed:
                h = opt.dt
            else:
                h = hh * fac
                if last:
                    h = max(h, h_prop)  # a step shortened to land on a breakpoint says little about h
                elif WITH_BDF:
                    if bdf_reenter:  # BDF starts again here, at order 1: its own first step
                        h = _initial_step(f, c, t, y, K, yt, ftmp, atol, rtol, n, 1.0, b - t)
                        stats.nfev += 1.0
            if last and t < t_end:
                b = seg(t, y, c)
                f(t, y, K, c)
                stats.nfev += 1.0
                events(t, y, c, g0)
                if n_ev > 0:
                    event_rates(t, y, K, c, d0)
                if WITH_BDF:
                    if bdf:  # the right-hand side may jump here: order 1 again, from a first step
                        bdf_restart = True
                        h = _initial_step(f, c, t, y, K, yt, ftmp, atol, rtol, n, 1.0, b - t)
                        stats.nfev += 1.0
        stats.status = status
        stats.t = t
        stats.min_step = min_step
        return status

    return solve


#: The driver for auto, tsit5, rodas4 and rk4 ...
solve = _make_solve(False)
#: ... and the one that also has BDF (it serves every method; the kernel compiles it on the
#: first run that asks for bdf).
solve_bdf = _make_solve(True)
