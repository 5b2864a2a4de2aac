"""Re-run a counterexample with an independent integrator before it is reported.

The kernel's run is compared with :func:`maglev.oracle.oracle` (scipy ``solve_ivp``, LSODA at
rtol 1e-11, on the kernel's own vector field, segments and discrete updates) **as trajectories**:
the largest gap difference up to where the first of the two ended, and the difference of their
end times when both ended in an event. A counterexample is *confirmed* only when

1. the oracle shows the failure (from its own states, with the kernel's pointwise maps but none
   of its integration: the stop status, the tail error of eq 22, the law's feasibility margin of
   eq 20, the rise of V of eq 23; or, for kind ``stl``, a negative robustness of the formula on
   the oracle's trajectory sampled where the kernel's monitors sampled it), and
2. the kernel's trajectory agrees with the oracle's up to the failure: every recorded gap
   within ``tolerances.CONFIRM_GAP_M`` of the oracle's gap within ``tolerances.CONFIRM_SHIFT_S``
   of the same time (:func:`shift_distance`; the difference at equal times is reported too),
   end times within ``tolerances.CONFIRM_EVENT_S``.

Where the oracle shows the failure and the kernel's trajectory does not agree with it, the
kernel is run again at tightened tolerances (every tolerance times each factor of
``tolerances.CONFIRM_TOLERANCE_SCALES``, the oracle unchanged): the first run that agrees is the
one confirmed and reported (``kernel_tolerance_scale``, and its scenario, whose command carries
those tolerances); every attempt is listed under ``attempts``. Where none agrees the candidate
is not reported as a counterexample, and what is written about it uses the oracle's numbers and
says so (:func:`evidence_numbers`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable

import numpy as np

from maglev.asymptotic import scheduled_changes
from maglev.errors import ParameterError
from maglev.oracle import ORACLE_METHOD, ORACLE_RTOL, oracle
from maglev.output import save_figure
from maglev.params import Scenario
from maglev.pointwise import ClosedLoop
from maglev.simulate import simulate
from maglev.vocabulary import signal

from . import checks as C
from . import stl
from . import tolerances as T

KINDS = ("stop", "not-converged", "infeasible", "v-increase", "metric", "stl")


def _pointwise(sc: Scenario, o) -> dict[str, np.ndarray]:
    """x_d, the law's feasibility margin, V and varpi at the oracle's samples (the kernel's
    pointwise maps), each sample evaluated on its own segment's side of any jump."""
    cl = ClosedLoop(sc)
    law = cl.law
    n = len(o.t)
    keys = ("x_d", "feas1", "feas2", "V", "w1", "w2", "done")
    out = {k: np.full(n, np.nan) for k in keys}
    feas = law.feasibility
    # The segment of each sample: between the breakpoints around it.
    bps = [0.0]
    while bps[-1] < sc.solver.t_end:
        bps.append(cl.next_breakpoint(bps[-1]))
    bps = np.asarray(bps)
    for i in range(n):
        t = float(o.t[i])
        k = int(np.searchsorted(bps, t, side="right")) - 1
        k = min(max(k, 0), len(bps) - 2)
        if t == bps[k] and k > 0:
            k -= 1  # a sample on a breakpoint is the left limit (the kernel observes it so)
        tseg = 0.5 * (bps[k] + bps[k + 1])
        v = cl.outputs(t, o.y[:, i], tseg)
        out["x_d"][i] = v["x_d"]
        out["w1"][i], out["w2"][i] = v["varpi1"], v["varpi2"]
        out["done"][i] = v["done"]
        out["V"][i] = v["V"]
        if feas:
            out["feas1"][i], out["feas2"][i] = v[f"{feas}1"], v[f"{feas}2"]
    return out


def _v_max_increase(V, w1, w2, done, step_ref: bool) -> float:
    """Largest rise of V inside a constant-fault segment (as the kernel's metric defines it)."""
    inc, run_min = 0.0, math.inf
    for i in range(len(V)):
        new_seg = i == 0 or w1[i] != w1[i - 1] or w2[i] != w2[i - 1] or (step_ref and done[i] != done[i - 1])
        if new_seg:
            run_min = V[i]
        else:
            inc = max(inc, V[i] - run_min)
            run_min = min(run_min, V[i])
    return inc


