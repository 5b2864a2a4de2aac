"""The asymptotic class of one trajectory: what a finite run says about lim e = 0 (eq 22).

A horizon cannot refute a limit by slowness (docs/verify.md, "Verdicts on limits"). This module
reads a recorded trajectory and names what it shows, with the numbers behind the name:

* ``converged`` — the error envelope over the last window is within the tolerance;
* ``converging`` — the envelope decays at a measured positive rate (reported, with the time at
  which the decay extrapolates to the tolerance), or the proof's own signals say so: along eq (12),
  while the square-root argument of eq (20) is >= 0, V (eq 23) does not increase and
  ∫ k Σ s_j² dt <= V(t0) (eq 25 integrated). A falling V with a bounded s² integral is the
  premise of Barbalat's lemma, the proof's last step: evidence of convergence even while the
  error is still large;
* ``persistent`` — a residual that does not decay: an ``offset`` (with its value) or a
  ``periodic`` error (with its amplitude and period);
* ``diverging`` — the envelope grows (or the integrator reports a blow-up);
* ``stopped`` — contact, drop, no lift-off, a law without a finite command: the run ended, and
  the premise it violates is named;
* ``undecided`` — the envelope trends, but neither clearly enough to name a class nor with the
  proof's signals to back it: a longer horizon is needed (or the integrator's budget ran out).

:func:`classify` and the helpers are pure functions of arrays. :func:`classify_scenario` records a
scenario's signals through :func:`maglev.simulate.simulate` and classifies them: the segment
judged starts at the scenario's last event (the end of the lift-off or the command, the last
fault onset or the end of a ramp), because the claims are about what follows it and V (eq 23) is
non-increasing only between fault events (ζ = M/ϖ jumps with ϖ). The proof's signals are passed
for a law tagged ``lyapunov`` (the paper's: its s_j = c e_j + ė_j, its k, its V, its square-root
argument), with ė_j = v_j − ẋ_d and ẋ_d the finite difference of the recorded x_d. A run whose law
was infeasible anywhere gets no Lyapunov evidence (the recording could miss where), and neither
does an intermittent fault (no segment without events). It lives in the core, beside the
metrics, so that the claims (verify) and the studies (studies) classify alike.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .params import Scenario
from .simulate import simulate

CLASSES = ("converged", "converging", "persistent", "diverging", "stopped", "undecided")
#: the classes that refute an asymptotic claim (within its premises)
REFUTING = ("persistent", "diverging", "stopped")

#: The segment after the last event is cut into this many equal windows; the envelope is the
#: largest |e| in each. Eight windows resolve a decade of decay per window pair while each window
#: still holds several periods of the paper's fastest reference (2 rad/s) over a 10-s segment.
N_WINDOWS = 8
#: The envelope "decays" when its last window is at most this fraction of its first and the
#: fitted rate is positive; it "grows" when its last window is at least the inverse. A factor 2
#: is the resolution of an eight-point log-linear fit on a trace that oscillates inside its
#: windows (a damped cosine's window maxima scatter by up to its decay over one period).
DECAY_FACTOR = 0.5
#: The envelope is "flat" (a persistent residual) when first and last windows are within this
#: factor of each other and the fitted rate moves it by less than this factor over the late part;
#: between FLAT_FACTOR and 1/DECAY_FACTOR it trends, not decisively.
FLAT_FACTOR = 1.25
#: The envelope's trend is read over the part of the segment after this fraction of it.
LATE_FRACTION = 0.5
#: V (eq 23) "does not increase" when it never rises above its running minimum by more than this
#: fraction of V at the segment's start (plus an absolute floor, the claims' TOL_V_INCREASE).
V_RISE_REL = 1.0e-6
V_RISE_ABS = 1.0e-9
#: ∫ k Σ s² dt is taken by the trapezoid rule on the recorded samples; it is "bounded by V(t0)"
#: when it is at most (1 + this) V(t0): the slack covers the quadrature error of the recording.
S2_INTEGRAL_SLACK = 0.05
#: A periodic residual: the detrended error crosses its mean at least this many times over the
#: last quarter of the segment, with an amplitude at least half its mean (else: an offset).
MIN_CROSSINGS = 4


@dataclass(frozen=True)
class Classification:
    """One trajectory's class, and what it was told from (SI units)."""

    kind: str
    reason: str
    envelope_first_m: float = math.nan
    envelope_last_m: float = math.nan
    #: envelope decay rate from a log-linear fit over the windows [1/s] (> 0: decays)
    rate_per_s: float = math.nan
    #: the time at which the fitted decay reaches the tolerance [s] (converging only)
    time_to_tolerance_s: float = math.nan
    #: persistent: "offset" or "periodic"
    residual: str | None = None
    amplitude_m: float = math.nan
    period_s: float = math.nan
    offset_m: float = math.nan
    #: stopped: the premise the run violates
    premise: str | None = None
    #: the proof's signals over the segment (:func:`lyapunov_evidence`), when V was given
    lyapunov: dict[str, Any] | None = None

    def __post_init__(self):
        if self.kind not in CLASSES:
            raise ValueError(f"kind must be one of {CLASSES}, got {self.kind!r}")

    @property
    def refutes(self) -> bool:
        return self.kind in REFUTING

    def to_dict(self) -> dict[str, Any]:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in asdict(self).items()}


