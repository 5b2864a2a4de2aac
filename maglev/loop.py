"""The closed loop: a plant and a law composed into one vector field, and what a run measures.

:func:`closed_loop_rhs` composes, at a time t and state y = (plant states, law states):

1. the exogenous signals (:mod:`maglev.signals`): x_d and its derivatives, z_g, varpi, stuck;
2. the law (a registered compiled function, :mod:`maglev.registry`): in continuous time it is
   evaluated at every stage and its states (zeta_hat for the paper's law) are integrated; in
   sampled-data control (``control.rate_hz``) it runs at the sample instants only (they are
   breakpoints: :func:`segment` applies it there), its states advance by forward Euler and the
   plant sees its held, possibly delayed, command;
3. the actuator: commands clipped to [0, i_max], the fault on the force (eq 18) or on the current
   (eq 14), the stuck offset;
4. the plant (:mod:`maglev.plants`).

Events (:func:`events`, :func:`on_event`): contact (a gap at ``solver.min_gap``) ends the run; a
magnet reaching its skids ends it as a drop if it had lifted off, and is otherwise an inelastic
landing (velocity reset to zero, the run goes on).

Metrics (:func:`observe`): taken at every accepted step's end, at interior points of the dense
output where a step is longer than ``solver.observe_dt`` and at the start of the tail window;
between two observations the extrema of each magnet's error, gap and distance to the settled
reference (zero crossings of their rates) and its crossings of the settling band and of the
law's feasibility margin are located on the dense output, so peak errors, overshoot, minimum
and maximum gaps, reach and settling times and the infeasible time do not depend on where the
steps fall. Law outputs (currents, the diagnostics, V) are sampled at those points.

Monitors (:func:`_mon_step`, a hook the observer calls after the recorder; see the "Monitors"
section and :mod:`maglev.monitor`): when the parameter record carries a monitor program
(``mon_nat > 0``), the minima and maxima of its atoms over the monitor trace are computed while
the run integrates and returned in a block after the law's metrics (:data:`MONITOR_METRICS`);
without one nothing runs.

Everything here is compiled into the kernels of :mod:`maglev.kernelgen`; the glue that binds a
plant and a law to these functions is generated there.
"""

from __future__ import annotations

import math
import sys

import numba as nb
import numpy as np

from . import abi as A
from . import integrate as I
from . import signals as S
from .integrate import NMAX, _jit, leaf
from .abi import NDIAG_MAX, NLAW_STATES_MAX

__all__ = ["PARAM_DTYPE", "STATUS_NAMES", "CORE_METRICS", "MAGNET_METRICS", "CORE_SIGNALS",
           "closed_loop_rhs", "segment", "events", "event_rates", "on_event", "observe", "run_one",
           "N_EVENTS", "MONITOR_METRICS", "MON_PROG", "MON_ATOMS"]

_f8, _i8 = np.float64, np.int64

#: Monitors (see "Monitors" below): a trajectory's atoms, and the floats of its packed program.
MON_ATOMS = 12
#: An atom of n opcode pairs packs into at most 2 n + 8 numbers (see MON_HEAD), 4 more than as
#: bare pairs with a 4-number header: every program that fitted 256 numbers then still fits.
MON_PROG = 256 + 4 * MON_ATOMS

STATUS_OK, STATUS_CONTACT, STATUS_DROP = 0, 1, 2
STATUS_DIVERGED, STATUS_STEP_LIMIT = I.STATUS_DIVERGED, I.STATUS_STEP_LIMIT
STATUS_NO_LIFTOFF = 5
STATUS_LAW_NONFINITE = 6  # the law returned a command or a state rate that is not finite
STATUS_WALL_LIMIT = I.STATUS_WALL_LIMIT
STATUS_LAW_ERROR = 8      # the law's code raised (an exception, an index out of bounds)
STATUS_NAMES = ("ok", "contact", "drop", "diverged", "step-limit", "no-liftoff", "law-nonfinite", "wall-limit",
                "law-error")
#: Two magnets whose gaps are within this of the skids when one lands land together [m].
SKID_SAME_INSTANT_M = 1e-9

