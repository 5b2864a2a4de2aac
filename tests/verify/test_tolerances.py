"""The convergence tolerance is well above what the integrator resolves (see verify/tolerances.py)."""

import numpy as np

from maglev import simulate
from maglev.oracle import oracle_trajectory
from verify import tolerances as T
from maglev.experiments import experiment


def test_rk4_error_on_the_papers_scenarios_is_far_below_the_tolerance():
    for sc in (experiment(1, 2), experiment(2, 2).with_updates({"solver.t_end": 8.0})):
        s = simulate(sc).signals
        o = oracle_trajectory(sc, s["t"])
        n = len(o["t"])
        err = max(np.max(np.abs(o["z1"] - s["z1"][:n])), np.max(np.abs(o["z2"] - s["z2"][:n])))
        assert err <= 2 * T.RK4_GAP_ERROR_M
        assert 10 * err < T.TOL_ERROR_M


def test_tolerances_are_reported():
    d = T.as_dict()
    assert d["TOL_ERROR_M"] == T.TOL_ERROR_M and "TOL_V_INCREASE" in d and "as_dict" not in d
