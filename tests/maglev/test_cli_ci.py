"""simulate and verify as CI steps (--fail-on), the LMI design as a run and in verify (--gains), the
nominal-follows-plant note, and one vocabulary of names and units (maglev/vocabulary.py)."""

from __future__ import annotations

import csv
import itertools
import json
import shutil
from pathlib import Path

import pytest

from maglev import Scenario, simulate
from maglev.cli import main, nominal_note
from maglev.vocabulary import label, metric, signal

ROOT = Path(__file__).resolve().parents[2]
GAINS = ROOT / "results" / "lmi" / "gains.json"
CONTACT = ["simulate", "--reference", "step", "--set", "reference.t_command=0", "--set", "reference.target=0.004",
           "--t-end", "1"]


def run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_fail_on_gates_on_the_status(capsys):
    code, out, err = run(CONTACT, capsys)
    assert code == 0 and "status: contact" in out  # a result, not an error, without --fail-on
    code, out, err = run([*CONTACT, "--fail-on", "drop,contact"], capsys)
    assert code == 1 and "status: contact" in out and "--fail-on drop,contact: exit 1" in err
    code, _, _ = run([*CONTACT, "--fail-on", "not-ok", "--json"], capsys)
    assert code == 1
    code, _, _ = run(["simulate", "--t-end", "3", "--fail-on", "contact,drop"], capsys)
    assert code == 0


@pytest.mark.parametrize("value, match", [("crash", "unknown status 'crash' (allowed: not-ok, ok, contact"),
                                          ("contact,", "expected STATUS[,STATUS]"), ("", "expected STATUS")])
def test_fail_on_refuses_an_unknown_status(value, match, capsys):
    code, _, err = run(["simulate", "--fail-on", value], capsys)
    assert code == 2 and match in err and err.count("\n") == 1


def test_gains_runs_the_passive_law_with_the_designs_gains(tmp_path, capsys):
    design = json.loads(GAINS.read_text())
    path = tmp_path / "g.json"
    path.write_text(json.dumps({**design, "gains": {**design["gains"], "kp": 12000.0}}))
    code, out, err = run(["simulate", "--gains", str(path), "--t-end", "6", "--fault", "left:0.5@5", "--json"], capsys)
    assert code == 0, err
    p = json.loads(out)["params"]
    assert p["controller"] == "passive" and p["passive.kp"] == 12000.0 and p["passive.kd"] == design["gains"]["kd"]


@pytest.mark.parametrize("doc, extra, match", [
    ({"status": "infeasible", "gains": {"kp": 1.0}}, [], "status is 'infeasible', not 'certified'"),
    ({"status": "certified"}, [], "not a gains document"),
    ({"status": "certified", "gains": {"kq": 1.0}}, [], "unknown gain 'kq'"),
    ({"status": "certified", "gains": {"kp": "x"}}, [], "gain 'kp' must be a finite number"),
    ({"status": "certified", "gains": {"kp": 1.0}}, ["--controller", "adaptive"], "--gains conflicts with --controller adaptive"),
    ({"status": "certified", "gains": {"kp": 1.0}}, ["--set", "passive.kp=2"], "conflicts with --gains"),
])
def test_a_bad_gains_file_is_one_line(doc, extra, match, tmp_path, capsys):
    path = tmp_path / "g.json"
    path.write_text(json.dumps(doc))
    code, _, err = run(["simulate", "--gains", str(path), *extra], capsys)
    assert code == 2 and match in err and err.count("\n") == 1, err


def test_the_lmi_command_writes_what_gains_reads(tmp_path, capsys):
    g = tmp_path / "g.json"
    code, _, err = run(["lmi", "--out", str(g)], capsys)
    assert code == 0, err
    code, out, err = run(["simulate", "--gains", str(g), "--t-end", "3", "--json"], capsys)
    assert code == 0, err
    assert json.loads(out)["params"]["passive.kp"] == json.loads(g.read_text())["gains"]["kp"]


def test_study_takes_the_gains_into_its_base(tmp_path):
    from studies.cli import _with_gains
    from studies.spec import builtin_path, load_spec
    from maglev.errors import UsageError

    spec = load_spec(builtin_path("mass-load"))
    out = _with_gains(spec, str(GAINS))
    assert out.base["controller"] == "passive" and out.base["passive.kp"] == json.loads(GAINS.read_text())["gains"]["kp"]
    assert out.hash() != spec.hash()  # a partial run, in its own directory
    from dataclasses import replace

    with pytest.raises(UsageError, match="--gains conflicts with the spec's base.controller = 'adaptive'"):
        _with_gains(replace(spec, base={**spec.base, "controller": "adaptive"}), str(GAINS))


def _half_kp_design(tmp_path) -> Path:
    """The committed design with kp halved: certified in name only, but a design whose passive
    runs differ visibly from lmi/'s (what the verify --gains tests need)."""
    design = json.loads(GAINS.read_text())
    path = tmp_path / "g.json"
    path.write_text(json.dumps({**design, "gains": {**design["gains"], "kp": 0.5 * design["gains"]["kp"]}}))
    return path


