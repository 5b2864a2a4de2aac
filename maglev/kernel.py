"""The compiled closed loop: one implementation for one trajectory and for a batch.

Physics (equation numbers are the paper's):

* design model eq (12): M_j z_j'' = M_j g - F_j + K_s (z_other - z_j)/2 + (M_h + M_c) g / 2,
  F_j = kappa_j (i_j / delta_j)^2 (eq 2), delta_j = z_j - z_gj (eq 1), coil current as input;
* full model eq (9) with the coil resistance of eqs (3)/(4) restored, the hover frame H as a
  state (eq 7) and Belleville damping (eq 5), voltage from a PI chopper loop;
* faults eqs (14)/(18): F_j = varpi_j(t) F_cj (force channel) or i_j = varpi_j i_cj + u_bar_j
  (current channel);
* adaptive law eqs (19)-(21), passive baseline eq (27); Lyapunov function eq (23).

Integration: classic fixed-step RK4. In continuous-time control the law and the update law
(21) are evaluated at every stage, zeta_hat being a state; in sampled-data control the law runs
at the sample instants with zero-order hold (and an optional delay), zeta_hat updated there by
forward Euler, and the plant integrates between samples. Discontinuities (fault onsets, the
step reference, intermittent windows) are evaluated at the step midpoint, which places each at
the grid point nearest to its nominal time.

The per-trajectory parameters are one record of :data:`PARAM_DTYPE`; the per-trajectory outputs
one record of :data:`METRIC_DTYPE`. :func:`run_batch` loops :func:`run_one` over a batch with
``prange``; a single run is exactly the same call, so it equals its twin inside a batch bit for
bit. No I/O, no Python objects.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

# State vector (the design model uses the first six entries).
Z1, V1, Z2, V2, ZH1, ZH2, I1, I2, H, HD, Q1, Q2 = range(12)
NX = 12

# Integer codes shared with :mod:`maglev.simulate`.
CTRL_ADAPTIVE, CTRL_PASSIVE = 0, 1
REF_LIFTOFF, REF_STEP, REF_SINE = 0, 1, 2
FAULT_NONE, FAULT_ABRUPT, FAULT_RAMP, FAULT_INTERMITTENT = 0, 1, 2, 3
STATUS_OK, STATUS_CONTACT, STATUS_DROP, STATUS_DIVERGED = 0, 1, 2, 3
STATUS_NAMES = ("ok", "contact", "drop", "diverged")

_f8, _i8 = np.float64, np.int64
PARAM_DTYPE = np.dtype([
    # plant
    ("m1", _f8), ("m2", _f8), ("load", _f8), ("ks", _f8), ("kap1", _f8), ("kap2", _f8),
    ("g", _f8), ("rest_gap", _f8),
    # the controller's nominal copy
    ("nm1", _f8), ("nm2", _f8), ("nload", _f8), ("nks", _f8), ("nkap1", _f8), ("nkap2", _f8), ("ng", _f8),
    # controllers
    ("controller", _i8), ("k", _f8), ("c", _f8), ("lam", _f8), ("zh01", _f8), ("zh02", _f8),
    ("projection", _i8), ("zeta_min", _f8), ("zeta_max", _f8),
    ("kp", _f8), ("kd", _f8), ("kpx", _f8), ("kdx", _f8),
    # initial state and reference
    ("z01", _f8), ("z02", _f8), ("v01", _f8), ("v02", _f8),
    ("ref_kind", _i8), ("x_start", _f8), ("target", _f8), ("t_cmd", _f8), ("t_lift", _f8),
    ("amp", _f8), ("omega", _f8),
    # faults, per side
    ("fk1", _i8), ("fd1", _f8), ("ft1", _f8), ("fdur1", _f8), ("fper1", _f8), ("fduty1", _f8), ("fstuck1", _f8),
    ("fk2", _i8), ("fd2", _f8), ("ft2", _f8), ("fdur2", _f8), ("fper2", _f8), ("fduty2", _f8), ("fstuck2", _f8),
    ("t_fault", _f8),
    # model switches
    ("full_model", _i8), ("fault_current", _i8), ("target_gap", _i8),
    # full model
    ("mh", _f8), ("damp", _f8), ("res", _f8), ("ideal_loop", _i8), ("wbw", _f8),
    # limits
    ("i_max", _f8), ("u_max", _f8),
    # sampled-data control and sensors
    ("sub", _i8), ("delay", _i8), ("noise", _f8), ("quant", _f8), ("vel_deriv", _i8), ("alpha_v", _f8),
    # track
    ("track_on", _i8), ("t_track", _f8), ("track_ramp", _f8), ("speed", _f8), ("rough", _f8), ("nh", _i8), ("w_lo", _f8), ("w_hi", _f8),
    ("spacing", _f8), ("jh", _f8), ("js", _f8), ("jl", _f8),
    # solver and metrics
    ("dt", _f8), ("n_steps", _i8), ("rec_every", _i8), ("min_gap", _f8), ("lift_gap", _f8),
    ("band", _f8), ("tail_start", _f8),
    ("seed", np.uint64),
    # derived (see simulate._pack_one): the design model's and the law's per-magnet constants
    ("g_eq1", _f8), ("g_eq2", _f8), ("ks_half1", _f8), ("ks_half2", _f8), ("inv_m1", _f8), ("inv_m2", _f8),
    ("ng_eq1", _f8), ("ng_eq2", _f8), ("nks_half1", _f8), ("nks_half2", _f8),
    ("ninv_kap1", _f8), ("ninv_kap2", _f8), ("n_ihold1", _f8), ("n_ihold2", _f8),
])

_MAGNET_METRICS = (
    "peak_error_pct_after_fault", "final_error_m", "tail_error_m", "min_gap_m", "max_gap_m",
    "reach_time_s", "settling_time_s", "settling_time_after_fault_s", "overshoot_pct",
    "max_current_a", "zeta_hat_final", "infeasible_steps", "min_sqrt_arg",
)
METRIC_DTYPE = np.dtype(
    [("status", _i8), ("t_event", _f8), ("lifted_1", _i8), ("lifted_2", _i8), ("v_max_increase", _f8), ("v_initial", _f8),
     ("v_final", _f8), ("max_abs_xdd", _f8), ("steps", _i8)]
    + [(f"{name}_{j}", _i8 if name == "infeasible_steps" else _f8)
       for j in (1, 2) for name in _MAGNET_METRICS])

SIGNALS = (
    "t", "z1", "z2", "gap1", "gap2", "v1", "v2", "x_d", "i_cmd1", "i_cmd2", "i_act1", "i_act2",
    "force1", "force2", "zeta_hat1", "zeta_hat2", "V", "sqrt_arg1", "sqrt_arg2", "varpi1",
    "varpi2", "z_g1", "z_g2",
)
NSIG = len(SIGNALS)

# Exogenous signals at one time: reference, track, faults (see :func:`exogenous`).
E_XD, E_XDD, E_XDDD, E_DONE, E_ZG1, E_ZGD1, E_ZG2, E_ZGD2, E_W1, E_W2, E_S1, E_S2 = range(12)
NEX = 12

# Auxiliary outputs of one derivative evaluation.
A_IC1, A_IC2, A_IA1, A_IA2, A_F1, A_F2, A_ARG1, A_ARG2, A_INF1, A_INF2, A_W1, A_W2 = range(12)
NAUX = 12

_jit = nb.njit(cache=True, fastmath=False, error_model="numpy")
# The per-stage helpers that take arrays (exogenous, control, deriv, lyapunov, _measure) only
# index them and never allocate, so they are compiled without numba's runtime: with it, every
# call from the RK4 loop paid an atomic incref/decref per array argument that the refcount
# pruning pass cannot remove across calls (numba issue #2345). perf put ~55 % of a run there;
# without it a 15-s Experiment-1 run went from 405 to 173 ns per step, bit-identical results.
# ``_nrt`` is numba's private switch (numba's own workaround in that issue); a helper compiled
# so must not create or return arrays.
_leaf = nb.njit(cache=True, fastmath=False, error_model="numpy", _nrt=False)


# ---------------------------------------------------------------------------------------------
# Signals: reference, faults, track
# ---------------------------------------------------------------------------------------------


@_jit
def _quintic(tau):
    """C2 blend 10 tau^3 - 15 tau^4 + 6 tau^5 on [0, 1]: value and first two derivatives."""
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    t2 = tau * tau
    return (t2 * tau * (10.0 + tau * (-15.0 + 6.0 * tau)),
            30.0 * t2 * (1.0 - tau) * (1.0 - tau),
            60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau))


@_jit
def reference(p, t, tm):
    """x_d, its first two derivatives, and whether the command is complete (blend = 1)."""
    x0 = p.x_start
    if p.ref_kind == REF_STEP:
        if tm >= p.t_cmd:
            return p.target, 0.0, 0.0, True
        return x0, 0.0, 0.0, False
    T = p.t_lift
    b, bd, bdd = _quintic((t - p.t_cmd) / T)
    bd /= T
    bdd /= T * T
    if p.ref_kind == REF_LIFTOFF:
        d = p.target - x0
        return x0 + b * d, bd * d, bdd * d, t >= p.t_cmd + T
    # sine, blended in: x_d = x0 + b (r - x0), r = target + amp sin(omega t)
    sn = math.sin(p.omega * t)
    cs = math.cos(p.omega * t)
    r = p.target + p.amp * sn
    rd = p.amp * p.omega * cs
    rdd = -p.amp * p.omega * p.omega * sn
    return (x0 + b * (r - x0), bd * (r - x0) + b * rd,
            bdd * (r - x0) + 2.0 * bd * rd + b * rdd, t >= p.t_cmd + T)


@_jit
def settle_reference(p, t):
    """The reference as it is once the command is complete (target, or the sine itself)."""
    if p.ref_kind == REF_SINE:
        return p.target + p.amp * math.sin(p.omega * t)
    return p.target


@_jit
def _fault(kind, degree, t0, dur, per, duty, t, tm):
    """Effectiveness varpi(t); jumps are decided at the step midpoint tm."""
    if kind == FAULT_NONE or tm < t0:
        return 1.0
    if kind == FAULT_ABRUPT:
        return degree
    if kind == FAULT_RAMP:
        return 1.0 + (degree - 1.0) * min(max((t - t0) / dur, 0.0), 1.0)
    phase = (tm - t0) / per
    return degree if phase - math.floor(phase) < duty else 1.0


@_jit
def faults(p, t, tm):
    """(varpi_1, varpi_2, stuck_1, stuck_2) at time t."""
    w1 = _fault(p.fk1, p.fd1, p.ft1, p.fdur1, p.fper1, p.fduty1, t, tm)
    w2 = _fault(p.fk2, p.fd2, p.ft2, p.fdur2, p.fper2, p.fduty2, t, tm)
    s1 = p.fstuck1 if (p.fk1 != FAULT_NONE and tm >= p.ft1) else 0.0
    s2 = p.fstuck2 if (p.fk2 != FAULT_NONE and tm >= p.ft2) else 0.0
    return w1, w2, s1, s2


@_jit
def _splitmix(x):
    x = (x + np.uint64(0x9E3779B97F4A7C15)) & np.uint64(0xFFFFFFFFFFFFFFFF)
    x = ((x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)) & np.uint64(0xFFFFFFFFFFFFFFFF)
    x = ((x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)) & np.uint64(0xFFFFFFFFFFFFFFFF)
    return x ^ (x >> np.uint64(31))


@_jit
def uniform(seed, stream, index):
    """A uniform number in (0, 1), a pure function of (seed, stream, index): counter-based, so
    every trajectory draws the same numbers whatever thread or batch runs it."""
    h = _splitmix(seed ^ _splitmix(np.uint64(stream) * np.uint64(0x100000001B3) + np.uint64(index)))
    return (float(h >> np.uint64(11)) + 0.5) * (1.0 / 9007199254740992.0)


@_jit
def normal(seed, stream, index):
    u1 = uniform(seed, stream, 2 * index)
    u2 = uniform(seed, stream, 2 * index + 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


STREAM_TRACK, STREAM_NOISE1, STREAM_NOISE2 = 1, 2, 3
_FRA_K, _FRA_WC = 0.25, 0.8245


@_jit
def _track_at(p, x):
    """Track displacement z_g and its slope dz_g/dX at longitudinal position x."""
    z = 0.0
    dz = 0.0
    if p.rough > 0.0:
        n = p.nh
        lw_lo = math.log(p.w_lo)
        lw_hi = math.log(p.w_hi)
        for k in range(n):
            a = math.exp(lw_lo + (lw_hi - lw_lo) * k / n)
            b = math.exp(lw_lo + (lw_hi - lw_lo) * (k + 1) / n)
            w = math.sqrt(a * b)
            s = _FRA_K * p.rough * _FRA_WC ** 2 / (w * w * (w * w + _FRA_WC ** 2))
            amp = math.sqrt(2.0 * s * (b - a))
            ph = 2.0 * math.pi * uniform(p.seed, STREAM_TRACK, k)
            z += amp * math.cos(w * x + ph)
            dz -= amp * w * math.sin(w * x + ph)
    if p.jh != 0.0:
        # Every other girder sits joint_height lower: a smoothed step of +-jh at each joint.
        span = math.floor(x / p.js)
        within = x - span * p.js
        b, bd, _ = _quintic(within / p.jl)
        odd = (int(span) & 1) == 1
        lvl_prev = 0.0 if odd else p.jh
        lvl_here = p.jh if odd else 0.0
        z += lvl_prev + (lvl_here - lvl_prev) * b
        dz += (lvl_here - lvl_prev) * bd / p.jl
    return z, dz


@_jit
def track(p, t):
    """(z_g1, z_g1', z_g2, z_g2') at time t; zero when the track is flat."""
    if p.track_on == 0 or t <= p.t_track:
        return 0.0, 0.0, 0.0, 0.0
    # The train moves from t_track on; the profile is blended in by a C2 quintic b(t).
    b, bd, _ = _quintic((t - p.t_track) / p.track_ramp)
    bd /= p.track_ramp
    x = p.speed * (t - p.t_track)
    z1, d1 = _track_at(p, x)
    z2, d2 = _track_at(p, x - p.spacing)
    return b * z1, bd * z1 + b * d1 * p.speed, b * z2, bd * z2 + b * d2 * p.speed


@_leaf
def exogenous(p, t, tm, ex):
    """Everything that depends on time alone, evaluated once per distinct stage time."""
    xd, xdd, xddd, done = reference(p, t, tm)
    ex[E_XD] = xd
    ex[E_XDD] = xdd
    ex[E_XDDD] = xddd
    ex[E_DONE] = 1.0 if done else 0.0
    ex[E_ZG1], ex[E_ZGD1], ex[E_ZG2], ex[E_ZGD2] = track(p, t)
    ex[E_W1], ex[E_W2], ex[E_S1], ex[E_S2] = faults(p, t, tm)


# ---------------------------------------------------------------------------------------------
# Control laws
# ---------------------------------------------------------------------------------------------


@_jit
def adaptive_law(p, side, x, v, x_other, gap, zeta_hat, xd, xdd_d, xddd):
    """Eqs (19)-(21) for one magnet, with the controller's nominal parameters.

    Returns (current command, sqrt argument [A^2], zeta_hat rate, infeasible flag). Where the
    argument of the square root in (20) is negative the law has no real value; an
    electromagnet cannot push, so the command is zero and the step is flagged.
    """
    if side == 1:
        g_eq, ks_half, inv_kap = p.ng_eq1, p.nks_half1, p.ninv_kap1
    else:
        g_eq, ks_half, inv_kap = p.ng_eq2, p.nks_half2, p.ninv_kap2
    e = x - xd
    ed = v - xdd_d
    s = p.c * e + ed
    # gamma of eq (24): k s + c e' + g + K_s (x_other - x) / (2 M) + (M_h + M_c) g / (2 M) - x_d''
    gamma = p.k * s + p.c * ed + g_eq + ks_half * (x_other - x) - xddd
    arg = gap * gap * zeta_hat * gamma * inv_kap
    infeasible = arg < 0.0
    i_cmd = 0.0 if infeasible else math.sqrt(arg)
    rate = p.lam * s * gamma
    if p.projection == 1:
        if (infeasible or i_cmd >= p.i_max
                or (zeta_hat <= p.zeta_min and rate < 0.0) or (zeta_hat >= p.zeta_max and rate > 0.0)):
            rate = 0.0
    return i_cmd, arg, rate, infeasible


@_jit
def passive_law(p, side, e, ed, e_other, ed_other, xd):
    """Eq (27) read as i_j = i_hold,j(x_d) + kp e_j + kd e_j' (+ cross terms of a full LMI K)."""
    i_hold = xd * (p.n_ihold1 if side == 1 else p.n_ihold2)
    i = i_hold + p.kp * e + p.kd * ed + p.kpx * e_other + p.kdx * ed_other
    # The "sqrt argument" slot carries the signed square of the unclipped command.
    return max(i, 0.0), i * abs(i), i < 0.0


