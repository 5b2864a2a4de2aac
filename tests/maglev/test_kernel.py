"""The compiled closed loop: against the scipy oracle, against itself in a batch, events,
statuses, budgets, breakpoints at their nominal times."""

import math

import numpy as np
import pytest

from maglev import Scenario, pack, simulate, simulate_batch
from maglev.experiments import experiment, hold_scenario
from maglev.oracle import oracle
from maglev.simulate import holding_current_a, kernel, metric_names, signal_names

PAPER_SCENARIOS = {
    "exp1-case1": experiment(1, 1),
    "exp1-case2": experiment(1, 2),
    "exp2-case1": experiment(2, 1),
    "exp2-case2": experiment(2, 2),
    "exp1-case2-passive-lmi": experiment(1, 2, "passive", passive_gains="lmi"),
    "exp1-case2-full": experiment(1, 2).with_updates({"model.plant": "full"}),
    "hold": hold_scenario(),
}


def gap_difference(sc, res=None, **oracle_kw):
    res = res or simulate(sc)
    o = oracle(sc, res.signals["t"], **oracle_kw)
    g1, g2 = o.gaps(sc)
    n = len(o.t)
    return res, o, max(np.max(np.abs(g1 - res.signals["gap1"][:n])), np.max(np.abs(g2 - res.signals["gap2"][:n])))


@pytest.mark.parametrize("name", sorted(PAPER_SCENARIOS))
def test_the_kernel_agrees_with_the_oracle_to_1e_9_m_on_the_papers_scenarios(name):
    res, o, diff = gap_difference(PAPER_SCENARIOS[name])
    assert res.status == o.status == "ok"
    assert res.error_controlled
    assert diff <= 1e-9, f"{name}: gaps differ from the oracle by {diff:.3g} m"


def test_the_comparison_fails_at_a_loose_tolerance():
    sc = experiment(1, 2).with_updates({"solver.rtol": 1e-4, "solver.atol.position": 1e-6,
                                        "solver.atol.velocity": 1e-4, "solver.atol.zeta": 1e-2})
    _, _, diff = gap_difference(sc)
    assert diff > 1e-9


def test_the_papers_own_start_with_a_step_hits_the_track_when_the_oracle_says():
    # The fixed-step kernel put this contact at 4 ms; LSODA and a 1e-5 s step agree on 17.06 ms.
    sc = Scenario().with_updates({"reference.kind": "step", "reference.t_command": 0.0})
    res, o, diff = gap_difference(sc)
    assert res.status == o.status == "contact"
    assert res.metrics["t_end_s"] == pytest.approx(0.0170555, abs=1e-6)
    assert abs(res.metrics["t_end_s"] - o.t_end) < 1e-7
    assert diff < 1e-6


def _variants():
    base = experiment(1, 2)
    return [
        base,
        experiment(2, 2, "passive", passive_gains="lmi"),
        base.with_updates({"model.plant": "full", "limits.u_max": 2000.0}),
        base.with_updates({"control.rate_hz": 5000.0, "sensor.noise_std": 1e-6, "sensor.velocity": "derivative",
                           "control.delay_steps": 1, "seed": 7, "solver.t_end": 6.0}),
        base.with_updates({"track.roughness": 1e-7, "seed": 3, "model.target": "gap", "solver.t_end": 6.0}),
        base.with_updates({"reference.kind": "step"}),
        base.with_updates({"fault_right.kind": "intermittent", "fault_right.degree": 0.3}),
        base.with_updates({"solver.method": "rk4"}),
    ]


def test_a_single_run_equals_its_twin_inside_a_batch_for_any_thread_count():
    scs = _variants()
    one = simulate_batch(scs, n_threads=1)
    two = simulate_batch(scs, n_threads=2)
    for i, sc in enumerate(scs):
        single = simulate(sc, record=False).flat
        for key in metric_names(sc.law):
            a, b, c = single[key], one[i][key], two[i][key]
            assert (a == b == c) or (a != a and b != b and c != c), f"variant {i}: {key} {a} {b} {c}"


def test_contact_is_located_and_no_gap_below_the_threshold_is_reported():
    sc = Scenario().with_updates({"reference.kind": "step", "reference.t_command": 0.0})
    res = simulate(sc)
    left = res.metrics["magnets"][0]
    assert res.status == "contact"
    gmin = min(left["min_gap_m"], res.metrics["magnets"][1]["min_gap_m"])
    assert sc.solver.min_gap <= gmin < sc.solver.min_gap + 1e-9
    assert np.min(res.signals["gap1"]) >= sc.solver.min_gap
    assert res.signals["t"][-1] == res.flat["t_event"]  # the last row is the located event,
    assert res.metrics["t_end_s"] == round(res.flat["t_event"], 9)  # reported to the observer's 1 ns
    assert left["tail_error_m"] is None  # undefined for a run that stopped


