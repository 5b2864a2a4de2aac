"""STL requirements: the kernel's compiled monitors against RTAMT, the reference semantics.

The main check simulates random points of every verify space (stopped runs included), computes
each formula's robustness with the kernel's monitors while it integrates (no signals stored)
and with RTAMT's offline discrete-time interpreter on the signals the same run records at the
monitors' samples, and asks them to agree to 1e-9 relative; verify.stl's numpy evaluator (what
the oracle's confirmation computes on the oracle's trajectory) does the same arithmetic in the
same order as the kernel and must give the kernel's number exactly, which pins the kernel's
monitor arithmetic bit for bit. The default run takes a few dozen trajectories (RTAMT: those of
at most RTAMT_MAX_SAMPLES samples); ``-m slow`` a few hundred per space, RTAMT on every one.
"""

import math

import numpy as np
import pytest

pytest.importorskip("rtamt")

from maglev.errors import ParameterError, UsageError
from maglev.experiments import experiment
from maglev.simulate import simulate, simulate_batch
from verify import stl
from verify.claims import REQUIREMENTS, space_formulas
from verify.space import SPACES

#: Formulas beyond the claims', so that every operator, kind of signal and window is compared:
#: eventually, or, not, implies, windows from the fault time, currents, gaps, the time signal.
EXTRA = {
    "peak-after-fault": "eventually[t_f : T](abs(z1 - x_d) >= 0.001 * x_d) or eventually[t_f : T](abs(z2 - x_d) >= 0.001 * x_d)",
    "current-bound": "always[0 : t_f + 1]((i_act1 <= 60) and (i_cmd2 <= 60))",
    "gap-or-late": "always((gap1 > min_gap) or (t >= T - w))",
    "not-near-track": "not eventually(gap1 <= 2 * min_gap)",
    "settle-window": "always[t_f + 0.5 : t_f + 2](abs(z1 - x_d) <= 0.5 * band * target)",
    "forces": "always[t_cmd : T](force1 + force2 >= 0.5 * (M1 + M2) * 9.8)",
}


def _formulas(space_name: str, law) -> dict:
    out = dict(space_formulas(space_name))
    for name, text in EXTRA.items():
        if "t_f" in text and space_name == "global":
            continue  # no fault in the global space
        out[name] = text
    return {k: v for k, v in out.items() if law.feasibility or "feas" not in v}


def _close(a: float, b: float) -> bool:
    if a == b or (math.isnan(a) and math.isnan(b)):
        return True
    return abs(a - b) <= 1e-9 * max(abs(a), abs(b))


def _same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


#: The default run asks RTAMT only about traces of at most this many samples. Its offline
#: interpreter's windows cost it time quadratic in a trace's length: 0.1-1.4 s for the 800-6 000
#: samples of most theorem points, 21 s for the one of 23 000 (of 31 s for the test's twelve).
#: Every point is still compared with verify.stl's numpy evaluator, bit for bit; the slow runs
#: ask RTAMT about every trace.
RTAMT_MAX_SAMPLES = 8000


def _compare(space_name: str, n: int, seed: int, monitor_dt=None, rtamt_max_samples: int | None = None) -> dict:
    space = SPACES[space_name]
    U = space.sample(n, np.random.SeedSequence(seed))
    scs = [space.scenario(u) for u in U]
    if monitor_dt is not None:
        scs = [sc.with_updates({"solver.monitor_dt": monitor_dt}) for sc in scs]
    mons = stl.Monitors(_formulas(space_name, scs[0].law))
    batch = simulate_batch(scs, monitors=mons)  # metrics only, as the Monte Carlo runs them
    statuses = []
    rtamt = 0
    for sc, m in zip(scs, batch):
        if m["status"] == "error":
            continue
        res = stl.record(sc, mons)
        tr = stl.trace(res)
        statuses.append(m["status"])
        ask_rtamt = rtamt_max_samples is None or len(tr) <= rtamt_max_samples
        rtamt += ask_rtamt
        for name, f in mons.formulas.items():
            kernel = m[stl.robustness_key(name)]
            assert res.flat[stl.robustness_key(name)] == kernel  # recording changes nothing
            if ask_rtamt:
                ref = stl.rtamt_robustness(f, res, tr)
                assert _close(kernel, ref), (space_name, name, kernel, ref, sc.to_dict())
            # the numpy evaluator (the oracle's confirmation uses it): the same semantics, and the
            # same arithmetic in the same order as the kernel's monitors, so the same number
            mine = stl.robustness(f, tr, sc)
            assert _same(mine, kernel), (space_name, name, mine, kernel, sc.to_dict())
    return {"runs": len(statuses), "stopped": sum(s != "ok" for s in statuses), "rtamt": rtamt}


