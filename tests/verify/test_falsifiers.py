"""PSY-TaLiRo as a second falsifier, the comparison report, the interchange records, and the
command line's answers to bad input. Tiny budgets: the committed report is made by
``maglev-ftc verify --compare-falsifiers`` (results/verify/falsifiers.md)."""

import builtins
import json

import pytest

pytest.importorskip("staliro")
pytest.importorskip("rtamt")

from maglev.cli import main
from maglev.params import Scenario
from maglev.simulate import simulate
from verify import falsifiers as FZ
from verify import stl
from verify.claims import formula_margin
from verify.falsify import falsify, using
from verify.space import GLOBAL, PAPER


@pytest.mark.parametrize("optimizer", ["psytaliro:uniform", "psytaliro:annealing"])
def test_psytaliro_falsifies_sqrt_feasibility_at_the_papers_gains(optimizer):
    rep = falsify(PAPER, formula_margin("sqrt-feasibility"), n_runs=2, budget=60, root_seed=7, falsifier=optimizer)
    s = rep.summary()
    assert s["searcher"].startswith("PSY-TaLiRo")
    assert s["falsification_rate"] > 0 and all(n <= 60 for n in s["simulations_to_falsify"])
    best = rep.best()
    m = simulate(PAPER.scenario(best.best_u), record=False, monitors=formula_margin("sqrt-feasibility").monitors).flat
    assert m["rho:sqrt-feasibility"] == best.best_margin < 0  # the cost PSY-TaLiRo saw is the formula's robustness


def test_a_formula_that_holds_comes_back_empty_within_the_budget():
    margin = stl.Monitors({"horizon": "always(t <= T)"})
    from verify.search import FormulaMargin

    for fz in ("de", "psytaliro:uniform", "psytaliro:annealing"):
        rep = falsify(GLOBAL, FormulaMargin("horizon", margin), n_runs=1, budget=12, root_seed=3, falsifier=fz)
        assert rep.rate == 0.0 and rep.runs[0].simulations == 12, fz


def test_the_active_falsifier_is_the_one_the_claims_use():
    with using("psytaliro:uniform"):
        rep = falsify(GLOBAL, formula_margin("global-stability"), n_runs=1, budget=8, root_seed=1)
    assert rep.searcher.startswith("PSY-TaLiRo") and "UniformRandom" in rep.searcher
    assert falsify(GLOBAL, formula_margin("global-stability"), n_runs=1, budget=8, root_seed=1).searcher.startswith("scipy")


@pytest.fixture(scope="module")
def tiny_report(tmp_path_factory):
    doc = FZ.compare(seeds=2, budget=12, only=["global-stability"])
    out = tmp_path_factory.mktemp("fz")
    paths = FZ.write(doc, out)
    return doc, out, paths


def test_the_report_has_arch_comp_columns_for_every_falsifier(tiny_report):
    doc, out, paths = tiny_report
    assert {r["falsifier"] for r in doc["rows"]} == set(FZ.COMPARED)
    for r in doc["rows"]:
        assert r["runs"] == 2 and r["budget"] == 12
        assert r["falsification_rate"] == 1.0  # the global space is mostly contact
    for run in doc["runs"]:
        assert {"instance", "property", "falsified", "simulations", "time", "input"} <= set(run)
    text = (out / "falsifiers.md").read_text()
    assert "global-stability" in text and "PSY-TaLiRo DualAnnealing" in text


def test_a_confirmed_counterexample_record_replays(tiny_report, capsys):
    doc, out, paths = tiny_report
    records = sorted((out / "counterexamples").glob("*.json"))
    assert records, "no confirmed counterexample in the tiny report"
    rec = json.loads(records[0].read_text())
    for key in ("instance", "property", "falsified", "simulations", "time", "input", "set", "formula", "robustness",
                "params", "oracle"):
        assert key in rec, key
    assert rec["confirmed"] and rec["oracle"]["oracle_shows_failure"] and rec["robustness"] < 0
    # the --set list alone gives the same scenario
    from maglev.cli import parse_set

    sc = Scenario().with_updates(parse_set(rec["set"]))
    assert sc == Scenario.from_dict(rec["params"])
    # maglev-ftc simulate --from replays it: the same run, the same robustness
    assert main(["simulate", "--from", str(records[0]), "--json"]) == 0
    replay = json.loads(capsys.readouterr().out)
    m = simulate(sc, record=False, monitors=stl.Monitors({"p": rec["formula"]})).flat
    assert replay["status"] == m["status"]
    assert m["rho:p"] == pytest.approx(rec["robustness"], rel=1e-12, abs=0.0)


