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

#: A stopped run (contact with the track, fall back onto the skids, numerical blow-up) is
#: further from "converged" than any running one: its margin is this, minus the fraction of the
#: horizon it did not survive (so that earlier stops rank worse).
STOPPED_MARGIN = -10.0


def stopped(m: Metrics) -> bool:
    return m["status"] != "ok"


def tail_error(m: Metrics) -> float:
    """Largest |e_j| over the last tail window, either magnet [m]."""
    return max(m["tail_error_m_1"], m["tail_error_m_2"])


def infeasible(m: Metrics) -> bool:
    """Did the square root of eq (20) have a negative argument at any evaluated instant?"""
    return (m["infeasible_steps_1"] + m["infeasible_steps_2"]) > 0


def sqrt_margin(m: Metrics) -> float:
    """min over the run of the argument of the square root in eq (20) [A^2] (< 0: infeasible)."""
    return min(m["min_sqrt_arg_1"], m["min_sqrt_arg_2"])


def convergence_margin(m: Metrics, t_end: float) -> float:
    """log10(TOL_ERROR_M / tail error): >= 0 when the error has 'tended to 0' (eq 22)."""
    if stopped(m):
        t_ev = m["t_event"] if math.isfinite(m["t_event"]) else 0.0
        return STOPPED_MARGIN - (1.0 - t_ev / t_end)
    return math.log10(T.TOL_ERROR_M / max(tail_error(m), 1e-300))


def converged(m: Metrics) -> bool:
    return not stopped(m) and tail_error(m) <= T.TOL_ERROR_M


def lyapunov_margin(m: Metrics) -> float:
    """log10(TOL_V_INCREASE / largest rise of V inside a constant-fault segment): >= 0 when V
    never rose by more than the tolerance (eq 25 says it never rises)."""
    return math.log10(T.TOL_V_INCREASE / max(m["v_max_increase"], 1e-300))


def gap_margin(m: Metrics, min_gap: float) -> float:
    """Smallest gap minus the contact gap [m] (< 0 never happens: the run stops at contact)."""
    return min(m["min_gap_m_1"], m["min_gap_m_2"]) - min_gap


def outcome(m: Metrics) -> str:
    """One word for the report: converged, slow (ok but above tolerance), or the stop status."""
    if stopped(m):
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
    """Is a simulated percentage 'about' the paper's (tolerances.REPORTED_REL / _ABS_PP)?"""
    if simulated is None or not math.isfinite(simulated):
        return False
    band = max(T.REPORTED_REL * abs(reported), T.REPORTED_ABS_PP)
    return abs(simulated - reported) <= band
