"""Requirements in Signal Temporal Logic: formulas, their compiled monitors, RTAMT's reference.

A formula is written as text in RTAMT's syntax (a subset) over the recorded signals of a run
(``maglev.simulate.signal_names(law)``: t, z1, z2, gap1, gap2, v1, v2, x_d, i_cmd1, ..., V,
varpi1, varpi2, z_g1, z_g2, then the law's states and diagnostics, e.g. zeta_hat1, sqrt_arg1),
the derived signal ``v_rise`` and the aliases ``feas1``, ``feas2`` (the law's feasibility
margin, ``sqrt_arg`` for the paper's law), with named constants (:data:`SYMBOLS`: the horizon
``T``, the tail window ``w``, the first fault time ``t_f``, the contact gap ``min_gap``, the
tolerances of :mod:`verify.tolerances`, the paper's reported numbers ...)::

    always[T - w : T]((abs(z1 - x_d) <= TOL_ERROR_M) and (abs(z2 - x_d) <= TOL_ERROR_M))

Grammar: ``implies``, ``or``, ``and``, ``not``; ``always`` and ``eventually``, unbounded or over
``[lo : hi]`` (seconds, expressions of constants); predicates ``e <= e``, ``e >= e`` (``<``,
``>`` alike); arithmetic ``+ - * /``, ``abs( )``, numbers. Temporal operators may not be nested
(every formula of the claims is a Boolean combination of one level of them): that is the
fragment the kernel's monitors compute.

**Semantics** (RTAMT's discrete-time robustness, evaluated at time 0): the trace is the run at
the integrator's accepted points (the default: the run's start and the end of every accepted
step, breakpoint and located event), or, with ``solver.monitor_dt = dt``, on the uniform grid
t_k = k dt, k = 0 .. K = T / dt (:mod:`maglev.monitor`). A run that stops before its horizon
(contact, drop) holds its final state to the horizon, so that "always over the tail window"
sees the magnet where it stopped. A bound [lo : hi] holds the samples whose time lies in it. ``e1 <= e2`` has robustness e2 - e1,
``and``/``or`` min/max, ``not`` minus, ``a implies b`` max(-a, b), ``always``/``eventually`` the
min/max over the samples (+inf/-inf over none). ``v_rise`` at sample k is V_k minus the least V
since its segment started (a segment: varpi1, varpi2 and, for a step reference, x_d constant):
"V does not increase inside constant-fault segments" is ``always(v_rise <= TOL_V_INCREASE)``.

**Computation.** :class:`Monitors` compiles formulas into the kernel's monitor programs
(:mod:`maglev.monitor`): the kernel evaluates each formula's atoms at the grid's samples while it
integrates, with or without recorded signals, and :func:`maglev.simulate.simulate_batch` returns
each formula's robustness as ``rho:<name>``. :func:`rtamt_robustness` evaluates the same formula
with RTAMT's offline discrete-time interpreter on the signals :func:`record` stores at the
monitors' own samples (RTAMT's time stamps are the sample numbers, each window translated into
the sample indices it holds): the reference semantics, against which
``tests/verify/test_stl.py`` checks the compiled monitors, and :func:`robustness` (numpy, the
oracle confirmation's evaluator), to 1e-9 relative. docs/verify-stl.md is the user's guide.
"""

from __future__ import annotations

import math
import operator
import re
import time
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping

import numpy as np

from maglev import monitor as MON
from maglev.errors import ParameterError, UsageError
from maglev.params import Scenario
from maglev.registry import get_law

from . import tolerances as TOL

__all__ = ["Formula", "parse", "Monitors", "SYMBOLS", "ALIASES", "rtamt_robustness", "rtamt_text", "trace",
           "record", "Trace", "robustness", "oracle_trace",
           "signals_of", "check_signals", "measure_monitor_cost", "ROBUSTNESS_PREFIX", "robustness_key",
           "RTAMT_INSTALL"]

