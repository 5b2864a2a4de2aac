"""The stability promise: the committed list of public names, the docs, and the version."""

import dataclasses
import inspect
import re
import tomllib
from pathlib import Path

import maglev
import verify.testing as api
from maglev.params import Scenario

ROOT = Path(__file__).resolve().parents[2]
LISTED = Path(__file__).with_name("public_api.txt")


def _sections() -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    current = None
    for line in LISTED.read_text().splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        if line.startswith("["):
            current = line.strip("[]")
            out[current] = []
        else:
            out[current].append(line)
    return out


def _parse(entry: str) -> tuple[str, str, list[str]]:
    """NAME -> ("const", NAME, []); NAME(a, b) -> ("call", NAME, [a, b]); NAME{a, b} -> ("class", ...)."""
    m = re.fullmatch(r"(\w+)(?:([({])(.*)[)}])?", entry)
    assert m, f"malformed entry {entry!r} in {LISTED.name}"
    name, bracket, inner = m.groups()
    items = [p.strip() for p in (inner or "").split(",") if p.strip()]
    return ({None: "const", "(": "call", "{": "class"}[bracket], name, items)


def _instance(name: str):
    """An instance of a public class, to look its attributes up on."""
    if name == "Simulator":
        return api.Simulator()
    if name in ("Counterexample", "UnconfirmedFailure"):
        return getattr(api, name)("assert_converges", "summary", Scenario(), "stop")
    if name == "ClaimOutcome":
        return api.ClaimOutcome(**{f.name: None for f in dataclasses.fields(api.ClaimOutcome)})
    raise AssertionError(f"no instance recipe for public class {name}")


def test_no_public_name_or_parameter_disappeared():
    for entry in _sections()["verify.testing"]:
        kind, name, items = _parse(entry)
        assert name in api.__all__, (f"verify.testing.{name} left __all__: removing a public name is an "
                                     "incompatible change (docs/testing.md, CHANGELOG.md)")
        obj = getattr(api, name)
        if kind == "call":
            params = inspect.signature(obj).parameters
            gone = [p for p in items if p not in params]
            assert not gone, f"verify.testing.{name} lost the parameter(s) {gone}"
        elif kind == "class":
            inst = _instance(name)
            gone = [a for a in items if not hasattr(inst, a)]
            assert not gone, f"verify.testing.{name} lost the attribute(s) {gone}"


def test_every_public_name_is_listed_and_documented():
    listed = {_parse(e)[1] for e in _sections()["verify.testing"]}
    docs = (ROOT / "docs" / "testing.md").read_text()
    for name in api.__all__:
        assert name in listed, f"verify.testing.{name} is public but not in {LISTED.name}: add it there"
        assert f"`{name}" in docs, f"verify.testing.{name} is public but docs/testing.md does not name it"
    assert len(api.__all__) == len(set(api.__all__))


def test_the_plugins_parts_are_there(pytestconfig):
    parts = dict(line.split(" ", 1)[::-1] for line in _sections()["verify.testing plugin"])
    assert parts == {"--maglev-profile": "option", "maglev_kernel": "fixture",
                     "maglev_claim_outcome": "fixture", "maglev_claim": "marker"}
    assert pytestconfig.getoption("maglev_profile") is None  # registered (this run does not set it)
    assert any(m.startswith("maglev_claim(") for m in pytestconfig.getini("markers"))
    plugin = pytestconfig.pluginmanager.get_plugin("maglev_ftc")
    assert plugin is not None and callable(plugin.maglev_kernel) and callable(plugin.maglev_claim_outcome)


def test_the_cores_public_names_are_there_and_listed():
    """maglev's promise (its module docstring): every listed name and attribute is there, and
    every name of maglev.__all__ is listed."""
    listed = [_parse(e) for e in _sections()["maglev"]]
    gone = [name for _, name, _ in listed if name not in maglev.__all__]
    assert not gone, f"maglev.__all__ lost {gone}: an incompatible change (CHANGELOG.md)"
    unlisted = [n for n in maglev.__all__ if n not in {name for _, name, _ in listed}]
    assert not unlisted, f"maglev.{unlisted} is public but not in {LISTED.name}: add it there"
    for kind, name, items in listed:
        if kind == "class" and name == "SimulationResult":
            res = maglev.SimulationResult(Scenario(), "ok", None, {}, {})
            gone = [a for a in items if a not in vars(res) and not hasattr(type(res), a)]
            assert not gone, f"maglev.SimulationResult lost {gone}"
    assert "Stability promise" in maglev.__doc__


def test_one_version_everywhere_and_in_the_changelog():
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert re.fullmatch(r"\d+\.\d+\.\d+", version), "semantic versioning: MAJOR.MINOR.PATCH"
    assert maglev.__version__ == api.__version__ == version
    changelog = (ROOT / "CHANGELOG.md").read_text()
    assert "## [Unreleased]" in changelog
    assert re.search(rf"^## \[{re.escape(version)}\] - \d{{4}}-\d{{2}}-\d{{2}}$", changelog, re.M), (
        f"CHANGELOG.md has no entry for version {version}")