def _shifted_oracle(sc: Scenario, t) -> tuple[Any, Any, Any]:
    """The oracle at the kernel's recorded times ``t`` and at ``t -+ CONFIRM_SHIFT_S``, from one
    run: (at t, at t - shift, at t + shift), each an OracleResult over the times the oracle
    reached (where t + shift lies past its end, the value at t stands in)."""
    t = np.asarray(t, dtype=float)
    tau = T.CONFIRM_SHIFT_S
    t_end = sc.solver.t_end
    grid = np.unique(np.concatenate([np.maximum(t - tau, 0.0), t, np.minimum(t + tau, t_end)]))
    o3 = oracle(sc, grid)

    def where(x):
        i = np.minimum(np.searchsorted(o3.t, x), max(len(o3.t) - 1, 0))
        ok = (i < len(o3.t)) & (o3.t[i] == x) if len(o3.t) else np.zeros(len(x), bool)
        return i, ok

    ic, okc = where(t)
    n = int(np.argmin(okc)) if not okc.all() else len(t)  # the oracle's times are a prefix of t
    ic = ic[:n]
    im, okm = where(np.maximum(t[:n] - tau, 0.0))
    ip, okp = where(np.minimum(t[:n] + tau, t_end))
    im, ip = np.where(okm, im, ic), np.where(okp, ip, ic)

    def part(idx):
        return dataclasses.replace(o3, t=o3.t[idx], y=o3.y[:, idx])

    plus = part(ip)
    # a sample within the shift of the oracle's end (an event) is also matched by its end state
    y_final = o3.extra.get("y_final")
    if o3.status != "ok" and y_final is not None:
        late = t[:n] + tau >= o3.t_end
        plus.t = np.where(late, o3.t_end, plus.t)
        plus.y = np.where(late[None, :], np.asarray(y_final, dtype=float)[:, None], plus.y)
    return part(ic), part(im), plus


def shift_distance(k: np.ndarray, o: np.ndarray, o_minus: np.ndarray, o_plus: np.ndarray) -> float:
    """The largest distance of the kernel's samples ``k`` from the range the oracle takes within
    CONFIRM_SHIFT_S of the same time (its values at t - shift, t, t + shift): the (tau, eps)
    closeness of conformance testing, one-sided. A velocity reset at a skid landing or a contact
    reached 1e-7 s later is then no difference; a trajectory that is elsewhere still is."""
    n = min(len(k), len(o))
    if n == 0:
        return 0.0
    lo = np.minimum(np.minimum(o[:n], o_minus[:n]), o_plus[:n])
    hi = np.maximum(np.maximum(o[:n], o_minus[:n]), o_plus[:n])
    d = np.maximum(np.maximum(k[:n] - hi, lo - k[:n]), 0.0)
    return float(np.max(d))


def _state_distance(signals, o, om, op, names) -> float:
    """The largest :func:`shift_distance` of the states ``names``; NaN if none of them is a
    state of both."""
    vals = [shift_distance(signals[v], o[v], om[v], op[v]) for v in names if v in o.states and v in signals]
    return max(vals) if vals else math.nan


def _gap_distance(sc: Scenario, signals, o, om, op) -> float:
    """:func:`shift_distance` of either magnet's gap."""
    g, gm, gp = o.gaps(sc), om.gaps(sc), op.gaps(sc)
    return max(shift_distance(signals[f"gap{j + 1}"], g[j], gm[j], gp[j]) for j in (0, 1))


def _gap_difference(sc: Scenario, signals, o) -> tuple[np.ndarray, np.ndarray, float]:
    """The oracle's gaps at the kernel's recorded times and the largest |gap difference| of
    either magnet up to the earlier end."""
    n = len(o.t)
    g1o, g2o = o.gaps(sc)
    diff = max(float(np.max(np.abs(g1o - signals["gap1"][:n]), initial=0.0)),
               float(np.max(np.abs(g2o - signals["gap2"][:n]), initial=0.0)))
    return g1o, g2o, diff