#: Flat-metric key prefix of a formula's robustness.
ROBUSTNESS_PREFIX = "rho:"
#: How to install the optional STL tools.
RTAMT_INSTALL = "pip install -e '.[stl]'"


def robustness_key(name: str) -> str:
    return ROBUSTNESS_PREFIX + name


# ---------------------------------------------------------------------------------------------
# Named constants
# ---------------------------------------------------------------------------------------------


def _first_fault(sc: Scenario) -> float:
    t = sc.first_fault_time
    if t is None:
        raise ParameterError("fault_left.kind", "the formula names t_f (the first fault time) but the scenario has no fault")
    return float(t)


def _symbols() -> dict[str, tuple[Callable[[Scenario], float], str]]:
    from maglev.paper import REPORTED

    out: dict[str, tuple[Callable[[Scenario], float], str]] = {
        "T": (lambda sc: sc.solver.t_end, "solver.t_end, the horizon [s]"),
        "w": (lambda sc: sc.solver.tail_window, "solver.tail_window [s]"),
        "t_f": (_first_fault, "the first fault's time [s]"),
        "t_cmd": (lambda sc: sc.reference.t_command, "reference.t_command [s]"),
        "t_lift": (lambda sc: sc.reference.liftoff_duration, "reference.liftoff_duration [s]"),
        "target": (lambda sc: sc.reference.target, "reference.target [m]"),
        "x_start": (lambda sc: 0.5 * sum(sc.initial_gaps), "where the reference starts: the mean initial gap [m]"),
        "band": (lambda sc: sc.solver.band, "solver.band, the settling band as a fraction of the target"),
        "min_gap": (lambda sc: sc.solver.min_gap, "solver.min_gap, the contact gap [m]"),
        "rest_gap": (lambda sc: sc.plant.rest_gap, "plant.rest_gap, the skids' gap [m]"),
        "M1": (lambda sc: sc.plant.m1, "plant.m1 [kg]"),
        "M2": (lambda sc: sc.plant.m2, "plant.m2 [kg]"),
        "noise": (lambda sc: sc.sensor.noise_std, "sensor.noise_std [m]"),
    }
    for name, value in TOL.as_dict().items():
        out[name] = ((lambda sc, v=value: v), f"verify.tolerances.{name} = {value:g}")
    for name, value in REPORTED.items():
        out[name] = ((lambda sc, v=value: v), f"maglev.paper.REPORTED[{name!r}] = {value:g} (the paper's number)")
    return out


#: Named constants a formula may use: name -> (value for a scenario, meaning).
SYMBOLS = _symbols()
#: Signal aliases: name -> (the law's diagnostic it stands for, magnet).
ALIASES = {"feas1": ("feasibility", 1), "feas2": ("feasibility", 2)}


# ---------------------------------------------------------------------------------------------
# The syntax tree
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Num:
    value: float


@dataclass(frozen=True)
class Name:
    """A signal, an alias or a named constant (decided at resolution)."""

    name: str


@dataclass(frozen=True)
class Bin:
    op: str  # + - * /
    a: Any
    b: Any


@dataclass(frozen=True)
class Un:
    op: str  # abs, neg
    a: Any


@dataclass(frozen=True)
class Pred:
    op: str  # <= >= < >
    a: Any
    b: Any


@dataclass(frozen=True)
class Bool:
    op: str  # and or implies not
    parts: tuple


@dataclass(frozen=True)
class Temporal:
    op: str  # always, eventually
    child: Any
    lo: Any = None  # arithmetic of constants [s], or None: the whole trace
    hi: Any = None


_TOKEN = re.compile(r"\s*(?:(\d+\.?\d*(?:[eE][-+]?\d+)?|\.\d+(?:[eE][-+]?\d+)?)|([A-Za-z_][A-Za-z0-9_]*)|(<=|>=|[-+*/()\[\]:,<>]))")
_KEYWORDS = {"and", "or", "not", "implies", "always", "eventually", "abs"}


