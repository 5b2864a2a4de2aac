"""Arrows point down: the core imports none of the packages above it, and the testing API
lives above the core, where the pieces it stands on are."""

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
ABOVE_THE_CORE = ("verify", "studies", "lmi")


def _module_level_imports(path: Path) -> list[str]:
    """Modules imported by statements that run on import (not inside a function or class)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    out = []

    def visit(nodes):
        for node in nodes:
            if isinstance(node, ast.Import):
                out.extend(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                out.append(node.module)
            elif isinstance(node, (ast.If, ast.Try, ast.With)):
                visit(getattr(node, "body", []) + getattr(node, "orelse", []) + getattr(node, "finalbody", [])
                      + [h for handler in getattr(node, "handlers", []) for h in handler.body])
    visit(tree.body)
    return out


def test_the_core_imports_nothing_above_it_at_module_level():
    bad = [(str(p.relative_to(ROOT)), m) for p in sorted((ROOT / "maglev").rglob("*.py"))
           for m in _module_level_imports(p) if m.split(".")[0] in ABOVE_THE_CORE]
    assert not bad, f"maglev/ imports from {ABOVE_THE_CORE} at module level: {bad}"


def test_importing_every_core_module_loads_nothing_above_it():
    code = ("import importlib, pkgutil, sys, maglev\n"
            "for m in pkgutil.walk_packages(maglev.__path__, 'maglev.'):\n"
            "    importlib.import_module(m.name)\n"
            f"print(sorted(n for n in sys.modules if n.split('.')[0] in {ABOVE_THE_CORE!r}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT).stdout
    assert out.strip() == "[]"


def test_the_testing_api_stands_on_the_core_and_verify_only():
    code = ("import sys, verify.testing\n"
            "print(sorted({n.split('.')[0] for n in sys.modules} & {'studies', 'lmi'}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT).stdout
    assert out.strip() == "[]"
    for path in sorted((ROOT / "verify" / "testing").glob("*.py")):
        mods = _module_level_imports(path)
        assert not [m for m in mods if m.split(".")[0] in ("studies", "lmi")], path.name