@pytest.mark.parametrize("space_name", sorted(SPACES))
def test_compiled_robustness_is_rtamts_at_the_accepted_points(space_name):
    n = 12 if space_name != "global" else 16
    out = _compare(space_name, n, 20260101, rtamt_max_samples=RTAMT_MAX_SAMPLES)
    assert out["runs"] >= n - 1
    assert out["rtamt"] >= n // 2  # the cut takes the longest traces only
    if space_name == "global":
        assert out["stopped"] >= 3  # contact runs are in the comparison


@pytest.mark.parametrize("space_name", ["theorem", "global"])
def test_compiled_robustness_is_rtamts_on_a_uniform_grid(space_name):
    out = _compare(space_name, 6, 20260102, monitor_dt=0.01)
    if space_name == "global":
        assert out["stopped"] >= 1


@pytest.mark.slow
@pytest.mark.parametrize("space_name", sorted(SPACES))
@pytest.mark.parametrize("monitor_dt", [None, 0.005])
def test_compiled_robustness_is_rtamts_thorough(space_name, monitor_dt):
    out = _compare(space_name, 200 if monitor_dt is None else 60, 20260103, monitor_dt)
    assert out["runs"] >= (190 if monitor_dt is None else 55)


def test_monitors_change_no_other_metric_and_a_batch_equals_single_runs():
    sc = experiment(1, 2)
    mons = stl.Monitors(space_formulas("theorem"))
    plain = simulate(sc, record=False).flat
    single = simulate(sc, record=False, monitors=mons).flat
    batch = simulate_batch([sc, sc.with_updates({"fault_left.degree": 0.3})], monitors=mons)[0]
    for key, v in plain.items():
        assert single[key] == v or (v != v and single[key] != single[key]), key
    assert {k: v for k, v in single.items() if k.startswith("rho:")} == {k: v for k, v in batch.items() if k.startswith("rho:")}


def test_a_stopped_run_is_held_where_it_stopped():
    """The passive law with the paper's K_f drops onto its skids: the tail window sees the magnet
    at the rest gap, 8 mm from its target (not an empty, vacuously satisfied window)."""
    sc = experiment(1, 2, "passive")
    m = simulate(sc, record=False, monitors=stl.Monitors({"conv": REQUIREMENTS["global-stability"].formula})).flat
    assert m["status"] == "drop"
    assert m["rho:conv"] == pytest.approx(1e-6 - (sc.plant.rest_gap - sc.reference.target), rel=1e-6)


def test_robustness_by_hand_on_the_papers_run():
    """Values a reader can check: 'always t <= T' is 0 at the horizon; the largest current of
    Experiment 1 case 2 is its max_current_a up to where the samples fall."""
    sc = experiment(1, 2)
    m = simulate(sc, record=False, monitors=stl.Monitors({
        "horizon": "always(t <= T)", "starts": "always[0 : 0](t <= 0)", "current": "eventually(i_act1 >= 0)",
        "empty": "always[T + 1 : T + 2](z1 <= 0)", "never": "eventually[T + 1 : T + 2](z1 >= 0)"})).flat
    assert m["rho:horizon"] == 0.0 and m["rho:starts"] == 0.0
    assert 0.99 * m["max_current_a_1"] <= m["rho:current"] <= m["max_current_a_1"]
    assert m["rho:empty"] == math.inf and m["rho:never"] == -math.inf


def test_bad_formulas_are_one_line_errors():
    law = experiment(1, 2).law
    with pytest.raises(UsageError, match="signal 'gap3'.*does not record"):
        stl.check_signals(stl.parse("always(gap3 >= min_gap)"), law)
    with pytest.raises(UsageError, match="nested temporal"):
        stl.parse("always(eventually[0 : 1](z1 >= 0))")
    with pytest.raises(UsageError, match="expected a comparison"):
        stl.parse("always(z1)")
    with pytest.raises(UsageError, match="interval bound may use constants only"):
        stl.parse("always[0 : z1](z1 >= 0)")
    passive = experiment(1, 2, "passive").law
    with pytest.raises(UsageError, match="feasibility margin"):
        stl.Monitors({"f": "always(feas1 >= 0)"}).program(experiment(1, 2, "passive"))
    assert "feas1" not in stl.signals_of(passive)