PARAM_DTYPE = np.dtype([
    # plant (true values)
    ("m1", _f8), ("m2", _f8), ("load", _f8), ("ks", _f8), ("kap1", _f8), ("kap2", _f8),
    ("g", _f8), ("rest_gap", _f8),
    ("g_eq1", _f8), ("g_eq2", _f8), ("ks_half1", _f8), ("ks_half2", _f8), ("inv_m1", _f8), ("inv_m2", _f8),
    # initial state
    ("z01", _f8), ("z02", _f8), ("v01", _f8), ("v02", _f8), ("xs0", _f8, (2 * NLAW_STATES_MAX,)),
    # reference
    ("ref_kind", _i8), ("x_start", _f8), ("target", _f8), ("t_cmd", _f8), ("t_lift", _f8),
    ("amp", _f8), ("omega", _f8),
    # faults, per side
    ("fk1", _i8), ("fd1", _f8), ("ft1", _f8), ("fdur1", _f8), ("fper1", _f8), ("fduty1", _f8), ("fstuck1", _f8),
    ("fk2", _i8), ("fd2", _f8), ("ft2", _f8), ("fdur2", _f8), ("fper2", _f8), ("fduty2", _f8), ("fstuck2", _f8),
    ("t_fault", _f8),
    # model switches
    ("fault_current", _i8), ("target_gap", _i8),
    # full model
    ("mh", _f8), ("damp", _f8), ("res", _f8), ("ideal_loop", _i8), ("wbw", _f8),
    # limits
    ("i_max", _f8), ("u_max", _f8),
    # sampled-data control and sensors
    ("ts", _f8), ("delay", _i8), ("noise", _f8), ("quant", _f8), ("vel_deriv", _i8), ("alpha_v", _f8),
    # track
    ("track_on", _i8), ("t_track", _f8), ("track_ramp", _f8), ("speed", _f8), ("rough", _f8), ("nh", _i8),
    ("w_lo", _f8), ("w_hi", _f8), ("spacing", _f8), ("jh", _f8), ("js", _f8), ("jl", _f8),
    ("seed", np.uint64),
    # solver
    ("method", _i8), ("rtol", _f8), ("atol", _f8, (NMAX,)), ("max_steps", _f8), ("max_wall", _f8), ("dt", _f8),
    ("t_end", _f8), ("observe_dt", _f8), ("record_dt", _f8),
    # metrics
    ("min_gap", _f8), ("lift_gap", _f8), ("band", _f8), ("tail_start", _f8), ("wants_lift", _i8),
    ("rate_floor", _f8),
    # layout of the state vector and of the law's outputs
    ("n_plant", _i8), ("n_law", _i8), ("n_diag", _i8), ("feas", _i8), ("has_v", _i8),
    # monitors (see "Monitors" below; mon_nat = 0: none, the observer runs as without them)
    ("mon_dt", _f8), ("mon_kend", _i8), ("mon_klo", _i8), ("mon_khi", _i8), ("mon_need", _i8),
    ("mon_vrise", _i8), ("mon_nat", _i8), ("mon_rec", _i8), ("mon_prog", _f8, (MON_PROG,)),
])