def test_a_graze_of_the_contact_threshold_inside_one_step_ends_the_run():
    """A global-space point (a hostile look at the deep profile's samples): the left gap touches
    min_gap and turns back within one step. Judged by signs at step ends, the run ended "ok"
    after 10 s with a min gap of 0.4994 mm; the oracle finds contact at 16.38 ms."""
    sc = Scenario().with_updates({
        "reference.kind": "step", "reference.t_command": 0.0, "solver.t_end": 10.0,
        "initial.gap1": 0.016291595079936088, "initial.gap2": 0.003011308387853205,
        "initial.velocity1": -0.003937163576483715, "initial.velocity2": -0.13697602041065693,
        "reference.target": 0.01416557289659977})
    res, o, diff = gap_difference(sc)
    assert res.status == o.status == "contact"
    assert abs(res.flat["t_event"] - o.t_end) < 1e-6 and diff < 1e-6
    assert min(res.flat["min_gap_m_1"], res.flat["min_gap_m_2"]) >= sc.solver.min_gap


def test_a_touch_of_the_skids_inside_one_step_is_a_landing():
    """Sample 63 of the sample-rate study (215-Hz control, lambda = 400): both magnets went
    0.44 um through their skids within one step, unseen, and fell to the track 0.022 s before
    the oracle's contact. Now they land there (no gap above rest_gap) and the contact is the
    oracle's."""
    sc = experiment(1, 2).with_updates({
        "fault_left.time": 5.0, "seed": 4104565891865490645, "control.rate_hz": 215.44346900318845,
        "gains.lam": 400.0})
    res = simulate(sc, record=False)
    assert res.status == "contact"
    assert max(res.flat["max_gap_m_1"], res.flat["max_gap_m_2"]) <= sc.plant.rest_gap
    o = oracle(sc, np.array([0.0]))
    assert o.status == "contact" and abs(res.flat["t_event"] - o.t_end) < 1e-4


def test_the_papers_kf_in_si_drops_the_magnets_back_onto_their_skids():
    res = simulate(experiment(1, 1, "passive", passive_gains="paper"))
    assert res.status == "drop" and res.metrics["lifted_off"] == [True, True]
    assert max(m["max_gap_m"] for m in res.metrics["magnets"]) <= res.scenario.plant.rest_gap + 1e-12


def test_a_non_finite_state_is_a_status_not_an_exception():
    sc = Scenario()
    pk = pack(sc)
    pk.P["v01"] = math.nan
    M = np.zeros((1, len(metric_names(pk.law))))
    kernel(sc).run(pk.P, pk.L, np.zeros((0, len(signal_names(pk.law)))), M, 0, 1)
    from maglev.simulate import STATUS_NAMES

    assert STATUS_NAMES[int(M[0, 0])] == "diverged"


def test_a_magnet_that_cannot_lift_says_so():
    res = simulate(Scenario().with_updates({"limits.i_max": 30.0}))  # 37 A are needed at 20 mm
    assert res.status == "no-liftoff" and res.metrics["lifted_off"] == [False, False]
    assert res.metrics["magnets"][0]["max_gap_m"] <= 0.02 + 1e-15
    assert res.metrics["magnets"][0]["reach_time_s"] is None


def test_a_run_over_its_step_budget_ends_with_step_limit_and_what_it_has():
    res = simulate(experiment(1, 2).with_updates({"solver.max_steps": 60}), record=False)
    assert res.status == "step-limit"
    assert 0.0 < res.metrics["t_end_s"] < 15.0
    assert res.metrics["solver"]["steps"] + res.metrics["solver"]["rejected_steps"] == 60


def test_liftoff_metrics():
    sc = experiment(1, 1)
    m = simulate(sc).metrics
    left = m["magnets"][0]
    assert m["status"] == "ok" and m["assumption1_held"]
    assert left["peak_error_pct_after_fault"] is None  # no fault
    assert left["settling_time_after_fault_s"] is None
    # The quintic reaches the 2 % band before it ends at 0.4 s, and the law follows it.
    assert 0.3 < left["reach_time_s"] < 0.4
    assert left["overshoot_pct"] < 1e-6
    hold20 = holding_current_a(0.02, 350.0, 2100.0, 0.004, 9.8)  # 37.04 A
    assert hold20 == pytest.approx(37.04, abs=0.005)
    # lifting accelerates the magnet upwards: a little more than the holding current at 20 mm
    assert hold20 < left["max_current_a"] < 1.01 * hold20
    assert left["infeasible_time_s"] == 0.0 and left["tail_error_m"] < 1e-12
    assert m["v_max_increase"] < 1e-12


def test_fault_metrics_and_zeta_estimate():
    m = simulate(experiment(1, 2)).metrics
    left, right = m["magnets"]
    assert 0.5 < left["peak_error_pct_after_fault"] < 5.0
    assert left["zeta_hat_final"] == pytest.approx(700.0, rel=1e-6)  # zeta = M / varpi
    assert right["zeta_hat_final"] == pytest.approx(350.0, rel=1e-6)
    assert left["tail_error_m"] < 1e-9


