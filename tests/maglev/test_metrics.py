"""Metrics that are extrema over time do not depend on where the steps fall.

Two independent checks, over the paper's scenarios and violent transients (random points of
the verify spaces, where steps are tiny in one place and seconds long in another):

1. the same scenario at the default tolerances and at rtol 1e-11 (a different, much finer step
   sequence) gives extrema that differ by no more than the underlying quantity differs along the
   two trajectories (plus the observer's stated floor);
2. the kernel's metrics agree with the same quantities recomputed from the same trajectory
   recorded every 0.1 ms: located maxima are at least the sampled ones, and close to them.
"""

import math

import numpy as np
import pytest

from maglev import Scenario, simulate
from maglev.experiments import experiment, hold_scenario


def _global_points():
    from verify.space import GLOBAL, THEOREM

    pts = [GLOBAL.scenario(u) for u in GLOBAL.sample(6, 11)]
    pts += [THEOREM.scenario(u) for u in THEOREM.sample(4, 12)]
    return pts


CASES = [experiment(1, 2), experiment(2, 2), hold_scenario(), experiment(1, 2).with_updates({"model.plant": "full"}),
         Scenario().with_updates({"reference.kind": "step", "reference.t_command": 0.0})] + _global_points()

#: The observer's own sampling floor, per metric (absolute, relative): what a located extremum
#: may miss beyond the trajectory's accuracy. Extrema approached at rates below the floor of
#: maglev.layout.RATE_FLOOR_FACTOR * atol.velocity are not located (a few 1e-12 m measured); the
#: maxima of law outputs are refined parabolically, exact only where the output is smooth.
FLOOR = {
    "min_gap_m": (2e-10, 0.0),
    "max_gap_m": (2e-10, 0.0),
    "max_current_a": (1e-6, 1e-6),
    "min_sqrt_arg": (1e-6, 1e-6),
    "peak_error_pct_after_fault": (1e-6, 1e-8),
}
#: metric -> the recorded signal it is an extremum of, and the sign (max +1, min -1)
SIGNAL = {"min_gap_m": ("gap", -1), "max_gap_m": ("gap", 1), "max_current_a": ("i_act", 1),
          "min_sqrt_arg": ("sqrt_arg", -1)}


@pytest.mark.parametrize("i", range(len(CASES)))
def test_metrics_differ_between_step_sequences_only_as_the_trajectories_do(i):
    """At the default tolerances and at rtol 1e-11 the steps fall elsewhere (and in violent
    transients the trajectories differ by up to ~1e-8 m): an extremum may differ by no more than
    the quantity itself differs along the two trajectories, plus the observer's floor."""
    sc = CASES[i].with_updates({"solver.record_dt": 1e-4})
    a = simulate(sc)
    b = simulate(sc.with_updates({"solver.rtol": 1e-11}))
    assert a.status == b.status
    n = min(len(a.signals["t"]), len(b.signals["t"]))
    for j, (ma, mb) in enumerate(zip(a.metrics["magnets"], b.metrics["magnets"]), start=1):
        for key, (sig, _) in SIGNAL.items():
            if key not in ma or ma[key] is None:
                continue
            da = np.abs(a.signals[f"{sig}{j}"][:n] - b.signals[f"{sig}{j}"][:n])
            fa, fr = FLOOR[key]
            bound = 1.5 * float(np.max(da)) + 2 * (fa + fr * abs(ma[key]))
            assert abs(ma[key] - mb[key]) <= bound, f"case {i} magnet {j} {key}: {ma[key]} vs {mb[key]} (bound {bound:.3g})"
        if ma["peak_error_pct_after_fault"] is not None:
            t = a.signals["t"][:n]
            w = t >= sc.first_fault_time
            ea = 100 * np.abs(a.signals[f"z{j}"][:n] - a.signals["x_d"][:n]) / a.signals["x_d"][:n]
            eb = 100 * np.abs(b.signals[f"z{j}"][:n] - b.signals["x_d"][:n]) / b.signals["x_d"][:n]
            fa, fr = FLOOR["peak_error_pct_after_fault"]
            bound = 1.5 * float(np.max(np.abs(ea[w] - eb[w]))) + 2 * (fa + fr * ma["peak_error_pct_after_fault"])
            assert abs(ma["peak_error_pct_after_fault"] - mb["peak_error_pct_after_fault"]) <= bound
    va, vb = a.metrics["v_max_increase"], b.metrics["v_max_increase"]
    if va is not None:
        thr = max(1e-9, 10 * (a.metrics["v_rise_resolution"] or 0.0))
        assert (va <= thr) == (vb <= thr), f"case {i}: V rise {va} vs {vb}"