def _state_difference(signals, o, names, floor: float | None = None) -> float:
    """The largest |kernel - oracle| of the states ``names`` at the oracle's samples; with
    ``floor``, relative to max(|oracle|, floor). NaN if none of them is a state of both."""
    worst = math.nan
    for name in names:
        if name not in o.states or name not in signals:
            continue
        n = min(len(o.t), len(signals[name]))
        ref = o[name][:n]
        d = np.abs(signals[name][:n] - ref)
        if floor is not None:
            d = d / np.maximum(np.abs(ref), floor)
        v = float(np.max(d, initial=0.0))
        worst = v if not math.isfinite(worst) else max(worst, v)
    return worst


def _agreement(sc: Scenario, res, oracle_sc: Scenario | None) -> dict[str, Any]:
    """The kernel's run ``res`` of ``sc`` against the oracle's (on ``oracle_sc``, default ``sc``)
    at its recorded times: the gap difference at equal times and the distance up to a shift of
    CONFIRM_SHIFT_S, the end times' difference when both ended in an event, and whether they
    agree (distance within CONFIRM_GAP_M, the same status, end times within CONFIRM_EVENT_S)."""
    o, om, op = _shifted_oracle(sc if oracle_sc is None else oracle_sc, res.signals["t"])
    g1o, g2o, diff = _gap_difference(sc, res.signals, o)
    dist = _gap_distance(sc, res.signals, o, om, op)
    both_stopped = res.status != "ok" and o.status != "ok"
    dt_event = abs(res.flat["t_event"] - o.t_end) if both_stopped else math.nan
    agree = (dist <= T.CONFIRM_GAP_M and res.status == o.status
             and (not both_stopped or dt_event <= T.CONFIRM_EVENT_S))
    return {"shifted": (o, om, op), "oracle_gaps": (g1o, g2o), "max_gap_difference_m": diff,
            "max_gap_distance_m": dist, "event_time_difference_s": dt_event, "trajectories_agree": bool(agree)}


def compare(sc: Scenario, oracle_sc: Scenario | None = None) -> dict[str, Any]:
    """Kernel and oracle side by side for ``sc``: both runs' numbers and their agreement. The
    oracle integrates ``oracle_sc`` (default ``sc``; the same scenario at other kernel
    tolerances, when the kernel is re-run tightened: the oracle's tolerances follow the
    scenario's atol)."""
    res = simulate(sc, record=True)
    s = res.signals
    a = _agreement(sc, res, oracle_sc)
    o, om, op = a["shifted"]
    g1o, g2o = a["oracle_gaps"]
    pw = _pointwise(sc, o)
    tail_from = sc.solver.t_end - sc.solver.tail_window
    sel = o.t >= tail_from - 1e-12
    if o.status == "ok" and sel.any():
        e1 = np.abs((g1o if sc.model.target == "gap" else o["z1"]) - pw["x_d"])
        e2 = np.abs((g2o if sc.model.target == "gap" else o["z2"]) - pw["x_d"])
        oracle_tail = float(max(np.max(e1[sel]), np.max(e2[sel])))
    else:
        oracle_tail = math.nan
    law = res.scenario.law
    if sc.control.rate_hz and law.feasibility:
        # A sampled law's feasibility is its diagnostic at its samples (as the kernel counts it).
        d = law.diagnostics.index(law.feasibility)
        diag = o.extra.get("sample_diagnostics", np.zeros((0, 2)))
        feas = diag[:, 2 * d:2 * d + 2].ravel() if len(diag) else np.zeros(0)
    else:
        feas = np.concatenate([pw["feas1"], pw["feas2"]])
    oracle_margin = float(np.nanmin(feas)) if np.isfinite(feas).any() else math.nan
    fin = np.isfinite(pw["V"])
    oracle_vinc = (_v_max_increase(pw["V"][fin], pw["w1"][fin], pw["w2"][fin], pw["done"][fin],
                                   sc.reference.kind == "step") if fin.any() else math.nan)
    m = res.flat
    kernel_tail = max(m["tail_error_m_1"], m["tail_error_m_2"]) if res.status == "ok" else math.nan
    kernel_margin = min(m["min_feasibility_margin_1"], m["min_feasibility_margin_2"])
    return {
        "kernel": {"status": res.status, "t_end_s": m["t_event"], "tail_error_m": kernel_tail,
                   "min_feasibility_margin": kernel_margin, "v_max_increase": m["v_max_increase"],
                   "method": m["method"], "rtol": m["rtol"], "steps": m["steps"],
                   "error_controlled": m["error_controlled"]},
        "oracle": {"status": o.status, "t_end_s": o.t_end, "tail_error_m": oracle_tail,
                   "min_feasibility_margin": oracle_margin, "v_max_increase": oracle_vinc,
                   "method": f"scipy solve_ivp {ORACLE_METHOD} rtol={ORACLE_RTOL:g} on the kernel's vector field"},
        "max_gap_difference_m": a["max_gap_difference_m"],
        "max_gap_distance_m": a["max_gap_distance_m"],
        "max_velocity_difference_mps": _state_difference(s, o, ("v1", "v2")),
        "max_velocity_distance_mps": _state_distance(s, o, om, op, ("v1", "v2")),
        # Under sampled control the law's states jump at the samples (forward Euler, loop.py),
        # and every 1-ms record falls on one, where either limit is the value: not compared.
        "max_zeta_relative_difference": (math.nan if sc.control.rate_hz else
                                         _state_difference(s, o, ("zeta_hat1", "zeta_hat2"), floor=1.0)),
        "event_time_difference_s": a["event_time_difference_s"],
        "trajectories_agree": a["trajectories_agree"],
        "_result": res, "_oracle": o, "_oracle_gaps": (g1o, g2o), "_oracle_shifted": (o, om, op),
    }


