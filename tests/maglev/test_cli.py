"""The command line: JSON shape, files written, one-line errors with exit code 2."""

import json
import subprocess
import sys

import pytest

from maglev.cli import main


def run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_simulate_json_has_the_documented_shape(capsys):
    code, out, err = run(["simulate", "--fault", "left:0.5@5", "--json", "--t-end", "8"], capsys)
    assert code == 0, err
    doc = json.loads(out)
    assert doc["status"] == "ok"
    assert [m["side"] for m in doc["magnets"]] == ["left", "right"]
    for key in ("peak_error_pct_after_fault", "final_error_m", "min_gap_m", "max_gap_m", "settling_time_s",
                "overshoot_pct", "max_current_a", "zeta_hat_final", "infeasible_time_s", "min_sqrt_arg"):
        assert key in doc["magnets"][0]
    assert doc["assumption1_held"] is True
    assert doc["params"]["fault_left.degree"] == 0.5 and doc["params"]["solver.t_end"] == 8.0
    assert "numpy" in doc["versions"]
    sv = doc["solver"]
    assert sv["method"] == "auto" and sv["error_controlled"] is True and sv["rtol"] == 1e-8
    assert sv["steps"] > 0 and sv["rhs_evaluations"] > sv["steps"] and sv["min_step_s"] > 0
    assert doc["t_end_s"] == 8.0  # the horizon exactly, not 8.000000000000002


def test_no_fault_gives_null_peak_error(capsys):
    code, out, _ = run(["simulate", "--json", "--t-end", "4"], capsys)
    assert json.loads(out)["magnets"][0]["peak_error_pct_after_fault"] is None


def test_set_and_options_reach_the_scenario(capsys):
    code, out, _ = run(["simulate", "--json", "--t-end", "6", "--controller", "adaptive", "--reference", "sine",
                        "--set", "plant.m1=400", "--set", "gains.lam=1000", "--fault", "right:0.7@4,ramp=1"],
                       capsys)
    p = json.loads(out)["params"]
    assert p["plant.m1"] == 400.0 and p["gains.lam"] == 1000.0 and p["reference.kind"] == "sine"
    assert p["fault_right.kind"] == "ramp" and p["fault_right.duration"] == 1.0


