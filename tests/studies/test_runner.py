"""studies.runner.evaluate: the public Monte Carlo entry point other packages call."""

import math

import pytest

from maglev import Scenario, simulate_batch
from maglev import kernel as K
from studies.runner import evaluate, metric_fields, record_to_dict

BASE = Scenario().with_updates({"solver.t_end": 3.0, "reference.t_command": 0.5,
                                "fault_left.kind": "abrupt", "fault_left.time": 2.0})


def _scenarios():
    return [BASE.with_updates({"fault_left.degree": d, "gains.lam": lam})
            for d in (0.05, 0.3, 0.6, 1.0) for lam in (40.0, 4000.0)]


def _same(a, b):
    """Equal dicts with NaN equal to NaN (bit-identical floats otherwise)."""
    if a.keys() != b.keys():
        return False
    for k in a:
        x, y = a[k], b[k]
        if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
            continue
        if x != y or type(x) is not type(y):
            return False
    return True


def test_evaluate_matches_the_batch_kernel_in_input_order():
    scs = _scenarios()
    got = evaluate(scs, n_jobs=1)
    ref = simulate_batch(scs, n_threads=1)
    assert len(got) == len(scs)
    for g, r in zip(got, ref):
        assert _same(g, record_to_dict(r))
        assert set(g) == {"status", *metric_fields()}
        assert g["status"] in K.STATUS_NAMES
        assert isinstance(g["steps"], int) and isinstance(g["v_final"], float)


def test_evaluate_is_independent_of_jobs_and_chunks():
    scs = _scenarios()
    one = evaluate(scs, n_jobs=1, chunk_size=100)
    two = evaluate(scs, n_jobs=2, chunk_size=3)
    assert all(_same(a, b) for a, b in zip(one, two))


def test_a_sample_that_raises_is_recorded_not_fatal():
    bad = BASE.with_updates({"solver.dt": 0.05})  # passes field validation, refused by pack (RK4 stability)
    scs = [BASE, bad, BASE]
    got = evaluate(scs, n_jobs=1)
    assert got[1]["status"] == "error" and "solver.dt" in got[1]["error"]
    assert got[0]["status"] == got[2]["status"] != "error"
    assert _same(got[0], got[2])


def test_nan_metrics_stay_nan():
    # no fault: the after-fault metrics are undefined and must come back as float nan, not None
    got = evaluate([BASE.with_updates({"fault_left.kind": "none"})], n_jobs=1)[0]
    assert isinstance(got["settling_time_after_fault_s_1"], float)
    assert any(isinstance(v, float) and math.isnan(v) for v in got.values())


def test_evaluate_rejects_a_bad_chunk_size():
    with pytest.raises(ValueError, match="chunk_size"):
        evaluate([BASE], chunk_size=0)


def test_evaluate_of_nothing_is_empty():
    assert evaluate([]) == []