#: The kernel's statuses that end a run early, the class they give and the premise they violate.
STOPS = {
    "contact": ("stopped", "the gap stays between the track and the landing skids (eq 12 has neither)"),
    "drop": ("stopped", "the gap stays between the track and the landing skids (eq 12 has neither)"),
    "no-liftoff": ("stopped", "the magnet lifts off the skids (the command can pull it off)"),
    "law-nonfinite": ("stopped", "the law has a finite command (eq 20 has a value)"),
    "diverged": ("diverging", None),
}
UNDECIDED_STATUSES = ("step-limit", "wall-limit", "error")


def envelope(t: np.ndarray, err: np.ndarray, n_windows: int = N_WINDOWS) -> tuple[np.ndarray, np.ndarray]:
    """Window mid-times and the largest |err| in each of ``n_windows`` equal windows of t."""
    t = np.asarray(t, float)
    a = np.abs(np.asarray(err, float))
    edges = np.linspace(t[0], t[-1], n_windows + 1)
    idx = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, n_windows - 1)
    env = np.full(n_windows, np.nan)
    for k in range(n_windows):
        sel = a[idx == k]
        if sel.size:
            env[k] = sel.max()
    return 0.5 * (edges[:-1] + edges[1:]), env


def decay_rate(mid: np.ndarray, env: np.ndarray, floor: float) -> float:
    """The envelope's decay rate [1/s]: minus the slope of a least-squares line through log(env)
    against time (> 0: decays), over the windows above ``floor`` (below it the envelope is the
    integrator's noise, whose level says nothing of the rate), at least the first two."""
    ok = np.isfinite(env) & (env > 0)
    above = ok & (env > floor)
    use = above if above.sum() >= 2 else ok & (np.arange(len(env)) < 2)
    if use.sum() < 2:
        return math.nan
    slope = np.polyfit(mid[use], np.log(env[use]), 1)[0]
    return float(-slope)


def residual_shape(t: np.ndarray, e: np.ndarray) -> dict[str, Any]:
    """Offset or periodic, over the signed error ``e``: mean, amplitude (half the range about
    the mean) and, for a periodic one, the period from the mean spacing of upward mean crossings."""
    t = np.asarray(t, float)
    e = np.asarray(e, float)
    mean = float(np.mean(e))
    x = e - mean
    amp = 0.5 * float(np.max(x) - np.min(x))
    up = np.nonzero((x[:-1] < 0) & (x[1:] >= 0))[0]
    crossings = int(np.count_nonzero(np.diff(np.sign(x)) != 0))
    if crossings >= MIN_CROSSINGS and amp >= 0.5 * abs(mean) and len(up) >= 2:
        # the exact crossing times by linear interpolation between the two samples
        tc = t[up] - x[up] * (t[up + 1] - t[up]) / (x[up + 1] - x[up])
        return {"residual": "periodic", "amplitude_m": amp, "period_s": float(np.mean(np.diff(tc))), "offset_m": mean}
    return {"residual": "offset", "amplitude_m": amp, "period_s": math.nan, "offset_m": mean}


