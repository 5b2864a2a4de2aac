"""The assertion helpers decide as the claims do, and their failures carry what the suite reports."""

import contextlib
import io
import json
import math
import pickle
from unittest import mock

import pytest
from hypothesis import Phase, given, settings
from hypothesis.errors import Unsatisfiable
from hypothesis import strategies as st

from maglev.cli import main
from maglev.experiments import experiment
from maglev.simulate import simulate
from verify import checks as C
from verify import claims
from verify import tolerances as T
from verify.commands import parse_command
from verify.testing import (FEASIBLE, IN_GAP, TOLERANCES, Counterexample, assert_converges, assert_current_bounded,
                            assert_estimate_converges, assert_lyapunov_nonincreasing, assert_no_contact,
                            assume_premises, confirm_failure, default_tolerance, departures_from_paper,
                            reproduce_command, scenarios, violated_premises, UnconfirmedFailure)
from verify.testing import _assertions as A


def _cli_status(command):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(parse_command(command) + ["--json"]) == 0
    return json.loads(buf.getvalue())


# -- convergence ------------------------------------------------------------------------------


def test_a_converging_run_passes_and_returns_its_metrics(exp1_fault):
    m = assert_converges(simulate(exp1_fault, record=False))
    assert m["status"] == "ok" and C.tail_error(m) <= T.TOL_ERROR_M


def test_a_scenario_is_simulated_for_you(exp1_fault):
    assert assert_converges(exp1_fault) == simulate(exp1_fault, record=False).flat


def test_a_slow_run_passes_only_through_the_extended_horizon(slow_adaptation):
    res = simulate(slow_adaptation, record=False)
    with pytest.raises(Counterexample, match="max \\|e\\| over the last 1 s is 5.57e-05 m > 1e-06 m") as err:
        assert_converges(res, extend=False)
    assert err.value.kind == "not-converged" and err.value.confirmed is True  # the oracle is as slow
    m = assert_converges(res)
    assert m["t_event"] == pytest.approx(T.EXTENDED_FACTOR * 20.0) and C.tail_error(m) <= T.TOL_ERROR_M


def test_the_rule_is_the_claims_rule(slow_adaptation, exp1_fault):
    """_decide agrees with the claims' rule (verify/decision.py: limit_of_run, a run tends to 0
    when converged or converging) on runs decided at 1x, 4x (converged there, or still halving)
    and never."""
    from maglev.asymptotic import classify_scenario
    from verify.decision import TENDS_TO_ZERO, limit_of_run

    cases = [exp1_fault, slow_adaptation, slow_adaptation.with_updates({"gains.lam": 4.0, "fault_left.degree": 0.5}),
             experiment(2, 2, "passive", passive_gains="paper").with_updates({"solver.t_end": 20.0})]
    for sc in cases:
        m = simulate(sc, record=False).flat
        ext = None
        if C.outcome(m) == "slow":
            ext = simulate(claims._longer(sc, T.EXTENDED_FACTOR), record=False).flat
            if claims._needs_long_look(m, ext):
                ext = {**simulate(claims._longer(sc, T.LONG_FACTOR), record=False).flat, "_long": True}
        ours = A._decide(sc, m, T.TOL_ERROR_M, True)
        lim = limit_of_run(sc, m, ext, lambda s: classify_scenario(s, T.TOL_ERROR_M)[0])
        assert ours[0] == (lim["kind"] in TENDS_TO_ZERO), sc.to_dict()


def test_the_halving_rule_passes_a_run_still_decaying_at_4x(slow_adaptation):
    sc = slow_adaptation.with_updates({"gains.lam": 4.0, "fault_left.degree": 0.5})
    m = assert_converges(sc)  # 7.7e-5 m at 20 s, 3.7e-6 m at 80 s: above the tolerance, but it halved
    assert C.tail_error(m) > T.TOL_ERROR_M and m["t_event"] == pytest.approx(80.0)


def test_a_tolerance_below_the_integrators_resolution_is_not_confirmed():
    """Experiment 2's sine leaves the kernel a tail error of 1.3e-11 m, the oracle 2e-13 m: the
    rest is the kernel's integration error (rtol 1e-8). At a tolerance between the two the
    helper fails, but says the oracle does not show the failure."""
    sc = experiment(2, 2).with_updates({"solver.t_end": 20.0})
    tail = C.tail_error(simulate(sc, record=False).flat)
    with pytest.raises(UnconfirmedFailure) as err:
        assert_converges(sc, tol=tail / 10, extend=False)
    cex = err.value
    assert not isinstance(cex, Counterexample)
    assert cex.kind == "not-converged" and cex.confirmed is False
    assert cex.comparison["trajectories_agree"] and cex.comparison["oracle"]["tail_error_m"] < tail / 10
    assert "oracle: NOT confirmed: the trajectories agree" in str(cex)
    assert_converges(sc, tol=tail * 10, extend=False)