def _tokens(text: str) -> list[tuple[str, str]]:
    out, i = [], 0
    text = text.rstrip()
    while i < len(text):
        m = _TOKEN.match(text, i)
        if not m or m.end() == i:
            raise UsageError(f"formula: cannot read {text[i:i + 20].strip()!r} in {text!r}")
        num, ident, op = m.groups()
        out.append(("num", num) if num else ("id", ident) if ident else ("op", op))
        i = m.end()
    return out


class _Parser:
    def __init__(self, text: str):
        self.text = text
        self.toks = _tokens(text)
        self.i = 0

    def peek(self, k: int = 0):
        j = self.i + k
        return self.toks[j] if j < len(self.toks) else ("end", "")

    def take(self, value: str | None = None):
        tok = self.peek()
        if value is not None and tok[1] != value:
            raise UsageError(f"formula: expected {value!r} at {tok[1] or 'the end'!r} in {self.text!r}")
        self.i += 1
        return tok

    def formula(self):
        a = self.disj()
        if self.peek()[1] == "implies":
            self.take()
            return Bool("implies", (a, self.formula()))
        return a

    def _chain(self, op: str, operand):
        """operand (op operand)*: one operand as it is, several as one n-ary Bool."""
        parts = [operand()]
        while self.peek()[1] == op:
            self.take()
            parts.append(operand())
        return parts[0] if len(parts) == 1 else Bool(op, tuple(parts))

    def disj(self):
        return self._chain("or", self.conj)

    def conj(self):
        return self._chain("and", self.unary)

    def unary(self):
        kind, val = self.peek()
        if val == "not":
            self.take()
            return Bool("not", (self.unary(),))
        if val in ("always", "eventually"):
            self.take()
            lo = hi = None
            if self.peek()[1] == "[":
                self.take()
                lo = self.arith()
                if self.peek()[1] not in (":", ","):
                    raise UsageError(f"formula: expected ':' in the interval of {val} in {self.text!r}")
                self.take()
                hi = self.arith()
                self.take("]")
            return Temporal(val, self.unary(), lo, hi)
        if val == "(":  # a parenthesised formula, or the start of a predicate's arithmetic
            save = self.i
            try:
                self.take("(")
                f = self.formula()
                self.take(")")
                if self.peek()[1] not in ("<=", ">=", "<", ">", "+", "-", "*", "/"):
                    return f
            except UsageError:
                pass
            self.i = save
        return self.predicate()

    def predicate(self):
        a = self.arith()
        op = self.peek()[1]
        if op not in ("<=", ">=", "<", ">"):
            raise UsageError(f"formula: expected a comparison (<=, >=) at {op or 'the end'!r} in {self.text!r}")
        self.take()
        return Pred(op, a, self.arith())

    def arith(self):
        a = self.term()
        while self.peek()[1] in ("+", "-"):
            op = self.take()[1]
            a = Bin(op, a, self.term())
        return a

    def term(self):
        a = self.factor()
        while self.peek()[1] in ("*", "/"):
            op = self.take()[1]
            a = Bin(op, a, self.factor())
        return a

    def factor(self):
        kind, val = self.peek()
        if val == "-":
            self.take()
            return Un("neg", self.factor())
        if kind == "num":
            self.take()
            return Num(float(val))
        if val == "abs":
            self.take()
            self.take("(")
            a = self.arith()
            self.take(")")
            return Un("abs", a)
        if val == "(":
            self.take()
            a = self.arith()
            self.take(")")
            return a
        if kind == "id" and val not in _KEYWORDS:
            self.take()
            return Name(val)
        raise UsageError(f"formula: unexpected {val or 'end'!r} in {self.text!r}")


def _names(node, out: set, consts_only: bool = False) -> set:
    if isinstance(node, Name):
        out.add(node.name)
    elif isinstance(node, (Bin, Pred)):
        _names(node.a, out)
        _names(node.b, out)
    elif isinstance(node, Un):
        _names(node.a, out)
    elif isinstance(node, Bool):
        for p in node.parts:
            _names(p, out)
    elif isinstance(node, Temporal):
        _names(node.child, out)
    return out


