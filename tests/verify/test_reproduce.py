"""Tests of verify.reproduce and verify.figures: the committed results match the code, the
tolerance means what it says, the "error at 5 s" is the windowed peak it claims to be."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from maglev import output, simulate
from verify import reproduce as R
from maglev.paper import PASSIVE_KF as PAPER_KF
from maglev.paper import REPORTED as PAPER_NUMBERS

COMMITTED = output.repo_root() / "results" / "paper" / "table.json"


@pytest.fixture(scope="module")
def design_runs():
    return R.run_matrix(models=("design",))


def _same(a, b, rel=1e-9):
    if a is None or b is None:
        return a is b
    if isinstance(a, str) or isinstance(b, str):
        return a == b
    return math.isclose(a, b, rel_tol=rel, abs_tol=1e-15)


def test_committed_design_column_matches_the_code(design_runs):
    """results/paper/table.json must be what the current code computes (design-model column)."""
    committed = json.loads(COMMITTED.read_text())
    assert committed["lmi_gains"] == R.lmi_gains(), "LMI gains changed since results/paper was generated: re-run " \
                                                   "'maglev-ftc reproduce'"
    fresh = R.design_column(R.claim_rows(design_runs))
    old = {r["id"]: r["design"] for r in committed["rows"]}
    assert set(fresh) == set(old)
    for rid, cell in fresh.items():
        ref = old[rid]
        assert cell["status"] == ref["status"], rid
        assert cell["reproduced"] == ref["reproduced"], rid
        assert _same(cell["value"], ref["value"]), (rid, cell["value"], ref["value"])


def test_committed_table_md_lists_every_row():
    text = (COMMITTED.parent / "table.md").read_text()
    for rid, *_rest, label in R.ROWS:
        assert label in text, rid
    assert "Reproduction tolerance" in text


@pytest.mark.parametrize("kind,paper,sim,expected", [
    ("pct", 5.5, 5.5 * 1.19, True), ("pct", 5.5, 5.5 * 0.81, True), ("pct", 5.5, 5.5 * 1.21, False),
    ("pct", 9.0, 1.58, False), ("bound", 0.5, 0.5, True), ("bound", 0.5, 0.51, False),
    ("overshoot", 0.0, 0.99, True), ("overshoot", 0.0, 1.01, False), ("pct", 5.5, None, False),
    ("pct", 5.5, math.nan, False), ("bound", 9.0, math.inf, False),
])
def test_judge_applies_the_stated_tolerance(kind, paper, sim, expected):
    assert R.judge(kind, paper, sim) is expected


def test_judge_rejects_unknown_kind():
    with pytest.raises(ValueError, match="kind"):
        R.judge("median", 1.0, 1.0)


def test_scenarios_are_the_paper_experiments():
    sc = R.case_scenario(2, 2, "passive-paper-kf", "realistic")
    passive = sc.section("passive")
    assert sc.controller == "passive" and (passive.kp, passive.kd) == PAPER_KF
    assert sc.reference.kind == "sine" and sc.fault_left.kind == "abrupt" and sc.fault_left.degree == 0.5
    assert sc.first_fault_time == 5.0 and sc.model.plant == "full"
    sc = R.case_scenario(1, 1, "adaptive", "design")
    assert sc.model.plant == "simplified" and sc.first_fault_time is None and sc.reference.target == 0.012


def test_bad_names_say_what_is_allowed():
    with pytest.raises(ValueError, match="model must be one of"):
        R.case_scenario(1, 1, "adaptive", "ideal-ish")
    with pytest.raises(ValueError, match="controller must be one of"):
        R.controller_updates("pid")
    with pytest.raises(ValueError, match="needs a scenario with a fault"):
        R.error_at_fault_pct([R.case_scenario(1, 1, "adaptive", "design")])


def test_lmi_column_uses_the_certified_gains_of_the_data_file(design_runs):
    """The passive-LMI runs use exactly maglev/data/passive_gains.json (written by 'lmi design')."""
    from maglev import paper

    g = paper.passive_gains()
    for run in design_runs.values():
        if run.controller == "passive-lmi":
            p = run.scenario.section("passive")
            assert (p.kp, p.kd, p.kp_cross, p.kd_cross) == (g["kp"], g["kd"], g["kp_cross"], g["kd_cross"])


@pytest.mark.parametrize("model,controller", [("design", "adaptive"), ("realistic", "passive-lmi"),
                                              ("design", "passive-paper-kf")])
def test_error_at_fault_is_the_peak_in_the_window_after_the_fault(model, controller):
    """The truncated kernel run's peak equals the peak of the full run's signals in [5, 6] s."""
    sc = R.case_scenario(1, 2, controller, model)
    res = simulate(sc)
    s = res.signals
    w = (s["t"] >= 5.0 - 1e-9) & (s["t"] <= 5.0 + R.TOLERANCE.fault_window_s + 1e-9)
    from_signals = float(np.max(100 * np.abs(s["z1"][w] - s["x_d"][w]) / s["x_d"][w]))
    got = R.error_at_fault_pct([sc])[0]
    assert got["status"] == "ok"
    # Same trajectory up to the fault; after it the truncated run's steps land on its own end,
    # so the two differ at the integration tolerance (rtol 1e-8; measured 8e-9 on the passive
    # run). The kernel locates the peak between steps, the signals sample it every
    # solver.record_dt: the kernel's is at least as large, up to that tolerance, and close.
    assert got["value"] >= from_signals * (1 - 10 * sc.solver.rtol)
    assert got["value"] == pytest.approx(from_signals, rel=0.02)


def test_the_truncated_run_is_the_full_run_up_to_its_last_step():
    """The horizon only clips the step that crosses it: every recorded point before the last
    few is bit-identical to the full run's, and the last ones agree to the tolerance."""
    sc = R.case_scenario(2, 2, "passive-paper-kf", "design")
    full = simulate(sc)
    short = simulate(sc.with_updates({"solver.t_end": 6.0}))
    k = len(short.signals["t"])
    np.testing.assert_array_equal(short.signals["t"], full.signals["t"][:k])
    a, b = short.signals["z1"], full.signals["z1"][:k]
    same = np.flatnonzero(a != b)
    assert same.size == 0 or short.signals["t"][same[0]] > 5.9, "a step well before the horizon changed"
    assert np.max(np.abs(a - b)) < 1e-9