def lyapunov_evidence(t: np.ndarray, V: np.ndarray, s2_sum: np.ndarray, k: float,
                      feasible: np.ndarray | None = None) -> dict[str, Any]:
    """The proof's signals over a segment without events: does V (eq 23) stay non-increasing,
    is ∫ k Σ s_j² dt bounded by V at the segment's start (eq 25 integrated), was the law
    feasible throughout (the premise under which eq 25 holds), and did V fall?

    ``supports_convergence`` is the conjunction: the premises of Barbalat's lemma as far as a
    finite record can show them (V bounded below by 0, so ∫ s² is bounded as t -> ∞ if V keeps
    obeying eq 25)."""
    t = np.asarray(t, float)
    V = np.asarray(V, float)
    s2 = np.asarray(s2_sum, float)
    finite = bool(np.all(np.isfinite(V)))
    v0 = float(V[0]) if V.size else math.nan
    out: dict[str, Any] = {"v_start": v0, "v_end": float(V[-1]) if V.size else math.nan}
    if not finite or V.size < 2:
        return {**out, "v_max_rise": math.nan, "s2_integral": math.nan, "feasible": False, "non_increasing": False,
                "integral_bounded": False, "falling": False, "supports_convergence": False}
    rise = float(np.max(V - np.minimum.accumulate(V)))
    integral = float(k * np.sum(0.5 * (s2[1:] + s2[:-1]) * np.diff(t)))
    feas = True if feasible is None else bool(np.all(feasible))
    non_increasing = rise <= V_RISE_ABS + V_RISE_REL * abs(v0)
    bounded = integral <= (1.0 + S2_INTEGRAL_SLACK) * v0 + V_RISE_ABS
    falling = float(V[-1]) < v0
    return {**out, "v_max_rise": rise, "s2_integral": integral, "feasible": feas, "non_increasing": non_increasing,
            "integral_bounded": bounded, "falling": falling,
            "supports_convergence": feas and non_increasing and bounded and falling}