@pytest.mark.parametrize("i", range(len(CASES)))
def test_located_metrics_bracket_the_finely_sampled_ones(i):
    sc = CASES[i]
    res = simulate(sc.with_updates({"solver.record_dt": 1e-4}))
    s, m = res.signals, res.metrics
    for j, mg in ((1, m["magnets"][0]), (2, m["magnets"][1])):
        gap = s[f"gap{j}"]
        assert mg["min_gap_m"] <= np.min(gap) + FLOOR["min_gap_m"][0]
        assert mg["min_gap_m"] >= np.min(gap) - 1e-7  # a located minimum, not far below the curve
        assert mg["max_gap_m"] >= np.max(gap) - FLOOR["max_gap_m"][0]
        imax = np.max(s[f"i_act{j}"])
        assert mg["max_current_a"] >= imax - FLOOR["max_current_a"][0] - FLOOR["max_current_a"][1] * imax
        tf = sc.first_fault_time
        if tf is not None and mg["peak_error_pct_after_fault"] is not None:
            w = s["t"] >= tf
            e = 100 * np.abs(s[f"z{j}"][w] - s["x_d"][w]) / s["x_d"][w]
            assert mg["peak_error_pct_after_fault"] >= np.max(e) - FLOOR["peak_error_pct_after_fault"][0]
            assert mg["peak_error_pct_after_fault"] <= np.max(e) + 1e-3 * max(np.max(e), 1e-6)
        if "min_sqrt_arg" in mg and mg["min_sqrt_arg"] is not None:
            amin = np.min(s[f"sqrt_arg{j}"])
            assert mg["min_sqrt_arg"] <= amin + FLOOR["min_sqrt_arg"][0] + FLOOR["min_sqrt_arg"][1] * abs(amin)
    # V never rises between samples by more than the kernel says it rose (within its resolution)
    V = s["V"]
    if np.isfinite(V).any() and m["v_max_increase"] is not None:
        seg = np.r_[True, (np.diff(s["varpi1"]) != 0) | (np.diff(s["varpi2"]) != 0)]
        rise, run_min = 0.0, math.inf
        for k in range(len(V)):
            if seg[k] or not math.isfinite(run_min):
                run_min = V[k]
                continue
            rise = max(rise, V[k] - run_min)
            run_min = min(run_min, V[k])
        assert rise <= m["v_max_increase"] + 10 * (m["v_rise_resolution"] or 0.0) + 1e-15


@pytest.mark.parametrize("i", range(len(CASES)))
def test_metrics_do_not_depend_on_the_observation_density(i):
    """The same trajectory observed every solver.observe_dt (default) and every 5 ms: the
    observations do not change the steps, so the metrics may differ only by what the observer
    cannot locate: an extremum approached at a rate below its floor (10 x atol.velocity) moves
    by at most floor x observe_dt between two observations."""
    sc = CASES[i]
    a = simulate(sc, record=False)
    b = simulate(sc.with_updates({"solver.observe_dt": 0.005}), record=False)
    assert a.status == b.status and a.flat["steps"] == b.flat["steps"]
    slack_m = 10 * sc.atol.velocity * sc.solver.observe_dt
    for j in (1, 2):
        for key in ("min_gap_m", "max_gap_m", "tail_error_m", "peak_error_m_after_fault"):
            x, y = a.flat[f"{key}_{j}"], b.flat[f"{key}_{j}"]
            if math.isnan(x) and math.isnan(y):
                continue
            assert abs(x - y) <= slack_m, f"case {i} {key}_{j}: {x} vs {y}"
        x, y = a.flat[f"peak_error_pct_after_fault_{j}"], b.flat[f"peak_error_pct_after_fault_{j}"]
        if not (math.isnan(x) and math.isnan(y)):
            assert abs(x - y) <= 100 * slack_m / sc.reference.target * 1.01, f"case {i} magnet {j}"
        for key, (fa, fr) in (("max_current_a", FLOOR["max_current_a"]),):
            x, y = a.flat[f"{key}_{j}"], b.flat[f"{key}_{j}"]
            assert abs(x - y) <= 2 * (fa + fr * abs(x)), f"case {i} {key}_{j}: {x} vs {y}"
    va, vb = a.flat["v_max_increase"], b.flat["v_max_increase"]
    if not math.isnan(va):
        thr = max(1e-9, 10 * a.flat["v_rise_resolution"])
        assert (va <= thr) == (vb <= thr), f"case {i}: V rise {va} vs {vb}"
