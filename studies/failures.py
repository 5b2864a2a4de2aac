"""Which failure a study saw: each failed sample's kind, and a failure boundary bisected finer
than the grid.

A study's failure definition (a stop status, or an error metric above a threshold at the
horizon) lumps together things a control engineer keeps apart. Each failed sample gets one kind:

* ``contact``, ``drop``, ``no-liftoff``, ``diverged``, ``law-nonfinite`` — the run ended (its status);
* ``undecided`` — the integrator's budget or a refused scenario (step-limit, wall-limit, error);
* ``slow convergence`` — ok at the horizon, above the threshold, but the error envelope decays at
  a measured rate (or V falls with a bounded ∫k s²; :mod:`maglev.asymptotic`): it would meet the
  threshold later (``failure_rate_per_s`` holds the rate, ``failure_detail`` the extrapolated time);
* ``persistent error`` — a residual that does not decay (offset, or periodic with its period);
* ``diverging`` — the envelope grows;
* ``threshold missed`` — above the threshold of a metric that is not an error at the horizon, or
  a run the classifier could not tell apart over its horizon (``undecided`` there: the detail says).

The error metric's threshold is the classifier's tolerance and its magnet the one classified.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Sequence

from maglev.asymptotic import classify_scenario
from maglev.params import Scenario
from maglev.simulate import simulate

from .analysis import _groups_multi, is_failure
from .spec import StudySpec

#: columns appended to samples.csv (empty for a sample that did not fail, the wind-up columns
#: also for one that failed by a stop): the kind, the measured envelope rate, the detail; for a
#: threshold failure of an adaptive law, its adaptation wind-up (zeta_hat's largest value, the
#: true zeta = M/varpi, the time the commanded current sat on its zero clip) and the kind the
#: same sample fails with under the law's projection option (gains.adaptation = projection:
#: zeta_hat frozen while the law is infeasible; not the paper's law, a diagnosis)
COLUMNS = ("failure_kind", "failure_rate_per_s", "failure_detail", "windup_zeta_hat_max_kg", "windup_zeta_kg",
           "windup_zero_clip_s", "kind_with_projection")
TEXT_COLUMNS = ("failure_kind", "failure_detail", "kind_with_projection")
STOP_KINDS = ("contact", "drop", "no-liftoff", "diverged", "law-nonfinite")
UNDECIDED = ("step-limit", "wall-limit", "error")
KINDS = STOP_KINDS + ("undecided", "slow convergence", "persistent error", "diverging", "threshold missed")
#: metrics that are an error at the horizon (the classifier applies): prefix -> magnet suffix
ERROR_METRICS = ("tail_error_m_", "final_error_m_")


def _error_magnet(metric: str | None) -> int | None:
    for p in ERROR_METRICS:
        if metric and metric.startswith(p) and metric[len(p):] in ("1", "2"):
            return int(metric[len(p):])
    return None


def kind_of(spec: StudySpec, row: dict[str, Any], scenario: Callable[[], Scenario | None],
            projection: bool = True) -> dict[str, Any]:
    """The failure kind of one sample (``row`` as read from samples.csv; ``scenario()`` builds
    its scenario, only called where the classifier is needed); with ``projection``, also the
    kind under gains.adaptation = projection where the law adapts as the paper's does."""
    empty = {"failure_kind": "", "failure_rate_per_s": math.nan, "failure_detail": "", "windup_zeta_hat_max_kg": math.nan,
             "windup_zeta_kg": math.nan, "windup_zero_clip_s": math.nan, "kind_with_projection": ""}
    if not is_failure(spec, row):
        return empty
    st = row["status"]
    if st in STOP_KINDS:
        return {**empty, "failure_kind": st}
    if st in UNDECIDED or st != "ok":
        return {**empty, "failure_kind": "undecided", "failure_detail": f"status {st}"}
    f = spec.failure
    j = _error_magnet(f.metric)
    if j is None:
        return {**empty, "failure_kind": "threshold missed", "failure_detail": f"{f.metric} > {f.above:g}"}
    sc = scenario()
    if sc is None:
        return {**empty, "failure_kind": "undecided", "failure_detail": "scenario not rebuilt"}
    c, m = classify_scenario(sc, f.above, magnets=(j,))
    out = dict(empty)
    w = (m.get("windup") or {}).get(j)
    if w is not None and "estimate" in sc.law.tags:
        out.update(windup_zeta_hat_max_kg=w["zeta_hat_max_kg"], windup_zeta_kg=w["zeta_kg"],
                   windup_zero_clip_s=w["time_on_zero_clip_s"])
        if projection and sc.gains.adaptation == "paper":
            proj = sc.with_updates({"gains.adaptation": "projection"})
            pm = simulate(proj, record=False).flat
            probe = {"status": pm["status"], f.metric: pm.get(f.metric, math.nan)}
            out["kind_with_projection"] = kind_of(spec, probe, lambda: proj, projection=False)["failure_kind"] or "ok"
    if c.kind in ("converging", "converged"):
        t = c.time_to_tolerance_s
        return {**out, "failure_kind": "slow convergence", "failure_rate_per_s": c.rate_per_s,
                "failure_detail": (f"extrapolated below {f.above:g} m at t = {t:.3g} s" if t == t else c.reason)}
    if c.kind == "persistent":
        what = (f"periodic, amplitude {c.amplitude_m:.3g} m, period {c.period_s:.3g} s" if c.residual == "periodic"
                else f"offset {c.offset_m:.3g} m")
        return {**out, "failure_kind": "persistent error", "failure_rate_per_s": c.rate_per_s, "failure_detail": what}
    if c.kind == "diverging":
        return {**out, "failure_kind": "diverging", "failure_rate_per_s": c.rate_per_s, "failure_detail": c.reason}
    return {**out, "failure_kind": "threshold missed", "failure_rate_per_s": c.rate_per_s,
            "failure_detail": f"{f.metric} > {f.above:g}; {c.kind}: {c.reason}"}


