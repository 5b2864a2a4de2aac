"""The registry and its decision rule."""

import pytest

from maglev.simulate import simulate
from verify import checks as C
from verify.claims import BY_ID, CLAIMS, VERDICTS, Outcome, premise_verdict, unconstrained
from verify.falsify import departures, flat_metrics, minimize_departure
from verify.paper import experiment
from verify.space import GLOBAL, PAPER


def test_the_issues_ids_are_registered_once():
    need = {"theorem1-convergence", "lyapunov-decrease", "sqrt-feasibility", "global-stability", "exp1-liftoff",
            "exp1-fault", "exp2-tracking", "adaptation-estimate", "full-model", "passive-kf-baseline"}
    assert need <= set(BY_ID) and len(BY_ID) == len(CLAIMS)
    for c in CLAIMS:
        assert c.statement and c.source and c.premises


def test_decision_rule():
    assert premise_verdict(0, 0) == "holds"
    assert premise_verdict(0, 3) == "holds-under-premises"
    assert premise_verdict(1, 3) == "falsified"
    with pytest.raises(ValueError, match="verdict"):
        Outcome("probably", "")
    assert len(VERDICTS) == 4


def test_minimize_departure_keeps_the_failure_and_drops_what_it_does_not_need():
    # The paper's start with a constant target fails; moving the velocity away and back is not needed.
    u = GLOBAL.nominal_u()
    u[2] = 0.6  # velocity1 = +0.04 m/s
    fails = lambda m, sc: C.stopped(m)  # noqa: E731
    assert fails(flat_metrics(simulate(GLOBAL.scenario(u)).metrics), None)
    red, sims = minimize_departure(GLOBAL, u, fails)
    assert departures(GLOBAL, red) == {} and sims >= 1


def test_unconstrained_moves_the_stops_only():
    sc = experiment(1, 2)
    free = unconstrained(sc)
    assert free.plant.rest_gap == 1.0 and free.initial_gaps == sc.initial_gaps and free.solver.min_gap == 1e-9
    assert C.converged(flat_metrics(simulate(free).metrics))


def test_nominal_paper_point_is_feasible():
    m = flat_metrics(simulate(PAPER.scenario(PAPER.nominal_u())).metrics)
    assert C.sqrt_margin(m) > 0 and C.converged(m)
