"""The asymptotic classifier on analytic trajectories whose class and numbers are known.

Each case states the class and a number only the trajectory's shape can give (a rate, a period,
an amplitude, an offset): ``test_every_case_fails_a_horizon_only_classifier`` runs the same
checks against the rule the classifier replaced (|e| at the horizon against the tolerance) and
requires each to fail there, whatever class that rule gives a run above the tolerance.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from maglev.asymptotic import CLASSES, classify, horizon_only, lyapunov_evidence, residual_shape

TOL = 1e-6
T = np.linspace(0.0, 20.0, 20001)
T_LONG = np.linspace(0.0, 200.0, 20001)  # for the very slow decay: 0.01/s is a 100-s time constant


def _decay(rate, e0=1e-3, t=T):
    return e0 * np.exp(-rate * t)


def _check_decay(rate, final_class):
    def check(c):
        assert c.kind == final_class
        assert c.rate_per_s == pytest.approx(rate, rel=0.05)
        if final_class == "converging":  # extrapolated time: e0 exp(-r t) = tol
            assert c.time_to_tolerance_s == pytest.approx(math.log(1e-3 / TOL) / rate, rel=0.1)
    return check


def _check_periodic(amp, period):
    def check(c):
        assert c.kind == "persistent" and c.residual == "periodic"
        assert c.amplitude_m == pytest.approx(amp, rel=0.02) and c.period_s == pytest.approx(period, rel=0.02)
    return check


def _check_offset(value):
    def check(c):
        assert c.kind == "persistent" and c.residual == "offset"
        assert c.offset_m == pytest.approx(value, rel=0.02)
    return check


def _check_diverging(c):
    assert c.kind == "diverging" and c.rate_per_s < 0


CASES = {
    # exponential decays from fast to very slow: converged once below the tolerance, else converging
    # at the measured rate, with the time the decay reaches the tolerance
    "fast decay (5/s)": (lambda: _decay(5.0), _check_decay(5.0, "converged")),
    "decay 0.5/s": (lambda: _decay(0.5), _check_decay(0.5, "converged")),
    "slow decay (0.1/s)": (lambda: _decay(0.1), _check_decay(0.1, "converging")),
    "very slow decay (0.01/s)": (lambda: _decay(0.01, t=T_LONG), _check_decay(0.01, "converging")),
    "decay then a residual": (lambda: 2e-6 * np.sin(2 * math.pi * T / 0.33) + _decay(2.0), _check_periodic(2e-6, 0.33)),
    "damped oscillation": (lambda: 1e-3 * np.exp(-0.15 * T) * np.cos(2.0 * T), _check_decay(0.15, "converging")),
    "pure limit cycle": (lambda: 2e-4 * np.sin(2 * math.pi * T / 0.33), _check_periodic(2e-4, 0.33)),
    "offset that stays": (lambda: 3e-4 + 0 * T, _check_offset(3e-4)),
    "offset with ripple": (lambda: 3e-4 + 2e-5 * np.sin(7 * T), _check_offset(3e-4)),
    "slow ramp away": (lambda: 1e-6 + 2e-5 * T, _check_diverging),
}


@pytest.mark.parametrize("name", list(CASES))
def test_the_classifier_names_each_analytic_trajectory(name):
    make, check = CASES[name]
    e = make()
    check(classify(T_LONG if len(e) == len(T_LONG) and "very slow" in name else T, e, TOL))


@pytest.mark.parametrize("name", list(CASES))
def test_every_case_fails_a_horizon_only_classifier(name):
    make, check = CASES[name]
    e = make()
    t = T_LONG if "very slow" in name else T
    for not_converged in CLASSES:
        with pytest.raises(AssertionError):
            check(horizon_only(t, e, TOL, not_converged))


def _lyapunov_run(decay_of_v, rise=0.0):
    """A design-model-like record: s = s0 exp(-a t), V = s²/2 + W exp(-b t) (the estimate's
    share), so that dV/dt <= -k s² for k = a (eq 25 with slack in the estimate's term)."""
    a = 0.02
    s = 1e-3 * np.exp(-a * T)
    V = 0.5 * s ** 2 + 1e-6 * np.exp(-decay_of_v * T)
    if rise:
        V = V + rise * np.clip(T - 10.0, 0.0, None)
    return s, V, a


def test_a_falling_v_with_bounded_s2_integral_is_converging_though_the_envelope_is_flat():
    s, V, a = _lyapunov_run(0.05)
    e = s / 500.0 + 2e-6 * np.cos(3 * T) * np.exp(-0.01 * T)  # envelope falls by less than 2 over 20 s
    assert classify(T, e, TOL).kind in ("persistent", "undecided")  # the envelope alone cannot tell
    c = classify(T, e, TOL, V=V, s2_sum=s ** 2, k=a)
    assert c.kind == "converging" and c.lyapunov["supports_convergence"]
    assert c.lyapunov["s2_integral"] <= c.lyapunov["v_start"]


def test_v_that_rises_or_an_infeasible_law_is_no_evidence():
    s, V, a = _lyapunov_run(0.05, rise=1e-6)
    ev = lyapunov_evidence(T, V, s ** 2, a)
    assert not ev["non_increasing"] and not ev["supports_convergence"]
    s, V, a = _lyapunov_run(0.05)
    feasible = T < 15.0
    assert not lyapunov_evidence(T, V, s ** 2, a, feasible)["supports_convergence"]
    assert lyapunov_evidence(T, V, s ** 2, a)["supports_convergence"]


def test_an_s2_integral_above_v0_is_no_evidence():
    s, V, a = _lyapunov_run(0.05)
    assert not lyapunov_evidence(T, V, s ** 2, 10 * a / 0.01)["integral_bounded"]


@pytest.mark.parametrize("status,kind,premise", [("contact", "stopped", "track"), ("drop", "stopped", "skids"),
                                                 ("no-liftoff", "stopped", "lifts off"),
                                                 ("diverged", "diverging", None), ("step-limit", "undecided", None)])
def test_a_run_that_ended_is_classified_by_its_status_with_the_premise_it_violates(status, kind, premise):
    c = classify(T, _decay(0.5), TOL, status)
    assert c.kind == kind
    assert (premise is None and c.premise is None) or premise in c.premise


def test_only_the_segment_after_the_last_event_is_judged():
    e = np.where(T < 14.0, 1e-3, 1e-3 * np.exp(-0.3 * (T - 14.0)))  # flat until an event at 14 s, then a decay
    assert classify(T, e, TOL).rate_per_s < 0.9 * 0.3  # the flat part before the event drags the fit
    c = classify(T, e, TOL, t_from=14.0)
    assert c.kind == "converging" and c.rate_per_s == pytest.approx(0.3, rel=0.05)


def test_residual_shape_of_a_sine_about_an_offset():
    r = residual_shape(T, 1e-4 + 5e-4 * np.sin(T))
    assert r["residual"] == "periodic" and r["period_s"] == pytest.approx(2 * math.pi, rel=0.01)
    assert r["amplitude_m"] == pytest.approx(5e-4, rel=0.01) and r["offset_m"] == pytest.approx(1e-4, abs=2e-5)


def test_an_unknown_class_is_refused():
    from maglev.asymptotic import Classification

    with pytest.raises(ValueError, match="kind"):
        Classification("slow", "")


def test_on_the_kernel_a_fast_sine_on_the_full_model_keeps_a_periodic_residual():
    """The full-model counterexample's kind of run: a 19-rad/s target the coil loop cannot follow
    exactly leaves a residual of the reference's period (2 pi / omega), however long the run
    (here ~5e-7 m without a fault: judged against a tolerance below it)."""
    from maglev.asymptotic import classify_scenario
    from maglev.experiments import experiment

    omega = 18.94623234165867
    sc = experiment(2, 2).with_updates({"model.plant": "full", "reference.omega": omega, "solver.t_end": 40.0,
                                        "fault_left.kind": "none"})
    c, m = classify_scenario(sc, 1e-8)
    assert m["status"] == "ok"
    assert c.kind == "persistent" and c.residual == "periodic", c.reason
    assert c.period_s == pytest.approx(2 * math.pi / omega, rel=0.02)


def test_on_the_kernel_the_papers_fault_case_converges_with_the_proofs_signals_clean():
    from maglev.asymptotic import classify_scenario, windup
    from maglev.experiments import experiment

    c, m = classify_scenario(experiment(1, 2), TOL)
    assert c.kind == "converged", c.reason
    w = windup(experiment(1, 2))
    assert w[1]["zeta_hat_end_kg"] == pytest.approx(700.0, rel=1e-3) and w[1]["zeta_kg"] == pytest.approx(700.0)


def test_v_is_read_after_the_jump_at_the_event():
    """At a fault V jumps (zeta = M/varpi changes with varpi): the evidence starts after it."""
    s, V, a = _lyapunov_run(0.05)
    V = np.where(T <= 10.0, 1e-21, V)  # V up to the fault event at 10 s (its sample included): the estimate was right
    e = s / 500.0 + 2e-6 * np.cos(3 * T) * np.exp(-0.01 * T)
    assert classify(T, e, TOL, t_from=10.0, V=V, s2_sum=s ** 2, k=a).kind != "converging"
    c = classify(T, e, TOL, t_from=10.0, V=V, s2_sum=s ** 2, k=a, lyapunov_from=10.002)
    assert c.kind == "converging" and c.lyapunov["supports_convergence"]