def classify(t: np.ndarray, e: np.ndarray, tol: float, status: str = "ok", *, t_from: float | None = None,
             V: np.ndarray | None = None, s2_sum: np.ndarray | None = None, k: float | None = None,
             feasible: np.ndarray | None = None, lyapunov_from: float | None = None) -> Classification:
    """The asymptotic class of one trajectory.

    ``t`` [s] and ``e`` [m] (one error signal, or an (n, m) array of m magnets' errors) over the
    run; ``tol`` the claim's tolerance on |e| [m]; ``status`` the kernel's end status;
    ``t_from`` the start of the segment judged (the last fault event or command: the claim is
    about what follows it); ``V``, ``s2_sum`` (Σ_j s_j², 1/s² ... in V's units), ``k`` and
    ``feasible`` (the law had a real value at each sample) the proof's signals, when known, read
    from ``lyapunov_from`` on (default: the segment's start) where it is later."""
    if status in STOPS:
        kind, premise = STOPS[status]
        return Classification(kind, f"the run ended in {status}", premise=premise)
    if status in UNDECIDED_STATUSES:
        return Classification("undecided", f"the run ended with status {status} (no trajectory to judge)")
    t = np.asarray(t, float)
    e = np.asarray(e, float)
    e2 = e.reshape(len(t), -1)
    sel = np.ones(len(t), bool) if t_from is None else t >= t_from
    if sel.sum() < 2 * N_WINDOWS:
        return Classification("undecided", "too few samples after the last event to judge")
    ts, es = t[sel], e2[sel]
    # The envelope is judged over the segment's second half: the transient right after the event
    # says nothing of the limit (a run that decays and then holds a residual decays over the
    # whole segment, not over its end). V is judged over the whole segment.
    late = ts >= ts[0] + LATE_FRACTION * (ts[-1] - ts[0])
    worst = np.max(np.abs(es[late]), axis=1)
    mid, env = envelope(ts[late], worst)
    first, last = float(env[0]), float(env[-1])
    common = {"envelope_first_m": first, "envelope_last_m": last}
    floor = 1e-3 * tol  # below the tolerance the envelope's shape no longer matters
    rate = decay_rate(mid, env, floor)
    common["rate_per_s"] = rate
    if last <= tol:
        return Classification("converged", f"envelope {last:.3g} m <= {tol:g} m over the last window", **common)
    lyap = None
    lsel = sel if lyapunov_from is None else sel & (t >= lyapunov_from)
    if V is not None and s2_sum is not None and k is not None and lsel.sum() >= 2 * N_WINDOWS:
        lyap = lyapunov_evidence(t[lsel], np.asarray(V, float)[lsel], np.asarray(s2_sum, float)[lsel], k,
                                 None if feasible is None else np.asarray(feasible)[lsel])
    ratio = last / first if first > 0 else math.inf

    def converging(why: str) -> Classification:
        t_tol = float(ts[-1] + math.log(last / tol) / rate) if rate > 0 else math.nan
        return Classification("converging", why, time_to_tolerance_s=t_tol, lyapunov=lyap, **common)

    if ratio <= DECAY_FACTOR and rate > 0:
        return converging(f"envelope fell {first:.3g} -> {last:.3g} m, rate {rate:.3g} 1/s")
    if ratio >= 1.0 / DECAY_FACTOR and rate < 0:
        return Classification("diverging", f"envelope grew {first:.3g} -> {last:.3g} m", lyapunov=lyap, **common)
    # A ramp away from a small error never doubles over the segment's second half (at most
    # (a + bT) / (a + bT/2) < 2): it diverges when its envelope rose in every late window and
    # ends at least 1/DECAY_FACTOR times above its least value over the whole segment.
    _, env_all = envelope(ts, np.max(np.abs(es), axis=1))
    rising = bool(np.all(np.diff(env) > 0))
    if rising and ratio > FLAT_FACTOR and last >= np.nanmin(env_all) / DECAY_FACTOR:
        return Classification("diverging", f"envelope rose in every window, {np.nanmin(env_all):.3g} -> {last:.3g} m",
                              lyapunov=lyap, **common)
    if lyap is not None and lyap["supports_convergence"]:
        return converging(f"V fell {lyap['v_start']:.3g} -> {lyap['v_end']:.3g} without rising, law feasible, "
                          f"∫k s² dt = {lyap['s2_integral']:.3g} <= V(t0) (Barbalat)")
    late_s = float(ts[-1] - ts[late][0])
    if 1.0 / FLAT_FACTOR <= ratio <= FLAT_FACTOR and abs(rate) * late_s <= math.log(FLAT_FACTOR):
        q = ts >= ts[-1] - 0.25 * (ts[-1] - ts[0])
        j = int(np.argmax(np.max(np.abs(es[q]), axis=0)))
        shape = residual_shape(ts[q], es[q, j])
        what = (f"periodic, amplitude {shape['amplitude_m']:.3g} m, period {shape['period_s']:.3g} s"
                if shape["residual"] == "periodic" else f"offset {shape['offset_m']:.3g} m")
        return Classification("persistent", f"envelope flat ({first:.3g} -> {last:.3g} m): {what}",
                              lyapunov=lyap, **common, **shape)
    return Classification("undecided", f"envelope {first:.3g} -> {last:.3g} m: a trend, not decisive over this "
                                       f"horizon", lyapunov=lyap, **common)


def horizon_only(t: np.ndarray, e: np.ndarray, tol: float, not_converged: str = "persistent") -> Classification:
    """The rule this module replaces, for the tests: |e| at the horizon against the tolerance,
    nothing else (every run above it gets the class ``not_converged``)."""
    last = float(np.max(np.abs(np.asarray(e, float).reshape(len(t), -1)[-1])))
    return Classification("converged" if last <= tol else not_converged, "error at the horizon")


# ---------------------------------------------------------------------------------------------
# On a scenario
# ---------------------------------------------------------------------------------------------


#: At most this many recorded rows per run (record_dt raised to t_end / MAX_ROWS if needed):
#: 40 000 rows of 23 signals is 7 MB, and resolves a 0.33-s residual period (the full-model
#: counterexample's 19 rad/s reference) with 40 samples per period over a 320-s run.
MAX_ROWS = 40_000


def scheduled_changes(sc: Scenario) -> list[float]:
    """The times at which the scenario changes by schedule, in order: the command (and the end of
    the lift-off), each fault's onset (and the end of a ramp), the load step."""
    ref = sc.reference
    times = [ref.t_command] + ([] if ref.kind == "step" else [ref.t_command + ref.liftoff_duration])
    for f in (sc.fault_left, sc.fault_right):
        if f.kind != "none":
            times += [f.time] + ([f.time + f.duration] if f.kind == "ramp" else [])
    if sc.plant.load_step != 0.0:
        times.append(sc.plant.load_step_time)
    return sorted(times)


