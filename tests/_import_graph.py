"""The project's own import graph, read from the sources with ``ast`` (nothing is imported).

Two kinds of edge, kept apart because they behave differently:

* a **file-level** import runs when the module is first imported; a circle of them is a real
  circle (the order of first import decides which half sees a half-built module);
* a **function-level** import (inside a ``def``, at any depth) runs only when the function is
  called; it is how circles have been held open, and it hides a dependency from a reader.

``python3 -m tests._import_graph`` prints the counts (the before/after table of issue 28);
tests/test_layers.py holds the graph to its rules.
"""

from __future__ import annotations

import ast
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("maglev", "lmi", "studies", "verify")


@dataclass(frozen=True)
class Import:
    importer: str  # dotted module name of the file holding the import
    target: str  # dotted name of the project module imported
    lineno: int
    function_level: bool
    type_checking: bool  # under ``if TYPE_CHECKING:`` (never runs)


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def project_files() -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py"))


def _modules() -> set[str]:
    return {module_name(p) for p in project_files()}


def _resolve(importer: str, is_package: bool, node: ast.ImportFrom) -> str | None:
    if node.level == 0:
        return node.module
    base = importer.split(".") if is_package else importer.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _targets(name: str, modules: set[str], sub: list[str] = ()) -> list[str]:
    """The project modules an import of ``name`` (and of ``from name import sub``) loads."""
    out = []
    attributes = False  # a name that is not a submodule comes from ``name``'s own body
    for s in sub:
        if f"{name}.{s}" in modules:
            out.append(f"{name}.{s}")
        else:
            attributes = True
    if name in modules and (attributes or not sub):
        out.append(name)
    elif not out:
        # ``import a.b.c`` of a name below a module: the longest module prefix
        parts = name.split(".")
        for i in range(len(parts) - 1, 0, -1):
            if ".".join(parts[:i]) in modules:
                out.append(".".join(parts[:i]))
                break
    return out


class _Visitor(ast.NodeVisitor):
    def __init__(self, importer: str, is_package: bool, modules: set[str]):
        self.importer, self.is_package, self.modules = importer, is_package, modules
        self.depth = 0
        self.type_checking = 0
        self.found: list[Import] = []

    def _add(self, targets, lineno):
        for t in targets:
            if t != self.importer:
                self.found.append(Import(self.importer, t, lineno, self.depth > 0, self.type_checking > 0))

    def visit_FunctionDef(self, node):
        self.depth += 1
        self.generic_visit(node)
        self.depth -= 1

    visit_AsyncFunctionDef = visit_FunctionDef
    visit_Lambda = visit_FunctionDef

    def visit_If(self, node):
        test = node.test
        tc = (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
            isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")
        if tc:
            self.type_checking += 1
            for n in node.body:
                self.visit(n)
            self.type_checking -= 1
            for n in node.orelse:
                self.visit(n)
        else:
            self.generic_visit(node)

    def visit_Import(self, node):
        for a in node.names:
            if a.name.split(".")[0] in PACKAGES:
                self._add(_targets(a.name, self.modules), node.lineno)

    def visit_ImportFrom(self, node):
        name = _resolve(self.importer, self.is_package, node)
        if name and name.split(".")[0] in PACKAGES:
            self._add(_targets(name, self.modules, [a.name for a in node.names]), node.lineno)


def imports() -> list[Import]:
    modules = _modules()
    out = []
    for path in project_files():
        v = _Visitor(module_name(path), path.name == "__init__.py", modules)
        v.visit(ast.parse(path.read_text(), filename=str(path)))
        out.extend(v.found)
    return out


def file_level_graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {m: set() for m in _modules()}
    for imp in imports():
        if not imp.function_level and not imp.type_checking:
            graph[imp.importer].add(imp.target)
    return graph


def _is_ancestor_package(a: str, b: str) -> bool:
    return b.startswith(a + ".")


def circles(graph: dict[str, set[str]] | None = None) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted.

    An edge from a package to one of its own submodules (``__init__`` re-exporting) and back is
    Python's normal package mechanism, not a circle a reader has to untangle; such pairs are not
    counted unless a third module joins them."""
    graph = graph if graph is not None else file_level_graph()
    index, low, on, stack, out = {}, {}, set(), [], []
    counter = [0]

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(max(10000, sys.getrecursionlimit()))
    for v in sorted(graph):
        if v not in index:
            strong(v)
    return [c for c in out if not (len(c) == 2 and _is_ancestor_package(c[0], c[1]))]


def function_level_project_imports() -> list[Import]:
    return [i for i in imports() if i.function_level]


def every_import_graph() -> dict[str, set[str]]:
    """File-level and function-level edges together: the circles that function-level imports
    hold open show here."""
    graph: dict[str, set[str]] = {m: set() for m in _modules()}
    for imp in imports():
        if not imp.type_checking:
            graph[imp.importer].add(imp.target)
    return graph


def main() -> None:
    fl = function_level_project_imports()
    by_file: dict[str, int] = {}
    for i in fl:
        by_file[i.importer] = by_file.get(i.importer, 0) + 1
    print(f"file-level circles: {len(circles())}")
    for c in circles():
        print("  " + " <-> ".join(c))
    held = circles(every_import_graph())
    print(f"circles held open by function-level imports: {len(held)}")
    for c in held:
        print("  " + " <-> ".join(c))
    print(f"function-level project imports: {len(fl)} in {len(by_file)} files")
    for f, n in sorted(by_file.items(), key=lambda kv: -kv[1]):
        print(f"  {n:4d} {f}")


if __name__ == "__main__":
    main()


# ---------------------------------------------------------------------------------------------
# The ratchet on function-level project imports (tests/test_layers.py)
# ---------------------------------------------------------------------------------------------

#: Today's function-level imports of project modules, as ``importer -> target  count  # reason``.
ALLOWLIST = Path(__file__).with_name("function_level_imports.txt")


def function_level_counts() -> dict[tuple[str, str], int]:
    out: dict[tuple[str, str], int] = {}
    for i in function_level_project_imports():
        out[(i.importer, i.target)] = out.get((i.importer, i.target), 0) + 1
    return out


def read_allowlist(path: Path = ALLOWLIST) -> dict[tuple[str, str], tuple[int, str]]:
    """{(importer, target): (count, reason)}; a line without a reason is an error."""
    out = {}
    for n, line in enumerate(path.read_text().splitlines(), 1):
        body, _, reason = line.partition("#")
        if not body.strip():
            continue
        parts = body.split()
        if len(parts) != 4 or parts[1] != "->" or not parts[3].isdigit() or not reason.strip():
            raise ValueError(f"{path.name}:{n}: not 'importer -> target count  # reason': {line!r}")
        out[(parts[0], parts[2])] = (int(parts[3]), reason.strip())
    return out


def format_allowlist(reasons: dict[tuple[str, str], str]) -> str:
    """The allowlist of today's imports, each with the reason given in ``reasons`` (by pair)."""
    counts = function_level_counts()
    width = max(len(f"{a} -> {b}") for a, b in counts)
    lines = [line for line in ALLOWLIST.read_text().splitlines() if line.startswith("#")] if ALLOWLIST.exists() else []
    for (a, b), c in sorted(counts.items()):
        lines.append(f"{a + ' -> ' + b:<{width}} {c:3d}  # {reasons.get((a, b), 'TODO: say why')}")
    return "\n".join(lines) + "\n"
