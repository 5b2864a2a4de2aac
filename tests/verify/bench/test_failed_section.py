"""A bench section that raises costs only its own rows: the others are measured and written,
bench.md names the failure, and the command exits 1 (the external-law section once ended a
whole bench 9 minutes in with exit 2, every measurement so far lost)."""

import json

from maglev.cli import main
from verify.bench import sections


def test_a_failing_section_is_recorded_and_the_rest_still_measured(tmp_path, monkeypatch, capsys):
    def broken(quick):
        raise ValueError("a defect in the section")

    monkeypatch.setitem(sections._RUNNERS, "external-law", broken)
    monkeypatch.setitem(sections._RUNNERS, "lmi", lambda quick: {"design_and_certify_s": 0.25})
    rc = main(["bench", "--only", "external-law", "lmi", "--out", str(tmp_path), "-q"])
    assert rc == 1
    doc = json.loads((tmp_path / "bench.json").read_text())
    assert doc["external-law"] == {"failed": "ValueError: a defect in the section"}
    assert doc["lmi"]["design_and_certify_s"] == 0.25
    md = (tmp_path / "bench.md").read_text()
    assert "`external-law` **failed**" in md and "LMI design + exact certificate" in md
    assert "section(s) failed: external-law" in capsys.readouterr().err
