"""Per-trajectory predicates and robustness margins behind the verdicts.

Each predicate reads one flat metric dict (:mod:`verify.evaluate`). A robustness margin is a
number that is >= 0 exactly when the trajectory satisfies the claim, and whose size says by how
much: the falsifier (:mod:`verify.falsify`) minimises it. All tolerances come from
:mod:`verify.tolerances`.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from . import tolerances as T

Metrics = Mapping[str, Any]

#: A stopped run (contact with the track, fall back onto the skids, a magnet that never lifted
#: off, numerical blow-up) is further from "converged" than any running one: its margin is this,
#: minus the fraction of the horizon it did not survive (so that earlier stops rank worse).
STOPPED_MARGIN = -10.0

#: Ends of a run short of its horizon (physical, or a law with no finite command at its first
#: step): every status but ok and the two below.
PHYSICAL_STOPS = ("contact", "drop", "no-liftoff", "diverged", "law-nonfinite", "law-error")
#: Runs that say nothing about the claim: the integrator could not meet its tolerance within its
#: budget of steps (step-limit) or of wall-clock time (wall-limit), or the core refused the
#: scenario (error). Counted and reported, never taken as a success or as a counterexample.
UNDECIDED = ("step-limit", "wall-limit", "error")


def undecided(m: Metrics) -> bool:
    return m["status"] in UNDECIDED


def stopped(m: Metrics) -> bool:
    """The run ended physically before its horizon (or the magnet never lifted off)."""
    return m["status"] in PHYSICAL_STOPS


def tail_error(m: Metrics) -> float:
    """Largest |e_j| over the last tail window, either magnet [m] (NaN for a run that stopped)."""
    return max(m["tail_error_m_1"], m["tail_error_m_2"])


def infeasible(m: Metrics) -> bool:
    """Did the law have no value (the square root of eq 20 a negative argument) at any time?"""
    if m["status"] == "error":
        return False
    margin = min(m.get("min_feasibility_margin_1", math.nan), m.get("min_feasibility_margin_2", math.nan))
    return (m["infeasible_time_s_1"] + m["infeasible_time_s_2"]) > 0.0 or margin < 0.0


def sqrt_margin(m: Metrics) -> float:
    """min over the run of the law's feasibility margin (the argument of the square root in
    eq 20 [A^2] for the paper's law; < 0: infeasible). NaN for a law without one."""
    return min(m["min_feasibility_margin_1"], m["min_feasibility_margin_2"])


def convergence_margin(m: Metrics, t_end: float) -> float:
    """log10(TOL_ERROR_M / tail error): >= 0 when the error has 'tended to 0' (eq 22)."""
    if stopped(m):
        t_ev = m["t_event"] if math.isfinite(m["t_event"]) else 0.0
        return STOPPED_MARGIN - (1.0 - t_ev / t_end)
    if undecided(m):
        return math.nan
    return math.log10(T.TOL_ERROR_M / max(tail_error(m), 1e-300))


def converged(m: Metrics) -> bool:
    return m["status"] == "ok" and tail_error(m) <= T.TOL_ERROR_M


def v_rise_threshold(m: Metrics) -> float:
    """The smallest rise of V that counts: TOL_V_INCREASE, or V_RESOLUTION_FACTOR times the
    kernel's resolution of V where it rose, whichever is larger."""
    res = m.get("v_rise_resolution", math.nan)
    return max(T.TOL_V_INCREASE, T.V_RESOLUTION_FACTOR * res) if math.isfinite(res) else T.TOL_V_INCREASE


def lyapunov_margin(m: Metrics) -> float:
    """log10(threshold / largest rise of V inside a constant-fault segment): >= 0 when V never
    rose by more than it can be resolved (eq 25 says it never rises). NaN without a V."""
    v = m["v_max_increase"]
    if m["status"] == "error" or not math.isfinite(v):
        return math.nan
    return math.log10(v_rise_threshold(m) / max(v, 1e-300))


def gap_margin(m: Metrics, min_gap: float) -> float:
    """Smallest gap minus the contact gap [m] (< 0 never happens: the run stops at contact)."""
    return min(m["min_gap_m_1"], m["min_gap_m_2"]) - min_gap


def outcome(m: Metrics) -> str:
    """One word for the report: converged, slow (ok but above tolerance), or the status
    (a physical stop, or step-limit/error: undecided)."""
    if m["status"] != "ok":
        return m["status"]
    return "converged" if converged(m) else "slow"


# ---------------------------------------------------------------------------------------------
# Signals
# ---------------------------------------------------------------------------------------------


def chattering_index(t: np.ndarray, i: np.ndarray, smooth_s: float = T.CHATTER_SMOOTH_S) -> float:
    """Total variation of the current over that of its ``smooth_s`` moving average.

    A smooth current (the paper's "no phenomenon of chattering") has almost all of its
    variation at low frequency, giving ~1; a current that switches at high frequency has a
    total variation far above its average's, giving >> 1. Returns 1.0 for a constant current.
    """
    i = np.asarray(i, dtype=float)
    t = np.asarray(t, dtype=float)
    ok = np.isfinite(i)
    i, t = i[ok], t[ok]
    if len(i) < 3:
        return 1.0
    dt = float(np.median(np.diff(t)))
    w = max(1, int(round(smooth_s / dt)))
    tv = float(np.sum(np.abs(np.diff(i))))
    if w >= len(i):
        return 1.0
    avg = np.convolve(i, np.ones(w) / w, mode="valid")
    tv_avg = float(np.sum(np.abs(np.diff(avg))))
    if tv <= 1e-12:
        return 1.0
    return tv / max(tv_avg, 1e-12)


def reported_matches(simulated: float | None, reported: float) -> bool:
    """Is a simulated percentage 'about' the paper's (within tolerances.REPORTED_REL of it)?"""
    if simulated is None or not math.isfinite(simulated):
        return False
    return abs(simulated - reported) <= T.REPORTED_REL * abs(reported)