# ---------------------------------------------------------------------------------------------
# The work array of one trajectory (offsets)
# ---------------------------------------------------------------------------------------------
W_TSEG = 0
W_HELD = 1                    # 2: held (sampled) commands
W_EX = 3                      # 12: exogenous signals
E_XD, E_XD1, E_XD2, E_DONE, E_ZG1, E_ZGD1, E_ZG2, E_ZGD2, E_W1, E_W2, E_S1, E_S2 = range(12)
W_MEAS = 15                   # 6: law input (x1, v1, x2, v2, gap1, gap2)
W_REF = 21                    # 3: (x_d, x_d', x_d'')
W_OUT = 24                    # 2 + 2 NDIAG_MAX: law output
NOUT = 2 + 2 * NDIAG_MAX
W_PACT = W_OUT + NOUT         # 4: plant input (i_ref1, i_ref2, force effectiveness 1, 2)
W_PAUX = W_PACT + 4           # 4: plant output (i_act1, i_act2, F1, F2)
W_ICMD = W_PAUX + 4           # 2: commanded currents after the limits
W_TRUTH = W_ICMD + 2          # 4: (varpi1, varpi2, M1, M2) for V
W_SAMPLE_NEXT = W_TRUTH + 4
W_SAMPLE_K = W_SAMPLE_NEXT + 1
W_VEST = W_SAMPLE_K + 1       # 2: filtered-derivative velocity
W_XPREV = W_VEST + 2          # 2: previous measured controlled variable
W_DIAG_S = W_XPREV + 2        # 2 NDIAG_MAX: diagnostics at the last sample
W_DXS = W_DIAG_S + 2 * NDIAG_MAX   # 2 NLAW_STATES_MAX: law-state rates at a sample
W_SAVE = W_DXS + 2 * NLAW_STATES_MAX  # NOUT + 4 + 2: law and plant outputs saved at a step end
NSAVE = NOUT + 4 + 2
W_DY = W_SAVE + NSAVE          # NMAX: dy of the observer's own evaluations
W_YT = W_DY + NMAX             # NMAX: the state at an observation point
W_YT2 = W_YT + NMAX            # NMAX: the state at a located point
W_YR = W_YT2 + NMAX            # NMAX: the state at a recorded time
W_YV = W_YR + NMAX             # NMAX: perturbed state for V's resolution
W_WB = W_YV + NMAX             # 2 NWATCH: watched values at an observation point (NWATCH below)
NQ_WORK = 2 + 2 * NDIAG_MAX + 1  # = NQ below
W_BAND_SIDE = W_WB + 12        # -1: a regular observation; >= 0: that magnet's located band crossing; -2: another located point
W_BAND_IN = W_BAND_SIDE + 1    # ... and whether it ends inside the band
W_QC = W_BAND_IN + 1           # NQ: the refined law outputs at the current observation (snapshot)
W_LOC = W_QC + NQ_WORK         # located points of one interval: (t, code) x NLOC, sorted by time
NLOC = 24
W_PREV = W_LOC + 2 * NLOC      # the previous step's dense output: kind, t0, h, then y0, y1, K
W_PREV_Y0 = W_PREV + 3
W_PREV_Y1 = W_PREV_Y0 + NMAX
W_PREV_K = W_PREV_Y1 + NMAX    # 7 NMAX
W_DBUF = W_PREV_K + 7 * NMAX   # 512: delay line (256 samples x 2)
W_TRACK = W_DBUF + 512         # 3 NTRACK: track harmonics
W_MON = W_TRACK + 3 * S.NTRACK  # the monitors' state (see "Monitors" below):
W_MON_K = W_MON                # the next sample of the monitor grid
W_MON_N = W_MON + 1            # samples evaluated
W_MON_VMIN = W_MON + 2         # v_rise: running minimum of V in the segment, the segment's key
W_MON_KEY = W_MON + 3          # 3: (varpi1, varpi2, x_d for a step reference)
W_MON_HAVE = W_MON + 6         # v_rise: 1 once a segment has started
W_MON_ACC = W_MON + 8          # MON_ATOMS: each atom's running minimum or maximum
MON_ROW = 48                   # >= every recorded signal of any law + the derived ones
W_MON_ROW = W_MON_ACC + MON_ATOMS  # one sample: the recorded row's layout, then v_rise
MON_STACK = 16
W_MON_STACK = W_MON_ROW + MON_ROW
W_MON_Y = W_MON_STACK + MON_STACK  # NMAX: the state at a monitor sample
W_HALT = W_MON_Y + NMAX        # a law's failure: its status (0: none), then the time it failed
W_HALT_T = W_HALT + 1
W_FAIL = W_HALT + 2            # the failing call's inputs: meas (6), ref (3), xs (2 NLAW_STATES_MAX)
N_FAIL = A.N_MEAS + A.N_REF + 2 * NLAW_STATES_MAX
NW = W_FAIL + N_FAIL

# ---------------------------------------------------------------------------------------------
# Metrics: the output vector, and the running state of the observer
# ---------------------------------------------------------------------------------------------
CORE_METRICS = ("status", "t_event", "lifted_1", "lifted_2", "v_initial", "v_final", "v_max_increase",
                "v_rise_resolution", "v_rise_time_s", "steps", "rejected_steps", "rhs_evaluations", "jacobian_evaluations",
                "stiff_steps", "method_switches", "min_step_s", "error_controlled", "recorded_rows")
(M_STATUS, M_T_EVENT, M_LIFTED1, M_LIFTED2, M_V0, M_VF, M_VINC, M_VRES, M_VTIME, M_STEPS, M_REJ,
 M_NFEV, M_NJEV, M_STIFF, M_SWITCHES, M_MINSTEP, M_ERRCTL, M_ROWS) = range(len(CORE_METRICS))
