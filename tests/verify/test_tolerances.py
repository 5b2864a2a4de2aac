"""The tolerances are far above what the integrator resolves (see verify/tolerances.py)."""

import numpy as np
import pytest

from maglev import simulate
from maglev.experiments import experiment
from maglev.oracle import oracle
from verify import tolerances as T


def test_the_kernels_error_on_the_papers_scenarios_is_far_below_the_tolerances():
    for sc in (experiment(1, 2), experiment(2, 2).with_updates({"solver.t_end": 8.0}),
               experiment(1, 2).with_updates({"model.plant": "full"})):
        s = simulate(sc).signals
        o = oracle(sc, s["t"])
        g1, g2 = o.gaps(sc)
        n = len(o.t)
        err = max(np.max(np.abs(g1 - s["gap1"][:n])), np.max(np.abs(g2 - s["gap2"][:n])))
        assert err <= 2 * T.KERNEL_GAP_ERROR_M
        assert 100 * err < T.TOL_ERROR_M and 100 * err < T.CONFIRM_GAP_M


def test_tolerances_are_reported():
    d = T.as_dict()
    assert d["TOL_ERROR_M"] == T.TOL_ERROR_M and "TOL_V_INCREASE" in d and "as_dict" not in d


def test_an_overridden_choice_is_restored_and_checked():
    from verify import tolerances as T

    before = T.LONG_FACTOR
    with T.overridden(LONG_FACTOR=256):
        assert T.LONG_FACTOR == 256.0 and T.as_dict()["LONG_FACTOR"] == 256.0
    assert T.LONG_FACTOR == before
    with pytest.raises(RuntimeError), T.overridden(LONG_FACTOR=64):
        raise RuntimeError("restored on the way out too")
    assert T.LONG_FACTOR == before
    for bad in (T.EXTENDED_FACTOR, 0.0, -1.0, float("nan"), float("inf"), 1e9, "16"):
        with pytest.raises(ValueError, match="LONG_FACTOR"), T.overridden(LONG_FACTOR=bad):
            pass
    with pytest.raises(KeyError, match="TOL_ERROR_M"), T.overridden(TOL_ERROR_M=1.0):
        pass
    assert T.LONG_FACTOR == before and all(isinstance(v, float) for v in T.as_dict().values())


def test_the_longer_look_sentence_says_whether_the_counterexample_converges():
    from verify.claims import longer_look_sentence

    row = lambda f, tail, ok=True, status="ok": {"factor": f, "t_end_s": 320 * f, "status": status,  # noqa: E731
                                                 "tail_error_m": tail, "converged": ok, "error_controlled": True}
    slow = {"command": "maglev-ftc simulate", "longer_look": [row(4, 1.8e-4, False), row(16, 4e-11)]}
    s = longer_look_sentence(slow)
    assert "0.00018 m at 1280 s, 4e-11 m at 5120 s" in s and "converges by 5120 s, against its class" in s
    assert "decision horizon" not in s
    stuck = {"command": "maglev-ftc simulate", "longer_look": [row(4, 1e-5, False), row(16, 1e-5, False)]}
    assert "has not converged there either" in longer_look_sentence(stuck)
    stopped = {"command": "x", "longer_look": [row(4, float("nan"), False, "contact"), row(16, 1e-5, False)]}
    assert "contact at 1280 s" in longer_look_sentence(stopped)
    assert longer_look_sentence(None) == "" and longer_look_sentence({"command": None, "longer_look": None}) == ""
    classified = {"command": "x", "limit": {"classification": {"kind": "persistent", "reason": "periodic, amplitude 1.2e-06 m"}},
                  "longer_look": [row(4, 1.2e-6, False), row(16, 1.2e-6, False)]}
    assert "classified persistent: periodic, amplitude 1.2e-06 m" in longer_look_sentence(classified)