def confirm_formula(sc: Scenario, formula, oracle_sc: Scenario | None = None) -> dict[str, Any]:
    """Confirm a violation of an STL formula (text or :class:`verify.stl.Formula`): the oracle's
    trajectory, sampled where the kernel's monitors sampled it and evaluated by the same
    semantics (:func:`verify.stl.robustness`), has a negative robustness, and the two
    trajectories agree at those samples up to the failure (gap difference at most
    ``CONFIRM_GAP_M``, the same status, end times within ``CONFIRM_EVENT_S``). One comparison,
    at ``sc``'s tolerances (the oracle on ``oracle_sc``, default ``sc``); :func:`confirm` with
    kind ``stl`` also tightens the kernel where it disagrees."""
    mons = stl.Monitors({"formula": formula})
    res = stl.record(sc, mons)
    s = res.signals
    a = _agreement(sc, res, oracle_sc)
    o = a["shifted"][0]
    m = res.flat
    agree = a["trajectories_agree"]
    kernel_rho = m[stl.robustness_key("formula")]
    oracle_rho = stl.robustness(mons.formulas["formula"], stl.oracle_trace(res, o), sc) if len(o.t) else math.nan
    return {
        "kind": "stl", "formula": str(mons.formulas["formula"]),
        "kernel": {"status": res.status, "t_end_s": m["t_event"], "robustness": kernel_rho, "samples": len(s["t"]),
                   "method": m["method"], "rtol": m["rtol"], "steps": m["steps"]},
        "oracle": {"status": o.status, "t_end_s": o.t_end, "robustness": oracle_rho,
                   "method": f"scipy solve_ivp {ORACLE_METHOD} rtol={ORACLE_RTOL:g} on the kernel's vector field"},
        "max_gap_difference_m": a["max_gap_difference_m"], "max_gap_distance_m": a["max_gap_distance_m"],
        "event_time_difference_s": a["event_time_difference_s"], "trajectories_agree": agree, "oracle_shows_failure": bool(oracle_rho < 0),
        "confirmed": bool(agree and oracle_rho < 0), "_result": res, "_oracle": o,
    }


def _oracle_shows(c: dict[str, Any], kind: str) -> bool:
    o = c["oracle"]
    return bool({
        "stop": lambda: o["status"] not in ("ok", "step-limit"),
        "not-converged": lambda: o["status"] != "ok" or not (o["tail_error_m"] <= T.TOL_ERROR_M),
        "infeasible": lambda: o["min_feasibility_margin"] < 0.0,
        "v-increase": lambda: o["v_max_increase"] > C.v_rise_threshold(c["_result"].flat),
        "metric": lambda: True,
    }[kind]())