MAGNET_METRICS = ("peak_error_pct_after_fault", "peak_error_m_after_fault", "final_error_m", "tail_error_m", "min_gap_m",
                  "max_gap_m", "reach_time_s", "settling_time_s", "settling_time_after_fault_s",
                  "overshoot_pct", "max_current_a", "infeasible_time_s")
(G_PEAK, G_PEAK_M, G_FINAL, G_TAIL, G_GMIN, G_GMAX, G_REACH, G_SETTLE, G_SETTLE_F, G_OVER, G_IMAX,
 G_INFEAS) = range(len(MAGNET_METRICS))
N_CORE = len(CORE_METRICS)
N_MAG = len(MAGNET_METRICS)
M_LAW = N_CORE + 2 * N_MAG     # law metrics: each state's final value, each diagnostic's minimum

# Observer state, per magnet (stride NJ) then global.
J_PEAK, J_TAIL, J_GMIN, J_GMAX, J_REACH, J_OVER, J_IMAX, J_INFEAS, J_ELAST = range(9)
J_CMD_IN, J_CMD_ENTRY, J_CMD_OUT, J_FLT_IN, J_FLT_ENTRY, J_FLT_OUT, J_LIFTED, J_PEAK_M = range(9, 17)
J_W = 17                      # NWATCH watched values at the previous observation
NWATCH = 6
WA_ERATE, WA_GRATE, WA_BAND, WA_DRATE, WA_FEAS, WA_PRATE = range(NWATCH)
J_DIAGMIN = J_W + NWATCH      # NDIAG_MAX
NJ = J_DIAGMIN + NDIAG_MAX
O_TPREV = 2 * NJ
_SCALARS = ("O_VMIN", "O_VINC", "O_V0", "O_VLAST", "O_KEY_W1", "O_KEY_W2", "O_KEY_DONE", "O_ROWS",
            "O_KREC", "O_HAVE", "O_SEGT", "O_NHIST", "O_VRES", "O_VTIME", "O_VMIN_A", "O_VMIN_B")
(O_VMIN, O_VINC, O_V0, O_VLAST, O_KEY_W1, O_KEY_W2, O_KEY_DONE, O_ROWS, O_KREC, O_HAVE,
 O_SEGT, O_NHIST, O_VRES, O_VTIME, O_VMIN_A, O_VMIN_B) = range(O_TPREV + 1, O_TPREV + 1 + len(_SCALARS))
# The last two regular observations of each law output whose extremum is refined: the two
# currents (maxima), each diagnostic of each magnet (minima), V (both): (t_a, f_a, t_b, f_b).
NQ = 2 + 2 * NDIAG_MAX + 1
Q_V = NQ - 1
O_HIST = O_TPREV + 1 + len(_SCALARS)  # after every scalar above
NMS = O_HIST + 4 * NQ

CORE_SIGNALS = ("t", "z1", "z2", "gap1", "gap2", "v1", "v2", "x_d", "i_cmd1", "i_cmd2", "i_act1",
                "i_act2", "force1", "force2", "V", "varpi1", "varpi2", "z_g1", "z_g2")
N_CORE_SIGNALS = len(CORE_SIGNALS)

#: The monitors' block of the metric vector, after the law's metrics, present only when the
#: caller packed monitors (mon_nat > 0) and gave the room: ``monitor_samples``, the samples of
#: the monitor grid evaluated (the held final state counts once), then ``monitor_atom_<a>``,
#: atom a's minimum (an 'always' atom) or maximum (an 'eventually' atom) over its window, +inf
#: or -inf when the window holds no sample, NaN when a sample's value was NaN.
MONITOR_METRICS = ("monitor_samples",) + tuple(f"monitor_atom_{a}" for a in range(MON_ATOMS))
N_MON_OUT = len(MONITOR_METRICS)
#: The signals a monitor sample needs beyond the state (mon_need bits): the time-only signals
#: (x_d, varpi, z_g, hence the gaps), the vector field (currents, forces, the law's
#: diagnostics), V of the law's certificate.
MON_NEED_EXO, MON_NEED_RHS, MON_NEED_V = 1, 2, 4
#: Opcodes of an atom's program (pairs (opcode, argument)), a stack machine over one sample:
#: push signal ``argument`` (a column of the sample's row), push the constant ``argument``, and
#: the arithmetic of RTAMT's predicates, in its order of evaluation.
(MOP_SIG, MOP_CONST, MOP_ADD, MOP_SUB, MOP_MUL, MOP_DIV, MOP_ABS, MOP_NEG, MOP_MIN,
 MOP_MAX) = range(1, 11)