def test_out_writes_csv_json_and_png(tmp_path, capsys):
    code, _, err = run(["simulate", "--t-end", "3", "--out", str(tmp_path)], capsys)
    assert code == 0, err
    header = (tmp_path / "trajectory.csv").read_text().splitlines()[0]
    assert header.startswith("t,z1,z2,gap1,gap2")
    assert json.loads((tmp_path / "metrics.json").read_text())["provenance"]["versions"]
    assert (tmp_path / "trajectory.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("argv, match", [
    (["simulate", "--fault", "left:1.5@5"], "fault_left.degree: must be in [0, 1]"),
    (["simulate", "--fault", "left:-0.1@5"], "fault_left.degree"),
    (["simulate", "--fault", "left0.5@5"], "--fault: expected SIDE:DEGREE@TIME"),
    (["simulate", "--fault", "up:0.5@5"], "--fault: side must be left|right"),
    (["simulate", "--fault", "left:0.5@20"], "fault_left.time: must be inside the horizon"),
    (["simulate", "--fault", "left:0.5@5", "--fault", "left:0.3@6"], "one fault per side"),
    (["simulate", "--set", "plant.m1=-350"], "plant.m1: must be in [1, 100000] kg, got -350"),
    (["simulate", "--set", "plant.m1=1e-30"], "plant.m1: must be in [1, 100000] kg"),
    (["simulate", "--set", "solver.rtol=0"], "solver.rtol: must be in [1e-14, 0.01)"),
    (["simulate", "--set", "solver.rtol=0.01"], "solver.rtol: must be in [1e-14, 0.01)"),
    (["simulate", "--set", "solver.atol.position=0"], "solver.atol.position: must be in (0, 0.001] m"),
    (["simulate", "--set", "solver.method=euler"], "solver.method: must be one of auto|tsit5|rodas4|rk4|bdf"),
    (["simulate", "--set", "solver.max_steps=0"], "solver.max_steps: must be an integer in [1, 2000000000]"),
    (["simulate", "--set", "solver.dt=1e-4"], "solver.dt: a fixed step needs solver.method=rk4"),
    (["simulate", "--set", "plant.load_mass=0"], "plant.load_mass"),
    (["simulate", "--set", "gains.k=0"], "gains.k"),
    (["simulate", "--set", "plant.nope=1"], "plant.nope: unknown parameter"),
    (["simulate", "--set", "plant.m1"], "--set: expected KEY=VALUE"),
    (["simulate", "--t-end", "-1"], "solver.t_end"),
    (["simulate", "--set", "solver.method=rk4", "--set", "solver.dt=0.5"], "solver.dt: must be <="),
    (["simulate", "--controller", "pid"], "controller: unknown law 'pid'"),
    (["simulate", "--controller", "no_such_module:LAW"], "its module failed to import"),
    (["simulate", "--t-end", "5", "--set", "solver.t_end=6"], "--set solver.t_end conflicts with --t-end"),
    (["simulate", "--fault", "left:0.5@5,ramp=3,period=2"], "ramp= and period=/duty= are different fault kinds"),
    (["simulate", "--out", ""], "--out: must name a directory"),
    (["simulate", "--tolerance-scale", "0"], "error: --tolerance-scale: must be a finite number > 0"),   # the flag as typed
    (["simulate", "--tolerance-scale", "nan"], "error: --tolerance-scale: must be a finite number > 0"),
    (["simulate", "--tolerance-scale", "1e-9"], "error: --tolerance-scale: x 1e-09 puts solver.rtol out of range"),
    (["simulate", "--tolerance-scale", "fine"], "argument --tolerance-scale: must be a number, got 'fine'"),
    (["simulate", "--tolerance-scale", "1_0"], "argument --tolerance-scale: must be a number in plain decimal"),
    (["simulate", "--t-end", "\u0665"], "argument --t-end: must be a number in plain decimal ASCII"),
    (["simulate", "--seed", "\u0663"], "argument --seed: must be an integer in plain decimal ASCII"),
    (["simulate", "--set", "plant.m1=\u0663\u0665\u0660"], "plant.m1: must be a number in plain decimal ASCII"),
    (["simulate", "--set", "plant.m1=1_000"], "plant.m1: must be a number in plain decimal ASCII digits (no underscores)"),
    (["simulate", "--fault", "left:\u0660.5@5"], "--fault: numbers must be plain decimal ASCII digits"),
    (["simulate", "--fault", "left:0.5@5,ramp=1_0"], "--fault: numbers must be plain decimal ASCII digits"),
    (["simulate", "--t-end", "5", "--set", "solver.min_gap=0.05"], "error: solver.min_gap: must be below plant.rest_gap = 0.02 m"),
    (["simulate", "--t-end", "5", "--set", "solver.monitor_dt=0.3"], "error: solver.monitor_dt: must divide the horizon"),
    (["simulate", "--t-end", "5", "--set", "solver.tail_window=100"], "error: solver.tail_window: must fit the horizon"),
])
def test_bad_input_is_one_line_exit_2(argv, match, capsys):
    code, out, err = run(argv, capsys)
    assert code == 2
    assert match in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_params_lists_every_name(capsys):
    code, out, _ = run(["params", "--json"], capsys)
    names = {r["name"] for r in json.loads(out)}
    assert {"plant.m1", "plant.m2", "plant.load_mass", "plant.ks", "gains.k", "gains.c", "gains.lam"} <= names


def test_console_script_exits_2_without_traceback():
    res = subprocess.run([sys.executable, "-m", "maglev.cli", "simulate", "--fault", "left:2@5"],
                         capture_output=True, text=True)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert res.stderr.strip().count("\n") == 0


def test_times_are_printed_to_the_observers_resolution_and_undefined_metrics_are_null(capsys):
    import importlib

    S = importlib.import_module("maglev.simulate")
    from maglev import layout

    assert 10.0 ** -S.TIME_DECIMALS == layout.LOCATE_TOL_S
    code, out, err = run(["simulate", "--reference", "step", "--set", "reference.t_command=0", "--json"], capsys)
    doc = json.loads(out)
    assert doc["status"] == "contact"
    for x in (doc["t_end_s"], doc["magnets"][0]["reach_time_s"]):
        assert x == round(x, S.TIME_DECIMALS) and x > 0
    assert doc["magnets"][0]["tail_error_m"] is None  # a run that stopped has no tail, not a tail of 0
    assert doc["assumption1_held"] is True  # a constant target from t = 0 satisfies Assumption 1