def _compare_once(sc: Scenario, oracle_sc: Scenario, kind: str, formula,
                  shows: Callable[[dict], bool] | None) -> dict[str, Any]:
    if kind == "stl":
        c = confirm_formula(sc, formula, oracle_sc)
    else:
        c = compare(sc, oracle_sc)
        c["kind"] = kind
        c["oracle_shows_failure"] = _oracle_shows(c, kind)
    if shows is not None:
        c["oracle_shows_failure"] = bool(shows(c))
    c["confirmed"] = bool(c["oracle_shows_failure"] and c["trajectories_agree"])
    c["_scenario"] = sc
    return c


def _attempt(c: dict[str, Any], scale: float) -> dict[str, Any]:
    return {"kernel_tolerance_scale": scale, "rtol": c["kernel"]["rtol"], "kernel_status": c["kernel"]["status"],
            "kernel_t_end_s": c["kernel"]["t_end_s"], "max_gap_distance_m": c["max_gap_distance_m"],
            "event_time_difference_s": c["event_time_difference_s"], "trajectories_agree": c["trajectories_agree"],
            "oracle_shows_failure": c["oracle_shows_failure"]}


def confirm(sc: Scenario, kind: str, formula=None, shows: Callable[[dict], bool] | None = None) -> dict[str, Any]:
    """:func:`compare` (kind ``stl``: :func:`confirm_formula` on ``formula``), and whether it
    confirms a failure of ``kind`` (one of :data:`KINDS`). ``shows`` replaces the test of
    whether the oracle's numbers show the failure (a caller's own tolerance).

    Where the oracle shows the failure and the kernel's trajectory disagrees with it, the kernel
    is run again with every tolerance times each factor of ``CONFIRM_TOLERANCE_SCALES`` (the
    oracle on ``sc`` unchanged) until one agrees: the answer is that comparison, with its
    ``kernel_tolerance_scale``; its scenario (``_scenario``) is the one to report. ``attempts``
    lists every comparison made when there was more than one."""
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    if kind == "stl" and formula is None:
        raise ValueError("kind 'stl' needs the formula")
    c = _compare_once(sc, sc, kind, formula, shows)
    c["kernel_tolerance_scale"] = 1.0
    if c["confirmed"] or not c["oracle_shows_failure"] or sc.solver.method == "rk4":
        return c  # (a fixed step has no tolerance to tighten)
    attempts = [_attempt(c, 1.0)]
    for scale in T.CONFIRM_TOLERANCE_SCALES:
        try:
            tight = sc.with_tolerance_scale(scale)
        except ParameterError:  # a tolerance would leave its range: nothing tighter to try
            break
        ct = _compare_once(tight, sc, kind, formula, shows)
        ct["kernel_tolerance_scale"] = scale
        attempts.append(_attempt(ct, scale))
        if ct["confirmed"]:
            ct["attempts"] = attempts
            return ct
    c["attempts"] = attempts
    return c


def evidence_numbers(conf: dict[str, Any]) -> dict[str, Any]:
    """The numbers to report for a compared candidate: the kernel's where the trajectories
    agree, else the oracle's, and which."""
    src = "kernel" if conf["trajectories_agree"] else "oracle"
    return {"source": src, **conf[src]}


def public(conf: dict[str, Any]) -> dict[str, Any]:
    """The JSON-ready part of a :func:`confirm` answer."""
    return {k: v for k, v in conf.items() if not k.startswith("_")}


#: A counterexample figure draws at least this many recorded points over its run: a run that ends
#: in contact after 17 ms had 18 rows at the default 1-ms record, a polyline of a current peak.
#: Fewer, and the figure's kernel and oracle curves are recomputed on a finer grid (for the figure
#: only: the reported comparison is the one made at the recorded times).
FIGURE_MIN_ROWS = 400
#: ... recomputed with this many rows over the run (or over the zoom's window, where it holds fewer),
FIGURE_ROWS = 1000
#: ... but never more rows than this over a whole run (23 signals: 18 MB; recording 400 000 rows took
#: 1.0 s where 100 000 took 0.07 s, measured on the theorem1 counterexample).
FIGURE_MAX_ROWS = 100_000
#: A not-converged counterexample gets a second column: the last ZOOM_FRACTION of its horizon (at
#: least ZOOM_MIN_S), where its residual is; over 80 s, a 0.33-s residual period is a solid band.
ZOOM_FRACTION = 0.025
ZOOM_MIN_S = 1.0



