"""The oracle confirms real failures, on trajectories that agree, and refuses the rest."""

import pytest

from maglev import Scenario
from maglev.experiments import experiment
from verify import tolerances as T
from verify.confirm import confirm


def test_contact_from_the_papers_start_is_confirmed_on_an_agreeing_trajectory():
    sc = Scenario().with_updates({"reference.kind": "step", "reference.t_command": 0.0})
    c = confirm(sc, "stop")
    assert c["confirmed"] and c["oracle"]["status"] == "contact" and c["trajectories_agree"]
    assert c["max_gap_difference_m"] <= T.CONFIRM_GAP_M
    assert c["event_time_difference_s"] <= T.CONFIRM_EVENT_S


def test_a_converging_run_is_not_confirmed_as_a_failure():
    sc = experiment(1, 2)
    for kind in ("stop", "not-converged", "infeasible", "v-increase"):
        assert not confirm(sc, kind)["confirmed"], kind
    c = confirm(sc, "metric")
    assert c["max_gap_difference_m"] < 1e-9 and c["trajectories_agree"]


def test_a_kernel_trajectory_that_disagrees_with_the_oracle_confirms_nothing():
    # RK4 at a step near its stability limit on the paper's step command: the kernel's own
    # trajectory is wrong (the old default kernel's contact at 4 ms); the oracle's is not.
    sc = Scenario().with_updates({"reference.kind": "step", "reference.t_command": 0.0,
                                  "solver.method": "rk4", "solver.dt": 2e-3})
    c = confirm(sc, "stop")
    assert not c["trajectories_agree"] and not c["confirmed"]
    assert c["oracle"]["status"] == "contact"


# A falsifier's input (the built-in DE, seed 7, theorem1-convergence): both magnets fall open-loop
# after faults of 0.016 and 0.19 at 3.58 s and the left one hits the track at 3.788 s; at the
# default tolerances the kernel gets there 3.7e-5 s after the oracle.
_FALL = {"sides": "both", "varpi_left": 0.01612679826148693, "varpi_right": 0.1862154560240701,
         "fault_time": 3.581261325769076, "m1_scale": 0.5290449637986011, "m2_scale": 0.6122356272775726,
         "load_scale": 0.7155976933320695, "ks_scale": 8.346502938808856, "k": 38.47339659292199,
         "c": 55.282601611255096, "lam": 4076.2984634964864, "reference": "liftoff",
         "target": 0.015112137652905231, "liftoff_duration": 0.4220067376731943,
         "amplitude": 0.002678105284050069, "omega": 16.781502500218636}


def _fall():
    from verify.corpus import unit_point
    from verify.falsifiers import targets

    t = next(t for t in targets(["theorem1-convergence"]) if t.name == "theorem1-convergence")
    return t, t.space.scenario(unit_point(t.space, _FALL))


def test_a_disagreement_at_the_default_tolerances_is_compared_again_tightened():
    from verify.commands import command

    t, sc = _fall()
    c = confirm(sc, "stl", t.formula)
    first, last = c["attempts"][0], c["attempts"][-1]
    assert first["kernel_tolerance_scale"] == 1.0 and not first["trajectories_agree"]
    assert first["event_time_difference_s"] > 1e-5  # the kernel's lag at its own tolerances
    assert c["confirmed"] and last["trajectories_agree"] and c["kernel_tolerance_scale"] < 1.0
    assert c["kernel_tolerance_scale"] in T.CONFIRM_TOLERANCE_SCALES
    assert c["_scenario"] == sc.with_tolerance_scale(c["kernel_tolerance_scale"])
    assert "solver.rtol=" in command(c["_scenario"])  # the report's command carries the tolerances
    # the lag shrinks with the tolerances: the failure is the dynamics', not the integration's
    lags = [a["event_time_difference_s"] for a in c["attempts"]]
    assert lags == sorted(lags, reverse=True)