def _temporal_depth(node) -> int:
    if isinstance(node, Temporal):
        return 1 + _temporal_depth(node.child)
    if isinstance(node, Bool):
        return max(_temporal_depth(p) for p in node.parts)
    return 0


@dataclass(frozen=True)
class Formula:
    """A parsed formula: its text as written, its tree, the signals and constants it names."""

    text: str
    tree: Any

    @property
    def names(self) -> set[str]:
        return _names(self.tree, set()) | set().union(*[_names(b, set()) for b in _bounds(self.tree)] or [set()])

    @property
    def signals(self) -> set[str]:
        return {n for n in self.names if n not in SYMBOLS}

    @property
    def constants(self) -> set[str]:
        return {n for n in self.names if n in SYMBOLS}

    def __str__(self) -> str:
        return self.text


def _bounds(node) -> list:
    if isinstance(node, Temporal):
        return [b for b in (node.lo, node.hi) if b is not None] + _bounds(node.child)
    if isinstance(node, Bool):
        return [b for p in node.parts for b in _bounds(p)]
    return []


def parse(text: str) -> Formula:
    """Parse a formula (one line error for bad syntax or nested temporal operators)."""
    p = _Parser(text)
    tree = p.formula()
    if p.peek()[0] != "end":
        raise UsageError(f"formula: unexpected {p.peek()[1]!r} after a complete formula in {text!r}")
    if _temporal_depth(tree) > 1:
        raise UsageError(f"formula: nested temporal operators are outside the monitored fragment (one level of "
                         f"always/eventually under and/or/not/implies): {text!r}")
    for b in _bounds(tree):
        sig = {n for n in _names(b, set()) if n not in SYMBOLS}
        if sig:
            raise UsageError(f"formula: an interval bound may use constants only, not {sorted(sig)[0]!r}, in {text!r}")
    return Formula(" ".join(text.split()), tree)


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


# ---------------------------------------------------------------------------------------------
# RTAMT: the reference semantics, offline on recorded signals
# ---------------------------------------------------------------------------------------------


@dataclass
class Trace:
    """A run's discrete-time trace as RTAMT is given it: ``data`` (every signal, ``v_rise``,
    the aliases; sample k at index k) and :meth:`window`, the sample indices of a window."""

    data: dict[str, np.ndarray]
    times: np.ndarray            # each sample's time [s] (a held sample: the final state's)
    on_grid: bool
    t_final: float               # where the run ended [s]
    horizon: float               # solver.t_end [s]
    held_from: int               # the first held sample (len(times) when none)

    def __len__(self) -> int:
        return len(self.times)

    def window(self, lo: float, hi: float) -> tuple[int, int]:
        """Indices a..b of the samples in the window (as the kernel's atoms see it); b < a: none."""
        if self.on_grid:
            return int(lo), int(hi)
        real = self.times[:self.held_from]
        a = int(np.searchsorted(real, lo, side="left"))
        b = int(np.searchsorted(real, hi, side="right")) - 1
        if self.held_from < len(self.times) and lo <= self.horizon and hi >= self.t_final:
            b = len(self.times) - 1
            a = min(a, b)
        return a, b


def _v_rise(out: dict, step_reference: bool) -> np.ndarray:
    """V minus its running minimum since the segment started (NaN propagates)."""
    V = out["V"]
    w1, w2 = out["varpi1"], out["varpi2"]
    kx = out["x_d"] if step_reference else np.zeros(len(V))
    rise = np.empty(len(V))
    vmin = math.nan
    for i in range(len(V)):
        if i == 0 or w1[i] != w1[i - 1] or w2[i] != w2[i - 1] or kx[i] != kx[i - 1]:
            vmin = V[i]
        else:
            vmin = _nan_min(vmin, V[i])
        rise[i] = V[i] - vmin
    return rise