def test_the_grid_must_divide_the_horizon():
    # refused when the scenario is built (maglev.params), whether or not monitors will run
    with pytest.raises(ParameterError, match="solver.monitor_dt"):
        experiment(1, 2).with_updates({"solver.monitor_dt": 0.007})


def test_every_claim_has_a_requirement_and_its_formulas_parse_for_the_papers_law():
    from verify.claims import CLAIMS, requirement_formulas

    law = experiment(1, 2).law
    for c in CLAIMS:
        req = REQUIREMENTS[c.id]
        assert req.formula is not None or req.note, c.id
        for text in requirement_formulas(c.id).values():
            stl.check_signals(stl.parse(text), law)
        if req.space:
            assert req.space in SPACES


def test_rtamt_text_is_instantiated_in_samples():
    sc = experiment(1, 2).with_updates({"solver.monitor_dt": 0.01})
    res = stl.record(sc, stl.Monitors({"c": REQUIREMENTS["theorem1-convergence"].formula}))
    text = stl.rtamt_text(REQUIREMENTS["theorem1-convergence"].formula, res.scenario, stl.trace(res))
    assert text.startswith("(always[1400:1500](")  # [T - w, T] = [14, 15] s on a 10-ms grid
    assert "1e-06" in text


def test_the_requirement_row_counts_the_monte_carlo_robustness():
    """claims.json's requirement of a claim with a space carries its formulas' robustness over
    that space's Monte Carlo sample (the sample the verdict reads, corpus points included)."""
    from verify.claims import Profile, run_claims
    from verify.corpus import corpus_points

    tiny = Profile("tiny", {"theorem": 4, "paper-gains": 12, "full-model": 2, "global": 4}, de_runs=1,
                   de_budget=6, hypothesis_examples=2, derandomize=True, max_extended=2)
    rows, _ = run_claims(["sqrt-feasibility"], tiny, figures=False)
    req = rows[0]["requirement"]
    assert req["formulas"] == {"sqrt-feasibility": REQUIREMENTS["sqrt-feasibility"].formula}
    stat = req["monte_carlo_robustness"]["sqrt-feasibility"]
    assert stat["samples"] == 12 + len(corpus_points("paper-gains"))
    assert stat["negative"] + stat["undefined"] <= stat["samples"] and stat["min"] is not None


def test_every_formula_checked_on_experiments_names_its_trajectories():
    """A claim without a space states its formulas on the experiments its check simulates:
    each formula has at least one trajectory, and every trajectory names a formula."""
    from verify.claims import requirement_formulas

    for cid, req in REQUIREMENTS.items():
        names = set(requirement_formulas(cid))
        if req.space is None and names:
            assert req.on is not None and set(req.on) == names, cid
            assert all(len(runs) >= 1 for runs in req.on.values()), cid
        else:
            assert req.on is None, cid


def test_the_experiment_robustness_is_the_kernels_monitor_on_that_experiment():
    from verify.claims import experiment_robustness, requirement_formulas

    out = experiment_robustness("exp1-liftoff")
    (row,) = out["exp1-liftoff"]
    sc = experiment(1, 1)
    res = stl.record(sc, stl.Monitors({"f": requirement_formulas("exp1-liftoff")["exp1-liftoff"]}))
    assert row["on"] == "Experiment 1 case 1" and row["status"] == res.status
    assert row["robustness"] == res.flat[stl.robustness_key("f")]
    assert row["command"].startswith("maglev-ftc simulate")


def test_committed_verdicts_agree_with_the_sign_of_the_experiment_robustness():
    """In the committed claims.json, a claim checked on experiments holds exactly when its
    formulas are satisfied (robustness >= 0) on every trajectory its check simulates. The check
    and the formula are two statements of one requirement: if they part, one of them is wrong."""
    import json

    from maglev.output import repo_root

    doc = json.loads((repo_root() / "results" / "verify" / "claims.json").read_text())
    seen = 0
    for c in doc["claims"]:
        ex = (c.get("requirement") or {}).get("experiment_robustness")
        if not ex:
            continue
        seen += 1
        satisfied = all(r["robustness"] >= 0 for rows in ex.values() for r in rows)
        assert satisfied == (c["verdict"] in ("holds", "holds-under-premises")), (c["id"], c["verdict"], ex)
    assert seen == sum(1 for r in REQUIREMENTS.values() if r.on)
