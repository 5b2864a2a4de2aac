"""The declared floors are the floors: pyproject.toml's lower bounds are what .ci/floors.txt
installs, and (marked slow) the project installs and passes a fast subset there.

The floors are the code's, not a guess: scipy >= 1.15 because ``qmc.Sobol(..., rng=)`` and
``qmc.LatinHypercube(..., rng=)`` take ``rng`` from 1.15 on (studies/spec.py, verify/space.py);
Python >= 3.11 because studies/spec.py reads TOML with ``tomllib``. A floor raised in
pyproject.toml without .ci/floors.txt (or the other way round) fails the fast test; a floor
the code outgrew fails the slow one.

    python3 -m pytest -m slow tests/test_floors.py     # a throwaway venv: pip, then a fast subset of the tests
"""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
import venv
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.specifiers import SpecifierSet
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]
FLOORS = ROOT / ".ci" / "floors.txt"
#: The ``test`` extra's requirements installed at their floors too (the rest of it skips where
#: absent; .ci/floors.txt says why they are not installable at their floors with numpy's).
TEST_TOOLS_AT_FLOOR = ("pytest", "pytest-xdist", "packaging")
#: The subset run at the floors: the spec schema and its samplers (scipy's qmc), the scenario
#: parameters (one of whose tests compiles and runs the adaptive law's kernel: numba's and
#: numpy's floors compile it), the LMI linearization, the layering.
FAST_SUBSET = ("tests/studies/test_spec.py", "tests/maglev/test_params.py", "tests/lmi/test_linearize.py",
               "tests/test_layers.py", "tests/test_floors.py")


def _project() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def _floor(spec: SpecifierSet) -> str | None:
    lows = [s.version for s in spec if s.operator in (">=", "==", "~=")]
    return lows[0] if len(lows) == 1 else None


def _floors_file() -> dict[str, str]:
    out = {}
    for line in FLOORS.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, sep, version = line.partition("==")
            assert sep, f".ci/floors.txt: not name==version: {line!r}"
            out[canonicalize_name(name)] = version
    return out


def _declared() -> dict[str, str]:
    project = _project()
    reqs = [Requirement(t) for t in project["dependencies"]]
    reqs += [r for r in map(Requirement, project["optional-dependencies"]["test"])
             if canonicalize_name(r.name) in TEST_TOOLS_AT_FLOOR]
    out = {}
    for r in reqs:
        low = _floor(r.specifier)
        assert low, f"pyproject.toml: {r} has no single lower bound"
        out[canonicalize_name(r.name)] = low
    return out


def _versions(pins: dict[str, str]) -> dict[str, Version]:
    return {k: Version(v) for k, v in pins.items()}


def test_the_floors_file_installs_the_declared_floors():
    assert _versions(_floors_file()) == _versions(_declared())


def test_python_floor_is_the_one_the_code_needs():
    assert SpecifierSet(_project()["requires-python"]) == SpecifierSet(">=3.11")
    assert "import tomllib" in (ROOT / "studies" / "spec.py").read_text()


@pytest.mark.slow
def test_the_fast_subset_passes_at_the_floors(tmp_path):
    """Measured on the 2-core machine (shared, 2026-12-23): 73 s of pip, downloads included, and
    163 s of tests, 153 s of which compile the kernel at numba 0.59 (its cache is the venv's)."""
    env_dir = tmp_path / "floors"
    venv.create(env_dir, with_pip=True)
    py = env_dir / "bin" / "python"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "MAGLEV_FTC_ENV")}
    # the floors' numba must not write into the caches the pinned environment shares
    env.update(NUMBA_CACHE_DIR=str(tmp_path / "numba"), MAGLEV_FTC_CACHE_DIR=str(tmp_path / "maglev"))
    pip = subprocess.run([str(py), "-m", "pip", "install", "-q", "-c", str(FLOORS), "-e", str(ROOT),
                          *TEST_TOOLS_AT_FLOOR], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=1800)
    assert pip.returncode == 0, pip.stderr[-3000:]
    probe = subprocess.run([str(py), "-c", "import importlib.metadata as m, sys; "
                            "print('\\n'.join(f'{n}=={m.version(n)}' for n in sys.argv[1:]))", *_declared()],
                           env=env, capture_output=True, text=True, check=True)
    installed = dict(line.split("==") for line in probe.stdout.split())
    assert _versions({canonicalize_name(k): v for k, v in installed.items()}) == _versions(_floors_file())
    res = subprocess.run([str(py), "-m", "pytest", "-q", "-p", "no:cacheprovider", "-m", "not slow", *FAST_SUBSET],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=1800)
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-2000:]
