"""The tolerances are far above what the integrator resolves (see verify/tolerances.py)."""

import numpy as np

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