def trace(result) -> Trace:
    """The discrete-time trace of a run recorded by :func:`record` (the monitors' samples)."""
    sc = result.scenario
    dt, kend = MON.grid(sc)
    sig = {k: np.asarray(v) for k, v in result.signals.items()}
    t = sig["t"]
    t_final, horizon = float(result.flat["t_event"]), sc.solver.t_end
    if dt > 0:
        if abs(sc.solver.record_dt - dt) > 1e-15 * dt:
            raise ValueError(f"the run was recorded every {sc.solver.record_dt:g} s, not on the monitor grid "
                             f"({dt:g} s): record it with verify.stl.record")
        # rows 0..n-1 are the grid's samples, except that the last may be the final state off the
        # grid (a stop, or a horizon a rounding away from kend dt): either way it is the sample
        # after the grid rows and is held to the horizon; rows beyond sample kend drop out
        n = min(len(t), kend + 1)
        idx = np.minimum(np.arange(kend + 1), n - 1)
        held_from = kend + 1  # on the grid the windows are sample indices: held samples are ordinary ones
    else:
        n = len(t)
        held = t_final < horizon
        idx = np.concatenate([np.arange(n), [n - 1]]) if held else np.arange(n)
        held_from = n
    out = {name: v[idx] for name, v in sig.items()}
    out["v_rise"] = _v_rise(out, sc.reference.kind == "step")
    law = sc.law
    if law.feasibility:
        for a, (_, j) in ALIASES.items():
            out[a] = out[f"{law.feasibility}{j}"]
    return Trace(out, out["t"], dt > 0, t_final, horizon, held_from)


def record(sc: Scenario, monitors: "Monitors"):
    """Simulate ``sc`` with ``monitors`` and record the monitors' own samples (the trace RTAMT
    is then given): on a grid, the recorder at ``record_dt`` = the grid's dt; at the accepted
    points, the kernel's monitors write each sample as a recorded row."""
    import importlib

    SIM = importlib.import_module("maglev.simulate")  # the module (maglev.simulate is also a function)
    dt, _ = MON.grid(sc)
    if dt > 0:
        return SIM.simulate(sc.with_updates({"solver.record_dt": dt}), record=True, monitors=monitors)
    first = SIM.simulate(sc, record=False, monitors=monitors)
    pk = SIM.pack(sc, monitors)
    law = pk.law
    pk.P[0]["mon_rec"] = 1  # the monitors record their own samples
    names = SIM.metric_names(law)
    sig = SIM.signal_names(law)
    rec = np.full((first.flat["stl_samples"] + 4, len(sig)), np.nan)
    M = np.zeros((1, len(names) + len(MON.L.MONITOR_METRICS)))
    n = SIM.kernel(sc).run(pk.P, pk.L, rec, M, 0, 1)
    flat = SIM.flat_metrics(M[0, :len(names)], names, sc)
    flat.update(monitors.outputs(M[0, len(names):], sc))
    signals = dict(zip(sig, rec[:n].T.copy()))
    return SIM.SimulationResult(sc, flat["status"], None, signals, flat)


def _rtamt_arith(node, sc) -> str:
    if isinstance(node, Num):
        return repr(float(node.value))
    if isinstance(node, Name):
        return repr(_const(node, sc)) if node.name in SYMBOLS else node.name
    if isinstance(node, Un):
        return f"abs({_rtamt_arith(node.a, sc)})" if node.op == "abs" else f"(0.0 - {_rtamt_arith(node.a, sc)})"
    return f"({_rtamt_arith(node.a, sc)} {node.op} {_rtamt_arith(node.b, sc)})"


