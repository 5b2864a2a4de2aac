"""STL formulas compiled into the kernel's monitor programs (:mod:`maglev.monitor`).

:class:`Monitors` turns parsed formulas (:mod:`verify.stl_parser`) into the atoms the kernel
evaluates while it integrates: each temporal operator's child as stack-machine code over the
recorded signals, its window resolved for each scenario, and each formula's robustness as a
combination of the atoms' values with RTAMT's Boolean semantics (:mod:`verify.stl`).
"""

from __future__ import annotations

import math
import operator
from typing import Any, Mapping

import numpy as np

from maglev import monitor as MON
from maglev.errors import UsageError
from maglev.params import Scenario
from maglev.registry import get_law

from .stl_parser import ALIASES, SYMBOLS, Bin, Bool, Formula, Name, Num, Pred, Temporal, Un, _names, check_window, parse

__all__ = ["Monitors", "signals_of", "check_signals", "ROBUSTNESS_PREFIX", "robustness_key"]

#: Flat-metric key prefix of a formula's robustness.
ROBUSTNESS_PREFIX = "rho:"
#: How to install the optional STL tools.
RTAMT_INSTALL = "pip install -e '.[stl]'"


def robustness_key(name: str) -> str:
    return ROBUSTNESS_PREFIX + name



# ---------------------------------------------------------------------------------------------
# Signals
# ---------------------------------------------------------------------------------------------


def signals_of(law) -> list[str]:
    """Every signal a formula may name for ``law``: recorded, derived, aliases."""
    return MON.signal_columns(law) + (list(ALIASES) if law.feasibility else [])


def _column(name: str, law, cols: list[str]) -> int:
    if name in ALIASES:
        if not law.feasibility:
            raise UsageError(f"formula names {name}, the feasibility margin, but law {law.name!r} has none")
        name = f"{law.feasibility}{ALIASES[name][1]}"
    return cols.index(name)


def check_signals(formula: Formula, law) -> None:
    """One-line error (exit 2) for a signal the kernel does not record for ``law``."""
    known = set(signals_of(law))
    for name in sorted(formula.signals):
        if name in ALIASES and not law.feasibility:
            raise UsageError(f"formula names {name}, the law's feasibility margin, but law {law.name!r} has none")
        if name not in known:
            raise UsageError(f"formula names signal {name!r}, which the kernel does not record for law "
                             f"{law.name!r} (recorded: {', '.join(signals_of(law))}; named constants: "
                             f"maglev-ftc verify --list-constants)")


# ---------------------------------------------------------------------------------------------
# Resolution for one scenario: values of the constants, sample windows
# ---------------------------------------------------------------------------------------------


def _const(node, sc: Scenario, memo: dict | None = None) -> float:
    """Value of an arithmetic expression of constants, evaluated as RTAMT evaluates (left to
    right, IEEE doubles); ``memo`` keeps the named constants' values for one scenario."""
    if isinstance(node, Num):
        return node.value
    if isinstance(node, Name):
        if memo is None:
            return float(SYMBOLS[node.name][0](sc))
        v = memo.get(node.name)
        if v is None:
            v = memo[node.name] = float(SYMBOLS[node.name][0](sc))
        return v
    if isinstance(node, Un):
        v = _const(node.a, sc, memo)
        return abs(v) if node.op == "abs" else -v
    a, b = _const(node.a, sc, memo), _const(node.b, sc, memo)
    return {"+": a + b, "-": a - b, "*": a * b, "/": a / b if b != 0 else math.inf}[node.op]


def _window(node: Temporal, sc: Scenario, dt: float, kend: int, memo: dict | None = None) -> tuple[float, float]:
    """The window of a temporal operator: on a grid (dt > 0) the sample indices lo..hi of the
    samples with lo <= t_k <= hi; at the accepted points (dt = 0) the times themselves."""
    if node.lo is None:
        return (0, kend) if dt > 0 else (-math.inf, math.inf)
    lo, hi = _const(node.lo, sc, memo), _const(node.hi, sc, memo)
    check_window(node.op, lo, hi)
    if dt == 0:
        return lo, hi
    return max(math.ceil(lo / dt - 1e-9), 0), math.floor(hi / dt + 1e-9)