def test_a_run_that_drops_reproduces_nothing(design_runs):
    rows = {r["id"]: r for r in R.claim_rows(design_runs)}
    run = design_runs[R.run_key(1, 2, "passive-paper-kf", "design")]
    if run.summary["status"] != "ok":
        assert rows["exp1_passive_kf_err"]["design"]["reproduced"] is False
    md = R.render_table_md(list(rows.values()))
    assert md.count("\n|") == len(R.ROWS) + 1


def test_rows_cover_every_paper_number():
    used = {pkey for _, pkey, *_ in R.ROWS if pkey}
    assert used == set(PAPER_NUMBERS)


def test_cli_writes_the_table(tmp_path, capsys):
    from maglev.cli import main

    assert main(["reproduce", "--out", str(tmp_path), "--no-figures", "--no-calibrate", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [r["id"] for r in doc["rows"]] == [r[0] for r in R.ROWS]
    assert (tmp_path / "table.md").exists() and (tmp_path / "table.json").exists()
    saved = json.loads((tmp_path / "table.json").read_text())
    assert "provenance" in saved and saved["provenance"]["command"].startswith("maglev-ftc reproduce")


def test_cli_refuses_bad_threads(capsys):
    from maglev.cli import main

    assert main(["reproduce", "--threads", "0", "--no-figures", "--no-calibrate"]) == 2
    assert "--threads" in capsys.readouterr().err


def test_figure_is_drawn_with_its_runs(design_runs, tmp_path):
    from verify.figures import PAPER_FIGURES, draw_figure

    assert sorted(PAPER_FIGURES) == list(range(4, 18))
    meta = draw_figure(8, design_runs, tmp_path / "fig08.png")
    assert (tmp_path / "fig08.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert meta["runs"] == [R.run_key(1, 2, "adaptive", "design")]


def test_committed_figures_exist():
    from verify.figures import PAPER_FIGURES, figure_file

    for n in PAPER_FIGURES:
        assert (COMMITTED.parent / figure_file(n)).exists(), n


def test_docs_block_shows_the_committed_table_and_figures():
    page = (output.repo_root() / R.DOC_PAGE).read_text()
    i, j = page.find(R.DOC_BEGIN), page.find(R.DOC_END)
    assert 0 <= i < j, f"{R.DOC_PAGE}: no generated reproduce block"
    block = page[i:j]
    table = (COMMITTED.parent / "table.md").read_text()
    for line in table.splitlines():
        if line.startswith("|"):
            assert line in block, f"{R.DOC_PAGE}'s block is stale (run 'maglev-ftc reproduce --docs-only'): {line}"
    for n in R.DOC_FIGURES:  # linked relative to docs/, and there
        assert f"](../results/paper/fig{n:02d}.png)" in block
        assert (output.repo_root() / "results" / "paper" / f"fig{n:02d}.png").exists()


def test_update_doc_touches_only_its_block(tmp_path):
    page = tmp_path / "reproduce.md"
    other = "<!-- BEGIN core -->\ncore text\n<!-- END core -->\n"
    page.write_text("# x\n\n" + other + f"{R.DOC_BEGIN}\nold\n{R.DOC_END}\n" + other.replace("core", "lmi"))
    R.update_doc("new block", page)
    text = page.read_text()
    assert f"{R.DOC_BEGIN}\nnew block\n{R.DOC_END}" in text
    assert other in text and other.replace("core", "lmi") in text and "old" not in text
    no_block = tmp_path / "other.md"
    no_block.write_text("no blocks here\n")
    with pytest.raises(ValueError, match="no <!-- BEGIN reproduce -->"):
        R.update_doc("x", no_block)


def test_the_denominator_reading_is_configurable(design_runs):
    """The paper does not say what its percentages are of; both readings are available."""
    ref = {r["id"]: r for r in R.claim_rows(design_runs)}
    tgt = {r["id"]: r for r in R.claim_rows(design_runs, R.Tolerance(error_denominator="target"))}
    run = design_runs[R.run_key(2, 2, "adaptive", "design")]
    assert ref["exp2_adaptive_err"]["design"]["value"] == run.summary["error_at_fault_pct"]
    assert tgt["exp2_adaptive_err"]["design"]["value"] == run.summary["error_at_fault_pct_of_target"]
    # x_d(5 s) = 12 + 2 sin(10) mm = 10.9 mm < 12 mm: the target reading is the smaller one.
    assert tgt["exp2_adaptive_err"]["design"]["value"] < ref["exp2_adaptive_err"]["design"]["value"]
    # Exp 1's reference is the 12-mm target itself at 5 s: both readings agree (1-ms samples vs steps).
    assert tgt["exp1_adaptive_err"]["design"]["value"] == pytest.approx(ref["exp1_adaptive_err"]["design"]["value"],
                                                                        rel=1e-3)
    with pytest.raises(ValueError, match="error_denominator"):
        R.Tolerance(error_denominator="mean")
    with pytest.raises(ValueError, match="rel_error"):
        R.Tolerance(rel_error=0.0)


def test_docs_block_from_results_outside_the_checkout(tmp_path):
    (tmp_path / "table.md").write_text("# title\n\n| a | b |\n|---|---|\n")
    block = R.docs_block(tmp_path, "What it means.")
    assert "| a | b |" in block and "What it means." in block
    assert f"]({tmp_path.resolve().as_posix()}/fig08.png)" in block
