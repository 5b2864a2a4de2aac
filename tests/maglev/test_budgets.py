"""Bounded work: every run ends, within its step budget, its wall-clock budget or its horizon.

The wall-clock guard (``solver.max_wall_s``) is the only budget that depends on the machine;
these tests check that it fires, that the run then reports what it has, and that the other
budgets (steps, observations, recording) are enforced at the boundary with the parameter named.
"""

import math
import time

import pytest

from maglev import Scenario
from maglev.errors import ParameterError
from maglev.experiments import experiment
from maglev.simulate import STATUS_NAMES, simulate, simulate_batch

#: A valid scenario that needs millions of steps (1-kg magnets: the fastest mode is ~20 times
#: the paper's): about 20 s at the default horizon, minutes at a long one.
SLOW = {"plant.m1": 1.0, "plant.m2": 1.0, "solver.t_end": 1000.0}


def test_the_kernel_reads_the_same_monotonic_clock_as_python():
    from maglev.integrate import monotonic_s

    a = time.monotonic()
    b = monotonic_s()
    c = time.monotonic()
    assert a - 1e-3 <= b <= c + 1e-3


def test_a_run_over_its_wall_clock_budget_ends_with_wall_limit_and_the_metrics_so_far():
    simulate(Scenario().with_updates({"solver.t_end": 2.5}), record=True)   # the kernel compiled, untimed
    t0 = time.monotonic()
    res = simulate(Scenario().with_updates({**SLOW, "solver.max_wall_s": 0.3}), record=True)
    elapsed = time.monotonic() - t0
    assert res.status == "wall-limit" and "wall-limit" in STATUS_NAMES
    assert 0.0 < res.metrics["t_end_s"] < 1000.0
    left = res.metrics["magnets"][0]
    # what was observed up to the stop is there; what needs the whole horizon is not
    assert 0.0 < left["min_gap_m"] <= 0.02 and left["max_current_a"] > 0.0
    assert left["tail_error_m"] is None
    assert len(res.signals["t"]) > 1 and res.signals["t"][-1] == pytest.approx(res.metrics["t_end_s"])
    # a hang guard, not a speed test: the bound is two orders of magnitude above the budget
    assert elapsed < 30.0


def test_the_wall_clock_budget_holds_for_each_member_of_a_batch():
    fast = Scenario().with_updates({"solver.t_end": 3.0, "solver.max_wall_s": 0.3})
    slow = Scenario().with_updates({**SLOW, "solver.max_wall_s": 0.3})
    out = simulate_batch([fast, slow, fast], n_threads=2)
    assert [o["status"] for o in out] == ["ok", "wall-limit", "ok"]


def test_the_default_wall_clock_budget_changes_no_ordinary_run():
    sc = experiment(1, 2)
    a = simulate(sc, record=False).flat
    b = simulate(sc.with_updates({"solver.max_wall_s": math.inf}), record=False).flat
    def same(x, y):
        return x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y))

    assert a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)


@pytest.mark.parametrize("value", [0.0, -1.0, math.nan])
def test_the_wall_clock_budget_is_validated(value):
    with pytest.raises(ParameterError, match=r"solver\.max_wall_s"):
        Scenario().with_updates({"solver.max_wall_s": value})


def test_observation_points_beyond_the_budget_are_refused_naming_observe_dt():
    # one long step at rest can hold all of them, so no step budget bounds this work
    with pytest.raises(ParameterError, match=r"solver\.observe_dt: .* observations, at most 1e\+07.*observe_dt >= 0\.01 s"):
        Scenario().with_updates({"solver.observe_dt": 1e-6, "solver.t_end": 1e5})
    Scenario().with_updates({"solver.observe_dt": 1e-6, "solver.t_end": 10.0})  # at the limit: accepted


def test_total_actuator_failure_is_a_valid_scenario_that_ends_quickly_with_a_status():
    # varpi = 0: the left magnet has no force left and hangs on the Belleville spring from the
    # right one, which holds its target; nothing touches the track, so the run reaches its end
    res = simulate(Scenario().with_updates({"fault_left.kind": "abrupt", "fault_left.degree": 0.0,
                                            "fault_left.time": 5.0, "solver.t_end": 8.0}), record=False)
    assert res.status == "ok" and res.metrics["solver"]["steps"] < 100_000
    left, right = res.metrics["magnets"]
    assert left["tail_error_m"] > 1e-3 and right["tail_error_m"] < 1e-6
    both = simulate(Scenario().with_updates({"fault_left.kind": "abrupt", "fault_left.degree": 0.0,
                                             "fault_left.time": 5.0, "fault_right.kind": "abrupt",
                                             "fault_right.degree": 0.0, "fault_right.time": 5.0,
                                             "solver.t_end": 8.0}), record=False)
    assert both.status == "drop" and 5.0 < both.metrics["t_end_s"] < 6.0


def test_a_recording_that_would_not_fit_in_memory_is_refused_before_the_run(tmp_path, capsys):
    """simulate --out records every solver.record_dt: a horizon whose recording exceeds
    MAX_RECORD_BYTES is refused in one line saying how much it needs and how to decimate."""
    from maglev.cli import main

    rc = main(["simulate", "--t-end", "1e5", "--set", "solver.record_dt=1e-6", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1, err
    assert "solver.record_dt" in err and "GiB" in err and "set solver.record_dt >=" in err
    assert not (tmp_path / "o").exists()   # nothing was simulated or written: the refused run removed the directory it made