def _is_const(node) -> bool:
    return all(n in SYMBOLS for n in _names(node, set()))


def _code(node, law, cols) -> list[tuple[str, Any]]:
    """Stack-machine code of a temporal-free subformula or expression, in RTAMT's order of
    evaluation (a predicate a <= b is b - a, a >= b is a - b; and/or: min/max, pairwise from
    the left; a implies b: max(-a, b)). A constant's argument is its node (Num or a named
    constant), resolved for each scenario by :meth:`_Template.atoms`."""
    if isinstance(node, Num):
        return [("const", node)]
    if isinstance(node, Name):
        if node.name in SYMBOLS:
            return [("const", node)]
        return [("sig", _column(node.name, law, cols))]
    if isinstance(node, Un):
        return _code(node.a, law, cols) + [(node.op, None)]
    if isinstance(node, Bin):
        op = {"+": "add", "-": "sub", "*": "mul", "/": "div"}[node.op]
        return _code(node.a, law, cols) + _code(node.b, law, cols) + [(op, None)]
    if isinstance(node, Pred):
        if node.op in ("<=", "<"):
            return _code(node.b, law, cols) + _code(node.a, law, cols) + [("sub", None)]
        return _code(node.a, law, cols) + _code(node.b, law, cols) + [("sub", None)]
    if isinstance(node, Bool):
        if node.op == "not":
            return _code(node.parts[0], law, cols) + [("neg", None)]
        if node.op == "implies":
            return (_code(node.parts[0], law, cols) + [("neg", None)] + _code(node.parts[1], law, cols)
                    + [("max", None)])
        out = _code(node.parts[0], law, cols)
        for p in node.parts[1:]:
            out += _code(p, law, cols) + [("min" if node.op == "and" else "max", None)]
        return out
    raise TypeError(f"not a temporal-free node: {node!r}")


class _Template:
    """Formulas compiled for one law: atoms with unresolved constants and windows, and each
    formula's robustness as a function of the atoms ('atom', i) | ('and'|'or', parts) |
    ('not', part) | ('implies', (a, b)). Atoms are shared between formulas."""

    def __init__(self, formulas: Mapping[str, Formula], law):
        cols = MON.signal_columns(law)
        self.atoms: list[tuple] = []
        index: dict = {}

        def plan(tree):
            if isinstance(tree, Bool):
                if tree.op == "not":
                    return ("not", plan(tree.parts[0]))
                return (tree.op, tuple(plan(p) for p in tree.parts))
            if isinstance(tree, Temporal):
                atom = ("min" if tree.op == "always" else "max", tree, tuple(_code(tree.child, law, cols)))
            else:  # a predicate outside any temporal operator: its value at time 0
                atom = ("min", None, tuple(_code(tree, law, cols)))
            key = (atom[0], None if atom[1] is None else (atom[1].lo, atom[1].hi), atom[2])
            if key not in index:
                index[key] = len(self.atoms)
                self.atoms.append(atom)
            return ("atom", index[key])

        self.plans = {name: plan(f.tree) for name, f in formulas.items()}
        self.combine = [(ROBUSTNESS_PREFIX + name, _compiled(p)) for name, p in self.plans.items()]
        self.consts = sorted({arg for _, _, code in self.atoms for op, arg in code if op == "const"}, key=repr)
        # the named constants the constants and the windows name: with the trace (dt, kend)
        # they determine the program, so the program is cached by their values
        names: set[str] = set()
        for c in self.consts:
            _names(c, names)
        for _, node, _ in self.atoms:
            if node is not None and node.lo is not None:
                _names(node.lo, names)
                _names(node.hi, names)
        self.names = tuple(sorted(names))
        self._getters = tuple(SYMBOLS[name][0] for name in self.names)
        self._cache: dict[tuple, MON.Program] = {}

    def program(self, sc: Scenario) -> MON.Program:
        """The atoms resolved for ``sc`` (once per distinct trace and named-constant values: a
        batch's scenarios mostly share them, and resolving costs more than the kernel's
        monitoring of a whole run at the accepted points)."""
        dt, kend = MON.grid(sc)
        named = tuple(float(get(sc)) for get in self._getters)
        key = (dt, kend, named)
        prog = self._cache.get(key)
        if prog is None:
            memo = dict(zip(self.names, named))
            values = {c: _const(c, sc, memo) for c in self.consts}
            windows = []
            for kind, node, _ in self.atoms:
                windows.append(((0, 0) if dt > 0 else (0.0, 0.0)) if node is None
                               else _window(node, sc, dt, kend, memo))
            atoms = tuple(MON.Atom(kind, lo, hi, tuple((op, values[arg] if op == "const" else arg) for op, arg in code))
                          for (kind, _, code), (lo, hi) in zip(self.atoms, windows))
            if len(self._cache) >= 4096:
                self._cache.clear()
            prog = self._cache[key] = MON.Program(dt, kend, atoms)
        return prog


