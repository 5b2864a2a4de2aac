"""The decision rules: how the evidence of a check becomes one of four verdicts.

* ``holds`` — every trajectory examined satisfies the claim;
* ``holds-under-premises`` — some trajectories meeting the stated premises violate the claim,
  but every one of them violates a named implicit premise, and every trajectory meeting the
  implicit premises too satisfies it;
* ``falsified`` — a trajectory meeting every premise the claim's scope allows violates it
  (a counterexample, re-run by the scipy oracle before it is reported);
* ``not-reproduced`` — a figure the paper reports that the simulation does not give.

For the asymptotic claims (eq 22: lim e = 0) a run that has not converged at its horizon is not a
failure: it is re-run and classified by :mod:`maglev.asymptotic`, and only a ``persistent``,
``diverging`` or ``stopped`` class counts against the claim (docs/verify.md, "Verdicts on limits").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from maglev.params import Scenario

from . import checks as C
from . import tolerances as T

VERDICTS = ("holds", "holds-under-premises", "falsified", "not-reproduced")

FEASIBLE = "the square-root argument of eq (20) stays >= 0 (the current law is real-valued)"
IN_GAP = "the gap stays between the track and the landing skids (eq 12 has neither)"


@dataclass
class Outcome:
    verdict: str
    evidence: str
    details: dict[str, Any] = field(default_factory=dict)
    counterexample: dict[str, Any] | None = None
    premise: str | None = None

    def __post_init__(self):
        if self.verdict not in VERDICTS:
            raise ValueError(f"verdict must be one of {VERDICTS}, got {self.verdict!r}")


def _longer(sc: Scenario, factor: float) -> Scenario:
    return sc.with_updates({"solver.t_end": factor * sc.solver.t_end})


def _needs_long_look(m: dict, m_ext: dict) -> bool:
    """At the extended horizon: not converged, not stopped, the error fell but by less than
    SLOW_DECAY; such a run is decided over T.LONG_FACTOR times the horizon instead."""
    if C.converged(m_ext) or C.stopped(m_ext):
        return False
    tail0, tail1 = C.tail_error(m), C.tail_error(m_ext)
    return T.SLOW_DECAY * tail0 < tail1 < tail0


def _horizon_factor(m_ext: dict | None) -> float:
    """The horizon multiple at which a run was decided (1, T.EXTENDED_FACTOR or T.LONG_FACTOR)."""
    if m_ext is None:
        return 1.0
    return T.LONG_FACTOR if m_ext.get("_long") else T.EXTENDED_FACTOR


def _final_convergence(m: dict, m_ext: dict | None) -> tuple[bool, dict]:
    """Converged at the horizon, or (slow) at the extended horizon, or still converging there
    (tail error at the extended horizon at most SLOW_DECAY of the one at the horizon: the claim
    is asymptotic and states no rate); and the deciding metrics. ``m_ext`` is the run over
    T.LONG_FACTOR times the horizon instead where :func:`_needs_long_look` asked for it."""
    if C.converged(m):
        return True, m
    if C.outcome(m) == "slow" and m_ext is not None:
        if C.converged(m_ext):
            return True, m_ext
        still_decaying = not C.stopped(m_ext) and C.tail_error(m_ext) <= T.SLOW_DECAY * C.tail_error(m)
        return still_decaying, m_ext
    return False, m


def two_point_decay(m: dict, m_ext: dict, t0: float, t1: float) -> tuple[float, float]:
    """The tail error's decay rate between two horizons t0 < t1 [1/s] and the time at which that
    rate brings it to TOL_ERROR_M [s] (NaN, NaN if it did not fall)."""
    e0, e1 = C.tail_error(m), C.tail_error(m_ext)
    if not (e0 > e1 > 0.0) or t1 <= t0:
        return math.nan, math.nan
    rate = math.log(e0 / e1) / (t1 - t0)
    return rate, t1 + max(0.0, math.log(e1 / T.TOL_ERROR_M)) / rate


#: The classes of :mod:`maglev.asymptotic` that satisfy an asymptotic claim.
TENDS_TO_ZERO = ("converged", "converging")


def limit_of_run(sc: Scenario, m: dict, m_ext: dict | None, classify) -> dict[str, Any]:
    """What one sampled run says about lim e = 0, as a class of :mod:`maglev.asymptotic` with
    the deciding horizon and, for ``converging``, the measured rate and the extrapolated time to
    the tolerance.

    Converged at the horizon, or at the extended look (EXTENDED_FACTOR), or at the long look
    (LONG_FACTOR): ``converged``. Still above the tolerance there but its tail error fell to at
    most SLOW_DECAY of the one at the horizon: ``converging`` at the two-point rate. Otherwise
    ``classify(scenario at the deciding horizon)`` (a :class:`maglev.asymptotic.Classification`)
    names it from the recorded signals. A stop or an undecided status is its own class. The look
    lengths only move runs between ``converging`` and ``converged``: the verdict reads the class."""
    t0 = sc.solver.t_end
    if C.converged(m):
        return {"kind": "converged", "horizon_s": t0, "how": "at the horizon"}
    dec = m if (m_ext is None or C.outcome(m) != "slow") else m_ext
    factor = 1.0 if dec is m else _horizon_factor(m_ext)
    h = factor * t0
    if C.undecided(dec):
        return {"kind": "undecided", "horizon_s": h, "how": f"status {dec['status']}"}
    if C.stopped(dec):
        return {"kind": "stopped", "horizon_s": h, "how": f"{dec['status']} at {dec['t_event']:.4g} s",
                "premise": IN_GAP if dec["status"] in ("contact", "drop") else dec["status"]}
    if C.converged(dec):
        return {"kind": "converged", "horizon_s": h, "how": f"within {factor:g}x the horizon"}
    if dec is not m and C.tail_error(dec) <= T.SLOW_DECAY * C.tail_error(m):
        rate, t_tol = two_point_decay(m, dec, t0, h)
        return {"kind": "converging", "horizon_s": h, "how": "tail error falling between the looks",
                "rate_per_s": rate, "time_to_tolerance_s": t_tol}
    cls = classify(_longer(sc, factor) if factor != 1.0 else sc)
    out = {"kind": cls.kind, "horizon_s": h, "how": "classified from the recorded signals (maglev/asymptotic.py)",
           "classification": cls.to_dict()}
    if cls.kind == "converging":
        out.update(rate_per_s=cls.rate_per_s, time_to_tolerance_s=cls.time_to_tolerance_s)
    return out


def premise_verdict(n_fail_with_premises: int, n_fail_without: int) -> str:
    """The rule of the module docstring, from the two failure counts."""
    if n_fail_with_premises:
        return "falsified"
    if n_fail_without:
        return "holds-under-premises"
    return "holds"