def _figure_runs(conf: dict[str, Any], window: tuple[float, float] | None) -> tuple[Any, Any, tuple]:
    """The kernel's result, the oracle's and its gaps to draw: those of the comparison, or, where
    the run or the zoom ``window`` holds fewer than FIGURE_MIN_ROWS records, both again on a grid
    that gives it FIGURE_ROWS."""
    res = conf["_result"]
    t = res.signals["t"]
    if len(t) < 2 or not t[-1] > 0.0:
        return res, conf["_oracle"], conf["_oracle_gaps"]
    t_end = float(t[-1])
    dts = []
    if len(t) < FIGURE_MIN_ROWS:
        dts.append(t_end / FIGURE_ROWS)
    if window is not None and np.count_nonzero((t >= window[0]) & (t <= window[1])) < FIGURE_MIN_ROWS:
        dts.append((window[1] - window[0]) / FIGURE_ROWS)
    if not dts:
        return res, conf["_oracle"], conf["_oracle_gaps"]
    fine = res.scenario.with_updates({"solver.record_dt": max(min(dts), t_end / FIGURE_MAX_ROWS)})
    res = simulate(fine, record=True)
    o = oracle(fine, res.signals["t"])
    return res, o, o.gaps(fine)


#: A run that stops within this fraction of its length after its last scheduled change (a drop
#: 20 ms after a fault at 5 s) gets a second column on that change and the stop.
STOP_ZOOM_FRACTION = 0.1


def zoom_window(kind: str, res) -> tuple[float, float] | None:
    """The second column's time window of a counterexample's figure, or None: for a not-converged
    one the end of its horizon (its residual); for one that stops soon after its last scheduled
    change (the command, a fault onset or ramp, the load step) that change and the stop."""
    t = res.signals["t"]
    if len(t) < 2 or not t[-1] > 0.0:
        return None
    t_end = float(t[-1])
    if kind == "not-converged":
        return max(0.0, t_end - max(ZOOM_MIN_S, ZOOM_FRACTION * t_end)), t_end
    if res.status == "ok":
        return None
    before = [c for c in scheduled_changes(res.scenario) if 0.0 < c < t_end]
    if not before:
        return None
    d = t_end - max(before)
    if d >= STOP_ZOOM_FRACTION * t_end:
        return None
    return max(0.0, max(before) - 0.25 * d), t_end


