"""The agreement harness (verify/agreement.py) on a small sample: the kernel against the oracle
over random points of every verify space, every built-in study spec and the realistic preset.
The target is 100 % agreement; ``maglev-ftc bench`` runs a larger sample."""

import math

import pytest

from maglev import Scenario
from maglev.experiments import experiment
from maglev.presets import REALISTIC
from verify import agreement as A


@pytest.fixture(scope="module")
def rows():
    pts = A.points(n_space=2, n_study=1, n_realistic=1, seed=7, max_samples=2000, max_t_end=0.5)
    assert {p.source for p in pts} == set(A.SOURCES)
    return A.run(pts, n_jobs=2)


#: The disagreements this sample shows, each with what was measured. Equality is asserted: a
#: new one fails the test, and so does one that goes away (then delete it here).
KNOWN = {
    # Lift-off from the skids under a noisy 10-kHz current (full model, derivative velocity, one
    # sample of delay); both runs drop at 0.18 s, gaps 1.1e-5 m apart. A graze below the
    # position tolerance: at t = 9.4 ms magnet 2 turns back 1.7e-10 m short of its skids at the
    # default tolerances (atol.position 1e-10 m), 1.3e-13 m short at a hundredth of every
    # tolerance, and the derivative sensor (gain 1/T_s) with the unstable magnet grows the
    # difference. Every tolerance x 0.1 / 0.01 / 0.001: 1.0e-5 / 1.3e-8 / 1.0e-8 m from the
    # oracle, which agrees with itself to 1.1e-10 m (measured 2026-12-14; an earlier note called
    # it the skid law's kink stepped over, from runs that had scaled rtol alone). Its
    # velocities differ by 1e-3 m/s by the drop, for the same reason.
    "study:fault-gain-map-realistic#0": ["gap within CONFIRM_GAP_M", "velocity within CONFIRM_VELOCITY_MPS"],
    # A step command from a 6-mm initial error with a wound-up zeta_hat (350 -> 1.7e5 kg in
    # 30 ms, at rates near 2e5 kg/s): zeta_hat1 is off by 3.3e-5 of itself at t = 4 ms (0.024
    # kg) while the gaps agree to 2e-8 m. Not a defect of the integration but its conditioning:
    # the adaptation integrates position errors the default tolerances admit (atol.position
    # 1e-10 m) with a huge gain; scaling every tolerance by 0.1 / 0.01 / 0.001 scales the
    # difference to 3.4e-6 / 5.3e-8 / 3.4e-9 (oracles LSODA and Radau agree to 1e-9). Tsit5
    # alone shows the same; Rodas4 alone 1.5e-7.
    "space:global#1": ["zeta_hat within CONFIRM_ZETA_REL"],
}


def test_the_kernel_agrees_with_the_oracle_everywhere_sampled(rows):
    s = A.summarize(rows)
    assert not s["errors"], s["errors"]
    al = s["by_source"]["all"]
    assert al["points"] == len(rows) >= 17
    for crit in ("status", "event time", "convergence class", "feasibility"):
        assert al[crit]["agree"] == al[crit]["compared"], (crit, s["disagreements"])
    assert {d["label"]: d["criteria"] for d in s["disagreements"]} == KNOWN, s["disagreements"]
    # each is the kernel's: the oracle at a tenth of its rtol agrees with itself there
    assert not any(d["ill_conditioned"] for d in s["disagreements"]), s["disagreements"]


def _known_points():
    return {p.label: p for p in A.points(n_space=2, n_study=1, n_realistic=1, seed=7, max_samples=2000, max_t_end=0.5)
            if p.label in KNOWN}


#: The wound-up point's disagreement is its zeta_hat winding up, in its first 30 ms (see KNOWN);
#: the oracle compares its first 50 ms in 0.1 s, its whole 0.5 s in ~20 s (most of it after 0.25 s).
WOUND_WINDOW_S = 0.05


def test_the_known_disagreements_are_the_tolerances_and_go_with_them():
    """Each KNOWN point agrees with the oracle once every tolerance is tightened: the kernel is
    as accurate as its tolerances there, and no integration defect hides behind the list. The
    wound-up point over the window where it disagrees (which it still does there at the default
    tolerances, by 3.3e-5 as over its whole horizon); that horizon: the slow twin below."""
    from verify import tolerances as T
    from verify.confirm import compare

    pts = _known_points()
    graze = compare(pts["study:fault-gain-map-realistic#0"].scenario.with_tolerance_scale(0.01))
    assert graze["max_gap_distance_m"] < 1e-7 and graze["event_time_difference_s"] < 1e-5, graze["max_gap_distance_m"]
    window = pts["space:global#1"].scenario.with_updates({"solver.t_end": WOUND_WINDOW_S, "solver.tail_window": 0.01})
    assert compare(window)["max_zeta_relative_difference"] > T.CONFIRM_ZETA_REL  # the disagreement is in the window
    wound = compare(window.with_tolerance_scale(0.001))
    assert wound["max_zeta_relative_difference"] < 1e-7, wound["max_zeta_relative_difference"]


