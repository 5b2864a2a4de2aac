"""The realism layer: each non-ideality moves the result the expected way, and vanishes when off.

The directions asserted here were derived from the physics before they were run: a slower
current loop, a slower or delayed controller, more noise or coarser quantization can only
degrade regulation; an exact limit (ideal loop, massless frame) must recover the design model.
"""

import numba as nb
import numpy as np
import pytest

from maglev import Scenario, simulate
from maglev.presets import REALISTIC, apply_preset
from maglev.experiments import experiment

BASE = experiment(1, 2).with_updates({"solver.t_end": 8.0})


def left(sc):
    res = simulate(sc)
    return res, res.metrics["magnets"][0]


def max_gap_difference(a, b):
    """Largest gap difference, the finer-sampled run interpolated onto the coarser one's times."""
    fine, coarse = (a, b) if len(a.signals["t"]) >= len(b.signals["t"]) else (b, a)
    t = coarse.signals["t"]
    return float(np.max(np.abs(np.interp(t, fine.signals["t"], fine.signals["gap1"]) - coarse.signals["gap1"])))


# ---- full model (eq 9) --------------------------------------------------------------------------


def test_full_model_recovers_the_design_model_in_its_limit():
    design = simulate(BASE)
    diffs = []
    for mh in (20.0, 2.0, 0.2):
        full = simulate(BASE.with_updates({"model.plant": "full", "full.current_loop": "ideal", "full.damping": 0.0,
                                           "full.hover_mass": mh, "solver.record_dt": 1e-5}))
        assert full.status == "ok"
        diffs.append(max_gap_difference(full, design))
    assert diffs[0] > diffs[1] > diffs[2], diffs  # the frame's inertia is what eq (10) neglects
    assert diffs[2] < 1e-6


def test_current_loop_bandwidth_approaches_the_ideal_loop():
    ideal = simulate(BASE.with_updates({"model.plant": "full", "full.current_loop": "ideal", "solver.record_dt": 1e-5}))
    diffs = [max_gap_difference(simulate(BASE.with_updates({"model.plant": "full", "full.loop_bandwidth": bw,
                                                            "solver.record_dt": 1e-5})), ideal)
             for bw in (300.0, 3000.0, 30000.0)]
    assert diffs[0] > diffs[1] > diffs[2], diffs


def test_a_slower_current_loop_or_a_voltage_limit_hurts():
    _, fast = left(BASE.with_updates({"model.plant": "full", "full.loop_bandwidth": 3000.0}))
    _, slow = left(BASE.with_updates({"model.plant": "full", "full.loop_bandwidth": 300.0}))
    assert slow["peak_error_pct_after_fault"] > fast["peak_error_pct_after_fault"]
    # A 300-V chopper cannot raise the flux fast enough after the abrupt 50 % loss.
    res, _ = left(BASE.with_updates({"model.plant": "full", "limits.u_max": 300.0}))
    assert res.status in ("drop", "contact")
    res, _ = left(BASE.with_updates({"model.plant": "full"}))
    assert res.status == "ok"


def test_hover_frame_damping_calms_the_fault_transient():
    """Damping of the hover frame's suspension dissipates the frame's ringing after the abrupt
    loss: the peak error falls monotonically with it (measured 1.692, 1.675, 1.475 % for 0, 2e4,
    2e5 N s/m), by far more than the integration tolerance (~1e-8 %)."""
    peaks = [left(BASE.with_updates({"model.plant": "full", "full.damping": c}))[1]["peak_error_pct_after_fault"]
             for c in (0.0, 2e4, 2e5)]
    assert peaks[0] - peaks[1] > 1e-3 and peaks[1] - peaks[2] > 1e-2, peaks


# ---- sampled-data control ------------------------------------------------------------------------


def test_sampling_and_delay_degrade_and_vanish_in_the_limit():
    _, cont = left(BASE)
    peaks = [left(BASE.with_updates({"control.rate_hz": fs}))[1]["peak_error_pct_after_fault"]
             for fs in (1000.0, 5000.0, 20000.0)]
    assert peaks[0] > peaks[1] > peaks[2] > cont["peak_error_pct_after_fault"]
    assert peaks[2] - cont["peak_error_pct_after_fault"] < 0.05
    d0 = left(BASE.with_updates({"control.rate_hz": 2000.0}))[1]["peak_error_pct_after_fault"]
    d3 = left(BASE.with_updates({"control.rate_hz": 2000.0, "control.delay_steps": 3}))[1]["peak_error_pct_after_fault"]
    assert d3 > d0
    res, _ = left(BASE.with_updates({"control.rate_hz": 1000.0, "control.delay_steps": 3}))
    assert res.status == "contact"  # 3 ms of delay destabilises the c = 500 /s law


