"""maglev-ftc lmi: JSON shape, exit codes, one-line errors."""

import json

import pytest

from maglev.cli import main

KEYS = {"status", "K", "varpi_min", "alpha", "structure", "vertices", "paper_kf", "solver"}


def _run(capsys, *argv):
    rc = main(["lmi", *argv])
    out, err = capsys.readouterr()
    return rc, out, err


def test_default_json_shape(capsys):
    rc, out, err = _run(capsys, "--json")
    assert rc == 0, err
    doc = json.loads(out)
    assert set(doc) == KEYS
    assert doc["status"] == "certified" and doc["structure"] == "decentralized"
    assert len(doc["K"]) == 2 and all(len(r) == 4 for r in doc["K"])
    assert [v["varpi"] for v in doc["vertices"]] == [[0.4, 0.4], [0.4, 1.0], [1.0, 0.4], [1.0, 1.0]]
    assert all(set(v) == {"varpi", "max_real_eig"} and v["max_real_eig"] < 0 for v in doc["vertices"])
    assert len(doc["paper_kf"]) == 8
    assert all(set(r) == {"interpretation", "max_real_eig_nominal", "stabilizes"} for r in doc["paper_kf"])
    si = doc["paper_kf"][0]
    assert si["interpretation"].startswith("SI") and si["stabilizes"] is False
    assert doc["solver"]["name"] == "Clarabel" and doc["solver"]["status"] == "optimal"


def test_full_structure_and_out_file(capsys, tmp_path):
    out_file = tmp_path / "g.json"
    rc, out, err = _run(capsys, "--structure", "full", "--varpi-min", "0.5", "--alpha", "5",
                        "--json", "--out", str(out_file))
    assert rc == 0, err
    doc = json.loads(out)
    K = doc["K"]
    assert K[0] == [K[1][2], K[1][3], K[1][0], K[1][1]]
    saved = json.loads(out_file.read_text())
    assert saved["K"] == K and saved["certificate"]["passed"] is True and saved["P"]


def test_infeasible_exits_1_and_names_the_limit(capsys):
    rc, out, err = _run(capsys, "--varpi-min", "0.2", "--json")
    assert rc == 1
    assert json.loads(out)["status"] == "infeasible" and json.loads(out)["K"] is None
    assert "smallest certified varpi_min at this alpha: 0.32" in err


def test_human_output(capsys):
    rc, out, err = _run(capsys)
    assert rc == 0 and "certified" in out and "kp = " in out and "UNSTABLE" in out


@pytest.mark.parametrize("argv, match", [
    (["--varpi-min", "0"], "--varpi-min"), (["--varpi-min", "1.2"], "--varpi-min"),
    (["--varpi-min", "nan"], "--varpi-min"), (["--alpha", "-1"], "--alpha"),
    (["--structure", "dense"], "--structure"), (["--write-default", "--alpha", "3"], "--write-default"),
    (["--alpha", "x"], "--alpha")])
def test_bad_arguments_one_line_exit_2(capsys, argv, match):
    rc, out, err = _run(capsys, *argv)
    assert rc == 2
    assert match in err and err.count("\n") == 1 and "Traceback" not in err


def test_limits_mode(capsys):
    rc, out, err = _run(capsys, "--limits", "--json")
    assert rc == 0, err
    doc = json.loads(out)
    a, b = doc["smallest_varpi_min"], doc["largest_alpha"]
    assert a["infeasible"] < a["feasible"] < 0.4 and a["at"]["alpha"] == 10.0
    assert b["feasible"] < b["infeasible"] and b["feasible"] > 10.0 and b["at"]["varpi_min"] == 0.4


def test_register_on_any_host_raises_the_cores_usage_error():
    """register(subparsers) is the whole interface to the CLI host; bad values come back as
    maglev.errors.UsageError, which any host prints as one line with exit code 2."""
    import argparse

    from maglev.errors import UsageError
    from lmi import cli

    parser = argparse.ArgumentParser(prog="host")
    cli.register(parser.add_subparsers())
    args = parser.parse_args(["lmi", "--varpi-min", "1.5"])
    with pytest.raises(UsageError, match="--varpi-min"):
        args.func(args)


@pytest.mark.parametrize("argv", [["--alpha", "1e308"], ["--varpi-min", "5e-324"],
                                  ["--structure", "full", "--alpha", "1e30"]])
def test_extreme_accepted_inputs_end_in_a_verdict_not_an_exception(capsys, argv):
    """The whole accepted range reaches the solver and the exact certificate without raising:
    an impossible decay rate or effectiveness is 'infeasible' (exit 1) with the limit that holds."""
    rc, out, err = _run(capsys, *argv, "--json")
    assert rc == 1 and json.loads(out)["status"] == "infeasible" and json.loads(out)["K"] is None
    assert "largest certified alpha" in err or "smallest certified varpi_min" in err
