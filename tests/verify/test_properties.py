"""Property-based checks of the claims (hypothesis; the ``ci`` profile of tests/conftest.py).

Each property restates a verdict of the registry in its own terms, independently of the
registry's decision code, so that it fails if the verdict is wrong: with the paper's gains the
error tends to 0 unless the law has no real value or the magnet leaves the gap (the implicit
premises), V does not rise while the law is real-valued, and the search tools find the known
counterexamples.
"""

import math

import pytest
from hypothesis import assume, given, settings

from maglev.simulate import simulate
from verify import checks as C
from verify import tolerances as T
from verify.falsify import falsify, hypothesis_search
from verify.space import GLOBAL, PAPER, THEOREM


def _metrics(sc, factor=1.0):
    if factor != 1.0:
        sc = sc.with_updates({"solver.t_end": factor * sc.solver.t_end})
    return simulate(sc, record=False).flat


def _converges_or_violates_an_implicit_premise(sc) -> bool:
    """The property as the paper's theorem states it, with its two unstated premises: either the
    law had no real value somewhere, or a magnet left the gap (contact, drop, no lift-off), or the
    error falls below TOL_ERROR_M within 16x the horizon or is still falling there (not yet halved
    from the horizon's is allowed only at 16x: the theorem gives no rate)."""
    m = _metrics(sc)
    if C.infeasible(m) or C.stopped(m) or C.converged(m):
        return True
    assume(not C.undecided(m))
    tail0 = C.tail_error(m)
    for factor in (T.EXTENDED_FACTOR, T.LONG_FACTOR):
        m2 = _metrics(sc, factor)
        if C.infeasible(m2) or C.stopped(m2) or C.converged(m2) or C.tail_error(m2) <= T.SLOW_DECAY * tail0:
            return True
        if C.tail_error(m2) >= tail0:  # not falling at all: decided at the extended horizon
            return False
    return False


@given(PAPER.strategy())
def test_paper_gains_converge_unless_an_implicit_premise_fails(u):
    assert _converges_or_violates_an_implicit_premise(PAPER.scenario(u))


@given(THEOREM.strategy())
def test_theorem_converges_unless_an_implicit_premise_fails(u):
    assert _converges_or_violates_an_implicit_premise(THEOREM.scenario(u))


@given(THEOREM.strategy())
def test_v_does_not_rise_while_the_law_is_feasible(u):
    m = _metrics(THEOREM.scenario(u))
    assume(not C.infeasible(m) and not C.stopped(m) and not C.undecided(m))
    threshold = max(T.TOL_V_INCREASE, T.V_RESOLUTION_FACTOR * m["v_rise_resolution"]) \
        if math.isfinite(m["v_rise_resolution"]) else T.TOL_V_INCREASE
    assert m["v_max_increase"] <= threshold


def test_hypothesis_shrinks_the_global_counterexample_to_the_papers_start():
    out = hypothesis_search(GLOBAL, lambda m, sc: C.convergence_margin(m, sc.solver.t_end), 10)
    assert out["falsified"]
    assert GLOBAL.point(out["minimal_failing_u"]) == GLOBAL.point(GLOBAL.nominal_u())


def test_differential_evolution_falsifies_sqrt_feasibility_at_the_papers_gains():
    rep = falsify(PAPER, lambda m, sc: C.sqrt_margin(m), n_runs=2, budget=120, root_seed=7)
    s = rep.summary()
    assert s["falsification_rate"] > 0 and s["simulations_to_falsify"]
    assert C.sqrt_margin(_metrics(PAPER.scenario(rep.best().best_u))) < 0


@pytest.mark.slow
@settings(max_examples=300)
@given(THEOREM.strategy())
def test_theorem_thorough(u):
    assert _converges_or_violates_an_implicit_premise(THEOREM.scenario(u))