def test_verify_gains_sets_the_passive_design_the_comparison_uses(tmp_path, capsys):
    import hashlib

    path = _half_kp_design(tmp_path)
    code, out, err = run(["verify", "--only", "superior-to-passive", "--json", "--out", str(tmp_path / "lmi")], capsys)
    assert code == 0, err
    ours = json.loads(out)
    code, out, err = run(["verify", "--gains", str(path), "--only", "superior-to-passive", "--json",
                          "--out", str(tmp_path / "g")], capsys)
    assert code == 0, err
    doc = json.loads(out)
    row, row0 = doc["claims"][0], ours["claims"][0]
    # the passive design's run changed (and the paper's printed K_f did not)
    for r, r0 in zip(row["details"]["rows"], row0["details"]["rows"]):
        assert r["passive_lmi"]["peak_pct"] != r0["passive_lmi"]["peak_pct"]
        assert r["passive_paper"] == r0["passive_paper"]
    assert f"the gains of {path}" in row["evidence"] and str(path) in row["details"]["passive_design_gains"]
    sha = hashlib.sha256(path.read_bytes()).hexdigest()
    assert doc["run"]["gains"]["sha256"] == sha and doc["run"]["gains"]["file"] == str(path)
    assert doc["run"]["gains"]["settings"]["passive.kp"] == 0.5 * json.loads(GAINS.read_text())["gains"]["kp"]
    assert doc["partial"] and doc["selection"]["gains"] == f"g.json-{sha[:12]}"
    md = (tmp_path / "g" / "claims.md").read_text()
    assert f"--gains {path}" in md and sha in md and sha in (tmp_path / "g" / "index.html").read_text()
    assert "gains" not in ours["run"] and "passive_design_gains" not in row0["details"]


def test_verify_gains_are_the_passive_laws_own_under_test(tmp_path, capsys):
    path = _half_kp_design(tmp_path)
    code, out, err = run(["verify", "--controller", "passive", "--gains", str(path), "--only", "no-fault-information",
                          "--json", "--out", str(tmp_path / "g")], capsys)
    assert code == 0, err
    from verify.context import Context
    from verify.profiles import PROFILES

    from maglev.laws.passive import Passive

    # without a file: the law's own defaults, in the experiments as in the spaces (not the paper's K_f)
    assert Context(PROFILES["quick"], controller="passive").experiment(2, 2).passive == Passive()
    ctx = Context(PROFILES["quick"], controller="passive", passive_gains={"passive.kp": 1234.0})
    assert ctx.experiment(1, 2).passive.kp == 1234.0
    from verify.space import GLOBAL

    space = ctx.space(GLOBAL)
    assert space.scenario(space.nominal_u()).passive.kp == 1234.0
    assert json.loads(out)["run"]["gains"]["used_by"].startswith("every claim")


def test_a_gains_run_of_all_claims_is_still_partial():
    from verify.cli import _selection
    from verify.tolerances import LONG_FACTOR

    every = ["a", "b"]
    assert _selection(every, every, LONG_FACTOR, None) is None  # the complete report
    assert _selection(every, every, LONG_FACTOR, {"file": "/x/g.json", "sha256": "ab" * 32}) == {
        "gains": "g.json-" + "ab" * 6}


