"""constraints.txt pins the environment the committed results are made with (issue 13, item 7).

Whether *this* environment is the pinned one can only be asked where it was built from the file:
.ci/run installs with ``-c constraints.txt`` and says so in ``MAGLEV_FTC_ENV=constraints.txt``.
Elsewhere (a developer's venv, a floor venv) the comparison skips, saying why; the checks of the
file itself run everywhere.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys

import pytest

from maglev import output

ROOT = output.repo_root()
CONSTRAINTS = ROOT / "constraints.txt"


def _pins() -> dict[str, str]:
    pins = {}
    for line in CONSTRAINTS.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, sep, version = line.partition("==")
            assert sep and name and version, f"constraints.txt: not name==version: {line!r}"
            pins[name.lower()] = version
    return pins


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def test_every_versioned_package_is_pinned():
    pins = _pins()
    missing = [p for p in output.VERSIONED if p != "maglev-ftc" and _norm(p) not in pins]
    assert not missing, f"constraints.txt does not pin {missing}"


def test_constraints_are_this_environment():
    """The refresh command reproduces the file: a changed environment fails here until
    ``python3 .ci/freeze-constraints > constraints.txt`` is run (docs/regenerate.md)."""
    if os.environ.get("MAGLEV_FTC_ENV") != "constraints.txt":
        pytest.skip("this environment was not built from constraints.txt (.ci/run builds one and sets "
                    "MAGLEV_FTC_ENV=constraints.txt); refresh the file with .ci/freeze-constraints")
    res = subprocess.run([sys.executable, str(ROOT / ".ci" / "freeze-constraints")], capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert res.stdout == CONSTRAINTS.read_text(), "constraints.txt is stale: python3 .ci/freeze-constraints > constraints.txt"


def test_ci_runs_the_readme_test_command_with_the_constraints():
    ci = [ln for ln in (ROOT / ".ci" / "run").read_text().splitlines() if ln.startswith("python3 ")]
    readme = [ln.split("#", 1)[0].strip() for ln in (ROOT / "README.md").read_text().splitlines()
              if "(what .ci/run runs)" in ln]
    assert ci == readme, (ci, readme)
    assert "-c constraints.txt" in ci[0]
    assert "export MAGLEV_FTC_ENV=constraints.txt" in (ROOT / ".ci" / "run").read_text()


def _committed_provenance() -> list[tuple[str, dict]]:
    out = []
    for path in sorted((ROOT / "results").rglob("*.json")):
        try:
            doc = json.loads(path.read_text())
        except ValueError:
            continue
        if not isinstance(doc, dict):
            continue
        prov = doc.get("provenance") if isinstance(doc.get("provenance"), dict) else {}
        versions = prov.get("versions") or doc.get("versions")
        if isinstance(versions, dict):
            out.append((str(path.relative_to(ROOT)), versions))
    return out


def test_committed_results_were_made_with_the_pinned_versions():
    """Every committed result whose provenance names versions names the pinned ones.

    EXPECTED TO FAIL until the committed results/ are regenerated with the pinned environment
    (the lead regenerates them at the end of issue 13, docs/regenerate.md): the results on main
    were made before constraints.txt existed, some with other versions and without llvmlite and
    matplotlib in their provenance."""
    pins = _pins()
    found = _committed_provenance()
    assert found, "no committed result names its versions"
    bad = []
    for rel, versions in found:
        for pkg in output.VERSIONED:
            if pkg == "maglev-ftc" or _norm(pkg) not in pins:
                continue
            got = versions.get(pkg)
            if got != pins[_norm(pkg)]:
                bad.append(f"{rel}: {pkg} {got} (pinned {pins[_norm(pkg)]})")
    assert not bad, f"{len(bad)} version(s) differ from constraints.txt; regenerate (docs/regenerate.md):\n" + "\n".join(bad[:20])
