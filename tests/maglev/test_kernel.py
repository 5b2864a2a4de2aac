"""The compiled kernel: against scipy's solve_ivp, against itself in a batch, events, metrics."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from maglev import Scenario, pack, simulate, simulate_batch
from maglev import kernel as K
from maglev.oracle import oracle_trajectory
from maglev.simulate import metrics_from_record
from maglev.experiments import experiment

PAPER_SCENARIOS = {
    "exp1-case1": experiment(1, 1),
    "exp1-case2": experiment(1, 2),
    "exp2-case1": experiment(2, 1),
    "exp2-case2": experiment(2, 2),
    # A stabilising passive design (the paper's K_f in SI is not one: see lmi/).
    "exp1-case2-passive": experiment(1, 2, "passive").with_updates({"passive.kp": 5000.0, "passive.kd": 30.0}),
    "exp1-case2-full": experiment(1, 2).with_updates({"model.plant": "full"}),
}


@pytest.mark.parametrize("name", sorted(PAPER_SCENARIOS))
def test_kernel_matches_solve_ivp_on_the_papers_scenarios(name):
    sc = PAPER_SCENARIOS[name]
    res = simulate(sc)
    ref = oracle_trajectory(sc, res.signals["t"], method="LSODA", rtol=1e-10, atol=1e-13)
    assert res.status == ref["status"] == "ok"
    for key in ("z1", "z2"):
        err = np.max(np.abs(res.signals[key] - ref[key]))
        assert err <= 1e-7, f"{name}: {key} differs from solve_ivp by {err:.3g} m"


def test_oracle_disagrees_when_the_kernel_step_is_too_coarse():
    # The comparison above can fail: at 20x the default step the error exceeds 1e-7 m.
    sc = experiment(1, 2).with_updates({"solver.dt": 4e-3, "solver.record_dt": 4e-3})
    res = simulate(sc)
    ref = oracle_trajectory(sc, res.signals["t"])
    assert np.max(np.abs(res.signals["z1"] - ref["z1"])) > 1e-7


def _variants():
    base = experiment(1, 2)
    return [
        base,
        experiment(2, 2, "passive").with_updates({"passive.kp": 5000.0, "passive.kd": 30.0}),
        base.with_updates({"model.plant": "full", "limits.u_max": 2000.0}),
        base.with_updates({"control.rate_hz": 5000.0, "sensor.noise_std": 1e-6, "sensor.velocity": "derivative",
                           "control.delay_steps": 1, "seed": 7}),
        base.with_updates({"track.roughness": 1e-7, "seed": 3, "model.target": "gap"}),
        base.with_updates({"reference.kind": "step"}),
        base.with_updates({"fault_right.kind": "intermittent", "fault_right.degree": 0.3}),
    ]


def test_single_run_equals_its_twin_inside_a_batch_bit_for_bit():
    scs = _variants()
    batch = simulate_batch(scs, n_threads=2)
    for i, sc in enumerate(scs):
        single = simulate(sc, record=False)
        # Compare raw records (NaN-aware, bit for bit).
        p = pack(sc)
        out = np.zeros(1, dtype=K.METRIC_DTYPE)
        K.run_single(p, np.zeros((0, K.NSIG)), out)
        assert out[0].tobytes() == batch[i].tobytes(), f"variant {i} differs"
        assert metrics_from_record(batch[i], sc)["status"] == single.status


@given(degree=st.floats(0.05, 1.0), lam=st.floats(10.0, 1e5), side=st.sampled_from(["fault_left", "fault_right"]),
       t_fault=st.floats(3.0, 9.0))
def test_batch_equals_single_for_drawn_scenarios(degree, lam, side, t_fault):
    sc = Scenario().with_updates({f"{side}.kind": "abrupt", f"{side}.degree": degree, f"{side}.time": t_fault,
                                  "gains.lam": lam, "solver.t_end": 10.0})
    batch = simulate_batch([sc, sc.with_updates({"gains.k": 300.0})], n_threads=2)
    out = np.zeros(1, dtype=K.METRIC_DTYPE)
    K.run_single(pack(sc), np.zeros((0, K.NSIG)), out)
    assert out[0].tobytes() == batch[0].tobytes()


def test_events_end_the_run_with_a_status():
    # The step reference from the rest gap winds zeta_hat up and pulls the magnet to the track.
    res = simulate(Scenario().with_updates({"reference.kind": "step"}))
    assert res.status == "contact"
    assert res.metrics["magnets"][0]["min_gap_m"] <= 5e-4
    assert res.metrics["t_end_s"] < 3.0
    # The paper's K_f read in SI does not hold the magnet up: it falls back onto its skids.
    res = simulate(experiment(1, 1, "passive"))
    assert res.status == "drop" and res.metrics["lifted_off"] == [True, True]
    # A non-finite state is reported, not raised.
    p = pack(Scenario())
    p["v01"] = math.nan
    out = np.zeros(1, dtype=K.METRIC_DTYPE)
    K.run_single(p, np.zeros((0, K.NSIG)), out)
    assert K.STATUS_NAMES[out[0]["status"]] == "diverged"


def test_a_magnet_that_cannot_lift_stays_on_its_skids():
    res = simulate(Scenario().with_updates({"limits.i_max": 30.0}))  # 37 A are needed at 20 mm
    assert res.status == "ok" and res.metrics["lifted_off"] == [False, False]
    assert res.metrics["magnets"][0]["max_gap_m"] <= 0.02 + 1e-15
    assert res.metrics["magnets"][0]["reach_time_s"] is None


def test_liftoff_metrics():
    m = simulate(experiment(1, 1)).metrics
    left = m["magnets"][0]
    assert m["status"] == "ok" and m["assumption1_held"]
    assert left["peak_error_pct_after_fault"] is None
    assert left["reach_time_s"] == pytest.approx(0.4, abs=2e-3)  # the quintic ends at 0.4 s
    assert left["settling_time_s"] < 0.4
    assert left["overshoot_pct"] < 1e-6
    assert left["max_current_a"] == pytest.approx(37.08, abs=0.05)  # holding current at 20 mm
    assert left["infeasible_steps"] == 0 and left["tail_error_m"] < 1e-12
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
    kappa = 0.004
    ok = s["i_act1"] > 0
    force = s["varpi1"][ok] * kappa * (s["i_act1"][ok] / s["gap1"][ok]) ** 2
    assert np.allclose(force, s["force1"][ok], rtol=1e-12)
    assert set(np.unique(s["varpi1"])) == {0.5, 1.0}
    assert s["t"][np.argmax(s["varpi1"] < 1)] == pytest.approx(5.0)


def test_assumption1_is_reported():
    assert simulate(Scenario().with_updates({"reference.kind": "step"})).metrics["assumption1_held"] is False
    fast = Scenario().with_updates({"reference.liftoff_duration": 0.05})  # 5.77 * 8 mm / 0.05^2 = 18 m/s^2 > g
    assert simulate(fast).metrics["assumption1_held"] is False


def test_step_is_chosen_from_the_fastest_rate_and_refused_when_too_large():
    from maglev.params import ParameterError

    assert pack(Scenario())["dt"][0] == pytest.approx(0.5 / 500.0)
    assert pack(Scenario().with_updates({"gains.c": 5000.0}))["dt"][0] == pytest.approx(0.5 / 5000.0)
    with pytest.raises(ParameterError, match=r"solver\.dt: must be <= "):
        pack(Scenario().with_updates({"solver.dt": 0.01}))