def test_signals_are_consistent():
    res = simulate(experiment(2, 2))
    s = res.signals
    assert np.allclose(s["gap1"], s["z1"] - s["z_g1"])
    ok = s["i_act1"] > 0
    force = s["varpi1"][ok] * 0.004 * (s["i_act1"][ok] / s["gap1"][ok]) ** 2
    assert np.allclose(force, s["force1"][ok], rtol=1e-12)
    assert set(np.unique(s["varpi1"])) == {0.5, 1.0}


def test_a_fault_acts_at_its_nominal_time_not_at_a_grid_point():
    sc = experiment(1, 2).with_updates({"fault_left.time": 5.0001234})
    s = simulate(sc.with_updates({"solver.record_dt": 1e-5})).signals
    # rows up to the onset (the onset row is the left limit) see varpi = 1, the next ones 0.5
    t_first = s["t"][np.argmax(s["varpi1"] < 1)]
    assert 5.0001234 < t_first <= 5.0001234 + 1e-5 + 1e-12


def test_assumption1_is_judged_on_the_reference_applied():
    assert simulate(Scenario().with_updates({"reference.kind": "step"})).metrics["assumption1_held"] is False
    # a step at t = 0 is a constant target: x_d' = x_d'' = 0 throughout
    const = Scenario().with_updates({"reference.kind": "step", "reference.t_command": 0.0})
    assert simulate(const, record=False).metrics["assumption1_held"] is True
    fast = Scenario().with_updates({"reference.liftoff_duration": 0.05})  # 5.77 * 8 mm / 0.05^2 = 18 m/s^2 > g
    assert simulate(fast, record=False).metrics["assumption1_held"] is False


def test_assumption1_is_judged_on_the_start_as_well_as_the_reference():
    # the judgement is cached per (reference, mean initial gap, g): two starts under one
    # reference must not share an entry
    ref = {"reference.kind": "liftoff", "reference.liftoff_duration": 0.3, "reference.target": 0.012}
    peaks = []
    for gap in (0.020, 0.016):
        sc = Scenario().with_updates({**ref, "initial.gap1": gap, "initial.gap2": gap})
        peaks.append(simulate(sc, record=False).flat["max_abs_xdd"])
        assert peaks[-1] == pytest.approx(10.0 / math.sqrt(3.0) * (gap - 0.012) / 0.3 ** 2, rel=1e-12)
    assert peaks[0] != peaks[1]


def test_the_nested_metrics_are_built_from_the_flat_dict_when_first_read():
    from maglev.simulate import nested_metrics

    r = simulate(experiment(2, 1), record=False)
    assert r._metrics is None  # a caller of the flat dict alone does not pay for them
    assert r.metrics == nested_metrics(r.flat, r.scenario)
    assert r.metrics is r.metrics


def test_rk4_is_kept_for_comparison_and_says_it_is_not_error_controlled():
    from maglev.params import ParameterError

    r = simulate(experiment(1, 2).with_updates({"solver.method": "rk4"}), record=False)
    assert r.status == "ok" and not r.error_controlled and r.metrics["solver"]["rtol"] is None
    with pytest.raises(ParameterError, match=r"solver\.dt: must be <= "):
        pack(Scenario().with_updates({"solver.method": "rk4", "solver.dt": 0.01}))
    with pytest.raises(ParameterError, match=r"solver\.dt: a fixed step needs solver\.method=rk4"):
        Scenario().with_updates({"solver.dt": 1e-4})


def test_the_stiff_switching_takes_far_fewer_steps_than_tsit5_alone_at_rest():
    auto = simulate(hold_scenario(), record=False).metrics["solver"]
    tsit5 = simulate(hold_scenario().with_updates({"solver.method": "tsit5"}), record=False).metrics["solver"]
    assert auto["method_switches"] >= 1 and auto["stiff_steps"] > 0
    assert auto["steps"] < tsit5["steps"] / 5


def test_a_batch_split_over_threads_keeps_order_and_refusals_in_place():
    """simulate_batch's threads pack, run and unpack chunks of their own: with a scenario the
    core refuses in the middle of a batch several chunks long, 2 threads give exactly what 1
    thread gives, the refusal at its index."""
    base = Scenario().with_updates({"solver.t_end": 0.3, "reference.t_command": 0.05})
    scs = [base.with_updates({"gains.k": 150.0 + 5.0 * i}) for i in range(40)]
    scs[23] = base.with_updates({"solver.method": "rk4", "solver.dt": 0.1})  # beyond RK4 stability
    one = simulate_batch(scs, n_threads=1)
    two = simulate_batch(scs, n_threads=2)
    assert one[23]["status"] == two[23]["status"] == "error" and "solver" in two[23]["error"]
    for i in range(40):
        if i != 23:
            assert one[i].keys() == two[i].keys() and one[i]["steps"] > 0, i
            assert all(a == b or (a != a and b != b) for a, b in zip(one[i].values(), two[i].values())), i
    for i in (0, 15, 16, 22, 24, 39):  # ... and each is its own scenario's (chunk edges included)
        single = simulate(scs[i], record=False).flat
        assert all(single[k] == two[i][k] or (single[k] != single[k] and two[i][k] != two[i][k]) for k in single), i