def test_the_default_tolerance_allows_for_sensor_noise(exp1_fault):
    assert default_tolerance(exp1_fault) == T.TOL_ERROR_M
    noisy = exp1_fault.with_updates({"control.rate_hz": 10000.0, "sensor.noise_std": 1e-6})
    assert default_tolerance(noisy) == T.TOL_ERROR_M + T.NOISE_SIGMAS * 1e-6


@pytest.mark.parametrize("tol", [0.0, -1e-6, math.nan, math.inf])
def test_a_bad_tolerance_is_refused(exp1_fault, tol):
    with pytest.raises(ValueError, match="tol must be a finite number > 0"):
        assert_converges(exp1_fault, tol=tol)


def test_a_stopped_run_fails_naming_the_stop_and_the_premise(paper_start):
    with pytest.raises(Counterexample, match="a magnet hit the track at t = ") as err:
        assert_converges(paper_start)
    assert err.value.kind == "stop" and err.value.confirmed is True
    assert IN_GAP in err.value.summary and FEASIBLE in err.value.summary


def test_the_printed_passive_gains_fall_onto_the_skids_which_is_not_contact():
    sc = experiment(1, 2, "passive", passive_gains="paper")
    res = simulate(sc, record=False)
    assert res.status == "drop"
    assert_no_contact(res)
    with pytest.raises(Counterexample, match="fell back onto its skids"):
        assert_converges(res, confirm=False)


def test_a_step_limited_run_is_undecided_not_a_counterexample(exp1_fault):
    sc = exp1_fault.with_updates({"solver.max_steps": 50})
    with pytest.raises(AssertionError, match="undecided: the integrator hit solver.max_steps = 50") as err:
        assert_converges(sc)
    assert not isinstance(err.value, Counterexample)


# -- premises ---------------------------------------------------------------------------------


def test_violated_premises_names_them(paper_start, infeasible_run, exp1_fault):
    assert violated_premises(paper_start) == [FEASIBLE, IN_GAP]
    assert violated_premises(infeasible_run) == [FEASIBLE]
    assert violated_premises(exp1_fault) == []
    assert FEASIBLE == claims.FEASIBLE and IN_GAP == claims.IN_GAP


def test_premises_outside_hypothesis_skip_the_test(paper_start, infeasible_run):
    with pytest.raises(pytest.skip.Exception, match="premise violated"):
        assume_premises(paper_start)
    with pytest.raises(pytest.skip.Exception, match="premise violated"):
        assert_converges(paper_start, premises=True)
    assert assume_premises(infeasible_run, feasible=False) is True
    assert assume_premises(paper_start, feasible=False, in_gap=False) is True


def test_premises_inside_hypothesis_reject_the_example(paper_start):
    @settings(max_examples=5, database=None)
    @given(st.just(paper_start))
    def prop(sc):
        assert_converges(simulate(sc, record=False), premises=True)

    with pytest.raises(Unsatisfiable):
        prop()


# -- contact, V, estimate, current ------------------------------------------------------------


def test_contact_is_reported_with_a_reproducing_command(paper_start):
    with pytest.raises(Counterexample) as err:
        assert_no_contact(simulate(paper_start, record=False))
    cex = err.value
    assert cex.kind == "stop" and cex.confirmed is True
    assert cex.comparison["oracle"]["status"] == "contact"
    assert abs(cex.comparison["event_time_difference_s"]) <= T.CONFIRM_EVENT_S
    assert cex.paper_scenario == "Experiment 1, case 1"
    assert cex.departures == {"initial.gap1": 0.02, "initial.gap2": 0.02, "reference.kind": "step",
                              "reference.t_command": 0.0, "solver.t_end": 10.0}
    doc = _cli_status(cex.command)
    assert doc["status"] == "contact" and doc["t_end_s"] == round(simulate(paper_start, record=False).flat["t_event"], 9)
    lines = str(cex).splitlines()
    assert lines[0].startswith("assert_no_contact: contact with the track at t = ")
    assert lines[1].startswith("oracle: confirmed")
    assert lines[2].startswith("departures from the paper's Experiment 1, case 1: ")
    assert lines[3] == f"reproduce: {cex.command}"


def test_a_clearance_is_checked_on_the_located_smallest_gap(exp1_fault):
    m = assert_no_contact(exp1_fault)
    gap = min(m["min_gap_m_1"], m["min_gap_m_2"])
    assert_no_contact(exp1_fault, clearance=0.9 * (gap - exp1_fault.solver.min_gap))
    with pytest.raises(Counterexample, match="smallest gap") as err:
        assert_no_contact(exp1_fault, clearance=1.1 * (gap - exp1_fault.solver.min_gap))
    assert err.value.kind == "metric" and err.value.confirmed is True


def test_v_decreases_on_the_papers_scenario_and_rises_where_the_law_is_infeasible(exp1_fault, paper_start):
    assert_lyapunov_nonincreasing(exp1_fault)
    with pytest.raises(Counterexample, match="V \\(eq 23\\) rose by") as err:
        assert_lyapunov_nonincreasing(paper_start, confirm=False)
    assert FEASIBLE in err.value.summary


