"""Tests of verify.calibrate: residuals and objective, seeds, a tiny grid end to end, and the
committed calibration's best point re-simulated by the current code."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from maglev import output
from verify import calibrate as C
from maglev.paper import REPORTED as PAPER_NUMBERS

COMMITTED = output.repo_root() / "results" / "paper" / "calibration.json"
ADAPTIVE = [t for t in C.TARGETS if t[0] == "adaptive"]


def test_residuals_and_objective():
    errs = np.array([[5.5, 7.1], [11.0, 7.1], [np.nan, 7.1]])
    res = C.residuals(errs, ADAPTIVE)
    assert res[0] == pytest.approx([0.0, 0.0])
    assert res[1] == pytest.approx([1.0, 0.0])
    obj = C.objective(res)
    assert obj[0] == 0.0 and obj[1] == pytest.approx(math.sqrt(0.5)) and math.isinf(obj[2])


def test_seeds_are_spawned_distinct_and_valid():
    s = C._seeds(C.QUICK_GRID, 6)
    assert len(set(s)) == 6 and all(0 <= x < 2 ** 63 for x in s)
    assert C._seeds(C.QUICK_GRID, 6) == s  # reproducible


def test_grid_points_cover_the_product():
    g = C.CalibrationGrid(loop_bandwidth=(500.0, 1000.0), u_max=(math.inf,), delay_steps=(0, 1),
                          noise_std=(0.0,), fault_channel=("force",))
    pts = g.points()
    assert len(pts) == 4 and {p["control.delay_steps"] for p in pts} == {0, 1}
    assert set(pts[0]) == set(C.UNITS)


def test_tiny_grid_end_to_end():
    g = C.CalibrationGrid(loop_bandwidth=(1000.0,), u_max=(math.inf,), delay_steps=(1,), noise_std=(0.0,),
                          fault_channel=("force", "current"), n_seed_check=0, max_survival_checks=2,
                          one_at_a_time=False)
    doc = C.calibrate(grid=g)
    fitd = doc["fits"]["adaptive"]
    assert fitd["n_points"] == 2 and fitd["best"] is not None
    assert "FITTED" in doc["label"]
    b = fitd["best"]
    paper = [PAPER_NUMBERS[k] for _, _, k in ADAPTIVE]
    assert b["residual_rel"] == pytest.approx([s / p - 1 for s, p in zip(b["simulated_pct"], paper)])
    md = C.render_md(doc)
    assert "FITTED" in md and "How well determined" in md


def test_one_at_a_time_scan_marks_failed_runs(monkeypatch):
    # A voltage limit far below what lift-off needs loses the magnet; an unlimited one does not.
    monkeypatch.setattr(C, "SCANS", {"limits.u_max": (440.0, math.inf)})
    out = C.scan_one_at_a_time(ADAPTIVE[:1], seed=1, channels=("force",))
    vals = out["scans"]["limits.u_max"]["force"]
    assert out["scans"]["limits.u_max"]["values"] == [440.0, math.inf]
    assert vals[1][0] is not None and vals[1][0] > 0
    doc = {"units": C.UNITS, "one_at_a_time": {**out, "targets": [{"controller": "adaptive", "experiment": 1}]},
           "base": "", "grid": {}, "objective": "", "tolerance_rel": 0.2, "pending_targets": [], "fits": {}}
    assert "| unlimited |" in C.render_md(doc)


def test_committed_calibration_matches_the_code():
    """Re-simulate each committed fit's best point: the current code must give the committed errors."""
    doc = json.loads(COMMITTED.read_text())
    assert doc["fits"], "no fit in the committed calibration"
    for name, fitd in doc["fits"].items():
        b = fitd["best"]
        if b is None:
            continue
        targets = [next(t for t in C.TARGETS if t[0] == x["controller"] and t[1] == x["experiment"])
                   for x in fitd["targets"]]
        vals = {k: (math.inf if v == "inf" else v) for k, v in b["values"].items()}
        errs = C.evaluate([vals], targets, fitd["common_seed"])[0]
        assert errs == pytest.approx(b["simulated_pct"], rel=1e-9), name


def test_committed_calibration_md_is_rendered_from_its_json():
    doc = C.load_calibration(COMMITTED)
    assert (COMMITTED.parent / "calibration.md").read_text() == C.render_md(doc)