@_leaf
def control(p, ex, xm1, vm1, xm2, vm2, gm1, gm2, zh1, zh2, aux):
    """Both magnets' commands from measured controlled variables (position or gap) and gaps.

    Writes commands, sqrt arguments and infeasibility into ``aux`` and returns the zeta_hat
    rates.
    """
    xd, xdd, xddd = ex[E_XD], ex[E_XDD], ex[E_XDDD]
    if p.controller == CTRL_ADAPTIVE:
        i1, a1, r1, f1 = adaptive_law(p, 1, xm1, vm1, xm2, gm1, zh1, xd, xdd, xddd)
        i2, a2, r2, f2 = adaptive_law(p, 2, xm2, vm2, xm1, gm2, zh2, xd, xdd, xddd)
    else:
        e1, e2 = xm1 - xd, xm2 - xd
        ed1, ed2 = vm1 - xdd, vm2 - xdd
        i1, a1, f1 = passive_law(p, 1, e1, ed1, e2, ed2, xd)
        i2, a2, f2 = passive_law(p, 2, e2, ed2, e1, ed1, xd)
        r1 = r2 = 0.0
    aux[A_IC1] = min(i1, p.i_max)
    aux[A_IC2] = min(i2, p.i_max)
    aux[A_ARG1] = a1
    aux[A_ARG2] = a2
    aux[A_INF1] = 1.0 if f1 else 0.0
    aux[A_INF2] = 1.0 if f2 else 0.0
    return r1, r2


