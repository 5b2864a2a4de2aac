"""The kernel's data layout, declared once: the parameter record, the work array of one
trajectory, the metric vector, the observer's running state, the recorded signals, the monitor
programs' encoding and the run statuses.

Every offset follows from the declaration before it (a slot's size is written once, beside its
name), so a slot can be added or resized without renumbering anything. The compiled modules
(:mod:`maglev.field`, :mod:`maglev.events`, :mod:`maglev.recorder`, :mod:`maglev.monitoring`,
:mod:`maglev.observer`, :mod:`maglev.loop`) read these as compile-time constants; Python callers
(packing, the oracle, the bench) size their arrays from them.
"""

from __future__ import annotations

import numpy as np

from . import abi as A
from . import signals as S
from .abi import NDIAG_MAX, NLAW_STATES_MAX
from .integrate import NMAX


_f8, _i8 = np.float64, np.int64

#: Monitors (see "Monitors" below): a trajectory's atoms, and the floats of its packed program.
MON_ATOMS = 12
#: An atom of n opcode pairs packs into at most 2 n + 8 numbers (see MON_HEAD), 4 more than as
#: bare pairs with a 4-number header: every program that fitted 256 numbers then still fits.
MON_PROG = 256 + 4 * MON_ATOMS

#: A run's status: its index in STATUS_NAMES (the metric vector carries the index).
STATUS_OK, STATUS_CONTACT, STATUS_DROP, STATUS_DIVERGED, STATUS_STEP_LIMIT = 0, 1, 2, 3, 4
STATUS_NO_LIFTOFF = 5
STATUS_LAW_NONFINITE = 6  # the law returned a command or a state rate that is not finite
STATUS_WALL_LIMIT = 7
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
    # load step (plant.load_step): the carriage heavier by dload from t_load on (t_load = inf: none);
    # dg_eq the matching change of g_eq
    ("dload", _f8), ("t_load", _f8), ("dg_eq1", _f8), ("dg_eq2", _f8),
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
    # 1: the integration alone, the observer skipped (the bench's split of a run's cost; the
    # metrics are then not valid, the solver's counts are); 0 in every packed scenario
    ("integration_only", _i8),
    # monitors (see "Monitors" below; mon_nat = 0: none, the observer runs as without them)
    ("mon_dt", _f8), ("mon_kend", _i8), ("mon_klo", _i8), ("mon_khi", _i8), ("mon_need", _i8),
    ("mon_vrise", _i8), ("mon_nat", _i8), ("mon_rec", _i8), ("mon_prog", _f8, (MON_PROG,)),
])

# ---------------------------------------------------------------------------------------------
# The work array of one trajectory (offsets)
# ---------------------------------------------------------------------------------------------
class _Slots:
    """Consecutive slots of a float64 array: each declaration takes ``size`` numbers after the
    previous one and returns its offset."""

    def __init__(self) -> None:
        self.size = 0

    def take(self, size: int) -> int:
        offset = self.size
        self.size += size
        return offset


NOUT = 2 + 2 * NDIAG_MAX       # the law's output: two commands, NDIAG_MAX diagnostics per magnet
NSAVE = NOUT + 4 + 2           # law and plant outputs saved at a step end
NQ_WORK = 2 + 2 * NDIAG_MAX + 1  # the refined law outputs (= NQ below)
NLOC = 24                      # located points of one observation interval
MON_ROW = 48                   # >= every recorded signal of any law + the derived ones
MON_STACK = 16
N_FAIL = A.N_MEAS + A.N_REF + 2 * NLAW_STATES_MAX  # a failed law call's inputs

_w = _Slots()
W_TSEG = _w.take(1)            # the segment's decision time (between two breakpoints)
W_HELD = _w.take(2)            # held (sampled) commands
W_EX = _w.take(12)             # exogenous signals (E_* below)
E_XD, E_XD1, E_XD2, E_DONE, E_ZG1, E_ZGD1, E_ZG2, E_ZGD2, E_W1, E_W2, E_S1, E_S2 = range(12)
W_MEAS = _w.take(A.N_MEAS)     # law input (x1, v1, x2, v2, gap1, gap2)
W_REF = _w.take(A.N_REF)       # (x_d, x_d', x_d'')
W_OUT = _w.take(NOUT)          # law output
W_PACT = _w.take(4)            # plant input (i_ref1, i_ref2, force effectiveness 1, 2)
W_PAUX = _w.take(4)            # plant output (i_act1, i_act2, F1, F2)
W_ICMD = _w.take(2)            # commanded currents after the limits
W_TRUTH = _w.take(A.N_TRUTH)   # (varpi1, varpi2, M1, M2) for V
W_SAMPLE_NEXT = _w.take(1)     # the sampled controller's next instant
W_SAMPLE_K = _w.take(1)        # ... and its index
W_VEST = _w.take(2)            # filtered-derivative velocity
W_XPREV = _w.take(2)           # previous measured controlled variable
W_DIAG_S = _w.take(2 * NDIAG_MAX)  # diagnostics at the last sample
W_DXS = _w.take(2 * NLAW_STATES_MAX)  # law-state rates at a sample
W_SAVE = _w.take(NSAVE)        # law and plant outputs saved at a step end
W_DY = _w.take(NMAX)           # dy of the observer's own evaluations
W_YT = _w.take(NMAX)           # the state at an observation point
W_YT2 = _w.take(NMAX)          # the state at a located point
W_YR = _w.take(NMAX)           # the state at a recorded time
W_YV = _w.take(NMAX)           # perturbed state for V's resolution
W_WB = _w.take(12)             # 2 NWATCH: watched values at an observation point (NWATCH below)
W_BAND_SIDE = _w.take(1)       # -1: a regular observation; >= 0: that magnet's located band crossing; -2: another located point
W_BAND_IN = _w.take(1)         # ... and whether it ends inside the band
W_QC = _w.take(NQ_WORK)        # the refined law outputs at the current observation (snapshot)
W_LOC = _w.take(2 * NLOC)      # located points of one interval: (t, code) x NLOC, sorted by time
W_PREV = _w.take(3)            # the previous step's dense output: kind, t0, h, then y0, y1, K
W_PREV_Y0 = _w.take(NMAX)
W_PREV_Y1 = _w.take(NMAX)
W_PREV_K = _w.take(7 * NMAX)
W_DBUF = _w.take(512)          # delay line (256 samples x 2)
W_TRACK = _w.take(3 * S.NTRACK)  # track harmonics
W_MON = _w.take(8)             # the monitors' state (see "Monitors" below):
W_MON_K = W_MON                # the next sample of the monitor grid
W_MON_N = W_MON + 1            # samples evaluated
W_MON_VMIN = W_MON + 2         # v_rise: running minimum of V in the segment, the segment's key
W_MON_KEY = W_MON + 3          # 3: (varpi1, varpi2, x_d for a step reference)
W_MON_HAVE = W_MON + 6         # v_rise: 1 once a segment has started
W_MON_ACC = _w.take(MON_ATOMS)  # each atom's running minimum or maximum
W_MON_ROW = _w.take(MON_ROW)   # one sample: the recorded row's layout, then v_rise
W_MON_STACK = _w.take(MON_STACK)
W_MON_Y = _w.take(NMAX)        # the state at a monitor sample
W_HALT = _w.take(1)            # a law's failure: its status (0: none) ...
W_HALT_T = _w.take(1)          # ... the time it failed
W_FAIL = _w.take(N_FAIL)       # ... and the failing call's inputs: meas, ref, xs
NW = _w.size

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
