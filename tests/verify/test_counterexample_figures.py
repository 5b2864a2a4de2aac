"""Counterexample figures a reader can read: a zoom where the story is (a residual at the end of a
long run, a drop right after a fault), enough points on a run that stops within milliseconds, and
redrawn from a report's claims.json alone (python3 -m verify.redraw)."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from maglev import Scenario
from maglev.experiments import experiment
from verify import confirm as CF
from verify.redraw import main as redraw_main
from verify.redraw import redraw

RESULTS = Path(__file__).resolve().parents[2] / "results" / "verify"


def _result(sc: Scenario, t_stop: float, status: str, rows: int = 100):
    return SimpleNamespace(scenario=sc, status=status, signals={"t": np.linspace(0.0, t_stop, rows)})


def test_a_not_converged_counterexample_zooms_on_the_end_of_its_horizon():
    sc = experiment(1, 2).with_updates({"solver.t_end": 80.0})
    assert CF.zoom_window("not-converged", _result(sc, 80.0, "ok")) == pytest.approx((78.0, 80.0))
    assert CF.zoom_window("not-converged", _result(sc, 10.0, "ok")) == pytest.approx((9.0, 10.0))   # at least 1 s


def test_a_stop_soon_after_a_fault_zooms_on_the_fault_and_the_stop():
    sc = experiment(1, 2)   # the left actuator at half effectiveness from 5 s
    t0, t1 = CF.zoom_window("stop", _result(sc, 5.02, "drop"))
    assert t1 == pytest.approx(5.02) and 4.99 < t0 < 5.0
    assert CF.zoom_window("stop", _result(sc, 9.0, "drop")) is None      # 4 s after it: the whole run shows it
    assert CF.zoom_window("stop", _result(sc, 15.0, "ok")) is None       # no stop, nothing to zoom on
    assert CF.zoom_window("metric", _result(sc, 5.02, "ok")) is None


def _short_report(tmp_path: Path) -> Path:
    """A report holding only the committed global-stability counterexample (contact in 17 ms)."""
    doc = json.loads((RESULTS / "claims.json").read_text())
    claim = next(c for c in doc["claims"] if c["id"] == "global-stability")
    (tmp_path / "claims.json").write_text(json.dumps({"claims": [claim]}))
    return tmp_path


def test_a_run_that_stops_in_milliseconds_is_drawn_from_enough_points(tmp_path, monkeypatch):
    d = _short_report(tmp_path)
    seen = []
    real = CF._figure_runs

    def spy(conf, window):
        out = real(conf, window)
        seen.append((len(conf["_result"].signals["t"]), len(out[0].signals["t"])))
        return out

    monkeypatch.setattr(CF, "_figure_runs", spy)
    assert redraw(d) == ["counterexample-global-stability.png"]
    (recorded, drawn), = seen
    assert recorded < CF.FIGURE_MIN_ROWS <= drawn   # 18 records at 1 ms; drawn again on a finer grid
    assert (d / "counterexample-global-stability.png").stat().st_size > 10_000


def test_redraw_without_a_report_is_one_line_and_exit_2(tmp_path, capsys):
    assert redraw_main([str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "holds no claims.json" in err