# ---- sensors -------------------------------------------------------------------------------------

SAMPLED = BASE.with_updates({"control.rate_hz": 10000.0})


def test_noise_raises_the_tail_error_and_zero_noise_is_noise_free():
    _, clean = left(SAMPLED)
    tails = [left(SAMPLED.with_updates({"sensor.noise_std": s}))[1]["tail_error_m"] for s in (1e-7, 1e-6)]
    assert clean["tail_error_m"] < 1e-12 < tails[0] < tails[1]
    res_zero, _ = left(SAMPLED.with_updates({"sensor.noise_std": 0.0, "seed": 5}))
    assert res_zero.metrics == simulate(SAMPLED).metrics


def test_noise_is_seeded():
    a = simulate(SAMPLED.with_updates({"sensor.noise_std": 1e-6, "seed": 1}))
    b = simulate(SAMPLED.with_updates({"sensor.noise_std": 1e-6, "seed": 1}))
    c = simulate(SAMPLED.with_updates({"sensor.noise_std": 1e-6, "seed": 2}))
    assert a.metrics == b.metrics
    # another seed is another draw of the same noise: a different tail error of the same size
    ta, tc = (r.metrics["magnets"][0]["tail_error_m"] for r in (a, c))
    assert ta != tc and 0.2 < ta / tc < 5.0


def test_quantization_leaves_a_residual_of_its_order():
    _, q = left(SAMPLED.with_updates({"sensor.quantization": 1e-5}))
    assert 1e-6 < q["tail_error_m"] < 1e-5


def test_derivative_velocity_approaches_the_exact_one_at_high_cutoff():
    _, exact = left(SAMPLED)
    _, lo = left(SAMPLED.with_updates({"sensor.velocity": "derivative", "sensor.derivative_cutoff_hz": 300.0}))
    _, hi = left(SAMPLED.with_updates({"sensor.velocity": "derivative", "sensor.derivative_cutoff_hz": 3000.0}))
    e = exact["peak_error_pct_after_fault"]
    assert abs(hi["peak_error_pct_after_fault"] - e) < abs(lo["peak_error_pct_after_fault"] - e)


# ---- limits and the adaptive law without anti-windup ---------------------------------------------


def test_current_saturation_leaves_an_error_and_winds_zeta_hat_up():
    fault = {"fault_left.degree": 0.3}  # needs 22.2 / sqrt(0.3) = 40.6 A at 12 mm
    _, free = left(BASE.with_updates(fault))
    _, sat = left(BASE.with_updates({**fault, "limits.i_max": 38.0}))
    assert free["tail_error_m"] < 1e-12 and sat["tail_error_m"] > 1e-4
    assert sat["max_current_a"] <= 38.0 + 1e-12
    assert sat["zeta_hat_final"] > 100 * free["zeta_hat_final"]  # windup, as eq (21) prescribes
    _, proj = left(BASE.with_updates({**fault, "limits.i_max": 38.0, "gains.adaptation": "projection"}))
    assert proj["zeta_hat_final"] < sat["zeta_hat_final"] / 100


def test_infinite_limits_are_no_limits():
    assert simulate(BASE.with_updates({"limits.i_max": float("inf")})).metrics == simulate(BASE).metrics


# ---- track irregularity ----------------------------------------------------------------------------


def test_flat_track_is_the_default_and_roughness_moves_the_gap():
    _, flat = left(BASE)
    res, rough = left(BASE.with_updates({"track.roughness": 1e-7, "seed": 4}))
    assert res.status == "ok"
    assert rough["min_gap_m"] < flat["min_gap_m"] - 1e-4  # position target: the gap follows the track
    assert rough["tail_error_m"] < 1e-12  # ... while the position itself is regulated
    _, gap_target = left(BASE.with_updates({"track.roughness": 1e-7, "seed": 4, "model.target": "gap"}))
    assert gap_target["min_gap_m"] > rough["min_gap_m"]  # regulating the gap keeps it closer to 12 mm
    assert gap_target["tail_error_m"] > 1e-7