def test_simulate_from_reads_a_set_list_and_multi_record_files(tmp_path, capsys):
    sc = GLOBAL.scenario(GLOBAL.nominal_u())
    rec = {"instance": "global", "property": "p", "set": FZ.set_list(sc)}
    one = tmp_path / "set.json"
    one.write_text(json.dumps(rec))
    assert main(["simulate", "--from", str(one), "--json"]) == 0
    first = json.loads(capsys.readouterr().out)
    lines = tmp_path / "many.jsonl"
    other = {"params": sc.with_updates({"reference.target": 0.014}).to_dict()}
    lines.write_text(json.dumps(rec) + "\n" + json.dumps(other) + "\n")
    assert main(["simulate", "--from", str(lines), "--record", "1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["status"] == first["status"]
    assert main(["simulate", "--from", str(lines)]) == 2
    err = capsys.readouterr().err
    assert "--record N" in err and len(err.strip().splitlines()) == 1
    assert main(["simulate", "--from", str(lines), "--record", "3"]) == 2
    assert "--record" in capsys.readouterr().err


def _one_line_error(capsys, argv, pattern):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and pattern in err, err
    return err


def test_bad_input_is_one_line_and_exit_2(capsys, monkeypatch):
    _one_line_error(capsys, ["verify", "--falsifier", "simulated-annealing"], "--falsifier")
    _one_line_error(capsys, ["verify", "--formula", "always(gap9 >= min_gap)", "--space", "theorem"],
                    "signal 'gap9'")
    _one_line_error(capsys, ["verify", "--formula", "always(eventually(z1 >= 0))", "--space", "theorem"], "nested")
    _one_line_error(capsys, ["verify", "--formula", "always(z1 >= 0)"], "--space")
    err = _one_line_error(capsys, ["verify", "--formula", "always(z1 >= )", "--space", "theorem"], "expected ')'")
    assert "error: --formula: " in err   # the flag as typed, not the parser's own 'formula'
    _one_line_error(capsys, ["verify", "--seeds", "3"], "--compare-falsifiers")
    _one_line_error(capsys, ["verify", "--compare-falsifiers", "--seeds", "0"], "--seeds")
    real_import = builtins.__import__

    def no_staliro(name, *args, **kw):
        if name == "staliro" or name.startswith("staliro."):
            raise ImportError("no staliro")
        return real_import(name, *args, **kw)

    monkeypatch.setattr(builtins, "__import__", no_staliro)
    err = _one_line_error(capsys, ["verify", "--falsifier", "psytaliro", "--only", "global-stability"], "not installed")
    assert "pip install" in err
    _one_line_error(capsys, ["verify", "--compare-falsifiers"], "not installed")


def test_formula_of_ones_own_over_a_space(capsys):
    assert main(["verify", "--formula", "always[T - w : T](abs(z1 - x_d) <= TOL_ERROR_M)", "--space", "global",
                 "--falsifier", "psytaliro:uniform", "--seeds", "1", "--budget", "6"]) == 0
    out = capsys.readouterr().out
    assert "falsification rate" in out and "PSY-TaLiRo UniformRandom" in out


def test_hypothesis_climbs_the_formulas_robustness_and_the_margin_decides():
    """A guide (the formula's robustness) steers hypothesis's target; the failure is the margin's."""
    from verify.falsify import hypothesis_search

    guide = formula_margin("global-stability")
    out = hypothesis_search(GLOBAL, lambda m, sc: 1.0, 6, derandomize=True, guide=guide)
    assert out["guide"] == "global-stability" and not out["falsified"]
    assert out["min_decision_margin"] == 1.0
    assert out["min_margin"] < 0  # the global space is mostly contact: the formula's robustness goes negative
    with pytest.raises(ValueError, match="guide"):
        hypothesis_search(GLOBAL, guide, 2, guide=guide)


def test_claim_monitors_keep_to_the_signals_a_law_records():
    """verify --controller: a law without the paper's adaptive estimate is monitored on the
    formulas over signals it records (the estimate's formula drops out, convergence stays)."""
    from pathlib import Path

    from maglev.registry import get_law
    from verify.claims import space_formulas, space_monitors

    assert set(space_monitors("theorem").formulas) == set(space_formulas("theorem"))
    law_file = Path(__file__).resolve().parents[2] / "examples" / "ism-law" / "src" / "maglev_ism" / "law.py"
    ism = get_law(f"{law_file}:LAW")
    kept = space_monitors("theorem", ism).formulas
    assert "theorem1-convergence" in kept and "adaptation-estimate" not in kept
    assert all(f.signals <= set(stl.signals_of(ism)) for f in kept.values())


def test_the_committed_comparison_is_complete_and_in_step_with_the_code():
    """results/verify/falsifiers.md: 10 seeds at the default budget, every claim formula with a
    space for every falsifier, and the text the current code renders from its falsifiers.json."""
    from maglev.output import repo_root

    root = repo_root() / "results" / "verify"
    doc = json.loads((root / "falsifiers.json").read_text())
    assert (doc["seeds"], doc["budget"]) == (FZ.DEFAULT_SEEDS, FZ.DEFAULT_BUDGET)
    assert {(r["property"], r["falsifier"]) for r in doc["rows"]} == {
        (t.name, f) for t in FZ.targets() for f in FZ.COMPARED}
    assert all(r["runs"] == FZ.DEFAULT_SEEDS for r in doc["rows"])
    assert (root / "falsifiers.md").read_text() == FZ.markdown(doc)


def test_committed_counterexample_records_replay_with_their_robustness(capsys):
    """Three of the committed records (one per falsifier), replayed at the current code."""
    from maglev.output import repo_root

    records = sorted((repo_root() / "results" / "verify" / "counterexamples").glob("global-stability--*.json"))
    assert len(records) == len(FZ.COMPARED)
    for path in records:
        rec = json.loads(path.read_text())
        assert rec["confirmed"] and rec["robustness"] < 0
        capsys.readouterr()
        assert main(["simulate", "--from", str(path), "--json"]) == 0
        replay = json.loads(capsys.readouterr().out)
        sc = Scenario.from_dict(rec["params"])
        m = simulate(sc, record=False, monitors=stl.Monitors({"p": rec["formula"]})).flat
        assert replay["status"] == m["status"] == rec["oracle"]["kernel"]["status"]
        assert m["rho:p"] == pytest.approx(rec["robustness"], rel=1e-12, abs=0.0)


def test_a_derandomized_search_draws_the_same_examples_whatever_the_projects_source(tmp_path, monkeypatch):
    """hypothesis mines the literals of every local module loaded and draws some values from
    them; verify's searches switch that off (verify.falsify.without_source_constants), so a
    module with new constants, imported between two derandomized searches, changes nothing.
    (Without the switch the two searches part at the third example: measured, with the
    integrator's BDF constants, and with the module below.)"""
    import sys

    import verify.falsify as F
    from verify.space import THEOREM

    class Space:
        name = "theorem"
        ndim = THEOREM.ndim

        def __init__(self):
            self.draws = []

        def strategy(self):
            return THEOREM.strategy()

        def scenario(self, u):
            self.draws.append(tuple(u))

    class Flat:
        flat = {}

    monkeypatch.setattr(F, "simulate", lambda sc, **kw: Flat())
    margin = lambda m, sc: 1.0  # noqa: E731 - never fails: every example is drawn, none shrunk

    def search():
        sp = Space()
        res = F.hypothesis_search(sp, margin, 40, derandomize=True)
        return sp.draws, res

    first, res = search()
    # a local module full of constants in the search's range, as an edit of the project would add
    (tmp_path / "fresh_constants_mod.py").write_text(
        "K = [" + ", ".join(f"{(-1) ** i * (i + 0.5) / 97:.17g}" for i in range(90)) + "]\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import fresh_constants_mod  # noqa: F401

    second, _ = search()
    sys.modules.pop("fresh_constants_mod", None)
    assert len(first) == 40 and first == second
    assert res["source_constants"] is False