# ---------------------------------------------------------------------------------------------
# Closed-loop vector field
# ---------------------------------------------------------------------------------------------


@_jit
def _skid(p, gap, v, a):
    """Landing skids at rest_gap: the magnet cannot hang lower than its skids, which carry any
    net downward force while it rests on them. Returns (dz/dt, dv/dt)."""
    if gap >= p.rest_gap and v >= 0.0:
        return 0.0, min(a, 0.0)
    return v, a


@_leaf
def deriv(p, ex, y, held, dy, aux):
    """dy/dt of the closed loop at state y, exogenous signals ``ex`` (:func:`exogenous`).

    ``held`` is the sampled controller's held output (i_cmd1, i_cmd2) or, with held[0] < 0, a
    request to evaluate the continuous-time law.
    """
    zg1, zgd1, zg2, zgd2 = ex[E_ZG1], ex[E_ZGD1], ex[E_ZG2], ex[E_ZGD2]
    gap1 = y[Z1] - zg1
    gap2 = y[Z2] - zg2
    if held[0] < 0.0:
        if p.target_gap == 1:
            r1, r2 = control(p, ex, gap1, y[V1] - zgd1, gap2, y[V2] - zgd2, gap1, gap2,
                             y[ZH1], y[ZH2], aux)
        else:
            r1, r2 = control(p, ex, y[Z1], y[V1], y[Z2], y[V2], gap1, gap2, y[ZH1], y[ZH2], aux)
    else:
        aux[A_IC1] = held[0]
        aux[A_IC2] = held[1]
        r1 = r2 = 0.0
    w1, w2, s1, s2 = ex[E_W1], ex[E_W2], ex[E_S1], ex[E_S2]
    aux[A_W1] = w1
    aux[A_W2] = w2
    # Actuator: what the coil is asked to carry (eq 14 on the current channel).
    if p.fault_current == 1:
        ref1 = max(w1 * aux[A_IC1] + s1, 0.0)
        ref2 = max(w2 * aux[A_IC2] + s2, 0.0)
        fw1 = fw2 = 1.0
    else:
        ref1 = max(aux[A_IC1] + s1, 0.0)
        ref2 = max(aux[A_IC2] + s2, 0.0)
        fw1, fw2 = w1, w2
    if p.full_model == 1 and p.ideal_loop == 0:
        ia1 = max(y[I1], 0.0)
        ia2 = max(y[I2], 0.0)
    else:
        ia1, ia2 = ref1, ref2
    aux[A_IA1] = ia1
    aux[A_IA2] = ia2
    # Electromagnetic forces (eq 2), scaled by the effectiveness (eq 18).
    r1g = ia1 / gap1
    r2g = ia2 / gap2
    F1 = fw1 * p.kap1 * r1g * r1g
    F2 = fw2 * p.kap2 * r2g * r2g
    aux[A_F1] = F1
    aux[A_F2] = F2
    dy[Z1] = y[V1]
    dy[Z2] = y[V2]
    dy[ZH1] = r1
    dy[ZH2] = r2
    if p.full_model == 0:
        # Eq (12): hover frame eliminated by eq (10).
        dy[V1] = p.g_eq1 - F1 * p.inv_m1 + p.ks_half1 * (y[Z2] - y[Z1])
        dy[V2] = p.g_eq2 - F2 * p.inv_m2 + p.ks_half2 * (y[Z1] - y[Z2])
        dy[Z1], dy[V1] = _skid(p, gap1, y[V1], dy[V1])
        dy[Z2], dy[V2] = _skid(p, gap2, y[V2], dy[V2])
        return
    # Eq (9): springs and dampers to the hover frame (eqs 5-7), carriage as a constant force.
    fs1 = p.ks * (y[H] - y[Z1]) + p.damp * (y[HD] - y[V1])
    fs2 = p.ks * (y[H] - y[Z2]) + p.damp * (y[HD] - y[V2])
    dy[V1] = p.g - F1 / p.m1 + fs1 / p.m1
    dy[V2] = p.g - F2 / p.m2 + fs2 / p.m2
    dy[Z1], dy[V1] = _skid(p, gap1, y[V1], dy[V1])
    dy[Z2], dy[V2] = _skid(p, gap2, y[V2], dy[V2])
    dy[H] = y[HD]
    dy[HD] = p.g * p.load / p.mh - (fs1 + fs2) / p.mh
    if p.ideal_loop == 1:
        dy[I1] = dy[I2] = dy[Q1] = dy[Q2] = 0.0
        return
    # Coil (eqs 3/4 with R): L(delta) di/dt = u - R i + (2 kappa i / delta^2) ddelta/dt,
    # L = 2 kappa / delta; chopper PI with kp = L w, ki = R w and a conditionally frozen integrator.
    for side in range(2):
        ii = I1 + side
        qi = Q1 + side
        gap = gap1 if side == 0 else gap2
        gapd = (y[V1] - zgd1) if side == 0 else (y[V2] - zgd2)
        kap = p.kap1 if side == 0 else p.kap2
        iref = ref1 if side == 0 else ref2
        ind = 2.0 * kap / gap
        err = iref - y[ii]
        u = ind * p.wbw * err + p.res * p.wbw * y[qi]
        if u > p.u_max:
            u = p.u_max
            dy[qi] = min(err, 0.0)
        elif u < -p.u_max:
            u = -p.u_max
            dy[qi] = max(err, 0.0)
        else:
            dy[qi] = err
        di = (u - p.res * y[ii]) / ind + y[ii] * gapd / gap
        if y[ii] <= 0.0 and di < 0.0:  # unipolar chopper: the current cannot reverse
            di = 0.0
        dy[ii] = di


