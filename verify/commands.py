"""A scenario as the ``maglev-ftc simulate ...`` command that re-runs it.

Every counterexample is reported with such a command; ``tests/verify/test_commands.py`` runs the
commands through ``maglev.cli.main`` and checks that they reproduce the same metrics.
"""

from __future__ import annotations

import shlex
from typing import Any

from maglev.params import Scenario

_FLAGGED = {"controller", "reference.kind", "model.plant", "solver.t_end"}


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return repr(v)  # round-trips exactly through float()
    return str(v)


def scenario_argv(sc: Scenario) -> list[str]:
    """Arguments after ``maglev-ftc``: ``simulate`` and the options giving ``sc``."""
    default = Scenario().to_dict()
    here = sc.to_dict()
    argv = ["simulate", "--controller", sc.controller, "--reference", sc.reference.kind]
    if sc.model.plant != "simplified":
        argv += ["--model", sc.model.plant]
    if here["solver.t_end"] != default["solver.t_end"]:
        argv += ["--t-end", _fmt(sc.solver.t_end)]
    fault_keys = set()
    for side in ("left", "right"):
        f = getattr(sc, f"fault_{side}")
        if f.kind == "abrupt":
            argv += ["--fault", f"{side}:{_fmt(f.degree)}@{_fmt(f.time)}"]
            fault_keys |= {f"fault_{side}.kind", f"fault_{side}.degree", f"fault_{side}.time"}
    for key, val in here.items():
        if key in _FLAGGED or key in fault_keys or val == default.get(key):
            continue
        if key == "seed":
            argv += ["--seed", str(val)]
            continue
        argv += ["--set", f"{key}={'none' if val is None else _fmt(val)}"]
    return argv


def command(sc: Scenario) -> str:
    """The shell command, quoted for a POSIX shell."""
    return "maglev-ftc " + " ".join(shlex.quote(a) for a in scenario_argv(sc))


def parse_command(cmd: str) -> list[str]:
    """The argv of a command made by :func:`command` (without the program name)."""
    parts = shlex.split(cmd)
    if not parts or parts[0] != "maglev-ftc":
        raise ValueError(f"not a maglev-ftc command: {cmd!r}")
    return parts[1:]