@pytest.mark.slow
def test_the_wound_up_disagreement_goes_with_the_tolerances_over_its_whole_horizon():
    """~20 s of oracle."""
    from verify.confirm import compare

    wound = compare(_known_points()["space:global#1"].scenario.with_tolerance_scale(0.001))
    assert wound["max_zeta_relative_difference"] < 1e-7, wound["max_zeta_relative_difference"]


def test_every_disagreement_would_be_reported_with_its_command():
    good = {"label": "x", "source": "space", "name": "n", "command": "maglev-ftc simulate", "status_agrees": True,
            "event_time_agrees": True, "class_compared": True, "class_agrees": True, "feasibility_compared": True,
            "feasibility_agrees": True, "gap_agrees": True, "max_gap_difference_m": 1e-11, "wall_s": 0.1,
            "max_gap_distance_m": 1e-11, "max_velocity_distance_mps": 1e-9,
            "kernel_status": "ok", "oracle_status": "ok", "kernel_tail_error_m": 1e-9, "oracle_tail_error_m": 1e-9,
            "event_time_difference_s": math.nan, "max_velocity_difference_mps": 1e-9, "velocity_agrees": True,
            "max_zeta_relative_difference": 1e-9, "zeta_compared": True, "zeta_agrees": True}
    bad = {**good, "label": "y", "status_agrees": False, "oracle_status": "contact", "max_gap_difference_m": 1e-3,
           "max_gap_distance_m": 1e-3, "gap_agrees": False, "ill_conditioned": True,
           "oracle_self_check": {"failed": ["gap_agrees"], "rtol": 1e-12}}
    slow = {**good, "label": "z", "max_zeta_relative_difference": 1e-4, "zeta_agrees": False}
    s = A.summarize([good, bad, slow])
    assert s["by_source"]["all"]["status"] == {"compared": 3, "agree": 2, "pct": 100.0 * 2 / 3}
    assert [d["label"] for d in s["disagreements"]] == ["y", "z"]
    assert s["disagreements"][0]["criteria"] == ["status", "gap within CONFIRM_GAP_M"]
    # a trajectory whose gaps agree but whose adaptive estimate does not is reported too
    assert s["disagreements"][1]["criteria"] == ["zeta_hat within CONFIRM_ZETA_REL"]
    assert s["by_source"]["all"]["max_zeta_relative_difference"] == 1e-4
    assert s["worst_gap"][0]["label"] == "y"
    # ... and whether the oracle's own re-run disagrees with it as well
    assert [d["ill_conditioned"] for d in s["disagreements"]] == [True, False] and s["ill_conditioned"] == 1


def test_compression_keeps_the_events_in_order_within_the_sample_budget():
    sc = experiment(1, 2).with_updates(REALISTIC)  # 10 kHz over 15 s
    short, cut = A.compress(sc, max_samples=3000)
    assert cut and short.solver.t_end == pytest.approx(0.3)
    r = short.reference
    assert r.t_command <= 0.03 + 1e-12 and r.t_command + r.liftoff_duration <= short.fault_left.time
    assert short.fault_left.time < short.solver.t_end and short.fault_left.degree == sc.fault_left.degree
    same, cut = A.compress(Scenario(), max_samples=10)  # continuous control: no sample budget
    assert same == Scenario() and not cut
    short, cut = A.compress(experiment(1, 2), max_t_end=1.0)  # continuous control, 15 s
    assert cut and short.solver.t_end == 1.0 and short.fault_left.time == 0.5
    assert short.solver.tail_window <= 0.2


@pytest.mark.slow
def test_the_kernel_agrees_with_the_oracle_at_the_default_horizon():
    """The default sample at the default 2-s horizon cap: ~10 min. Statuses, event times,
    convergence classes and feasibility must all agree (gap differences: see KNOWN)."""
    rows = A.run(A.points(n_space=2, n_study=1, n_realistic=1, seed=2026), n_jobs=2)
    s = A.summarize(rows)
    assert not s["errors"], s["errors"]
    al = s["by_source"]["all"]
    for crit in ("status", "event time", "convergence class", "feasibility"):
        assert al[crit]["agree"] == al[crit]["compared"], (crit, s["disagreements"])