def _rtamt(node, sc, tr: Trace) -> str:
    if isinstance(node, Pred):
        op = {"<": "<=", ">": ">="}.get(node.op, node.op)
        return f"({_rtamt_arith(node.a, sc)} {op} {_rtamt_arith(node.b, sc)})"
    if isinstance(node, Bool):
        if node.op == "not":
            return f"(not {_rtamt(node.parts[0], sc, tr)})"
        return "(" + f" {node.op} ".join(_rtamt(p, sc, tr) for p in node.parts) + ")"
    if isinstance(node, Temporal):
        if node.lo is None:
            return f"({node.op}({_rtamt(node.child, sc, tr)}))"
        dt, kend = MON.grid(sc)
        a, b = tr.window(*_window(node, sc, dt, kend))
        if b < a:  # no sample in the window: RTAMT's value over none (+inf, -inf), as a constant
            return "(1e308 * 10.0 >= 0.0)" if node.op == "always" else "(0.0 >= 1e308 * 10.0)"
        return f"({node.op}[{a}:{b}]({_rtamt(node.child, sc, tr)}))"
    raise TypeError(node)


def rtamt_text(formula: Formula | str, sc: Scenario, tr: Trace) -> str:
    """The formula for RTAMT's discrete-time interpreter on the trace ``tr`` of ``sc``:
    constants as numbers, every interval as the sample indices it holds (the time stamps given
    to RTAMT are the sample numbers, period 1)."""
    f = formula if isinstance(formula, Formula) else parse(formula)
    return _rtamt(_subst_alias(f.tree, sc.law), sc, tr)


def _subst_alias(node, law):
    if isinstance(node, Name) and node.name in ALIASES:
        if not law.feasibility:
            raise UsageError(f"formula names {node.name}, the feasibility margin, but law {law.name!r} has none")
        return Name(f"{law.feasibility}{ALIASES[node.name][1]}")
    if isinstance(node, Bin):
        return Bin(node.op, _subst_alias(node.a, law), _subst_alias(node.b, law))
    if isinstance(node, Pred):
        return Pred(node.op, _subst_alias(node.a, law), _subst_alias(node.b, law))
    if isinstance(node, Un):
        return Un(node.op, _subst_alias(node.a, law))
    if isinstance(node, Bool):
        return Bool(node.op, tuple(_subst_alias(p, law) for p in node.parts))
    if isinstance(node, Temporal):
        return Temporal(node.op, _subst_alias(node.child, law), node.lo, node.hi)
    return node


def _values(node, sc, tr: Trace) -> np.ndarray:
    """A temporal-free subformula's robustness (or an expression's value) at every sample."""
    n = len(tr)
    if isinstance(node, Num):
        return np.full(n, node.value)
    if isinstance(node, Name):
        return np.full(n, _const(node, sc)) if node.name in SYMBOLS else np.asarray(tr.data[node.name], dtype=float)
    if isinstance(node, Un):
        a = _values(node.a, sc, tr)
        return np.abs(a) if node.op == "abs" else -a
    if isinstance(node, Bin):
        a, b = _values(node.a, sc, tr), _values(node.b, sc, tr)
        with np.errstate(all="ignore"):
            return {"+": a + b, "-": a - b, "*": a * b, "/": a / b}[node.op]
    if isinstance(node, Pred):
        a, b = _values(node.a, sc, tr), _values(node.b, sc, tr)
        return b - a if node.op in ("<=", "<") else a - b
    if isinstance(node, Bool):
        vals = [_values(p, sc, tr) for p in node.parts]
        if node.op == "not":
            return -vals[0]
        if node.op == "implies":
            return np.maximum(-vals[0], vals[1])
        out = vals[0]
        for v in vals[1:]:
            out = np.minimum(out, v) if node.op == "and" else np.maximum(out, v)
        return out
    raise TypeError(node)


def _at0(node, sc, tr: Trace) -> float:
    if isinstance(node, Bool):
        vals = [_at0(p, sc, tr) for p in node.parts]
        if node.op == "not":
            return -vals[0]
        if node.op == "implies":
            return _nan_max(-vals[0], vals[1])
        out = vals[0]
        for v in vals[1:]:
            out = _nan_min(out, v) if node.op == "and" else _nan_max(out, v)
        return out
    if isinstance(node, Temporal):
        dt, kend = MON.grid(sc)
        a, b = (0, len(tr) - 1) if node.lo is None else tr.window(*_window(node, sc, dt, kend))
        b = min(b, len(tr) - 1)
        if b < a:
            return math.inf if node.op == "always" else -math.inf
        v = _values(node.child, sc, tr)[a:b + 1]
        if np.isnan(v).any():
            return math.nan
        return float(v.min() if node.op == "always" else v.max())
    return float(_values(node, sc, tr)[0])