@_leaf
def lyapunov(p, y, xd, xdd, w1, w2, zg1, zg2, zgd1, zgd2):
    """V of eq (23) with the true zeta_j = M_j / varpi_j and the plant's phi_j = varpi_j / M_j."""
    if p.target_gap == 1:
        e1, e2 = y[Z1] - zg1 - xd, y[Z2] - zg2 - xd
        ed1, ed2 = y[V1] - zgd1 - xdd, y[V2] - zgd2 - xdd
    else:
        e1, e2 = y[Z1] - xd, y[Z2] - xd
        ed1, ed2 = y[V1] - xdd, y[V2] - xdd
    s1 = p.c * e1 + ed1
    s2 = p.c * e2 + ed2
    v = 0.5 * s1 * s1 + 0.5 * s2 * s2
    # |phi| zeta_tilde^2 = (w zeta_hat - M)^2 / (w M), infinite for a dead actuator.
    if w1 <= 0.0 or w2 <= 0.0:
        return math.inf
    v += (w1 * y[ZH1] - p.m1) ** 2 / (w1 * p.m1) / (2.0 * p.lam)
    v += (w2 * y[ZH2] - p.m2) ** 2 / (w2 * p.m2) / (2.0 * p.lam)
    return v


# ---------------------------------------------------------------------------------------------
# One trajectory
# ---------------------------------------------------------------------------------------------