#: An atom's kind: the minimum ('always') or the maximum ('eventually') over its window.
MON_MIN, MON_MAX = 0, 1
#: A packed atom (maglev.monitor.pack_fields): a header of MON_HEAD numbers (kind, window lo,
#: window hi, MOP_MIN or MOP_MAX: how its terms combine, the number of terms, the atom's size),
#: then its terms. The atom's expression is its terms combined from the left (an 'and' / 'or'
#: chain of predicates); a term is one of the common predicate shapes, MON_TERM numbers (kind,
#: i, j, c) evaluated directly: MT_SIG_C row[i] - c (sig >= c), MT_C_SIG c - row[i] (sig <= c),
#: MT_C_ABSDIFF c - |row[i] - row[j]| (|sig - sig| <= c); or any other expression, MT_PROG, its
#: number of opcode pairs and the pairs, evaluated by the stack machine.
MON_HEAD, MON_TERM = 6, 4
MT_PROG, MT_SIG_C, MT_C_SIG, MT_C_ABSDIFF = 0, 1, 2, 3

#: contact (either gap at min_gap), and each magnet reaching its skids.
N_EVENTS = 3

#: An extremum between two observations is located only if a rate exceeds RATE_FLOOR_FACTOR
#: times solver.atol.velocity on one side: below that the rate is integration ripple (within the
#: tolerance, its sign flips from step to step at rest), and the function moves by at most about
#: floor * observe_dt / 4 (~1e-10 m at the defaults) between the two observations.
RATE_FLOOR_FACTOR = 10.0
#: Located extrema and crossings are found to this width [s].
LOCATE_TOL_S = 1e-9

