"""The certified default gains in the nonlinear design model (eq 12): evidence beyond the
linear certificate, which speaks only of the linearisation."""

import numpy as np
from hypothesis import given, settings, strategies as st

from maglev import paper, simulate_batch
from maglev.experiments import experiment

#: The committed certified design (maglev/data/passive_gains.json, what the passive law defaults to).
G = paper.passive_gains()


def _passive(exp=1):
    sc = experiment(exp, 2, "passive", passive_gains="lmi")
    ps = sc.passive
    assert (ps.kp, ps.kd, ps.kp_cross, ps.kd_cross) == (G["kp"], G["kd"], G["kp_cross"], G["kd_cross"])
    return sc


@settings(max_examples=10)
@given(st.floats(G["varpi_min"], 1.0), st.floats(G["varpi_min"], 1.0), st.sampled_from([1, 2]))
def test_levitates_for_both_actuators_anywhere_in_the_box(w1, w2, exp):
    sc = _passive(exp).with_updates({"fault_right.kind": "abrupt", "fault_right.degree": w2,
                                     "fault_right.time": 6.0, "fault_left.degree": w1})
    m = simulate_batch([sc], n_threads=1)[0]
    assert m["status"] == "ok"
    for j in (1, 2):
        assert m[f"lifted_{j}"] and m[f"min_gap_m_{j}"] < 0.019   # it lifted off
        assert m[f"final_error_m_{j}"] < 0.25 * 0.012             # a bounded offset, not a drop


def test_time_varying_effectiveness_inside_the_box_is_tolerated():
    """The common Lyapunov function covers varpi(t): intermittent faults switching between 1
    and varpi_min on both sides, at periods near the closed loop's time scale."""
    scs = []
    for period in (0.02, 0.1, 0.5):
        scs.append(_passive().with_updates({
            "fault_left.kind": "intermittent", "fault_left.degree": G["varpi_min"], "fault_left.period": period,
            "fault_left.duty": 0.5, "fault_right.kind": "intermittent", "fault_right.degree": G["varpi_min"],
            "fault_right.time": 5.0, "fault_right.period": period * 1.37, "fault_right.duty": 0.3}))
    out = simulate_batch(scs, n_threads=1)
    assert [r["status"] for r in out] == ["ok"] * 3


def test_steady_offset_is_the_static_balance_of_eq_12():
    """A PD law leaves an offset under a fault. At 15 s (10 s after varpi_1 = 0.5, decay
    >= 10 1/s) the simulated errors equal the exact static balance of eq (12) under the law:
    varpi_j kappa (i_j/delta_j)^2 = W + K_s (delta_other - delta_j)/2, i_j = i_0 + kp e_j."""
    from scipy.optimize import fsolve

    sc = _passive()
    m = simulate_batch([sc], n_threads=1)[0]
    assert m["status"] == "ok"
    kap, W, ks, d0 = 0.004, 1400.0 * 9.8, 1.236e7, 0.012
    i0 = d0 * np.sqrt(W / kap)
    w = (0.5, 1.0)

    def residual(e):
        d = d0 + e
        i = i0 + G["kp"] * e + G["kp_cross"] * e[::-1]
        return [w[j] * kap * (i[j] / d[j]) ** 2 - W - 0.5 * ks * (d[1 - j] - d[j]) for j in (0, 1)]

    e = fsolve(residual, [1e-3, 1e-4], xtol=1e-12)
    assert e[0] > 0
    for j in (0, 1):
        assert abs(m[f"final_error_m_{j + 1}"] - abs(e[j])) < 1e-3 * abs(e[0])