def robustness(formula: Formula | str, tr: Trace, sc: Scenario) -> float:
    """The robustness at time 0 of ``formula`` on a trace, computed with numpy (the third
    implementation of the same semantics: the oracle's confirmation uses it, RTAMT need not be
    installed)."""
    f = formula if isinstance(formula, Formula) else parse(formula)
    check_signals(f, sc.law)
    return _at0(_subst_alias(f.tree, sc.law), sc, tr)


def oracle_trace(result, oracle_result) -> Trace:
    """The trace the oracle's trajectory gives at the kernel's samples (``result`` recorded by
    :func:`record`): every signal from the kernel's pointwise maps at the oracle's states, each
    sample on its own segment's side of any jump (the left limit at a breakpoint, as the kernel
    records it), held after the oracle's own end."""
    from maglev.pointwise import ClosedLoop

    sc = result.scenario
    o = oracle_result
    cl = ClosedLoop(sc)
    law = cl.law
    bps = [0.0]
    while bps[-1] < sc.solver.t_end:
        bps.append(cl.next_breakpoint(bps[-1]))
    bps = np.asarray(bps)
    names = list(result.signals)
    n = len(o.t)
    sig = {k: np.full(n, np.nan) for k in names}
    for i in range(n):
        t = float(o.t[i])
        k = int(np.searchsorted(bps, t, side="right")) - 1
        k = min(max(k, 0), len(bps) - 2)
        if t == bps[k] and k > 0:
            k -= 1
        y = o.y[:, i]
        out = cl.outputs(t, y, 0.5 * (bps[k] + bps[k + 1]))
        row = {"t": t, "z1": y[0], "v1": y[1], "z2": y[2], "v2": y[3], **out}
        row["gap1"], row["gap2"] = y[0] - out["z_g1"], y[2] - out["z_g2"]
        for j, name in enumerate(law.state_names()):
            row[name] = y[cl.plant.n_states + j]
        for key in names:
            sig[key][i] = row[key]
    flat = {"t_event": o.t_end, "status": o.status}

    class _R:
        pass

    r = _R()
    r.scenario, r.signals, r.flat = sc, sig, flat
    return trace(r)


def _import_rtamt():
    try:
        import rtamt  # noqa: F401
    except ImportError:
        raise UsageError(f"RTAMT is not installed; install the STL extra: {RTAMT_INSTALL}") from None
    return rtamt


def rtamt_robustness(formula: Formula | str, result, tr: Trace | None = None) -> float:
    """RTAMT's offline discrete-time robustness at time 0 of ``formula`` on a run recorded by
    :func:`record` (its :class:`Trace` may be given, to build it once for many formulas)."""
    rtamt = _import_rtamt()
    sc = result.scenario
    f = formula if isinstance(formula, Formula) else parse(formula)
    check_signals(f, sc.law)
    tr = tr or trace(result)
    spec = rtamt.StlDiscreteTimeSpecification()
    names = sorted({n.name for n in _leaves(_subst_alias(f.tree, sc.law)) if n.name not in SYMBOLS})
    for name in names:
        spec.declare_var(name, "float")
    spec.spec = rtamt_text(f, sc, tr)
    spec.set_sampling_period(1, "s", 0.1)
    spec.parse()
    data = {"time": list(range(len(tr)))}
    data.update({name: [float(x) for x in tr.data[name]] for name in names})
    return float(spec.evaluate(data)[0][1])