# Compiled functions passed as values must be reached as module attributes, not bare globals:
# numba lowers a global dispatcher value as a pointer to the Python object ("dynamic global"),
# which makes the caller uncacheable.
_self = sys.modules[__name__]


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
    or a state rate that is not finite from finite inputs, halts the run."""
    st = A.call_control(c[5][A.F_CONTROL], t, A.data_address(meas), A.data_address(ref),
                        A.data_address(c[1]), A.data_address(xs), A.data_address(dxs),
                        A.data_address(out), xs.shape[0])
    if st != 0:
        _halt(c, STATUS_LAW_ERROR, t, meas, ref, xs)
        return
    if math.isfinite(out[0]) and math.isfinite(out[1]):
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


# ---------------------------------------------------------------------------------------------
# Events
# ---------------------------------------------------------------------------------------------


@leaf
def events(t, y, c, g):
    p = c[0]
    w = c[2]
    zg1, _, zg2, _ = S.track(p, w[W_TRACK:], t)
    gap1 = y[0] - zg1
    gap2 = y[2] - zg2
    g[0] = min(gap1, gap2) - p.min_gap
    g[1] = p.rest_gap - gap1
    g[2] = p.rest_gap - gap2


#: The integrator searches a step for a dip of a gap event through zero only where the event
#: function is above this many position tolerances (solver.atol.position) at both ends: at rest
#: on its skids a magnet's gap wobbles about rest_gap by about one tolerance (measured: 9e-14 m at
#: atol 1e-13 m), and a "landing" found at every wobble restarted the integration for nothing.
EVENT_ATOL_FACTOR = 100.0


@leaf
def event_rates(t, y, dy, c, gd):
    """d/dt of :func:`events` at (t, y), given dy = f(t, y) and called right after that
    evaluation: the track's heights and rates are those the vector field left in the work
    array (the integrator's search for grazes inside a step uses them)."""
    w = c[2]
    r1 = dy[0] - w[W_EX + E_ZGD1]
    r2 = dy[2] - w[W_EX + E_ZGD2]
    gd[0] = r1 if y[0] - w[W_EX + E_ZG1] <= y[2] - w[W_EX + E_ZG2] else r2
    gd[1] = -r1
    gd[2] = -r2


@leaf
def on_event(k, t, y, c):
    p = c[0]
    w = c[2]
    ms = c[3]
    if k == 0:
        return STATUS_CONTACT
    side = k - 1
    if ms[side * NJ + J_LIFTED] > 0.0:
        return STATUS_DROP
    # A magnet that never lifted off lands on its skids again: inelastic, the run goes on. The
    # other magnet may land at the same instant (before a fault the two are symmetric): its
    # surface is crossed too, and it would never trigger an event of its own.
    zg1, _, zg2, _ = S.track(p, w[W_TRACK:], t)
    for j in range(2):
        zg = zg1 if j == 0 else zg2
        landing = j == side or (y[2 * j] - zg >= p.rest_gap - SKID_SAME_INSTANT_M and y[2 * j + 1] > 0.0)
        if landing:
            if j != side and ms[j * NJ + J_LIFTED] > 0.0:
                return STATUS_DROP
            y[2 * j] = p.rest_gap + zg
            y[2 * j + 1] = min(y[2 * j + 1], 0.0)
    return 0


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
    Illinois method on the dense output; returns its time (state at it left in yt)."""
    p = c[0]
    w = c[2]
    law_needed = which == WA_FEAS
    tol = LOCATE_TOL_S * max(1.0, abs(tb))
    sgn = 0
    tm = 0.5 * (ta + tb)
    for _ in range(60):
        if tb - ta <= tol:
            break
        tm = tb - fb * (tb - ta) / (fb - fa)
        if not (ta < tm < tb):
            tm = 0.5 * (ta + tb)
        I.dense(kind, (tm - t0) / h, h, y0, y1, K, n, yt)
        if law_needed:
            rhs(tm, yt, w[W_DY:W_DY + NMAX], c)
        else:
            exogenous(p, w, tm, w[W_TSEG])
        fm = _watched(p, w, tm, yt, side, which)
        if (fm > 0.0) == (fa > 0.0):
            ta, fa = tm, fm
            if sgn == 1:
                fb *= 0.5
            sgn = 1
        else:
            tb, fb = tm, fm
            if sgn == -1:
                fa *= 0.5
            sgn = -1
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
    npl = p.n_plant
    nl = p.n_law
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
    n_loc = 0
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


#: numba's IR inlining, for the small functions called once per recorded row or monitor sample
#: (their call overhead, the closure tuple c passed by value, is comparable to their work).
_inline = nb.njit(cache=False, fastmath=False, error_model="numpy", _nrt=False, inline="always")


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
def run_one(rhs, seg, obs, p, lp, rec, mout, fout, fns):
    """Integrate one trajectory; metrics into ``mout`` (CORE_METRICS, MAGNET_METRICS per magnet,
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
    opt = np.zeros(I.NOPT)
    opt[I.O_METHOD] = p.method
    opt[I.O_RTOL] = p.rtol
    opt[I.O_MAX_STEPS] = p.max_steps
    opt[I.O_MAX_WALL] = p.max_wall
    opt[I.O_DT] = p.dt
    opt[I.O_N] = n
    opt[I.O_NEV] = N_EVENTS
    opt[I.O_T_END] = p.t_end
    # the event functions are gaps: a dip inside a step counts from EVENT_ATOL_FACTOR x the
    # position tolerance (a magnet at rest on its skids wobbles about them by ~ that tolerance)
    opt[I.O_EVENT_ATOL] = EVENT_ATOL_FACTOR * atol[0]
    st = np.zeros(I.NSTAT)
    # A law that fails on its first command (it raised, or gave no finite command from a finite
    # state) fails before anything is integrated; a non-finite initial state is not the law's
    # failure (the integrator's "diverged").
    first_ok = w[W_HALT] == 0.0
    if first_ok:
        status = I.solve(rhs, seg, _self.events, _self.event_rates, _self.on_event, obs, _self.halted, c, y, 0.0,
                         atol, opt, st)
    else:
        status = int(w[W_HALT])
        st[I.S_MIN_STEP] = math.inf
    t_final = st[I.S_T]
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
    mout[M_STEPS] = st[I.S_ACCEPTED]
    mout[M_REJ] = st[I.S_REJECTED]
    mout[M_NFEV] = st[I.S_NFEV]
    mout[M_NJEV] = st[I.S_NJEV]
    mout[M_STIFF] = st[I.S_STIFF_STEPS]
    mout[M_SWITCHES] = st[I.S_SWITCHES]
    mout[M_MINSTEP] = st[I.S_MIN_STEP] if st[I.S_MIN_STEP] < math.inf else math.nan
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
    k = M_LAW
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
