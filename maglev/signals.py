"""Signals that depend on time alone: the reference x_d (eq 16), the faults varpi_j(t) (eqs 14,
18), the guideway z_g(t) (eq 1), the sensor noise, and the schedule of breakpoints.

Every function reads the closed loop's parameter record ``p`` (:data:`maglev.layout.PARAM_DTYPE`)
by field name. A jump of the right-hand side (fault onset, step command, intermittent window,
sample instant) is decided by the *segment time* ``ts``, a time strictly inside the current
integration segment, so that the integrator, which stops exactly at every breakpoint
(:func:`next_breakpoint`), evaluates each piece on its own side of the jump. Continuous pieces
(ramps, quintic blends, the sine, the track) use the stage time ``t``.
"""

from __future__ import annotations

import math

import numpy as np

from .integrate import leaf

__all__ = ["REF_LIFTOFF", "REF_STEP", "REF_SINE", "FAULT_NONE", "FAULT_ABRUPT", "FAULT_RAMP",
           "FAULT_INTERMITTENT", "reference", "settle_reference", "faults", "track", "track_tables",
           "uniform", "normal", "next_breakpoint", "quintic", "STREAM_TRACK", "STREAM_NOISE1",
           "STREAM_NOISE2", "NTRACK"]

REF_LIFTOFF, REF_STEP, REF_SINE = 0, 1, 2
FAULT_NONE, FAULT_ABRUPT, FAULT_RAMP, FAULT_INTERMITTENT = 0, 1, 2, 3
STREAM_TRACK, STREAM_NOISE1, STREAM_NOISE2 = 1, 2, 3
_FRA_K, _FRA_WC = 0.25, 0.8245
#: Largest number of track harmonics (track.harmonics).
NTRACK = 256
_EPS = 2.220446049250313e-16


@leaf
def quintic(tau):
    """C2 blend 10 tau^3 - 15 tau^4 + 6 tau^5 on [0, 1]: value and first two derivatives."""
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    t2 = tau * tau
    return (t2 * tau * (10.0 + tau * (-15.0 + 6.0 * tau)),
            30.0 * t2 * (1.0 - tau) * (1.0 - tau),
            60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau))


@leaf
def reference(p, t, ts):
    """x_d, dx_d/dt, d2x_d/dt2 at t, and whether the command is complete at t."""
    x0 = p.x_start
    if p.ref_kind == REF_STEP:
        if ts >= p.t_cmd:
            return p.target, 0.0, 0.0, t >= p.t_cmd
        return x0, 0.0, 0.0, False
    T = p.t_lift
    b, bd, bdd = quintic((t - p.t_cmd) / T)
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


@leaf
def settle_reference(p, t):
    """The reference as it is once the command is complete (target, or the sine itself), and
    its rate."""
    if p.ref_kind == REF_SINE:
        return p.target + p.amp * math.sin(p.omega * t), p.amp * p.omega * math.cos(p.omega * t)
    return p.target, 0.0


@leaf
def _fault(kind, degree, t0, dur, per, duty, t, ts):
    if kind == FAULT_NONE or ts < t0:
        return 1.0
    if kind == FAULT_ABRUPT:
        return degree
    if kind == FAULT_RAMP:
        return 1.0 + (degree - 1.0) * min(max((t - t0) / dur, 0.0), 1.0)
    phase = (ts - t0) / per
    return degree if phase - math.floor(phase) < duty else 1.0


@leaf
def faults(p, t, ts):
    """(varpi_1, varpi_2, stuck_1, stuck_2) at t."""
    w1 = _fault(p.fk1, p.fd1, p.ft1, p.fdur1, p.fper1, p.fduty1, t, ts)
    w2 = _fault(p.fk2, p.fd2, p.ft2, p.fdur2, p.fper2, p.fduty2, t, ts)
    s1 = p.fstuck1 if (p.fk1 != FAULT_NONE and ts >= p.ft1) else 0.0
    s2 = p.fstuck2 if (p.fk2 != FAULT_NONE and ts >= p.ft2) else 0.0
    return w1, w2, s1, s2


@leaf
def _splitmix(x):
    x = (x + np.uint64(0x9E3779B97F4A7C15)) & np.uint64(0xFFFFFFFFFFFFFFFF)
    x = ((x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)) & np.uint64(0xFFFFFFFFFFFFFFFF)
    x = ((x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)) & np.uint64(0xFFFFFFFFFFFFFFFF)
    return x ^ (x >> np.uint64(31))


@leaf
def uniform(seed, stream, index):
    """A uniform number in (0, 1), a pure function of (seed, stream, index): counter-based, so
    every trajectory draws the same numbers whatever thread, batch or step size runs it."""
    h = _splitmix(seed ^ _splitmix(np.uint64(stream) * np.uint64(0x100000001B3) + np.uint64(index)))
    return (float(h >> np.uint64(11)) + 0.5) * (1.0 / 9007199254740992.0)


