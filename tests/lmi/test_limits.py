"""Bisection limits (lmi.limits) and the paper's K_f readings (lmi.paper_kf)."""

import json
import math

import numpy as np
import pytest

from maglev import output
from lmi.design import DEFAULT, design_and_certify
from lmi.limits import largest_alpha, smallest_varpi_min
from lmi.linearize import linearize
from lmi.paper_kf import evaluate_linear, evaluate_nonlinear, interpretations
from lmi.report import REPORT_PATH

ROOT = output.repo_root()


def test_smallest_varpi_min_brackets_the_certified_boundary():
    lim = smallest_varpi_min(DEFAULT.alpha)
    assert 0 < lim.infeasible < lim.feasible <= lim.infeasible + 1e-3
    assert design_and_certify(lim.feasible, DEFAULT.alpha).certified
    assert not design_and_certify(lim.infeasible, DEFAULT.alpha).certified
    assert lim.feasible < DEFAULT.varpi_min  # the default is not at the edge


def test_largest_alpha_brackets_the_certified_boundary():
    lim = largest_alpha(DEFAULT.varpi_min)
    assert lim.feasible < lim.infeasible <= lim.feasible + 0.05
    assert design_and_certify(DEFAULT.varpi_min, lim.feasible).certified
    assert not design_and_certify(DEFAULT.varpi_min, lim.infeasible).certified
    assert lim.feasible > DEFAULT.alpha


def _analytic_max_real(kp, kd, m):
    """Decentralized PD at varpi = 1: symmetric mode M s^2 + k_i kd s + (k_i kp - k_z), the
    antisymmetric one with + K_s in the stiffness (independent of lmi's matrices)."""
    ki, kz, M, ks = m.current_gain_n_per_a[0], m.negative_stiffness_n_per_m[0], m.masses_kg[0], m.ks_n_per_m
    r = list(np.roots([M, ki * kd, ki * kp - kz])) + list(np.roots([M, ki * kd, ki * kp - kz + ks]))
    return max(x.real for x in r)


def test_paper_kf_linear_readings_match_the_modal_analysis():
    m = linearize()
    rows = evaluate_linear(m)
    assert len(rows) == 8 and rows[0]["interpretation"].startswith("SI")
    for r in rows:
        ref = _analytic_max_real(r["kp_si"], r["kd_si"], m)
        assert r["max_real_eig_nominal"] == pytest.approx(ref, rel=1e-6, abs=1e-9)
    # SI: k_i kp = 1.52e6 N/m < k_z = 2.29e6 N/m, the symmetric mode is unstable
    assert not rows[0]["stabilizes"] and not rows[0]["stabilizes_at_fault"]
    by = {r["interpretation"]: r for r in rows}
    assert by["A/mm, A/(m/s)"]["stabilizes"] and by["A/mm, A/(m/s)"]["stabilizes_at_fault"]


def test_force_reading_uses_the_current_gain():
    its = interpretations()
    ki = linearize().current_gain_n_per_a[0]
    f = [it for it in its if it.output == "force" and it.error_unit == "m" and it.rate_unit == "m/s"][0]
    assert f.kp == pytest.approx(1233.1 / ki) and f.kd == pytest.approx(897.0 / ki)
    assert math.isclose(ki, 1234.68, rel_tol=1e-5)


def test_committed_report_matches_cheap_regeneration():
    path = ROOT / REPORT_PATH
    if not path.exists():
        pytest.fail(f"{REPORT_PATH} is missing: run maglev-ftc lmi --report")
    rep = json.loads(path.read_text())
    for a, b in zip(rep["paper_kf_linear"], evaluate_linear()):
        assert a["interpretation"] == b["interpretation"] and a["stabilizes"] == b["stabilizes"]
        assert a["max_real_eig_nominal"] == pytest.approx(b["max_real_eig_nominal"], rel=1e-9, abs=1e-12)
    # all eight readings: the two stiff ones (kd ~ 9e5 A s/m) cost the error-controlled core
    # a few hundred steps (the fixed-step kernel needed ~1e8 and left them to a slow test)
    fresh = {r["interpretation"]: r for r in evaluate_nonlinear()}
    committed = rep["paper_kf_nonlinear_experiment1_case2"]
    assert {r["interpretation"] for r in committed} == set(fresh)
    for r in committed:
        f = fresh[r["interpretation"]]
        assert r["verdict"] == f["verdict"]
        if "dt_s" in r:
            # Written by the old fixed-step RK4 kernel, which reported "ok" for a run that never
            # lifted off (the verdict said so) and saw an event at the end of the step it fell
            # in: its event time is the true one to within that step.
            assert r["status"] == ("ok" if f["status"] == "no-liftoff" else f["status"])
            assert abs(r["t_end_s"] - f["t_end_s"]) <= r["dt_s"]
        else:
            assert r["status"] == f["status"]
            assert r["t_end_s"] == pytest.approx(f["t_end_s"], rel=1e-12)
    lim = {(d["quantity"], d["at"]["structure"], d["at"].get("alpha", d["at"].get("varpi_min"))): d
           for d in rep["limits"]}
    d = lim[("varpi_min", "decentralized", DEFAULT.alpha)]
    assert d["feasible"] == pytest.approx(smallest_varpi_min(DEFAULT.alpha).feasible, abs=1e-3)
    assert rep["default_design"]["gains"] == design_and_certify().gains()
