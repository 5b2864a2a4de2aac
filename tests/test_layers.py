"""The packages layer: every import, at module level or inside a function, follows the graph

    maglev (the core: params, laws, plants, integrator, kernel, oracle, CLI host)
      <- lmi, studies (each uses the core only)
      <- verify (claims, reproduction, peers, bench: the application layer, uses all three)

and nothing imports ``verify``. The command line host lives in the core but imports no
command: the other packages' subcommands come in through the ``maglev_ftc.commands`` entry
points (pyproject.toml), so the graph stays acyclic.

Inside the packages, file by file (tests/_import_graph.py reads the graph from the sources):
no file-level import circle anywhere, and no new function-level import of a project module
(tests/function_level_imports.txt lists today's, each with its reason, and may only shrink).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from tests import _import_graph as G

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("maglev", "lmi", "studies", "verify")
ALLOWED = {
    "maglev": set(),
    "lmi": {"maglev"},
    "studies": {"maglev"},
    "verify": {"maglev", "lmi", "studies"},
}


def _imports(path: Path) -> set[str]:
    """Top-level package names imported anywhere in a module (relative imports stay inside)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split(".")[0])
    return out


@pytest.mark.parametrize("pkg", PACKAGES)
def test_imports_follow_the_layers(pkg):
    bad = []
    for path in sorted((ROOT / pkg).rglob("*.py")):
        for dep in _imports(path) & set(PACKAGES):
            if dep != pkg and dep not in ALLOWED[pkg]:
                bad.append(f"{path.relative_to(ROOT)} imports {dep}")
    assert not bad, "\n".join(bad)


def test_the_graph_has_no_cycle():
    seen, stack = set(), set()

    def visit(p):
        assert p not in stack, f"import cycle through {p}"
        if p in seen:
            return
        stack.add(p)
        for q in ALLOWED[p]:
            visit(q)
        stack.discard(p)
        seen.add(p)

    for p in PACKAGES:
        visit(p)


def test_the_paper_data_lives_in_one_module():
    """The paper's numbers (plant, gains, experiments, the figures it reports) are read from
    maglev/paper.py: its gains and masses are not literals anywhere else in the packages."""
    literals = ("1233.1", "4000.0", "13720", "2100.0", "1.236e7")
    offenders = []
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            if path.name == "paper.py" or "testing" in path.parts:
                continue
            tree = ast.parse(path.read_text())
            for node in ast.walk(tree):
                if isinstance(node, ast.Constant) and isinstance(node.value, float):
                    if repr(node.value) in literals:
                        offenders.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.value!r}")
    assert not offenders, "\n".join(offenders)


def test_no_file_level_import_circle():
    """A circle of imports that run at import time: which module of it a caller imports first
    decides which of the others sees a half-built module."""
    circles = G.circles(G.file_level_graph())
    assert not circles, "file-level import circles:\n" + "\n".join(" <-> ".join(c) for c in circles)


def test_the_graph_reader_sees_a_circle_and_a_function_level_import(tmp_path, monkeypatch):
    """The two tests below can fail: a two-file package with a circle held open inside a
    function is read as one function-level import and, with it counted, one circle."""
    pkg = tmp_path / "maglev"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from . import b\n")
    (pkg / "b.py").write_text("def f():\n    from .a import x\n    import numpy\n")
    monkeypatch.setattr(G, "ROOT", tmp_path)
    monkeypatch.setattr(G, "PACKAGES", ("maglev",))
    assert G.circles(G.file_level_graph()) == []
    assert [(i.importer, i.target) for i in G.function_level_project_imports()] == [("maglev.b", "maglev.a")]
    assert G.circles(G.every_import_graph()) == [["maglev.a", "maglev.b"]]


def test_no_new_function_level_import_of_a_project_module():
    now = G.function_level_counts()
    allowed = G.read_allowlist()
    new = [f"{a} -> {b}: {c} (allowed {allowed.get((a, b), (0, ''))[0]})"
           for (a, b), c in sorted(now.items()) if c > allowed.get((a, b), (0, ""))[0]]
    assert not new, ("function-level imports of project modules not in tests/function_level_imports.txt "
                     "(import at file level; if a circle or a measured start-up cost forbids it, say so "
                     "there):\n" + "\n".join(new))
    gone = [f"{a} -> {b}: allowed {c}, now {now.get((a, b), 0)}"
            for (a, b), (c, _) in sorted(allowed.items()) if now.get((a, b), 0) < c]
    assert not gone, ("tests/function_level_imports.txt allows more than there is: lower these counts "
                      "(the list only shrinks):\n" + "\n".join(gone))
