"""Import every project module, for a fixture that substitutes a function on a module.

``monkeypatch.setattr(module, "f", substitute)`` is undone after the test, but a module first
imported while it is in place, and which imports ``f`` by name at file level, keeps the
substitute for the rest of the session (in that worker): a later test then meets a tripwire, or a
simulation bounded to 2 s, where it expected the real function, depending only on the order the
tests ran in. Importing everything first leaves no module to be first imported meanwhile.
"""

from __future__ import annotations

import importlib

from tests import _import_graph as G


def import_every_project_module() -> None:
    for path in G.project_files():
        name = G.module_name(path)
        if not name.endswith("__main__"):
            importlib.import_module(name)
