"""``maglev-ftc verify``: errors, the JSON document, and the committed results matching the code."""

import json
from pathlib import Path

import pytest

from maglev.cli import main
from maglev.output import repo_root

CHEAP = ["exp1-fault", "exp2-tracking", "passive-kf-baseline", "no-fault-information", "global-stability",
         "superior-to-passive", "no-chattering", "exp1-liftoff"]


def test_unknown_id_is_a_one_line_error(capsys):
    assert main(["verify", "--only", "no-such-claim"]) == 2
    err = capsys.readouterr().err.strip()
    assert "no-such-claim" in err and "--only" in err and "\n" not in err


def test_list_names_every_claim(capsys):
    from verify.claims import CLAIMS

    assert main(["verify", "--list"]) == 0
    out = capsys.readouterr().out
    assert all(c.id in out for c in CLAIMS) and len(CLAIMS) >= 10


@pytest.fixture(scope="module")
def cheap_doc(tmp_path_factory):
    import contextlib
    import io

    out = tmp_path_factory.mktemp("verify")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["verify", "--only", *CHEAP, "--json", "--out", str(out)]) == 0
    return json.loads(buf.getvalue()), out


def test_json_document_shape(cheap_doc):
    doc, out = cheap_doc
    assert doc["profile"] == "quick" and "numpy" in doc["versions"]
    from verify.claims import CLAIMS

    # --only runs exactly the claims asked for, in the registry's order, and writes what it printed
    assert [c["id"] for c in doc["claims"]] == [c.id for c in CLAIMS if c.id in CHEAP]
    assert [c["id"] for c in json.loads((out / "claims.json").read_text())["claims"]] == [c["id"] for c in doc["claims"]]
    for c in doc["claims"]:
        assert {"id", "statement", "verdict", "evidence", "counterexample"} <= set(c)
        assert c["verdict"] in ("holds", "holds-under-premises", "falsified", "not-reproduced")
        if c["counterexample"] is not None:
            assert c["counterexample"]["command"].startswith("maglev-ftc simulate")
            assert c["counterexample"]["oracle"]["confirmed"] is True
            assert set(c["counterexample"]["params"]) >= {"controller", "plant.m1"}
            assert (out / c["counterexample"]["figure"]).exists()
    assert (out / "claims.md").read_text().count("| `") >= len(CHEAP)


def test_committed_results_match_the_code(cheap_doc):
    """The deterministic claims, regenerated now, equal the committed results/verify copy."""
    doc, _ = cheap_doc
    committed = json.loads((repo_root() / "results" / "verify" / "claims.json").read_text())
    by_id = {c["id"]: c for c in committed["claims"]}
    for c in doc["claims"]:
        old = by_id[c["id"]]
        assert (c["verdict"], c["evidence"]) == (old["verdict"], old["evidence"]), \
            f"{c['id']}: results/verify is stale: re-run 'maglev-ftc verify'"
        assert (c["counterexample"] or {}).get("command") == (old["counterexample"] or {}).get("command")


def test_committed_counterexamples_reproduce(capsys):
    """Each committed counterexample command, run through the CLI, shows the reported failure."""
    committed = json.loads((repo_root() / "results" / "verify" / "claims.json").read_text())
    from verify.commands import parse_command

    n = 0
    for c in committed["claims"]:
        cx = c["counterexample"]
        if not cx:
            continue
        n += 1
        capsys.readouterr()
        assert main(parse_command(cx["command"]) + ["--json"]) == 0
        doc = json.loads(capsys.readouterr().out)
        assert doc["status"] == cx["oracle"]["kernel"]["status"], c["id"]
        if cx["kind"] == "infeasible":
            assert min(m["min_sqrt_arg"] for m in doc["magnets"]) < 0, c["id"]
        if cx["kind"] == "v-increase":
            assert doc["v_max_increase"] > max(1e-9, 10 * (doc["v_rise_resolution"] or 0.0)), c["id"]
        if cx["kind"] == "not-converged":
            assert doc["status"] != "ok" or max(m["tail_error_m"] for m in doc["magnets"]) > 1e-6, c["id"]
    assert n >= 3, "the committed results name fewer counterexamples than the claims have"


@pytest.mark.slow
def test_every_committed_verdict_and_counterexample_regenerates(tmp_path):
    """All claims, not only the cheap ones, regenerated now (the full-model counterexample takes
    about 80 s), equal the committed results/verify copy: verdict, evidence and counterexample."""
    import contextlib
    import io

    from verify.claims import CLAIMS

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["verify", "--json", "--out", str(tmp_path)]) == 0
    doc = json.loads(buf.getvalue())
    committed = {c["id"]: c for c in json.loads((repo_root() / "results" / "verify" / "claims.json").read_text())["claims"]}
    assert [c["id"] for c in doc["claims"]] == [c.id for c in CLAIMS]
    assert set(committed) == {c.id for c in CLAIMS}, "results/verify lacks claims the registry has"
    for c in doc["claims"]:
        old = committed[c["id"]]
        assert (c["verdict"], c["evidence"]) == (old["verdict"], old["evidence"]), \
            f"{c['id']}: results/verify is stale: re-run 'maglev-ftc verify'"
        assert (c["counterexample"] or {}).get("command") == (old["counterexample"] or {}).get("command"), c["id"]
        if c["counterexample"]:
            assert c["counterexample"]["oracle"]["confirmed"] is True, c["id"]
            assert (tmp_path / c["counterexample"]["figure"]).exists(), c["id"]


def test_fail_on_falsified_is_exit_1_after_the_report(tmp_path, capsys):
    out = tmp_path / "v"
    assert main(["verify", "--only", "passive-kf-baseline", "no-fault-information", "--fail-on", "falsified",
                 "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "1 claim(s) with a verdict in --fail-on falsified: passive-kf-baseline: exit 1" in err
    assert (out / "claims.json").exists() and (out / "index.html").exists()  # the report is written all the same
    assert main(["verify", "--only", "no-fault-information", "--fail-on", "falsified,not-reproduced",
                 "--out", str(tmp_path / "w")]) == 0


@pytest.mark.parametrize("argv, match", [
    (["--fail-on", "wrong"], "--fail-on: unknown status 'wrong' (allowed: falsified, not-reproduced"),
    (["--list", "--fail-on", "falsified"], "--fail-on: only with a run of the claims"),
])
def test_fail_on_is_checked_first(argv, match, capsys):
    assert main(["verify", *argv]) == 2
    assert match in capsys.readouterr().err
