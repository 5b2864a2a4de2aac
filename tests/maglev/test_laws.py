"""Bring your own law: the registry, the example law of examples/ism-law, and bad laws.

The example is a second fault-tolerant suspension law (integral sliding mode with a boundary
layer and anti-windup) written only against the public interface. It is loaded here the three
ways a user can load one: ``package.module:NAME`` (on the path), ``file.py:NAME``, and an entry
point of an installed distribution (simulated by a ``.dist-info`` folder on ``sys.path`` in a
subprocess, which is all ``importlib.metadata`` looks at).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from maglev import Scenario, simulate
from maglev.cli import main
from maglev.errors import ParameterError
from maglev.experiments import experiment
from maglev.presets import REALISTIC

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE_SRC = ROOT / "examples" / "ism-law" / "src"
EXAMPLE_FILE = EXAMPLE_SRC / "maglev_ism" / "law.py"
SPEC = "maglev_ism.law:LAW"


@pytest.fixture(autouse=True, scope="module")
def _example_on_path():
    sys.path.insert(0, str(EXAMPLE_SRC))
    yield
    sys.path.remove(str(EXAMPLE_SRC))


def ism(number: int, case: int, **upd) -> Scenario:
    return experiment(number, case).with_updates({"controller": SPEC, **upd})


# ---- the claims that apply to any law, on the example -------------------------------------------


@pytest.mark.parametrize("number", [1, 2])
def test_example_converges_after_the_fault_without_contact_and_within_the_current_limit(number):
    res = simulate(ism(number, 2), record=True)
    m = res.flat
    assert res.status == "ok"  # no contact, no drop: the run reached its horizon
    assert m["tail_error_m_1"] < 1e-6 and m["tail_error_m_2"] < 1e-6  # e -> 0 after varpi_1 = 0.5
    sc = res.scenario
    assert min(m["min_gap_m_1"], m["min_gap_m_2"]) > sc.solver.min_gap
    assert max(res.signals["i_cmd1"].max(), res.signals["i_cmd2"].max()) <= sc.limits.i_max
    assert m["min_demand_1"] > 0  # the law stayed feasible: it never asked the magnet to push
    assert m["error_controlled"]


def test_example_survives_the_realism_layer_and_its_boundary_layer_trades_peak_for_it():
    """Measured on Experiment 1 case 2: phi = 0.2 m/s (default) peaks at 7.5 % (design) and
    holds under the realistic preset; phi = 0.05 peaks lower on the design model (2.3 %) but
    drops onto the skids under the realistic preset."""
    d = simulate(ism(1, 2), record=False).flat
    r = simulate(ism(1, 2).with_updates(REALISTIC), record=False)
    assert r.status == "ok" and r.flat["tail_error_m_1"] < 1e-5
    narrow = ism(1, 2, **{"ism.phi": 0.05})
    assert simulate(narrow, record=False).flat["peak_error_pct_after_fault_1"] < d["peak_error_pct_after_fault_1"] / 2
    assert simulate(narrow.with_updates(REALISTIC), record=False).status in ("drop", "contact")


def test_anti_windup_freezes_the_integral_while_the_current_saturates():
    """With a current limit below what the fault needs, the integral state grows without bound
    unless anti-windup freezes it; with it the magnet recovers once the limit is lifted (here:
    the run simply ends with a bounded integral state)."""
    lim = {"limits.i_max": 45.0, "fault_left.degree": 0.6}
    on = simulate(ism(1, 2, **lim), record=False).flat
    off = simulate(ism(1, 2, **lim, **{"ism.anti_windup": False}), record=False).flat
    assert abs(on["z_int_final_1"]) <= abs(off["z_int_final_1"])


def test_the_example_law_runs_as_a_file_spec_and_its_own_parameters_are_settable(capsys):
    spec = f"{EXAMPLE_FILE}:LAW"
    assert main(["simulate", "--controller", spec, "--set", "ism.lam=50", "--fault", "left:0.5@5", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["status"] == "ok" and doc["params"]["ism.lam"] == 50.0
    assert main(["params", "--controller", spec]) == 0
    out = capsys.readouterr().out
    assert "ism.phi" in out and "m/s" in out and "Boundary-layer width" in out


def test_a_small_study_runs_the_example_law(tmp_path):
    spec = tmp_path / "ism.toml"
    spec.write_text(textwrap.dedent(f"""
        question = "Does the ISM example converge over fault degrees?"
        [base]
        controller = "{SPEC}"
        "fault_left.kind" = "abrupt"
        "fault_left.time" = 5.0
        "solver.t_end" = 10.0
        [sampler]
        kind = "grid"
        [dimensions."fault_left.degree"]
        low = 0.3
        high = 1.0
        points = 4
        [output]
        metrics = ["tail_error_m_1", "z_int_final_1", "min_demand_1"]
        """))
    out = tmp_path / "out"
    # a spec is data: naming a module law needs the user's --trust-law (maglev.lawfiles)
    assert main(["study", str(spec), "--out", str(out), "--n-jobs", "1", "--json"]) == 2
    assert main(["study", str(spec), "--out", str(out), "--n-jobs", "1", "--json", "--trust-law", SPEC]) == 0
    rows = (out / "samples.csv").read_text().splitlines()
    assert len(rows) == 5 and all(",ok," in r for r in rows[1:])


def test_verify_runs_the_claims_that_apply_and_names_the_skipped_ones():
    from verify.claims import PROFILES, Profile, run_claims

    tiny = Profile("tiny", {"theorem": 4, "paper-gains": 6, "full-model": 2, "global": 4}, de_runs=1, de_budget=8,
                   hypothesis_examples=2, derandomize=True, max_extended=2)
    assert PROFILES  # the real profiles exist; this one keeps the test short
    rows, info = run_claims(["paper-gains-convergence", "no-fault-information", "theorem1-convergence",
                             "adaptation-estimate"], tiny, controller=SPEC)
    assert [r["id"] for r in rows] == ["paper-gains-convergence", "no-fault-information"]
    assert {s["id"]: s["applies_to"] for s in info["skipped"]} == {"theorem1-convergence": "paper-law",
                                                                  "adaptation-estimate": "estimate"}
    assert all(SPEC in s["reason"] for s in info["skipped"])
    assert rows[0]["details"]["samples"] >= 6 and rows[1]["verdict"] in ("holds", "falsified")
    assert "zeta_hat" not in rows[1]["evidence"]  # the paper law's wording is not used for another law


def test_entry_point_of_an_installed_distribution_is_found(tmp_path):
    """What `pip install examples/ism-law` registers: an entry point in maglev_ftc.controllers."""
    dist = tmp_path / "maglev_ftc_ism-0.1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: maglev-ftc-ism\nVersion: 0.1.0\n")
    (dist / "entry_points.txt").write_text("[maglev_ftc.controllers]\nism = maglev_ism:LAW\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(EXAMPLE_SRC), str(ROOT)])}
    code = ("import sys; from maglev.cli import main; "
            "sys.exit(main(['simulate', '--controller', 'ism', '--t-end', '3', '--json']))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    assert json.loads(res.stdout)["status"] == "ok"
    listing = subprocess.run([sys.executable, "-m", "maglev.cli", "params", "--laws"], capture_output=True,
                             text=True, env=env, timeout=600)
    assert any(line.startswith("ism ") for line in listing.stdout.splitlines()), listing.stdout


# ---- bad laws: exit 2, one line naming the law --------------------------------------------------


def _law_file(tmp_path, body: str, name: str = "badlaw") -> str:
    f = tmp_path / f"{name}.py"
    f.write_text(textwrap.dedent(body))
    return f"{f}:LAW"


_HEADER = """
    import math
    from dataclasses import dataclass
    from maglev.registry import Law, law_function
    from maglev.sections import Section, param

    @dataclass(frozen=True)
    class P(Section):
        SECTION = "{section}"
        gain: float = param(1.0, "1", "a gain", ("range", 0.0, 10.0))
