"""Where verify writes a partial run, what its report says, and the figures it leaves (issue 13)."""

from __future__ import annotations

import json

from maglev.cli import main

ONE = "exp1-liftoff"  # two simulations: the cheapest claim, and it has a counterexample figure


def test_a_partial_run_goes_to_its_own_subdirectory_and_says_so(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["verify", "--only", ONE, "-q"]) == 0
    out = tmp_path / "results" / "verify" / f"partial-only-{ONE}"
    doc = json.loads((out / "claims.json").read_text())
    assert doc["partial"] is True and doc["selection"] == {"only": [ONE]}
    assert [c["id"] for c in doc["claims"]] == [ONE]
    md = (out / "claims.md").read_text()
    assert "**Partial report**" in md and f"--only {ONE}" in md
    assert not (tmp_path / "results" / "verify" / "claims.json").exists()
    assert str(out) in capsys.readouterr().out


def test_figures_of_claims_not_run_are_removed_and_a_complete_report_is_kept(tmp_path, capsys):
    stale = tmp_path / "counterexample-global-stability.png"
    mine = tmp_path / "notes.png"
    stale.write_text("old")
    mine.write_text("not the suite's")
    assert main(["verify", "--only", ONE, "--out", str(tmp_path), "-q"]) == 0
    assert not stale.exists() and mine.exists()
    doc = json.loads((tmp_path / "claims.json").read_text())
    figures = {c["counterexample"]["figure"] for c in doc["claims"] if c["counterexample"]}
    assert all((tmp_path / f).exists() for f in figures)

    complete = tmp_path / "complete"
    complete.mkdir()
    (complete / "claims.json").write_text(json.dumps({"claims": [], "profile": "quick"}))
    capsys.readouterr()
    assert main(["verify", "--only", ONE, "--out", str(complete)]) == 2
    assert "complete report" in capsys.readouterr().err
    assert json.loads((complete / "claims.json").read_text()) == {"claims": [], "profile": "quick"}


def test_only_claims_that_do_not_apply_to_the_law_is_a_conflict(tmp_path, monkeypatch, capsys):
    from verify.claims import APPLIES_TO, CLAIMS, not_applicable

    paper_only = [c.id for c in CLAIMS if not_applicable(c.id, "passive") is not None]
    assert paper_only, APPLIES_TO
    monkeypatch.chdir(tmp_path)
    assert main(["verify", "--controller", "passive", "--only", paper_only[0]]) == 2
    assert "conflicts with --controller passive" in capsys.readouterr().err


def test_another_long_factor_is_a_partial_report_that_says_so(tmp_path, monkeypatch, capsys):
    from verify import tolerances as T

    monkeypatch.chdir(tmp_path)
    before = T.LONG_FACTOR
    assert main(["verify", "--only", ONE, "--long-factor", "64", "-q"]) == 0
    assert T.LONG_FACTOR == before  # restored after the run
    out = tmp_path / "results" / "verify" / f"partial-only-{ONE}-long_factor-64.0"
    doc = json.loads((out / "claims.json").read_text())
    assert doc["partial"] is True and doc["selection"] == {"only": [ONE], "long_factor": 64.0}
    assert doc["tolerances"]["LONG_FACTOR"] == 64.0
    md = (out / "claims.md").read_text()
    assert "--long-factor 64" in md and "looked at over 64x their horizon" in md and "decision horizon" not in md
    # the default factor, given explicitly, is the default report
    assert main(["verify", "--only", ONE, "--long-factor", str(before), "-q"]) == 0
    assert (tmp_path / "results" / "verify" / f"partial-only-{ONE}" / "claims.json").exists()


def test_a_bad_long_factor_is_one_line_and_exit_2(capsys):
    for argv in (["--long-factor", "4"], ["--long-factor", "nan"], ["--long-factor", "1e9"],
                 ["--long-factor", "64", "--compare-falsifiers"]):
        capsys.readouterr()
        assert main(["verify", *argv]) == 2, argv
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and "--long-factor" in err and "Traceback" not in err, err
