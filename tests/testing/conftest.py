"""Scenarios the tests of the testing API share (each one measured, see the comments)."""

import pytest

from maglev.experiments import experiment
from maglev.kernelgen import cache_root
from verify.space import GLOBAL

_KERNEL_CACHE = str(cache_root())


@pytest.fixture
def pytester(pytester, monkeypatch):
    """pytester points HOME at a temporary directory; the compiled kernels' cache stays where it
    is, or every inner session would compile its kernels again (15-20 s each)."""
    monkeypatch.setenv("MAGLEV_FTC_CACHE_DIR", _KERNEL_CACHE)
    return pytester


@pytest.fixture(scope="session")
def paper_start():
    """The paper's own start with a constant 12-mm target from t = 0 (the global space's nominal
    point): both magnets hit the track, with a negative square-root argument before (falsifies
    global-stability)."""
    return GLOBAL.scenario(GLOBAL.nominal_u())


@pytest.fixture(scope="session")
def exp1_fault():
    """Experiment 1, case 2 over the claims' 20-s horizon: converges, tail error ~1e-18 m."""
    return experiment(1, 2).with_updates({"solver.t_end": 20.0})


@pytest.fixture(scope="session")
def slow_adaptation(exp1_fault):
    """lambda = 10 (400x below the paper's) and varpi_1 = 0.3: tail error 5.6e-5 m at 20 s,
    7.9e-7 m over 80 s: converges only within the extended horizon."""
    return exp1_fault.with_updates({"gains.lam": 10.0, "fault_left.degree": 0.3})


@pytest.fixture(scope="session")
def infeasible_run(exp1_fault):
    """varpi_1 = 0.02 with a stiff spring (K_s 8.26x): the square-root argument of eq (20) goes
    to -1063 A^2 for a moment; the run stays in the gap and converges."""
    return exp1_fault.with_updates({"fault_left.degree": 0.02, "plant.ks": 1.020936e8})
