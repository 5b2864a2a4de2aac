"""The bench's ``levers`` section: the stability arithmetic it rests on, and its rows."""

from __future__ import annotations

import json

import numpy as np
import pytest

from verify.bench import levers
from verify.bench.report import headline


def test_the_real_stability_interval_of_textbook_methods():
    """Explicit Euler's interval is [-2, 0] and classic RK4's [-2.785, 0] (Hairer & Wanner I,
    Fig. IV.2.1); the function must find both from their tableaus."""
    euler = (np.zeros((1, 1)), np.array([1.0]))
    A = np.zeros((4, 4))
    A[1, 0], A[2, 1], A[3, 2] = 0.5, 0.5, 1.0
    rk4 = (A, np.array([1, 2, 2, 1]) / 6.0)
    assert levers.real_stability_interval(*euler) == pytest.approx(2.0, abs=2e-4)
    assert levers.real_stability_interval(*rk4) == pytest.approx(2.7853, abs=2e-4)


def test_the_two_pairs_tableaus_are_consistent_and_their_intervals_as_published():
    """Row sums equal the nodes' order conditions: sum b = 1, b.c = 1/2, and for Vern7 b.c^6 = 1/7
    (order 7); a transcription error in one coefficient breaks them."""
    A, b = levers.tsit5_tableau()
    c = A.sum(axis=1)
    assert b.sum() == pytest.approx(1.0, abs=1e-12) and b @ c == pytest.approx(0.5, abs=1e-12)
    Av, bv = levers._tableau(levers.VERN7_A, levers.VERN7_B, 10)
    cv = Av.sum(axis=1)
    for q in range(7):
        assert bv @ cv**q == pytest.approx(1.0 / (q + 1), abs=1e-12), q
    # Tsit5's interval is about 3.5 and Vern7's about 4.6: per evaluation Vern7's is the smaller
    assert 3.4 < levers.real_stability_interval(A, b) < 3.6
    assert 4.5 < levers.real_stability_interval(Av, bv) < 4.8


def test_the_rows_read_the_section():
    doc = {"levers": {"tsit5_interval_per_evaluation": 0.58, "vern7_interval_per_evaluation": 0.46,
                      "deep_profile": {"wall_s": 1800.0, "git_commit": "abc", "date": "2026-12-23",
                                       "load_average_at_start": [1.0, 1.0, 1.0]},
                      "spaces": {"theorem": {"points": 8, "tsit5_steps": 1000, "tsit5_loose100_steps": 900,
                                             "compared_with_numbalsoda": 8, "kernel_evaluations_compared": 4000,
                                             "numbalsoda_evaluations": 1000, "kernel_s": 2.0, "numbalsoda_s": 0.5,
                                             "auto_s": 3.0, "bdf_s": 1.5, "bdf_rtol_factor": 0.1,
                                             "auto_evaluations": 9000, "bdf_evaluations": 3000,
                                             "bdf_status_differs": 0, "oracle_points": 8,
                                             "oracle_auto_max_m": 1e-9, "oracle_auto_median_m": 2e-11,
                                             "oracle_bdf_max_m": 2e-10, "oracle_bdf_median_m": 1e-11}},
                      "longer_looks": [{"factor": 4.0, "points": 8, "auto_s": 1.0, "bdf_s": 0.4,
                                        "bdf_status_differs": 1}],
                      "deep_floor": {"cores": 2, "samples": {"theorem": 100}, "lsoda_s": 1000.0,
                                     "kernel_bdf_s": 2000.0}}}
    rows = {r["what"].split(" (")[0]: r for r in headline(doc)}
    deep = next(r for w, r in rows.items() if w.startswith("`verify --profile deep`"))
    assert deep["measured"] == 1800.0 and deep["met"] is False
    steps = next(r for w, r in rows.items() if w.startswith("levers, theorem space") and "steps" in r["what"])
    assert steps["measured"] == pytest.approx(0.9)
    evals = next(r for r in headline(doc) if "evaluations / numbalsoda" in r["what"])
    assert evals["measured"] == pytest.approx(4.0)
    bdf = next(r for r in headline(doc) if "default method time / the kernel's BDF time" in r["what"]
               and "horizon" not in r["what"])
    assert bdf["measured"] == pytest.approx(2.0) and "0 of 8" in bdf["what"]
    looks = next(r for r in headline(doc) if "at 4x its horizon" in r["what"])
    assert looks["measured"] == pytest.approx(2.5) and "another status: 1" in looks["what"]
    floor = next(r for r in headline(doc) if r["what"].startswith("the deep profile's floor"))
    assert floor["measured"] == 1000.0 and floor["met"] is False and "100 runs" in floor["what"]


def test_the_deep_floor_prices_each_space_at_lsodas_time_per_run():
    spaces = {"theorem": {"points": 4, "compared_with_numbalsoda": 2, "numbalsoda_s": 0.01, "bdf_s": 0.04},
              "full-model": {"points": 4, "compared_with_numbalsoda": 4, "numbalsoda_s": 0.04, "bdf_s": 0.08}}
    fl = levers.deep_floor(spaces, cores=2)
    n_th, n_fm = levers.PROFILES["deep"].mc["theorem"], levers.PROFILES["deep"].mc["full-model"]
    assert fl["lsoda_s"] == pytest.approx((n_th * 0.005 + n_fm * 0.01) / 2)
    assert fl["kernel_bdf_s"] == pytest.approx((n_th * 0.01 + n_fm * 0.02) / 2)
    # a space LSODA could not be compared on: no floor, rather than a low one
    assert levers.deep_floor({**spaces, "paper-gains": {"points": 4, "compared_with_numbalsoda": 0}}, 2) is None


def test_the_committed_deep_run_is_read_from_its_own_record(tmp_path):
    d = tmp_path / "results" / "verify" / "deep"
    d.mkdir(parents=True)
    (d / "claims.json").write_text(json.dumps({"run": {"seconds": 123.0, "simulations": 7, "deep": {
        "load_average_at_start": [2.0, 2.0, 2.0]}}, "provenance": {"git_commit": "c0ffee", "date": "d"}}))
    rec = levers.committed_deep_run(tmp_path)
    assert rec["wall_s"] == 123.0 and rec["git_commit"] == "c0ffee" and rec["load_average_at_start"][0] == 2.0
    assert levers.committed_deep_run(tmp_path / "nowhere") is None