def _compiled(plan):
    """:func:`_combine` of one plan as a closure of the atoms' values, a list of floats
    (outputs() runs once per trajectory)."""
    kind = plan[0]
    if kind == "atom":
        return operator.itemgetter(plan[1])
    if kind == "not":
        f = _compiled(plan[1])
        return lambda v: -f(v)
    fs = [_compiled(p) for p in plan[1]]
    if kind == "implies":
        a, b = fs
        return lambda v: _nan_max(-a(v), b(v))
    red = _nan_min if kind == "and" else _nan_max

    def comb(v):
        out = fs[0](v)
        for f in fs[1:]:
            out = red(out, f(v))
        return out
    return comb


def _combine(plan, values) -> float:
    """The robustness from the atom values, with RTAMT's Boolean semantics."""
    kind = plan[0]
    if kind == "atom":
        return float(values[plan[1]])
    if kind == "not":
        return -_combine(plan[1], values)
    vals = [_combine(p, values) for p in plan[1]]
    if kind == "implies":
        return _nan_max(-vals[0], vals[1])
    out = vals[0]
    for v in vals[1:]:
        out = _nan_min(out, v) if kind == "and" else _nan_max(out, v)
    return out


def _nan_min(a, b):
    return math.nan if (a != a or b != b) else min(a, b)


def _nan_max(a, b):
    return math.nan if (a != a or b != b) else max(a, b)


# ---------------------------------------------------------------------------------------------
# Monitors: the formulas compiled for the kernel
# ---------------------------------------------------------------------------------------------


class Monitors:
    """Formulas (name -> text or :class:`Formula`) as the kernel's monitors: pass an instance
    as ``monitors=`` to :func:`maglev.simulate.simulate` or ``simulate_batch``; each run's flat
    metrics then hold ``rho:<name>`` (the robustness at time 0) and ``stl_samples`` (the samples
    of the grid the kernel evaluated). A signal the scenario's law does not record is refused
    with a one-line error."""

    def __init__(self, formulas: Mapping[str, str | Formula]):
        self.formulas = {name: (f if isinstance(f, Formula) else parse(f)) for name, f in formulas.items()}
        self._templates: dict[tuple, _Template] = {}

    def __repr__(self) -> str:
        return f"Monitors({', '.join(self.formulas)})"

    def _template(self, law) -> _Template:
        """The formulas compiled for ``law``. program() and outputs() run once per trajectory
        and resolve the law as Scenario.law does, without its import of the registry (half a
        microsecond, a tenth of the monitors' Python cost per trajectory)."""
        key = (law.name, law.origin)
        tpl = self._templates.get(key)
        if tpl is None:
            for f in self.formulas.values():
                check_signals(f, law)
            tpl = self._templates[key] = _Template(self.formulas, law)
        return tpl

    def program(self, sc: Scenario) -> MON.Program:
        return self._template(get_law(sc.controller)).program(sc)

    def outputs(self, values: np.ndarray, sc: Scenario) -> dict[str, Any]:
        tpl = self._template(get_law(sc.controller))
        block = values.tolist()
        atoms = block[1:]
        out: dict[str, Any] = {"stl_samples": int(block[0])}
        for key, comb in tpl.combine:
            out[key] = comb(atoms)
        return out

