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