@leaf
def normal(seed, stream, index):
    u1 = uniform(seed, stream, 2 * index)
    u2 = uniform(seed, stream, 2 * index + 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@leaf
def track_tables(p, tab):
    """Amplitude, wavenumber and phase of each harmonic into tab[0:3 NTRACK] (once per run)."""
    n = p.nh
    lw_lo = math.log(p.w_lo)
    lw_hi = math.log(p.w_hi)
    for k in range(n):
        a = math.exp(lw_lo + (lw_hi - lw_lo) * k / n)
        b = math.exp(lw_lo + (lw_hi - lw_lo) * (k + 1) / n)
        w = math.sqrt(a * b)
        s = _FRA_K * p.rough * _FRA_WC ** 2 / (w * w * (w * w + _FRA_WC ** 2))
        tab[k] = math.sqrt(2.0 * s * (b - a))
        tab[NTRACK + k] = w
        tab[2 * NTRACK + k] = 2.0 * math.pi * uniform(p.seed, STREAM_TRACK, k)


@leaf
def _track_at(p, tab, x):
    """Track displacement z_g and its slope dz_g/dX at longitudinal position x."""
    z = 0.0
    dz = 0.0
    if p.rough > 0.0:
        for k in range(p.nh):
            amp = tab[k]
            w = tab[NTRACK + k]
            arg = w * x + tab[2 * NTRACK + k]
            z += amp * math.cos(arg)
            dz -= amp * w * math.sin(arg)
    if p.jh != 0.0:
        # Every other girder sits joint_height lower: a smoothed step of +-jh at each joint.
        span = math.floor(x / p.js)
        within = x - span * p.js
        b, bd, _ = quintic(within / p.jl)
        odd = (int(span) & 1) == 1
        lvl_prev = 0.0 if odd else p.jh
        lvl_here = p.jh if odd else 0.0
        z += lvl_prev + (lvl_here - lvl_prev) * b
        dz += (lvl_here - lvl_prev) * bd / p.jl
    return z, dz


@leaf
def track(p, tab, t):
    """(z_g1, z_g1', z_g2, z_g2') at time t; zero when the track is flat."""
    if p.track_on == 0 or t <= p.t_track:
        return 0.0, 0.0, 0.0, 0.0
    # The train moves from t_track on; the profile is blended in by a C2 quintic b(t).
    b, bd, _ = quintic((t - p.t_track) / p.track_ramp)
    bd /= p.track_ramp
    x = p.speed * (t - p.t_track)
    z1, d1 = _track_at(p, tab, x)
    z2, d2 = _track_at(p, tab, x - p.spacing)
    return b * z1, bd * z1 + b * d1 * p.speed, b * z2, bd * z2 + b * d2 * p.speed


@leaf
def _later(best, cand, t):
    """best, or cand if cand is a time after t that comes sooner."""
    if cand > t + 4.0 * _EPS * max(1.0, abs(t)) and cand < best:
        return cand
    return best


@leaf
def _next_periodic(best, t0, period, t):
    """The first of t0, t0 + period, t0 + 2 period, ... after t."""
    if t < t0:
        return _later(best, t0, t)
    k = math.floor((t - t0) / period) + 1.0
    cand = t0 + k * period
    if not cand > t + 4.0 * _EPS * max(1.0, abs(t)):
        cand = t0 + (k + 1.0) * period
    return _later(best, cand, t)


@leaf
def _next_fault(best, kind, t0, dur, per, duty, t):
    if kind == FAULT_NONE:
        return best
    best = _later(best, t0, t)
    if kind == FAULT_RAMP:
        best = _later(best, t0 + dur, t)
    elif kind == FAULT_INTERMITTENT:
        best = _next_periodic(best, t0, per, t)
        best = _next_periodic(best, t0 + duty * per, per, t)
    return best


#: On a rough track the integrator also stops this many times per period of the track's shortest
#: harmonic (wavelength_min / speed). The gap z_j - z_g is an event function whose z_g the states
#: need not follow: under the position target (eq 16 as printed) the law ignores the track, the
#: states sit still and an error-controlled step grows to seconds, stepping over every dip of the
#: gap below solver.min_gap between its two ends (a track-irregularity sample ended "ok" with the
#: gap at -15 mm). A contact is then found wherever the gap is below the threshold at one of these
#: instants; between two of them, a harmonic of amplitude A can hide a dip of at most
#: A (1 - cos(pi / TRACK_SCAN_PER_PERIOD)) = 0.019 A, and the shortest harmonics are the smallest.
TRACK_SCAN_PER_PERIOD = 16.0


@leaf
def next_breakpoint(p, t):
    """The first time after t at which the closed loop's right-hand side jumps or kinks, or
    t_end: command start and end, fault onsets, ramp ends, intermittent windows, the load step, sample
    instants (which are also the delay releases), the start of the track and of its blend, the
    track joints under each magnet, and on a rough track the event scan of the gap
    (TRACK_SCAN_PER_PERIOD per period of its shortest harmonic)."""
    best = p.t_end
    best = _later(best, p.t_cmd, t)
    if p.ref_kind != REF_STEP:
        best = _later(best, p.t_cmd + p.t_lift, t)
    best = _next_fault(best, p.fk1, p.ft1, p.fdur1, p.fper1, p.fduty1, t)
    best = _next_fault(best, p.fk2, p.ft2, p.fdur2, p.fper2, p.fduty2, t)
    best = _later(best, p.t_load, t)   # inf without a load step
    if p.ts > 0.0:
        best = _next_periodic(best, 0.0, p.ts, t)
    if p.track_on == 1:
        best = _later(best, p.t_track, t)
        best = _later(best, p.t_track + p.track_ramp, t)
        if p.rough > 0.0 and p.speed > 0.0:
            scan = 2.0 * math.pi / (p.w_hi * p.speed) / TRACK_SCAN_PER_PERIOD
            best = _next_periodic(best, p.t_track, scan, t)
        if p.jh != 0.0:
            period = p.js / p.speed
            smooth = p.jl / p.speed
            lag = p.spacing / p.speed
            for off in (0.0, smooth, lag, lag + smooth):
                best = _next_periodic(best, p.t_track + off, period, t)
    return best
