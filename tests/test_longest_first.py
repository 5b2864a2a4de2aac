"""The long tests collected first (tests/conftest.py LONGEST_FIRST) still exist: a renamed or
removed one would silently stop being moved to the front, and the run's two workers would end
further apart."""

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _longest_first() -> tuple[str, ...]:
    """LONGEST_FIRST as written in tests/conftest.py (read, not imported: pytest owns that module)."""
    tree = ast.parse((ROOT / "tests" / "conftest.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "LONGEST_FIRST" for t in node.targets):
            return ast.literal_eval(node.value)
    raise AssertionError("tests/conftest.py defines no LONGEST_FIRST")


def test_every_test_moved_first_exists_under_its_name():
    names = _longest_first()
    assert names
    for nodeid in names:
        path, _, name = nodeid.partition("::")
        name = name.split("[", 1)[0]
        source = ROOT / path
        assert source.is_file(), f"LONGEST_FIRST names {path}, which is not there"
        assert re.search(rf"^def {re.escape(name)}\(", source.read_text(), re.M), \
            f"LONGEST_FIRST names {nodeid}: no test {name} in {path}"
