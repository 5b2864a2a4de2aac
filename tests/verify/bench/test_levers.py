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
                                             "numbalsoda_evaluations": 1000, "kernel_s": 2.0, "numbalsoda_s": 0.5}}}}
    rows = {r["what"].split(" (")[0]: r for r in headline(doc)}
    deep = next(r for w, r in rows.items() if w.startswith("`verify --profile deep`"))
    assert deep["measured"] == 1800.0 and deep["met"] is False
    steps = next(r for w, r in rows.items() if w.startswith("levers, theorem space") and "steps" in r["what"])
    assert steps["measured"] == pytest.approx(0.9)
    evals = next(r for r in headline(doc) if "evaluations / numbalsoda" in r["what"])
    assert evals["measured"] == pytest.approx(4.0)


def test_the_committed_deep_run_is_read_from_its_own_record(tmp_path):
    d = tmp_path / "results" / "verify" / "deep"
    d.mkdir(parents=True)
    (d / "claims.json").write_text(json.dumps({"run": {"seconds": 123.0, "simulations": 7, "deep": {
        "load_average_at_start": [2.0, 2.0, 2.0]}}, "provenance": {"git_commit": "c0ffee", "date": "d"}}))
    rec = levers.committed_deep_run(tmp_path)
    assert rec["wall_s"] == 123.0 and rec["git_commit"] == "c0ffee" and rec["load_average_at_start"][0] == 2.0
    assert levers.committed_deep_run(tmp_path / "nowhere") is None