def test_v_needs_a_law_with_one(exp1_fault):
    with pytest.raises(ValueError, match="law 'passive' has no Lyapunov function"):
        assert_lyapunov_nonincreasing(exp1_fault.with_updates({"controller": "passive"}))


def test_the_estimate_converges_to_m_over_varpi(exp1_fault):
    m = assert_estimate_converges(exp1_fault)
    assert m["zeta_hat_final_1"] == pytest.approx(350.0 / 0.5, rel=T.TOL_ZETA_REL)


def test_the_estimate_target_is_m_over_varpi_squared_when_the_fault_scales_the_current(exp1_fault):
    sc = exp1_fault.with_updates({"model.fault_channel": "current"})
    m = assert_estimate_converges(sc)
    assert m["zeta_hat_final_1"] == pytest.approx(350.0 / 0.25, rel=T.TOL_ZETA_REL)


def test_the_estimate_fails_with_both_values_in_the_message(exp1_fault):
    # varpi_1 = 0.3: zeta_1 = 350/0.3 kg is not a double, so zeta_hat_1 ends a few ulps from it
    # (~1e-15 relative) and a tolerance of 1e-18 fails
    sc = exp1_fault.with_updates({"fault_left.degree": 0.3})
    with pytest.raises(Counterexample, match="zeta_hat_1 = 1166.66667 kg \\(zeta_1 = 1166.66667 kg\\), .*: "
                                             "largest relative error [0-9.]+e-1[5-7] > 1e-18") as err:
        assert_estimate_converges(sc, rel_tol=1e-18, extend=False, confirm=False)
    assert err.value.kind == "metric"


def test_the_estimate_needs_a_constant_fault_and_a_law_with_an_estimate(exp1_fault):
    with pytest.raises(ValueError, match="fault_left: zeta = M/varpi is constant only"):
        assert_estimate_converges(exp1_fault.with_updates({"fault_left.kind": "intermittent"}))
    with pytest.raises(ValueError, match="has no estimate zeta_hat"):
        assert_estimate_converges(exp1_fault.with_updates({"controller": "passive"}))


def test_the_current_bound(exp1_fault):
    m = assert_current_bounded(exp1_fault, 100.0)
    i = max(m["max_current_a_1"], m["max_current_a_2"])
    with pytest.raises(Counterexample, match=f"coil current reaches {i:.6g} A > 30 A") as err:
        assert_current_bounded(exp1_fault, 30.0, confirm=False)
    assert err.value.kind == "metric"


# -- reports ----------------------------------------------------------------------------------


def test_departures_are_taken_from_the_nearest_experiment():
    assert departures_from_paper(experiment(2, 2)) == ("Experiment 2, case 2", {})
    assert departures_from_paper(experiment(1, 1).with_updates({"plant.m1": 400.0})) == (
        "Experiment 1, case 1", {"plant.m1": 400.0})
    assert departures_from_paper(experiment(1, 2, "passive", passive_gains="lmi")) == ("Experiment 1, case 2", {})


def test_the_command_reproduces_the_scenario():
    sc = experiment(2, 2).with_updates({"plant.m2": 412.25, "fault_right.kind": "ramp", "fault_right.degree": 0.3})
    doc = _cli_status(reproduce_command(sc))
    assert doc["magnets"] == simulate(sc).metrics["magnets"]


def test_a_counterexample_survives_pickling(paper_start):
    with pytest.raises(Counterexample) as err:
        assert_no_contact(paper_start)
    back = pickle.loads(pickle.dumps(err.value))
    assert str(back) == str(err.value) and back.confirmed is True and back.scenario == paper_start


def test_confirm_failure_returns_the_comparison(paper_start):
    c = confirm_failure(simulate(paper_start, record=False), "stop")
    assert c["confirmed"] and c["kernel"]["status"] == c["oracle"]["status"] == "contact"
    assert not any(k.startswith("_") for k in c)
    with pytest.raises(ValueError, match="kind must be one of"):
        confirm_failure(paper_start, "nonsense")


def test_tolerances_are_the_suites_and_read_only():
    assert dict(TOLERANCES) == T.as_dict()
    with pytest.raises(TypeError):
        TOLERANCES["TOL_ERROR_M"] = 1.0


def test_inside_hypothesis_the_oracle_runs_once_on_the_minimal_example():
    """While hypothesis searches and shrinks, failures are raised unconfirmed; the oracle runs
    on its final replay only, and that is the failure the test reports."""
    calls = []
    real = A.confirm

    def counting(sc, kind, **kwargs):
        calls.append(sc)
        return real(sc, kind, **kwargs)

    @settings(max_examples=10, database=None, phases=[p for p in Phase if p != Phase.explain])
    @given(sc=scenarios("global"))
    def prop(sc):
        assert_no_contact(simulate(sc, record=False))

    with mock.patch.object(A, "confirm", counting):
        with pytest.raises(Counterexample) as err:
            prop()
    assert len(calls) == 1 and err.value.confirmed is True and err.value.scenario == calls[0]


def test_a_bad_argument_is_refused():
    with pytest.raises(TypeError, match="expected a maglev SimulationResult or Scenario"):
        assert_converges({"status": "ok"})