def plot(conf: dict[str, Any], path, title: str, kind: str | None = None) -> None:
    """Gap (kernel and oracle), coil current, zeta_hat and V of a counterexample of ``kind``;
    a second column on :func:`zoom_window`'s window where it has one (the error e = x - x_d for
    a not-converged one, whose residual the gap's scale hides)."""
    import textwrap

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    window = zoom_window(kind, conf["_result"]) if kind else None
    zoom = window is not None
    res, o, (g1o, g2o) = _figure_runs(conf, window)
    s = res.signals
    t = s["t"]
    t_end = float(t[-1]) if len(t) else 0.0
    cols = 2 if zoom else 1
    # wide enough for the legends beside the panels: inside, they covered the trajectories
    fig, axes = plt.subplots(4, cols, figsize=(12.0 if zoom else 9.0, 9.0), squeeze=False, sharex="col",
                             gridspec_kw={"width_ratios": [3, 1]} if zoom else None)
    names = res.scenario.law.state_names()
    units = {signal(n).unit for n in names}
    unit = next(iter(units)) if len(units) == 1 else ""
    v = np.where(np.isfinite(s["V"]), s["V"], np.nan)

    on_gap = res.scenario.model.target == "gap"
    n_o = len(o.t)   # the oracle's times are the kernel's first n_o records (it may end sooner)
    # a run over in a fraction of a second (contact within 17 ms) reads in milliseconds
    t_unit, t_scale = ("ms", 1e3) if 0.0 < t_end < 0.5 else ("s", 1.0)
    ot = o.t * t_scale

    def draw(ax, sel, ot_sel, legend: bool, error: bool = False):
        tt = t_scale * t[sel]
        if error:   # the zoom: the residual itself, e = x - x_d, which the gap's scale hides
            xd = s["x_d"]
            for j, (side, style, go) in enumerate((("left", ":", g1o), ("right", ":", g2o)), start=1):
                ek = (s[f"gap{j}"] if on_gap else s[f"z{j}"]) - xd
                eo = (go if on_gap else o[f"z{j}"]) - xd[:n_o]
                ax[0].plot(tt, 1e3 * ek[sel], label=f"{side} (kernel)", alpha=1.0 if j == 1 else 0.7)
                ax[0].plot(ot[ot_sel], 1e3 * eo[ot_sel], style, color="k" if j == 1 else "0.4", lw=1.2,
                           label=f"{side} (scipy oracle)")
        else:
            ax[0].plot(tt, 1e3 * s["gap1"][sel], label="left gap (kernel)")
            ax[0].plot(tt, 1e3 * s["gap2"][sel], label="right gap (kernel)", alpha=0.7)
            ax[0].plot(ot[ot_sel], 1e3 * g1o[ot_sel], "k:", lw=1.2, label="left (scipy oracle)")
            ax[0].plot(ot[ot_sel], 1e3 * g2o[ot_sel], ":", color="0.4", lw=1.2, label="right (scipy oracle)")
            ax[0].plot(tt, 1e3 * s["x_d"][sel], "k--", lw=0.8, label="x_d")
            ax[0].axhline(1e3 * res.scenario.solver.min_gap, color="r", lw=0.8, label="contact threshold")
        ax[1].plot(tt, s["i_act1"][sel], label="left")
        ax[1].plot(tt, s["i_act2"][sel], label="right", alpha=0.7)
        for name in names:
            ax[2].plot(tt, s[name][sel], label=signal(name).label)
        if not names:
            ax[2].text(0.5, 0.5, f"law {res.scenario.controller!r} has no states", transform=ax[2].transAxes,
                       ha="center", va="center")
            ax[2].set_yticks([])  # a 0-1 scale of nothing
        if np.isfinite(v[sel]).any():
            ax[3].semilogy(tt, np.maximum(v[sel], 1e-30), label="V (eq 23)")
            ax[3].yaxis.set_minor_formatter(NullFormatter())   # a label at every minor tick of a short decade
        elif legend:  # an empty panel would read as a missing curve
            ax[3].text(0.5, 0.5, f"law {res.scenario.controller!r} has no Lyapunov function V (eq 23 is the adaptive "
                       "law's)", transform=ax[3].transAxes, ha="center", va="center")
            ax[3].set_yticks([])
        for a in ax:
            a.grid(alpha=0.3)
            if a.get_yscale() == "linear":   # no "1e-5 + 1.2e1" offset above a zoomed axis
                a.ticklabel_format(axis="y", useOffset=False, style="plain")
            if legend and a.get_legend_handles_labels()[0]:
                a.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)

    everything = np.ones(len(t), bool)
    draw(axes[:, 0], everything, np.ones(n_o, bool), legend=True)
    left = axes[:, 0]
    left[0].set_ylabel("air gap [mm]")
    left[0].set_title("air gap (up: farther from the track)", fontsize=8, loc="left")
    left[1].set_ylabel("coil current [A]")
    left[2].set_ylabel("law states" + (f" [{unit}]" if unit and unit != "?" else ""))
    left[3].set_ylabel("Lyapunov V [m^2/s^2]")
    left[3].set_xlabel(f"time [{t_unit}]")
    if zoom:
        t0, t1 = window
        error = kind == "not-converged"
        draw(axes[:, 1], (t >= t0) & (t <= t1), (o.t >= t0) & (o.t <= t1), legend=False, error=error)
        what = f"error e = {'gap' if on_gap else 'x'} - x_d [mm]" if error else "air gap [mm]"
        span = (f"the last {t_scale * (t1 - t0):.3g} {t_unit}" if error else
                f"{t_scale * t0:.4g}-{t_scale * t1:.4g} {t_unit}")
        axes[0, 1].set_title(f"{span}: {what}", fontsize=8, loc="left")
        axes[3, 1].set_xlabel(f"time [{t_unit}]")
    fig.align_ylabels(left)
    fig.suptitle("\n".join(textwrap.wrap(title, 110 if not zoom else 150)), fontsize=9)  # a long title would run off
    fig.tight_layout()
    save_figure(fig, path, dpi=100)
    plt.close(fig)
