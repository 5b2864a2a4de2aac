"""The registry and its decision rule."""

import pytest

from maglev.simulate import simulate
from verify import checks as C
from verify.claims import BY_ID, CLAIMS, VERDICTS, Outcome, premise_verdict, unconstrained
from verify.falsify import departures, minimize_departure
from maglev.experiments import experiment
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
    assert fails(simulate(GLOBAL.scenario(u)).flat, None)
    red, sims = minimize_departure(GLOBAL, u, fails)
    assert departures(GLOBAL, red) == {} and sims >= 1


def test_unconstrained_moves_the_stops_only():
    sc = experiment(1, 2)
    free = unconstrained(sc)
    assert free.plant.rest_gap == 1.0 and free.initial_gaps == sc.initial_gaps and free.solver.min_gap == 1e-9
    assert C.converged(simulate(free).flat)


def test_nominal_paper_point_is_feasible():
    m = simulate(PAPER.scenario(PAPER.nominal_u())).flat
    assert C.sqrt_margin(m) > 0 and C.converged(m)


def _m(tail, status="ok"):
    """A metrics dict with what the convergence rule reads."""
    return {"status": status, "tail_error_m_1": tail, "tail_error_m_2": 0.0,
            "infeasible_time_s_1": 0.0, "infeasible_time_s_2": 0.0,
            "min_feasibility_margin_1": 1.0, "min_feasibility_margin_2": 1.0}


def test_slow_runs_get_a_longer_look_and_stalled_ones_do_not():
    from verify import tolerances as T
    from verify.claims import _final_convergence, _horizon_factor, _needs_long_look

    tol = T.TOL_ERROR_M
    horizon = _m(300 * tol)
    # Fell by 40 % over the extended horizon: not yet halved, so look longer ...
    ext = _m(180 * tol)
    assert _needs_long_look(horizon, ext) and not _final_convergence(horizon, ext)[0]
    # ... and decide there: converged, or halved relative to the horizon.
    assert _final_convergence(horizon, {**_m(0.5 * tol), "_long": True})[0]
    assert _final_convergence(horizon, {**_m(140 * tol), "_long": True})[0]
    assert not _final_convergence(horizon, {**_m(170 * tol), "_long": True})[0]
    assert _horizon_factor({"_long": True}) == T.LONG_FACTOR and _horizon_factor(ext) == T.EXTENDED_FACTOR
    # A residual that does not fall at all (a periodic error) is decided at the extended horizon.
    assert not _needs_long_look(horizon, _m(300 * tol)) and not _needs_long_look(horizon, _m(310 * tol))
    # Halved already, converged, or stopped: nothing more to look at.
    assert not _needs_long_look(horizon, _m(100 * tol)) and _final_convergence(horizon, _m(100 * tol))[0]
    assert not _needs_long_look(horizon, _m(0.5 * tol))
    assert not _needs_long_look(horizon, _m(0.0, status="drop"))


def test_a_slow_run_is_judged_by_its_asymptotic_class_not_by_the_horizon():
    """limit_of_run: the looks only move runs between converging and converged; a run neither
    converged nor halved is classified, and only persistent or diverging counts against lim e = 0."""
    from maglev.asymptotic import Classification
    from maglev.experiments import experiment
    from verify import tolerances as T
    from verify.decision import TENDS_TO_ZERO, limit_of_run

    tol = T.TOL_ERROR_M
    sc = experiment(1, 2).with_updates({"solver.t_end": 20.0})
    asked = []

    def classify_as(kind):
        def classify(s):
            asked.append(s.solver.t_end)
            return Classification(kind, "test", rate_per_s=1e-3, time_to_tolerance_s=5e3)
        return classify

    horizon, stalled = _m(300 * tol), {**_m(170 * tol), "_long": True}
    assert limit_of_run(sc, _m(0.5 * tol), None, classify_as("persistent"))["kind"] == "converged" and not asked
    halved = limit_of_run(sc, horizon, _m(100 * tol), classify_as("persistent"))
    assert halved["kind"] == "converging" and halved["rate_per_s"] > 0 and not asked
    for kind in ("converging", "persistent", "diverging", "undecided"):
        lim = limit_of_run(sc, horizon, stalled, classify_as(kind))
        assert lim["kind"] == kind and (kind in TENDS_TO_ZERO) == (kind == "converging")
    assert asked and all(t == T.LONG_FACTOR * 20.0 for t in asked)  # classified at the horizon that decided
    stop = limit_of_run(sc, horizon, {**_m(0.0, status="contact"), "t_event": 30.0}, classify_as("converging"))
    assert stop["kind"] == "stopped" and "track" in stop["premise"]


def test_corpus_points_are_points_of_their_spaces():
    from verify.corpus import CORPUS, corpus_points, unit_point
    from verify.space import SPACES

    assert CORPUS, "the corpus is empty"
    for name, entries in CORPUS.items():
        space = SPACES[name]
        for e, u in zip(entries, corpus_points(name)):
            assert e["found"] and e["shows"]
            pt = space.point(u)
            for k, v in e["point"].items():
                assert pt[k] == pytest.approx(v, rel=1e-12) if not isinstance(v, str) else pt[k] == v
            for d in space.dims:  # every coordinate not named is the paper's value
                if d.name not in e["point"]:
                    assert pt[d.name] == d.nominal
    with pytest.raises(ValueError, match="not coordinates"):
        unit_point(SPACES["full-model"], {"k": 1.0})


def test_the_corpus_joins_the_monte_carlo_sample_of_its_space():
    from verify.claims import PROFILES, Context
    from verify.corpus import CORPUS
    from verify.space import FULL

    quick = PROFILES["quick"]
    tiny = type(quick)("tiny", {**quick.mc, "full-model": 2}, 1, 10, 1, True, 0)
    mc = Context(tiny).monte_carlo(FULL)
    assert mc["n"] == 2 and len(mc["scenarios"]) == 2 + len(CORPUS["full-model"]) == len(mc["U"])
    assert mc["scenarios"][2].reference.omega == pytest.approx(CORPUS["full-model"][0]["point"]["omega"])


def test_undecided_runs_are_neither_successes_nor_failures():
    for status in ("step-limit", "error"):
        m = _m(0.0, status)
        assert C.undecided(m) and not C.stopped(m) and not C.converged(m)
    assert C.stopped(_m(0.0, "no-liftoff")) and C.stopped(_m(0.0, "contact"))