@pytest.mark.parametrize("doc, extra, match", [
    ({"status": "infeasible", "gains": {"kp": 1.0}}, [], "--gains /"),
    ({"status": "certified", "gains": {"kq": 1.0}}, [], "unknown gain 'kq'"),
    ({"status": "certified", "gains": {"kp": 1.0}}, ["--controller", "passive", "--profile", "deep"],
     "not with --profile deep"),
    ({"status": "certified", "gains": {"kp": 1.0}}, ["--only", "exp1-liftoff"], "none of the claims run uses"),
])
def test_a_bad_verify_gains_is_one_line(doc, extra, match, tmp_path, capsys):
    path = tmp_path / "g.json"
    path.write_text(json.dumps(doc))
    code, _, err = run(["verify", "--gains", str(path), "--only", "superior-to-passive", *extra,
                        "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and match in err and err.count("\n") == 1, err
    assert not (tmp_path / "o").exists()


def test_a_changed_plant_with_a_following_nominal_says_so(capsys):
    assert nominal_note(Scenario()) is None
    sc = Scenario().with_updates({"plant.m1": 420.0})
    assert "nominal.* follows the plant" in nominal_note(sc) and "nominal.m1" in nominal_note(sc)
    assert nominal_note(sc.with_updates({"nominal.m1": 350.0})) is None  # a mismatch: nothing hidden
    code, out, _ = run(["simulate", "--t-end", "3", "--set", "plant.m1=420"], capsys)
    assert "note: nominal.* follows the plant" in out.splitlines()[1]
    code, out, _ = run(["simulate", "--t-end", "3", "--set", "plant.m1=420", "--json"], capsys)
    assert "follows the plant" in json.loads(out)["nominal_note"]
    code, out, _ = run(["params"], capsys)
    assert "--set plant.m1=420 --set nominal.m1=350" in out


def test_the_metrics_table_labels_every_row_with_a_unit(capsys):
    code, out, _ = run(["simulate", "--t-end", "6", "--fault", "left:0.5@5"], capsys)
    rows = out.splitlines()[2:-1]
    assert rows and all(("[" in r and "]" in r) for r in rows), rows
    assert not any("_m_" in r or r.startswith("peak_error") for r in rows)
    assert any(r.startswith("final zeta_hat [kg]") for r in rows)
    assert "max |x_d''|" in out.splitlines()[0]


def test_the_csv_has_a_units_sidecar_and_the_error(tmp_path, capsys):
    code, _, err = run(["simulate", "--t-end", "6", "--fault", "left:0.5@5", "--out", str(tmp_path)], capsys)
    assert code == 0, err
    header = (tmp_path / "trajectory.csv").read_text().splitlines()[0].split(",")
    units = list(csv.DictReader((tmp_path / "trajectory.units.csv").open()))
    assert [u["name"] for u in units] == header and "e1" in header
    by = {u["name"]: u for u in units}
    assert by["gap1"]["unit"] == "m" and by["zeta_hat1"]["unit"] == "kg" and by["i_act2"]["unit"] == "A"
    assert all(u["unit"] != "?" for u in units)


def test_every_signal_and_metric_of_the_papers_law_has_a_unit():
    from maglev.simulate import metric_names, signal_names

    law = Scenario().law
    assert all(signal(n).unit != "?" for n in signal_names(law))
    assert all(metric(n).unit != "?" for n in metric_names(law) if n not in ("status",))
    assert metric("max_abs_xdd_d").unit == "m/s^2" and "Assumption 1" in metric("max_abs_xdd_d").meaning
    assert label("peak_error_pct_after_fault_1") == "peak error after fault (left) [% of target]"
    assert label("zeta_hat1") == "left estimate zeta_hat [kg]"
    assert label("something_else") == "something_else"


def test_the_result_documents_its_signals_and_gives_a_table():
    from maglev import SimulationResult

    doc = SimulationResult.__doc__
    for name in ("gapj", "i_actj", "zeta_hatj", "x_d", "max_abs_xdd_d", "to_dataframe"):
        assert name in doc, name
    res = simulate(Scenario().with_updates({"solver.t_end": 3.0}))
    cols = res.columns()
    assert (cols["e1"] == cols["z1"] - cols["x_d"]).all()
    assert res.units()["V"] == "m^2/s^2"
    with pytest.raises(ValueError, match="record=True"):
        simulate(Scenario().with_updates({"solver.t_end": 3.0}), record=False).columns()
    pd = pytest.importorskip("pandas")
    df = res.to_dataframe()
    assert isinstance(df, pd.DataFrame) and df.index.name == "t" and df.attrs["units"]["e1"] == "m"


def test_the_trajectory_figure_zooms_the_error_on_the_fault():
    from maglev.output import _error_window

    res = simulate(Scenario().with_updates({"fault_left.kind": "abrupt", "fault_left.degree": 0.5,
                                            "fault_left.time": 5.0}))
    lo, hi, what = _error_window(res)
    assert what == "around the fault" and lo < 5.0 < hi <= 5.0 + 5.0 and hi - lo < 1.0
    lo, hi, what = _error_window(simulate(Scenario()))
    assert what == "after the command" and lo == pytest.approx(2.4)


def test_a_study_axis_names_the_parameter_in_words_with_its_unit():
    from maglev.vocabulary import parameter_label

    assert parameter_label("plant.m1") == "left magnet mass $M_1$ [kg] (plant.m1)"
    assert parameter_label("fault_left.degree") == r"left actuator effectiveness $\varpi_1$ (fault_left.degree)"
    assert parameter_label("control.delay_steps").endswith("[samples] (control.delay_steps)")
    assert parameter_label("no.such") == "no.such"


def test_a_short_log_axis_gets_plain_ticks_that_do_not_collide(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from maglev.output import plain_log_ticks

    fig, ax = plt.subplots()
    ax.set_xscale("log")
    ax.set_xlim(150.0, 2000.0)  # 1.1 decades: matplotlib labels minor ticks 3x10^2, 4x10^2 ... here
    plain_log_ticks(ax)
    fig.canvas.draw()
    labels = [t for t in ax.get_xticklabels(minor=False) + ax.get_xticklabels(minor=True)
              if t.get_text() and 150.0 <= t.get_position()[0] <= 2000.0]
    assert [t.get_text() for t in labels] == ["200", "500", "1000", "2000"]
    boxes = sorted((t.get_window_extent().x0, t.get_window_extent().x1) for t in labels)
    assert all(a[1] < b[0] for a, b in itertools.pairwise(boxes))  # no two labels overlap
    plt.close(fig)
