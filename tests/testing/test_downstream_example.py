"""examples/downstream-ci runs as a downstream project would run it, using the public API only."""

import ast
import os
import subprocess
import sys
from pathlib import Path

import maglev
import verify.testing

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "downstream-ci"


def test_the_example_project_passes_with_nothing_more_installed(tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTEST_", "HYPOTHESIS_"))}
    # Leave the example's tree as it is: no byte code, and hypothesis's own files (it keeps a
    # cache of the constants in the code under test even without an example database) elsewhere.
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    env["HYPOTHESIS_STORAGE_DIRECTORY"] = str(tmp_path / "hypothesis")
    before = sorted(p.relative_to(EXAMPLE) for p in EXAMPLE.rglob("*"))
    # A third-party plugin of the machine's own (pytest-benchmark) would add .benchmarks/: not ours to test.
    res = subprocess.run([sys.executable, "-m", "pytest", "-q", "-rA", "-p", "no:benchmark"], cwd=EXAMPLE, env=env,
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "6 passed" in res.stdout and "failed" not in res.stdout and "error" not in res.stdout.lower()
    assert "PASSED tests/test_suspension.py::test_global_stability_counterexample_is_found_and_reported" in res.stdout
    assert sorted(p.relative_to(EXAMPLE) for p in EXAMPLE.rglob("*")) == before  # no .hypothesis, no cache


def test_the_example_uses_only_the_public_api():
    public = {"verify.testing": set(verify.testing.__all__), "maglev": set(maglev.__all__)}
    allowed = {"pytest", "hypothesis", "suspension_ci"}
    for path in EXAMPLE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.module in public:
                    extra = {a.name for a in node.names} - public[node.module]
                    assert not extra, f"{path.name} imports non-public {node.module} names {extra}"
                else:
                    assert node.module in allowed, f"{path.name} imports from {node.module}"
            elif isinstance(node, ast.Import):
                assert all(a.name.split(".")[0] in allowed for a in node.names), path.name