def kinds(spec: StudySpec, rows: Sequence[dict[str, Any]], scenario_of: Callable[[int], Scenario | None]) -> list[dict]:
    """:func:`kind_of` for every row (``scenario_of(k)`` builds row k's scenario)."""
    return [kind_of(spec, r, lambda k=k: scenario_of(k)) for k, r in enumerate(rows)]


def counts(rows: Sequence[dict[str, Any]]) -> dict[str, int]:
    """Failed samples per kind (kinds with none left out)."""
    out = {k: 0 for k in KINDS}
    for r in rows:
        k = r.get("failure_kind") or ""
        if k:
            out[k] = out.get(k, 0) + 1
    return {k: v for k, v in out.items() if v}


def bisect_boundaries(spec: StudySpec, rows: Sequence[dict[str, Any]], scenario_at: Callable[[dict, float], Scenario],
                      steps: int) -> list[dict[str, Any]]:
    """Per group of ``boundary.by``: every place along ``boundary.along`` where two neighbouring
    grid values have different outcomes (ok, or a failure kind), bisected ``steps`` times.

    ``scenario_at(group_row, x)`` is the scenario of a sample of the group (its other dimensions
    as in ``group_row``) with ``along`` = x. Returns one record per transition: the group, the two
    kinds, the bracket on the grid and the bracket after bisection (each probe's kind by
    :func:`kind_of` with the study's own failure definition)."""
    along, by = spec.boundary
    out = []
    for key, sel in _groups_multi(spec, rows, by):
        pts = sorted(((float(r[along]), r) for r in sel), key=lambda p: p[0])
        seen_x: dict[float, tuple[str, dict]] = {}
        for x, r in pts:
            seen_x.setdefault(x, (r.get("failure_kind") or "ok", r))
        xs = sorted(seen_x)
        for a, b in zip(xs[:-1], xs[1:]):
            ka, ra = seen_x[a]
            kb, _ = seen_x[b]
            if ka == kb:
                continue
            lo, hi = a, b
            for _ in range(steps):
                mid = 0.5 * (lo + hi)
                sc = scenario_at(ra, mid)
                probe = _probe_row(spec, sc)
                km = kind_of(spec, probe, lambda sc=sc: sc, projection=False)["failure_kind"] or "ok"
                if km == ka:
                    lo = mid
                elif km == kb:
                    hi = mid
                else:  # a third kind in between: keep the side nearer the lower kind, note it
                    out.append({**key, "along": along, "below": ka, "above": km, "grid_bracket": [a, b],
                                "bracket": [lo, mid], "note": "a third kind between two grid points"})
                    hi = mid
                    kb = km
            out.append({**key, "along": along, "below": ka, "above": kb, "grid_bracket": [a, b],
                        "bracket": [lo, hi], "boundary": 0.5 * (lo + hi), "resolution": hi - lo})
    return out


def _probe_row(spec: StudySpec, sc: Scenario) -> dict[str, Any]:
    """The metrics a failure test needs, of one bisection probe (a row like samples.csv's)."""
    m = simulate(sc, record=False).flat
    row = {"status": m["status"]}
    if spec.failure.metric:
        row[spec.failure.metric] = m.get(spec.failure.metric, math.nan)
    return row


def rates(rows: Sequence[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Per failure kind that has a measured envelope rate: least, median and largest rate [1/s]
    (slow convergence: the slowest is the least)."""
    out = {}
    for k in ("slow convergence", "persistent error", "diverging", "threshold missed"):
        v = [r["failure_rate_per_s"] for r in rows if r.get("failure_kind") == k
             and isinstance(r.get("failure_rate_per_s"), float) and math.isfinite(r["failure_rate_per_s"])]
        if v:
            v.sort()
            out[k] = {"n": len(v), "min": v[0], "median": v[len(v) // 2], "max": v[-1]}
    return out
