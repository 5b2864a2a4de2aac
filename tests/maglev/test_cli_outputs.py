"""Where commands write (maglev.output), and conflicting flags on one command line (issue 13)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from maglev import output
from maglev.cli import main
from maglev.errors import UsageError


def test_default_out_dir_is_under_the_current_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert output.default_out_dir("verify") == tmp_path / "results" / "verify"
    assert output.repo_root() not in output.default_out_dir("verify").parents


def test_partial_dir_names_the_selection():
    base = Path("/r/verify")
    assert output.partial_dir(base, {"only": ["exp1-liftoff"]}) == base / "partial-only-exp1-liftoff"
    assert output.partial_dir(base, {"quick": True, "no-figures": True}) == base / "partial-quick-no-figures"
    long = output.partial_dir(base, {"only": [f"claim-number-{i}" for i in range(10)]})
    assert long.parent == base and len(long.name) <= len("partial-") + 51
    other = output.partial_dir(base, {"only": [f"claim-number-{i}" for i in range(11)]})
    assert other != long  # the hash tells selections with the same prefix apart


def test_a_partial_run_never_replaces_a_complete_report(tmp_path):
    output.refuse_partial_over_complete(tmp_path, "claims.json", True)  # nothing there yet
    (tmp_path / "claims.json").write_text(json.dumps({"partial": True}))
    output.refuse_partial_over_complete(tmp_path, "claims.json", True)  # partial over partial
    (tmp_path / "claims.json").write_text(json.dumps({"claims": []}))
    output.refuse_partial_over_complete(tmp_path, "claims.json", False)  # complete over complete
    with pytest.raises(UsageError, match="complete report"):
        output.refuse_partial_over_complete(tmp_path, "claims.json", True)


def test_remove_stale_touches_only_the_named_files(tmp_path):
    for name in ("counterexample-a.png", "counterexample-b.png", "mine.png"):
        (tmp_path / name).write_text("x")
    removed = output.remove_stale(tmp_path, {"counterexample-a.png", "counterexample-b.png", "counterexample-c.png"},
                                  {"counterexample-a.png"})
    assert removed == [tmp_path / "counterexample-b.png"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["counterexample-a.png", "mine.png"]


def test_source_checkout_and_the_developer_actions(tmp_path, monkeypatch):
    root = output.source_checkout()
    if root is None:
        pytest.skip("not run from a source checkout")
    monkeypatch.chdir(root)
    assert output.require_source_checkout("x") == root
    monkeypatch.chdir(tmp_path)
    with pytest.raises(UsageError, match="run it from the checkout's root"):
        output.require_source_checkout("x")
    monkeypatch.setattr(output, "repo_root", lambda: tmp_path)  # as if installed from a wheel
    assert output.source_checkout() is None
    with pytest.raises(UsageError, match="not in a checkout"):
        output.require_source_checkout("x")


def test_write_default_refuses_outside_the_checkout_root(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["lmi", "--write-default"]) == 2
    err = capsys.readouterr().err
    assert "lmi --write-default" in err and "developer action" in err
    assert not (tmp_path / "results").exists()


@pytest.mark.parametrize("argv, named", [
    (["simulate", "--fault", "left:0.5@5", "--set", "fault_left.degree=0.3"], "--set fault_left.degree conflicts with --fault"),
    (["simulate", "--fault", "left:0.5@5", "--set", "fault_left.duration=2"], "--set fault_left.duration conflicts with --fault"),
    (["simulate", "--reference", "step", "--set", "reference.kind=sine"], "conflicts with --reference"),
    (["simulate", "--t-end", "5", "--set", "solver.t_end=6"], "conflicts with --t-end"),
    (["simulate", "--from", "x.json", "--t-end", "5"], "--from"),
    (["params", "--laws", "--json"], "--laws conflicts with --json"),
    (["verify", "--list", "--only", "exp1-liftoff"], "--list conflicts"),
    (["verify", "--list", "-q", "-v"], "-q/--quiet conflicts with -v/--verbose"),
    (["-q", "verify", "--list", "-v"], "-q/--quiet conflicts with -v/--verbose"),
    (["reproduce", "--docs-only", "--quick"], "--docs-only conflicts with --quick"),
    (["reproduce", "--quick", "--no-calibrate"], "--quick conflicts with --no-calibrate"),
    (["study", "--list", "liftoff"], "--list conflicts"),
    (["lmi", "--limits", "--report"], "--limits conflicts with --report"),
    (["lmi", "--report", "--out", "g.json"], "--out conflicts with --report"),
    (["lmi", "--write-default", "--json"], "--json conflicts with --write-default"),
])
def test_conflicting_flags_exit_2_naming_the_conflict(argv, named, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert named in err and "\n" not in err, err
    assert not (tmp_path / "results").exists()


def test_a_fault_and_a_set_of_another_section_go_together():
    from maglev.cli import build_parser, scenario_from_args

    args = build_parser().parse_args(["simulate", "--fault", "left:0.5@5", "--set", "fault_right.degree=0.7",
                                      "--set", "fault_right.time=6", "--set", "fault_right.kind=abrupt"])
    sc = scenario_from_args(args)
    assert sc.fault_left.degree == 0.5 and sc.fault_right.degree == 0.7