def last_event_time(sc: Scenario) -> float:
    """When the scenario's last scheduled change ends (:func:`scheduled_changes`); one at or after
    the horizon counts as its middle."""
    t = scheduled_changes(sc)[-1]
    return min(t, 0.5 * sc.solver.t_end) if t >= sc.solver.t_end else t


def classify_scenario(sc: Scenario, tol: float, magnets: tuple[int, ...] = (1, 2)) -> tuple[Classification, dict[str, Any]]:
    """The class of ``sc`` over its own horizon, and the flat metrics of the recorded run
    (``magnets``: whose errors are judged, both by default; a study's threshold on magnet 1 judges 1)."""
    dt = max(sc.solver.record_dt, sc.solver.t_end / MAX_ROWS)
    res = simulate(sc.with_updates({"solver.record_dt": dt}), record=True)
    m = res.flat
    s = res.signals
    t = s["t"]
    if m["status"] != "ok" or len(t) < 2:
        return classify(t, np.zeros_like(t), tol, m["status"]), m
    e = np.column_stack([s[f"z{j}"] - s["x_d"] for j in magnets])
    t_from = last_event_time(sc)
    proof: dict[str, Any] = {}
    intermittent = "intermittent" in (sc.fault_left.kind, sc.fault_right.kind)
    if "lyapunov" in res.scenario.law.tags and "V" in s and not intermittent:
        xd_dot = np.gradient(s["x_d"], t)
        c = sc.gains.c
        s1 = c * (s["z1"] - s["x_d"]) + (s["v1"] - xd_dot)
        s2 = c * (s["z2"] - s["x_d"]) + (s["v2"] - xd_dot)
        feasible = (s["sqrt_arg1"] >= 0) & (s["sqrt_arg2"] >= 0)
        # eq (25) holds from the last recorded infeasible sample on (a wound-up run that left its
        # clip); an infeasible moment between samples would show as a rise of V, which the
        # evidence checks (V can rise only where the law is infeasible: verify/proof.py)
        # V jumps at the event itself (zeta = M/varpi with the new varpi): read it two recorded
        # steps after the event, and after the last infeasible sample
        after = t_from + 2.0 * dt
        if (~feasible).any():
            after = max(after, float(t[~feasible].max()) + 2.0 * dt)
        proof = {"V": s["V"], "s2_sum": s1 ** 2 + s2 ** 2, "k": sc.gains.k, "feasible": feasible,
                 "lyapunov_from": after}
    if "zeta_hat1" in s:  # a law with an adaptive estimate (the windup summary reads it)
        m = {**m, "windup": windup(sc, s)}
    return classify(t, e, tol, m["status"], t_from=t_from, **proof), m


def windup(sc: Scenario, res_signals: dict[str, np.ndarray] | None = None) -> dict[str, Any]:
    """Adaptation wind-up on one run (eqs 20-21 with a unilateral actuator): per magnet, the time
    the commanded force sat on its zero clip (the square-root argument < 0, or the current 0)
    and how far zeta_hat grew meanwhile against its start and the true zeta = M/varpi."""
    if res_signals is None:
        dt = max(sc.solver.record_dt, sc.solver.t_end / MAX_ROWS)
        res_signals = simulate(sc.with_updates({"solver.record_dt": dt}), record=True).signals
    s = res_signals
    t = s["t"]
    out = {}
    for j, f, mass in ((1, sc.fault_left, sc.plant.m1), (2, sc.fault_right, sc.plant.m2)):
        clip = (s[f"i_cmd{j}"] <= 0.0)
        dtv = np.diff(t, append=t[-1])
        zh = s[f"zeta_hat{j}"]
        w = f.degree if f.kind != "none" else 1.0
        out[j] = {"time_on_zero_clip_s": float(np.sum(dtv[clip])),
                  "zeta_hat_start_kg": float(zh[0]), "zeta_hat_max_kg": float(np.nanmax(zh)),
                  "zeta_hat_end_kg": float(zh[-1]), "zeta_kg": mass / w if w > 0 else float("inf")}
    return out