"""


def _run_cli(argv, capsys):
    """The exit code and stderr, less the progress lines of a law's first compile (said when it
    takes a while: under load, a unit's compile does)."""
    code = main(argv)
    err = capsys.readouterr().err
    return code, "".join(ln for ln in err.splitlines(keepends=True) if not ln.startswith("maglev-ftc: compil"))


def test_unknown_law(capsys):
    code, err = _run_cli(["simulate", "--controller", "pid"], capsys)
    assert code == 2 and "controller" in err and "'pid'" in err and len(err.strip().splitlines()) == 1


def test_law_whose_module_fails_to_import(tmp_path, capsys):
    spec = _law_file(tmp_path, "import no_such_module_anywhere\n", "brokenimport")
    code, err = _run_cli(["simulate", "--controller", spec], capsys)
    assert code == 2 and "failed to import" in err and "brokenimport" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_law_with_the_wrong_signature(tmp_path, capsys):
    spec = _law_file(tmp_path, _HEADER.format(section="badsig") + """
    @law_function
    def control(t, meas, ref, lp, out):          # dxs and xs missing
        out[0] = 10.0
        out[1] = 10.0

    LAW = Law(name="badsig", params=P, control=control)
    """, "badsig")
    code, err = _run_cli(["simulate", "--controller", spec, "--t-end", "3"], capsys)
    assert code == 2 and "badsig" in err and "interface" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_law_that_returns_nan_at_the_first_step(tmp_path, capsys):
    spec = _law_file(tmp_path, _HEADER.format(section="nanlaw") + """
    @law_function
    def control(t, meas, ref, lp, xs, dxs, out):
        out[0] = math.nan
        out[1] = 10.0

    LAW = Law(name="nanlaw", params=P, control=control)
    """, "nanlaw")
    code, err = _run_cli(["simulate", "--controller", spec, "--t-end", "3"], capsys)
    assert code == 2 and "nanlaw" in err and "first step" in err and len(err.strip().splitlines()) == 1
    # In a batch the same law is a result of its own, not a crash.
    from maglev.simulate import simulate_batch

    assert simulate_batch([Scenario().with_updates({"controller": spec, "solver.t_end": 3.0})])[0]["status"] == "law-nonfinite"


def test_a_law_whose_section_clashes_with_the_core_is_refused(tmp_path):
    spec = _law_file(tmp_path, _HEADER.format(section="plant") + """
    @law_function
    def control(t, meas, ref, lp, xs, dxs, out):
        out[0] = 0.0
        out[1] = 0.0

    LAW = Law(name="clash", params=P, control=control)
    """, "clash")
    with pytest.raises(ParameterError, match="clashes with the core"):
        Scenario().with_updates({"controller": spec})


def test_a_new_file_law_takes_its_own_set_names_on_the_simulate_line(tmp_path, capsys):
    """The law named by --controller is registered before --set is parsed (its section did not
    exist before this command: 'pdfresh.gain: unknown parameter' was the bug)."""
    spec = _law_file(tmp_path, _HEADER.format(section="pdfresh") + """
    @law_function
    def control(t, meas, ref, lp, xs, dxs, out):
        for j in range(2):
            out[j] = 37.0 * lp.gain

    LAW = Law(name="pdfresh", params=P, control=control)
    """, "pdfresh")
    code = main(["simulate", "--controller", spec, "--set", "pdfresh.gain=2.0", "--t-end", "3", "--json"])
    out = capsys.readouterr().out
    assert code == 0 and json.loads(out)["params"]["pdfresh.gain"] == 2.0
