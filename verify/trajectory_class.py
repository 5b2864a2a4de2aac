"""One scenario's asymptotic class: record its signals through :func:`maglev.simulate.simulate`
and hand them to :func:`verify.asymptotic.classify`.

The segment judged starts at the scenario's last event (the end of the lift-off or the command,
the last fault onset or the end of a ramp): the claims are about what follows it, and V (eq 23)
is non-increasing only between fault events (ζ = M/ϖ jumps with ϖ). The proof's signals are
passed for the paper's law only (its s_j = c e_j + ė_j, its k, its V, its square-root argument):
ė_j = v_j − ẋ_d with ẋ_d the finite difference of the recorded x_d. A run whose law was
infeasible anywhere gets no Lyapunov evidence (the recording could miss where), and neither does
an intermittent fault (no segment without events).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from maglev.params import Scenario
from maglev.simulate import simulate

from . import checks as C
from . import tolerances as T
from .asymptotic import Classification, classify

#: At most this many recorded rows per run (record_dt raised to t_end / MAX_ROWS if needed):
#: 40 000 rows of 23 signals is 7 MB, and resolves a 0.33-s residual period (the full-model
#: counterexample's 19 rad/s reference) with 40 samples per period over a 320-s run.
MAX_ROWS = 40_000


def last_event_time(sc: Scenario) -> float:
    """When the scenario's last scheduled change ends: command (and lift-off), fault onsets, ramps."""
    ref = sc.reference
    t = ref.t_command + (0.0 if ref.kind == "step" else ref.liftoff_duration)
    for f in (sc.fault_left, sc.fault_right):
        if f.kind == "none":
            continue
        t = max(t, f.time + (f.duration if f.kind == "ramp" else 0.0))
    return min(t, 0.5 * sc.solver.t_end) if t >= sc.solver.t_end else t


def classify_scenario(sc: Scenario, tol: float = T.TOL_ERROR_M) -> tuple[Classification, dict[str, Any]]:
    """The class of ``sc`` over its own horizon, and the flat metrics of the recorded run."""
    dt = max(sc.solver.record_dt, sc.solver.t_end / MAX_ROWS)
    res = simulate(sc.with_updates({"solver.record_dt": dt}), record=True)
    m = res.flat
    s = res.signals
    t = s["t"]
    if m["status"] != "ok" or len(t) < 2:
        return classify(t, np.zeros_like(t), tol, m["status"]), m
    e = np.column_stack([s["z1"] - s["x_d"], s["z2"] - s["x_d"]])
    proof: dict[str, Any] = {}
    intermittent = "intermittent" in (sc.fault_left.kind, sc.fault_right.kind)
    if "lyapunov" in res.scenario.law.tags and "V" in s and not intermittent and not C.infeasible(m):
        xd_dot = np.gradient(s["x_d"], t)
        c = sc.gains.c
        s1 = c * e[:, 0] + (s["v1"] - xd_dot)
        s2 = c * e[:, 1] + (s["v2"] - xd_dot)
        feasible = (s["sqrt_arg1"] >= 0) & (s["sqrt_arg2"] >= 0)
        proof = {"V": s["V"], "s2_sum": s1 ** 2 + s2 ** 2, "k": sc.gains.k, "feasible": feasible}
    return classify(t, e, tol, m["status"], t_from=last_event_time(sc), **proof), m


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
