"""studies.runner.evaluate: the public Monte Carlo entry point other packages call."""

import math

import pytest

from maglev import Scenario, simulate_batch
from maglev.simulate import result_fields, ERROR_STATUS, STATUS_NAMES, metric_names
from studies.runner import evaluate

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
    # the degrees differ, so the results do too: a reordering would show
    assert len({g["zeta_hat_final_1"] for g in got}) == len(scs)
    for g, r in zip(got, ref):
        assert _same(g, r)
        assert set(g) == set(result_fields(BASE.law))
        assert g["status"] in STATUS_NAMES
        assert isinstance(g["steps"], int) and isinstance(g["v_final"], float)
        assert g["error_controlled"] is True and g["method"] == "auto"


def test_evaluate_is_independent_of_jobs_and_chunks():
    scs = _scenarios()
    one = evaluate(scs, n_jobs=1, chunk_size=100)
    two = evaluate(scs, n_jobs=2, chunk_size=3)
    assert all(_same(a, b) for a, b in zip(one, two))


def test_a_sample_that_raises_is_recorded_not_fatal():
    # a valid scenario that the core refuses when packing it: an RK4 step beyond RK4's stability
    bad = BASE.with_updates({"solver.method": "rk4", "solver.dt": 0.05})
    scs = [BASE, bad, BASE]
    got = evaluate(scs, n_jobs=1)
    assert got[1]["status"] == ERROR_STATUS and "solver.dt" in got[1]["error"] and "stab" in got[1]["error"]
    assert got[0]["status"] == got[2]["status"] != "error"
    assert _same(got[0], got[2])


def test_a_batch_that_raises_sinks_only_its_culprit(monkeypatch):
    # should the core raise for a whole batch (not a refusal it records itself), the chunk is
    # re-run one scenario at a time: only the culprit becomes an error
    import sys

    S = sys.modules["maglev.simulate"]   # the module (maglev.simulate the attribute is the function)

    real = S.simulate_batch

    def flaky(scenarios, n_threads=None):
        if any(sc.fault_left.degree == 0.3 for sc in scenarios):
            raise RuntimeError("boom\nsecond line")
        return real(scenarios, n_threads=n_threads)

    scs = _scenarios()
    ref = evaluate(scs, n_jobs=1)
    monkeypatch.setattr(S, "simulate_batch", flaky)
    got = evaluate(scs, n_jobs=1, chunk_size=len(scs))
    for sc, g, r in zip(scs, got, ref):
        if sc.fault_left.degree == 0.3:
            assert g == {"status": ERROR_STATUS, "error": "RuntimeError: boom second line"}
        else:
            assert _same(g, r)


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