def test_no_tightened_run_agreeing_confirms_nothing_and_lists_every_attempt(monkeypatch):
    t, sc = _fall()
    monkeypatch.setattr(T, "CONFIRM_TOLERANCE_SCALES", (0.1,))  # not tight enough here
    c = confirm(sc, "stl", t.formula)
    assert not c["confirmed"] and c["oracle_shows_failure"]
    assert [a["kernel_tolerance_scale"] for a in c["attempts"]] == [1.0, 0.1]
    assert c["kernel_tolerance_scale"] == 1.0 and c["_scenario"] is sc


def test_a_tightening_past_the_tolerances_range_stops_the_attempts(monkeypatch):
    t, sc = _fall()
    monkeypatch.setattr(T, "CONFIRM_TOLERANCE_SCALES", (1e-9, 0.1))  # rtol 1e-17: refused, and the rest skipped
    c = confirm(sc, "stl", t.formula)
    assert not c["confirmed"] and [a["kernel_tolerance_scale"] for a in c["attempts"]] == [1.0]


def test_an_agreeing_or_an_oracle_passing_run_is_compared_once():
    c = confirm(Scenario().with_updates({"reference.kind": "step", "reference.t_command": 0.0}), "stop")
    assert c["confirmed"] and "attempts" not in c and c["kernel_tolerance_scale"] == 1.0
    c = confirm(experiment(1, 2), "stop")  # the oracle converges: nothing to confirm, nothing to retry
    assert not c["oracle_shows_failure"] and "attempts" not in c


def test_unknown_kind_is_refused():
    with pytest.raises(ValueError, match="kind"):
        confirm(experiment(1, 1), "wrong")


def test_the_shift_distance_forgives_a_shift_within_the_window_and_nothing_else():
    import numpy as np

    from verify.confirm import shift_distance

    tau = T.CONFIRM_SHIFT_S
    t = np.arange(0.0, 0.01, 1e-3) + 0.5e-3

    def step(at):  # a velocity reset at ``at``: 0.4 m/s, then 0
        return np.where(t < at, 0.4, 0.0)

    def sampled(f, at):
        return f(at), np.where(t - tau < at, 0.4, 0.0), np.where(t + tau < at, 0.4, 0.0)

    # the oracle's reset 0.3 tau after a sample, the kernel's 0.3 tau before it: equal-time
    # values differ by the jump, the distance is zero
    at_o, at_k = t[4] + 0.3 * tau, t[4] - 0.3 * tau
    o, om, op = sampled(step, at_o)
    k = step(at_k)
    assert np.max(np.abs(k - o)) == pytest.approx(0.4)
    assert shift_distance(k, o, om, op) == 0.0
    # the oracle's reset 2 tau after the sample, the kernel's before it: a difference
    o, om, op = sampled(step, t[4] + 2 * tau)
    assert shift_distance(k, o, om, op) == pytest.approx(0.4)
    # an offset is one, less what the trajectory moves within the window (0.1 m/s x tau)
    ramp = 0.1 * t
    assert shift_distance(ramp + 1e-6, ramp, 0.1 * (t - tau), 0.1 * (t + tau)) == pytest.approx(1e-6 - 0.1 * tau)
    assert shift_distance(ramp + 1e-6, ramp, ramp, ramp) == pytest.approx(1e-6)


def test_a_contact_reached_a_moment_apart_is_the_same_trajectory():
    """The paper's start ends in contact at ~7 m/s; the kernel's and the oracle's contact times
    differ by far less than CONFIRM_SHIFT_S, and the gap distance that decides the agreement
    then includes the oracle's state at its located contact."""
    sc = Scenario().with_updates({"reference.kind": "step", "reference.t_command": 0.0})
    c = confirm(sc, "stop")
    assert c["event_time_difference_s"] < T.CONFIRM_SHIFT_S
    assert c["max_gap_distance_m"] <= c["max_gap_difference_m"] and c["max_gap_distance_m"] <= T.CONFIRM_GAP_M
    assert c["max_velocity_distance_mps"] <= T.CONFIRM_VELOCITY_MPS