def _leaves(node) -> list:
    if isinstance(node, Name):
        return [node]
    if isinstance(node, (Bin, Pred)):
        return _leaves(node.a) + _leaves(node.b)
    if isinstance(node, Un):
        return _leaves(node.a)
    if isinstance(node, Bool):
        return [x for p in node.parts for x in _leaves(p)]
    if isinstance(node, Temporal):
        return _leaves(node.child)
    return []


# ---------------------------------------------------------------------------------------------
# Cost
# ---------------------------------------------------------------------------------------------


def measure_monitor_cost(formulas: Mapping[str, str] | None = None, n: int = 600, t_end: float = 15.0,
                         repeats: int = 3, threads: int | None = None, rtamt_runs: int = 3,
                         grids: Iterable[float | None] = (None, 1e-3)) -> dict[str, Any]:
    """The cost of the compiled monitors, for ``maglev-ftc bench``: the throughput of a
    metrics-only Monte Carlo batch (``n`` Experiment 1 case 2 variants, fault degree 0.3-1, as
    the bench's batch figure runs it) without monitors and with the monitors of ``formulas``
    (default: every claim formula over the theorem space) on each trace in ``grids`` (None: the
    integrator's accepted points, the default; a number: a uniform grid of that step), medians of
    ``repeats`` interleaved runs; and, for reference, RTAMT's own cost per trajectory (its
    offline evaluation of the same formulas on the recorded trace, median of ``rtamt_runs``).
    Nothing is asserted; ratios are what to read on a shared machine."""
    import statistics

    from maglev.experiments import experiment
    from maglev.simulate import default_threads, simulate_batch

    if formulas is None:
        from .requirements import space_formulas

        formulas = space_formulas("theorem")
    mons = Monitors(formulas)
    grids = list(grids)
    threads = threads or default_threads()
    base = experiment(1, 2).with_updates({"solver.t_end": t_end})
    degrees = np.linspace(0.3, 1.0, n)
    batches = {g: [base.with_updates({"fault_left.degree": float(d), "solver.monitor_dt": g}) for d in degrees]
               for g in grids}
    plain = [base.with_updates({"fault_left.degree": float(d)}) for d in degrees]
    simulate_batch(plain[:2], n_threads=threads)
    samples = {}
    for g, scs in batches.items():
        samples[g] = simulate_batch(scs[:1], n_threads=threads, monitors=mons)[0]["stl_samples"]
    t_off: list[float] = []
    t_on: dict = {g: [] for g in grids}
    for _ in range(repeats):
        t0 = time.perf_counter()
        simulate_batch(plain, n_threads=threads)
        t_off.append(time.perf_counter() - t0)
        for g, scs in batches.items():
            t0 = time.perf_counter()
            simulate_batch(scs, n_threads=threads, monitors=mons)
            t_on[g].append(time.perf_counter() - t0)
    off = statistics.median(t_off)
    have_rtamt = True
    try:
        _import_rtamt()
    except UsageError:
        have_rtamt = False
    modes = []
    for g in grids:
        on = statistics.median(t_on[g])
        mode = {"trace": "the integrator's accepted points" if g is None else f"uniform grid, {g:g} s",
                "monitor_dt_s": g, "samples_per_trajectory": samples[g],
                "traj_seconds_per_s_without_monitors": n * t_end / off,
                "traj_seconds_per_s_with_monitors": n * t_end / on,
                "throughput_ratio_with_over_without": off / on}
        if have_rtamt:
            res = record(batches[g][0], mons)
            tr = trace(res)
            ts = []
            for _ in range(max(1, rtamt_runs)):
                t0 = time.perf_counter()
                for f in mons.formulas.values():
                    rtamt_robustness(f, res, tr)
                ts.append(time.perf_counter() - t0)
            mode["rtamt_s_per_trajectory"] = statistics.median(ts)
        else:
            mode["rtamt_s_per_trajectory"] = None
        modes.append(mode)
    return {"trajectories": n, "t_end_s": t_end, "threads": threads, "repeats": repeats,
            "formulas": dict(formulas), "kernel_s_per_trajectory_without_monitors": off / n * threads,
            "modes": modes}
