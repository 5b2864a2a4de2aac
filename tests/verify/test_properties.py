"""Property-based checks of the claims (hypothesis; the ``ci`` profile of tests/conftest.py).

Each property states a verdict of the registry so that it fails if the verdict is wrong: the
convergence claims hold *under the implicit premises* (feasible sqrt, gap in range), V does not
rise while the law is feasible, and the search tools find the known counterexamples.
"""

import pytest
from hypothesis import given, settings

from maglev.simulate import simulate
from verify import checks as C
from verify.claims import _premised_convergence_margin
from verify.falsify import falsify, flat_metrics, hypothesis_search
from verify.space import GLOBAL, PAPER, THEOREM


def _metrics(sc):
    return flat_metrics(simulate(sc, record=False).metrics)


@given(PAPER.strategy())
def test_paper_gains_converge_unless_an_implicit_premise_fails(u):
    sc = PAPER.scenario(u)
    assert _premised_convergence_margin(_metrics(sc), sc) >= 0


@given(THEOREM.strategy())
def test_theorem_converges_unless_an_implicit_premise_fails(u):
    sc = THEOREM.scenario(u)
    assert _premised_convergence_margin(_metrics(sc), sc) >= 0


@given(THEOREM.strategy())
def test_v_does_not_rise_while_the_law_is_feasible(u):
    m = _metrics(THEOREM.scenario(u))
    if not C.infeasible(m):
        assert C.lyapunov_margin(m) >= 0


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
    sc = THEOREM.scenario(u)
    assert _premised_convergence_margin(_metrics(sc), sc) >= 0