def test_a_rough_track_is_never_stepped_over():
    """Under the position target the law ignores the track, so the states sit still and an
    error-controlled step could grow past every dip of the gap: a track-irregularity sample
    (roughness 3.6e-5, 65 m/s) once ended "ok" with the gap at -15 mm (one 4-s step). The
    integrator now stops TRACK_SCAN_PER_PERIOD times per period of the shortest harmonic; no run
    may report a gap below the contact threshold it did not end on, and the status and event
    time must not depend on the method or the tolerance."""
    from maglev.simulate import simulate_batch

    base = experiment(1, 1).with_updates({"solver.t_end": 8.0, "model.target": "position"})
    scs = [base.with_updates({"track.roughness": r, "track.speed": v, "seed": s})
           for r, v, s in ((3.634799009226929e-05, 65.4223877106661, 38), (1e-4, 120.0, 1), (5e-5, 30.0, 2),
                           (2e-5, 140.0, 3), (1e-5, 90.0, 4))]
    runs = {m: simulate_batch([sc.with_updates(u) for sc in scs])
            for m, u in (("auto", {}), ("tsit5", {"solver.method": "tsit5"}), ("tight", {"solver.rtol": 1e-10}))}
    min_gap = base.solver.min_gap
    for i, r in enumerate(runs["auto"]):
        lowest = min(r["min_gap_m_1"], r["min_gap_m_2"])
        assert lowest >= min_gap - 1e-12, (i, r["status"], lowest)
        for other in ("tsit5", "tight"):
            o = runs[other][i]
            assert o["status"] == r["status"], (i, other, o["status"], r["status"])
            assert abs(o["t_event"] - r["t_event"]) < 1e-6, (i, other)
    assert {r["status"] for r in runs["auto"]} - {"ok"}  # the sample reaches the track or the skids


def test_joint_steps():
    res, pos = left(BASE.with_updates({"track.joint_height": 1e-3}))
    assert res.status == "ok" and pos["min_gap_m"] == pytest.approx(0.011, abs=1e-6)
    # A 1-mm step over 1 ms seen as a gap error violates Assumption 1 by orders of magnitude.
    res, _ = left(BASE.with_updates({"track.joint_height": 1e-3, "model.target": "gap"}))
    assert res.status == "contact"


# ---- plant/controller mismatch -----------------------------------------------------------------------


def test_mismatch_is_one_setting_away_and_changes_the_response():
    _, matched = left(BASE)
    for name, value in (("nominal.m1", 300.0), ("nominal.load_mass", 1800.0), ("nominal.kappa1", 0.0035),
                        ("nominal.ks", 2.4e7)):
        res, mis = left(BASE.with_updates({name: value}))
        # Measured: 1.589 % matched against 1.625, 1.554, 1.526, 1.696 %: changes of >= 0.03 % where
        # the integration error is ~1e-8 %.
        assert abs(mis["peak_error_pct_after_fault"] - matched["peak_error_pct_after_fault"]) > 1e-2, name
    # A wrong nominal mass is absorbed by zeta_hat, which adapts to whatever gain closes the loop.
    res, mis = left(BASE.with_updates({"nominal.m1": 300.0}))
    assert res.status == "ok" and mis["tail_error_m"] < 1e-9
    assert res.metrics["v_max_increase"] > 1e-6  # V of eq (23) no longer decreases: a premise is gone


def test_realistic_preset_is_all_of_the_layer_at_once():
    sc = apply_preset(Scenario(), "realistic")
    for name, value in REALISTIC.items():
        assert sc.get(name) == value
    res = simulate(experiment(1, 1).with_updates(REALISTIC))
    assert res.status == "ok" and res.metrics["magnets"][0]["reach_time_s"] is not None


def test_track_profile_has_the_variance_of_its_one_sided_psd():
    """Harmonic superposition of a one-sided PSD S: the profile's variance is the integral of S
    over the band, k A_v [-1/W - atan(W/W_c)/W_c] between the band's ends."""
    from maglev import signals as S
    from maglev.simulate import pack

    sc = Scenario().with_updates({"track.roughness": 1e-7, "track.harmonics": 64, "seed": 11})
    P = pack(sc).P
    p = P[0]

    @nb.njit(cache=False)
    def profile(P, xs):  # the kernel's own functions, called from compiled code (no Python wrapper)
        tab = np.zeros(3 * S.NTRACK)
        S.track_tables(P[0], tab)
        z = np.empty(xs.shape[0])
        for i in range(xs.shape[0]):
            z[i] = S._track_at(P[0], tab, xs[i])[0]
        return z

    z = profile(P, np.arange(0.0, 20000.0, 0.05))
    k, a_v, wc = 0.25, 1e-7, 0.8245
    prim = lambda w: -1.0 / w - np.arctan(w / wc) / wc  # noqa: E731
    expected = k * a_v * (prim(float(p["w_hi"])) - prim(float(p["w_lo"])))
    assert z.var() == pytest.approx(expected, rel=0.02)
    assert abs(z.mean()) < 0.05 * z.std()