@_leaf
def _measure(p, k, y, zg, zgd, side):
    """Sampled measurement of one magnet: (controlled variable, its true rate, measured gap)."""
    zi = Z1 if side == 1 else Z2
    vi = V1 if side == 1 else V2
    gap = y[zi] - zg
    if p.noise > 0.0:
        gap += p.noise * normal(p.seed, STREAM_NOISE1 if side == 1 else STREAM_NOISE2, k)
    if p.quant > 0.0:
        gap = p.quant * math.floor(gap / p.quant + 0.5)
    if p.target_gap == 1:
        return gap, y[vi] - zgd, gap
    return gap + zg, y[vi], gap


@_jit
def run_one(p, rec, out):
    """Integrate one trajectory; write metrics into ``out`` and, if rec has rows, signals."""
    dt = p.dt
    n_steps = p.n_steps
    nx = NX if p.full_model == 1 else ZH2 + 1  # the design model needs six states
    y = np.zeros(NX)
    y[Z1] = p.z01
    y[Z2] = p.z02
    y[V1] = p.v01
    y[V2] = p.v02
    y[ZH1] = p.zh01
    y[ZH2] = p.zh02
    k1 = np.zeros(NX)
    k2 = np.zeros(NX)
    k3 = np.zeros(NX)
    k4 = np.zeros(NX)
    yt = np.zeros(NX)
    aux = np.zeros(NAUX)
    aux_s = np.zeros(NAUX)
    ex0 = np.zeros(NEX)  # exogenous signals at t, t + dt/2, t + dt
    exm = np.zeros(NEX)
    ex1 = np.zeros(NEX)
    held = np.full(2, -1.0)
    sampled = p.sub > 0
    # Delay line of the sampled controller's commands.
    dbuf = np.zeros((256, 2))
    # Full model: the hover frame at static equilibrium (eq 10), coil and PI at steady state.
    exogenous(p, 0.0, 0.5 * dt, ex0)
    deriv(p, ex0, y, held, k1, aux)
    if sampled:
        held[0] = aux[A_IC1]
        held[1] = aux[A_IC2]
        for j in range(256):
            dbuf[j, 0] = held[0]
            dbuf[j, 1] = held[1]
    if p.full_model == 1:
        y[H] = 0.5 * (y[Z1] + y[Z2]) + p.load * p.g / (2.0 * p.ks)
        y[I1] = aux[A_IC1]  # the coil carries the commanded holding current
        y[I2] = aux[A_IC2]
        y[Q1] = y[I1] / p.wbw
        y[Q2] = y[I2] / p.wbw

    # Running metrics.
    t_fault = p.t_fault
    band = p.band * p.target
    travel = p.x_start - p.target
    peak = np.zeros(2)
    tail = np.zeros(2)
    gmin = np.full(2, math.inf)
    gmax = np.full(2, -math.inf)
    reach = np.full(2, math.nan)
    # Settling: the last sample outside the band, and the last sample seen, in each window
    # (after the command and before the fault; after the fault).
    out_cmd = np.full(2, -math.inf)
    out_flt = np.full(2, -math.inf)
    seen_cmd = -math.inf
    seen_flt = -math.inf
    over = np.zeros(2)
    imax = np.zeros(2)
    infeas = np.zeros(2, dtype=np.int64)
    min_arg = np.full(2, math.inf)
    w_prev1 = -1.0
    w_prev2 = -1.0
    v_run_min = math.inf
    v_max_inc = 0.0
    v0 = math.nan
    vl = math.nan
    done_prev = False
    max_xdd = 0.0
    status = STATUS_OK
    t_event = math.nan
    v_est = np.zeros(2)
    x_prev = np.zeros(2)
    lifted = np.zeros(2, dtype=np.bool_)  # has the magnet left its skids (by the lift margin)?
    e_last = np.zeros(2)
    n_rec = rec.shape[0]
    r = 0
    n = 0
    while True:
        t = n * dt
        tm = t + 0.5 * dt
        # ---- controller sample (sampled-data mode) -------------------------------------------
        exogenous(p, t, tm, ex0)
        if sampled and n % p.sub == 0:
            ks = n // p.sub
            ts = p.sub * dt
            zg1, zgd1, zg2, zgd2 = ex0[E_ZG1], ex0[E_ZGD1], ex0[E_ZG2], ex0[E_ZGD2]
            xm1, vt1, gm1 = _measure(p, ks, y, zg1, zgd1, 1)
            xm2, vt2, gm2 = _measure(p, ks, y, zg2, zgd2, 2)
            if p.vel_deriv == 1:
                if ks == 0:
                    v_est[0], v_est[1] = vt1, vt2
                else:
                    v_est[0] = p.alpha_v * v_est[0] + (1.0 - p.alpha_v) * (xm1 - x_prev[0]) / ts
                    v_est[1] = p.alpha_v * v_est[1] + (1.0 - p.alpha_v) * (xm2 - x_prev[1]) / ts
                vm1, vm2 = v_est[0], v_est[1]
            else:
                vm1, vm2 = vt1, vt2
            x_prev[0], x_prev[1] = xm1, xm2
            r1, r2 = control(p, ex0, xm1, vm1, xm2, vm2, gm1, gm2, y[ZH1], y[ZH2], aux_s)
            slot = ks % 256
            dbuf[slot, 0] = aux_s[A_IC1]
            dbuf[slot, 1] = aux_s[A_IC2]
            old = (ks - p.delay) % 256
            held[0] = dbuf[old, 0]
            held[1] = dbuf[old, 1]
            y[ZH1] += ts * r1
            y[ZH2] += ts * r2
            infeas[0] += int(aux_s[A_INF1])
            infeas[1] += int(aux_s[A_INF2])
            min_arg[0] = min(min_arg[0], aux_s[A_ARG1])
            min_arg[1] = min(min_arg[1], aux_s[A_ARG2])
        # ---- stage 1 doubles as the output evaluation at t -----------------------------------
        deriv(p, ex0, y, held, k1, aux)
        if sampled:
            aux[A_ARG1] = aux_s[A_ARG1]
            aux[A_ARG2] = aux_s[A_ARG2]
        else:
            infeas[0] += int(aux[A_INF1])
            infeas[1] += int(aux[A_INF2])
            min_arg[0] = min(min_arg[0], aux[A_ARG1])
            min_arg[1] = min(min_arg[1], aux[A_ARG2])
        zg1, zg2 = ex0[E_ZG1], ex0[E_ZG2]
        zgd1, zgd2 = ex0[E_ZGD1], ex0[E_ZGD2]
        gap1 = y[Z1] - zg1
        gap2 = y[Z2] - zg2
        xd, xdd, xddd = ex0[E_XD], ex0[E_XDD], ex0[E_XDDD]
        done = ex0[E_DONE] == 1.0
        max_xdd = max(max_xdd, abs(xddd))
        vl = lyapunov(p, y, xd, xdd, aux[A_W1], aux[A_W2], zg1, zg2, zgd1, zgd2)
        # ---- metrics at t --------------------------------------------------------------------
        if n == 0:
            v0 = vl
        # A constant-fault segment ends where varpi changes or the step reference jumps.
        jump = p.ref_kind == REF_STEP and done != done_prev
        if aux[A_W1] != w_prev1 or aux[A_W2] != w_prev2 or jump:
            v_run_min = vl
        else:
            v_max_inc = max(v_max_inc, vl - v_run_min)
            v_run_min = min(v_run_min, vl)
        w_prev1, w_prev2 = aux[A_W1], aux[A_W2]
        done_prev = done
        xs = settle_reference(p, t)
        in_cmd = t >= p.t_cmd and t < t_fault
        in_flt = t >= t_fault
        if in_cmd:
            seen_cmd = t
        if in_flt:
            seen_flt = t
        for j in range(2):
            gap = gap1 if j == 0 else gap2
            ctl = gap if p.target_gap == 1 else y[Z1 + 2 * j]
            e = ctl - xd
            e_last[j] = e
            gmin[j] = min(gmin[j], gap)
            gmax[j] = max(gmax[j], gap)
            imax[j] = max(imax[j], aux[A_IA1 + j])
            if in_flt:
                peak[j] = max(peak[j], 100.0 * abs(e) / xd)
                if abs(e) > band:
                    out_flt[j] = t
            if t >= p.tail_start:
                tail[j] = max(tail[j], abs(e))
            if in_cmd:
                d = ctl - xs
                if abs(d) > band:
                    out_cmd[j] = t
                elif done and math.isnan(reach[j]):
                    reach[j] = t - p.t_cmd
                if travel != 0.0:
                    o = -d if travel > 0.0 else d
                    over[j] = max(over[j], 100.0 * o / abs(travel))
        # ---- record --------------------------------------------------------------------------
        if r < n_rec and n % p.rec_every == 0:
            row = rec[r]
            row[0] = t
            row[1] = y[Z1]
            row[2] = y[Z2]
            row[3] = gap1
            row[4] = gap2
            row[5] = y[V1]
            row[6] = y[V2]
            row[7] = xd
            row[8] = aux[A_IC1]
            row[9] = aux[A_IC2]
            row[10] = aux[A_IA1]
            row[11] = aux[A_IA2]
            row[12] = aux[A_F1]
            row[13] = aux[A_F2]
            row[14] = y[ZH1]
            row[15] = y[ZH2]
            row[16] = vl
            row[17] = aux[A_ARG1]
            row[18] = aux[A_ARG2]
            row[19] = aux[A_W1]
            row[20] = aux[A_W2]
            row[21] = zg1
            row[22] = zg2
            r += 1
        # ---- events --------------------------------------------------------------------------
        acc = 0.0
        for j in range(nx):
            acc += y[j]
        if not math.isfinite(acc):
            status = STATUS_DIVERGED
        elif min(gap1, gap2) <= p.min_gap:
            status = STATUS_CONTACT
        else:
            if gap1 < p.lift_gap:
                lifted[0] = True
            if gap2 < p.lift_gap:
                lifted[1] = True
            if (lifted[0] and gap1 >= p.rest_gap) or (lifted[1] and gap2 >= p.rest_gap):
                status = STATUS_DROP
        if status != STATUS_OK or n == n_steps:
            t_event = t
            break
        # ---- RK4 step ------------------------------------------------------------------------
        for j in range(nx):
            yt[j] = y[j] + 0.5 * dt * k1[j]
        exogenous(p, t + 0.5 * dt, tm, exm)
        deriv(p, exm, yt, held, k2, aux)
        for j in range(nx):
            yt[j] = y[j] + 0.5 * dt * k2[j]
        deriv(p, exm, yt, held, k3, aux)
        for j in range(nx):
            yt[j] = y[j] + dt * k3[j]
        exogenous(p, t + dt, tm, ex1)
        deriv(p, ex1, yt, held, k4, aux)
        for j in range(nx):
            y[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        # Inelastic landing on the skids: no position below them, no velocity into them.
        for zi in (Z1, Z2):
            zg = ex1[E_ZG1] if zi == Z1 else ex1[E_ZG2]
            if y[zi] - zg > p.rest_gap:
                y[zi] = p.rest_gap + zg
                y[zi + 1] = min(y[zi + 1], 0.0)
        n += 1

    out.status = status
    out.t_event = t_event
    out.lifted_1 = 1 if lifted[0] else 0
    out.lifted_2 = 1 if lifted[1] else 0
    out.steps = n
    out.v_max_increase = v_max_inc
    out.v_initial = v0
    out.v_final = vl
    out.max_abs_xdd = max_xdd
    has_fault = t_fault < math.inf
    for j in range(2):
        _store_magnet(out, j + 1, peak[j] if has_fault else math.nan, abs(e_last[j]), tail[j],
                      gmin[j], gmax[j], reach[j], _settled(out_cmd[j], seen_cmd, p.t_cmd, dt),
                      _settled(out_flt[j], seen_flt, t_fault, dt) if has_fault else math.nan,
                      over[j] if travel != 0.0 else math.nan, imax[j], y[ZH1 + j], infeas[j],
                      min_arg[j])
    return r


@_jit
def _settled(last_out, last_seen, t_from, dt):
    """Time from t_from to the first sample after the last excursion outside the band;
    0 if it never left, NaN if it is still outside at the end of the window."""
    if last_out == -math.inf:
        return 0.0
    if last_out >= last_seen:
        return math.nan
    return last_out + dt - t_from


@_jit
def _store_magnet(out, j, peak, final, tail, gmin, gmax, reach, settle, settle_f, over, imax, zh,
                  infeas, min_arg):
    if j == 1:
        out.peak_error_pct_after_fault_1 = peak
        out.final_error_m_1 = final
        out.tail_error_m_1 = tail
        out.min_gap_m_1 = gmin
        out.max_gap_m_1 = gmax
        out.reach_time_s_1 = reach
        out.settling_time_s_1 = settle
        out.settling_time_after_fault_s_1 = settle_f
        out.overshoot_pct_1 = over
        out.max_current_a_1 = imax
        out.zeta_hat_final_1 = zh
        out.infeasible_steps_1 = infeas
        out.min_sqrt_arg_1 = min_arg
    else:
        out.peak_error_pct_after_fault_2 = peak
        out.final_error_m_2 = final
        out.tail_error_m_2 = tail
        out.min_gap_m_2 = gmin
        out.max_gap_m_2 = gmax
        out.reach_time_s_2 = reach
        out.settling_time_s_2 = settle
        out.settling_time_after_fault_s_2 = settle_f
        out.overshoot_pct_2 = over
        out.max_current_a_2 = imax
        out.zeta_hat_final_2 = zh
        out.infeasible_steps_2 = infeas
        out.min_sqrt_arg_2 = min_arg


@nb.njit(cache=True, parallel=True)
def run_batch(params, out):
    """Metrics of every trajectory of a batch (no signals), in parallel over trajectories."""
    empty = np.zeros((0, NSIG))
    for i in nb.prange(params.shape[0]):
        run_one(params[i], empty, out[i])


@_jit
def run_single(params, rec, out):
    """One trajectory with signals; ``params`` and ``out`` are length-1 record arrays."""
    return run_one(params[0], rec, out[0])


@_jit
def deriv_flat(p, t, tm, y, dy):
    """The continuous-time closed-loop vector field for an outside integrator (the scipy oracle):
    the same :func:`deriv`; ``tm`` decides on which side of each discontinuity t lies."""
    aux = np.zeros(NAUX)
    ex = np.zeros(NEX)
    held = np.full(2, -1.0)
    for j in range(NX):
        dy[j] = 0.0
    exogenous(p, t, tm, ex)
    deriv(p, ex, y, held, dy, aux)
