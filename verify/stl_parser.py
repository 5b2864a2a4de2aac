"""The STL language of the claims: its named constants, its syntax tree and its parser.

The grammar, the signals and the semantics are described in :mod:`verify.stl`. The parser is a
recursive-descent one with explicit limits, so that no formula reaches Python's recursion limit:
a formula is at most :data:`MAX_FORMULA_CHARS` characters, nests brackets and prefix operators
(``not``, unary ``-``, ``abs(``, ``always``/``eventually``) at most :data:`MAX_NESTING` deep,
and its tree is at most :data:`MAX_TREE_DEPTH` levels deep (a chain of n arithmetic terms or
``implies`` is n - 1 levels); past a limit the formula is refused in one line naming it. Every
walk over a tree (here, in :mod:`verify.stl_compiler`, :mod:`verify.stl_rtamt`) is recursive, and
these limits are what keep it well inside the interpreter's stack. A constant interval
``[lo : hi]`` with lo > hi, or a bound that is not a number (NaN), is refused when parsed; a
bound of named constants is checked when it is resolved for a scenario. Error messages show
at most :data:`SHOWN_CHARS` characters of the formula.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any, Callable

from maglev.errors import ParameterError, UsageError
from maglev.paper import REPORTED
from maglev.params import Scenario

from . import tolerances as TOL

__all__ = ["Formula", "parse", "SYMBOLS", "ALIASES", "Num", "Name", "Bin", "Un", "Pred", "Bool", "Temporal",
           "MAX_FORMULA_CHARS", "MAX_NESTING", "MAX_TREE_DEPTH", "shown", "check_window"]

#: The longest formula text accepted [characters] (the claims' longest is a few hundred).
MAX_FORMULA_CHARS = 10_000
#: The deepest nesting of brackets and prefix operators accepted.
MAX_NESTING = 40
#: The deepest syntax tree accepted (nodes on the longest path from the root to a leaf).
MAX_TREE_DEPTH = 200
#: The most characters of a formula an error message shows.
SHOWN_CHARS = 120


def shown(text: str) -> str:
    """A formula as an error message shows it: whole if short, else its start and its length."""
    text = " ".join(text.split()) if len(text) <= 4 * SHOWN_CHARS else text
    if len(text) <= SHOWN_CHARS:
        return repr(text)
    return f"{text[:SHOWN_CHARS]!r}... ({len(text)} characters)"


# ---------------------------------------------------------------------------------------------
# Named constants
# ---------------------------------------------------------------------------------------------


def _first_fault(sc: Scenario) -> float:
    t = sc.first_fault_time
    if t is None:
        raise ParameterError("fault_left.kind", "the formula names t_f (the first fault time) but the scenario has no fault")
    return float(t)


def _symbols() -> dict[str, tuple[Callable[[Scenario], float], str]]:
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
            raise UsageError(f"formula: cannot read {text[i:i + 20].strip()!r} in {shown(text)}")
        num, ident, op = m.groups()
        out.append(("num", num) if num else ("id", ident) if ident else ("op", op))
        i = m.end()
    return out


class _Parser:
    def __init__(self, text: str):
        self.text = text
        self.toks = _tokens(text)
        self.i = 0
        self.nesting = 0

    def enter(self) -> None:
        """One more level of brackets or prefix operators (undone by :meth:`leave`)."""
        self.nesting += 1
        if self.nesting > MAX_NESTING:
            raise _TooDeep()

    def leave(self) -> None:
        self.nesting -= 1

    def peek(self, k: int = 0):
        j = self.i + k
        return self.toks[j] if j < len(self.toks) else ("end", "")

    def take(self, value: str | None = None):
        tok = self.peek()
        if value is not None and tok[1] != value:
            raise UsageError(f"formula: expected {value!r} at {tok[1] or 'the end'!r} in {shown(self.text)}")
        self.i += 1
        return tok

    def formula(self):
        """disj (implies disj)*, right-associative, read without recursion."""
        parts = [self.disj()]
        while self.peek()[1] == "implies":
            self.take()
            parts.append(self.disj())
        out = parts.pop()
        while parts:
            out = Bool("implies", (parts.pop(), out))
        return out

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
            self.enter()
            child = self.unary()
            self.leave()
            return Bool("not", (child,))
        if val in ("always", "eventually"):
            self.take()
            lo = hi = None
            if self.peek()[1] == "[":
                self.take()
                lo = self.arith()
                if self.peek()[1] not in (":", ","):
                    raise UsageError(f"formula: expected ':' in the interval of {val} in {shown(self.text)}")
                self.take()
                hi = self.arith()
                self.take("]")
            self.enter()
            child = self.unary()
            self.leave()
            return Temporal(val, child, lo, hi)
        if val == "(":  # a parenthesised formula, or the start of a predicate's arithmetic
            save, depth = self.i, self.nesting
            try:
                self.take("(")
                self.enter()
                f = self.formula()
                self.take(")")
                self.leave()
                if self.peek()[1] not in ("<=", ">=", "<", ">", "+", "-", "*", "/"):
                    return f
            except UsageError:
                pass
            self.i, self.nesting = save, depth
        return self.predicate()

    def predicate(self):
        a = self.arith()
        op = self.peek()[1]
        if op not in ("<=", ">=", "<", ">"):
            raise UsageError(f"formula: expected a comparison (<=, >=) at {op or 'the end'!r} in {shown(self.text)}")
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
            self.enter()
            a = self.factor()
            self.leave()
            return Un("neg", a)
        if kind == "num":
            self.take()
            return Num(float(val))
        if val in ("abs", "("):
            self.take()
            if val == "abs":
                self.take("(")
            self.enter()
            a = self.arith()
            self.take(")")
            self.leave()
            return Un("abs", a) if val == "abs" else a
        if kind == "id" and val not in _KEYWORDS:
            self.take()
            return Name(val)
        raise UsageError(f"formula: unexpected {val or 'end'!r} in {shown(self.text)}")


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


class _TooDeep(Exception):
    """Raised inside the parser past :data:`MAX_NESTING` (not a UsageError: the backtracking
    of a parenthesised formula must not swallow it)."""


def _depth(tree) -> int:
    """The number of nodes on the longest path from ``tree`` to a leaf (without recursion)."""
    deepest, stack = 0, [(tree, 1)]
    while stack:
        node, d = stack.pop()
        deepest = max(deepest, d)
        if isinstance(node, (Bin, Pred)):
            stack += [(node.a, d + 1), (node.b, d + 1)]
        elif isinstance(node, Un):
            stack.append((node.a, d + 1))
        elif isinstance(node, Bool):
            stack += [(p, d + 1) for p in node.parts]
        elif isinstance(node, Temporal):
            stack += [(b, d + 1) for b in (node.child, node.lo, node.hi) if b is not None]
    return deepest


def _temporals(node) -> list:
    if isinstance(node, Temporal):
        return [node]
    if isinstance(node, Bool):
        return [t for p in node.parts for t in _temporals(p)]
    return []


def _number(node) -> float | None:
    """The value of an arithmetic expression of numbers only (None if it names a constant),
    as :func:`verify.stl_compiler._const` computes it."""
    if isinstance(node, Num):
        return node.value
    if isinstance(node, Un):
        v = _number(node.a)
        return None if v is None else (abs(v) if node.op == "abs" else -v)
    if isinstance(node, Bin):
        a, b = _number(node.a), _number(node.b)
        if a is None or b is None:
            return None
        return {"+": a + b, "-": a - b, "*": a * b, "/": a / b if b != 0 else math.inf}[node.op]
    return None


def _check_interval(op: str, lo, hi, text: str) -> None:
    """A numeric interval must be numbers with lo <= hi (one of named constants is checked for
    each scenario, by verify.stl_compiler._window)."""
    a, b = _number(lo), _number(hi)
    if a is not None and b is not None:
        check_window(op, a, b, text)


def check_window(op: str, lo: float, hi: float, text: str = "") -> None:
    """Refuse a window that holds no time a run can reach: not a number, inverted, infinite
    (``[0 / 0 : 0 / 0]`` is [inf : inf]) or wholly before t = 0 (``[-5 : -1]``). Over such a
    window ``always`` would be +inf and ``eventually`` -inf, a verdict no run could change. (A
    window that starts before 0 and ends after it means its part from 0.)"""
    if math.isnan(lo) or math.isnan(hi):
        why = "not a number"
    elif lo > hi:
        why = "inverted (lo > hi)"
    elif math.isinf(lo) or math.isinf(hi):
        why = "infinite (no run reaches it)"
    elif hi < 0:
        why = "before t = 0 (no run reaches it)"
    else:
        return
    where = f" in {shown(text)}" if text else ""
    raise UsageError(f"formula: the interval [{lo:g} : {hi:g}] of {op} is {why}: an interval needs finite bounds "
                     f"with 0 <= hi and lo <= hi{where}")


def parse(text: str) -> Formula:
    """Parse a formula (one line error for bad syntax, nested temporal operators, an inverted
    or NaN interval, or a formula past the limits of the module docstring)."""
    if not isinstance(text, str):
        raise UsageError(f"formula: must be text, got {type(text).__name__}")
    if len(text) > MAX_FORMULA_CHARS:
        raise UsageError(f"formula: {len(text)} characters, at most {MAX_FORMULA_CHARS}: {shown(text)}")
    p = _Parser(text)
    try:
        tree = p.formula()
    except (_TooDeep, RecursionError):
        raise UsageError(f"formula: nested more than {MAX_NESTING} levels deep (brackets, not, unary minus, abs, "
                         f"always/eventually): {shown(text)}") from None
    if p.peek()[0] != "end":
        raise UsageError(f"formula: unexpected {p.peek()[1]!r} after a complete formula in {shown(text)}")
    if _depth(tree) > MAX_TREE_DEPTH:
        raise UsageError(f"formula: its syntax tree is more than {MAX_TREE_DEPTH} levels deep (a chain of n terms "
                         f"or implications is n - 1 levels; split it with brackets or into several formulas): "
                         f"{shown(text)}")
    if _temporal_depth(tree) > 1:
        raise UsageError(f"formula: nested temporal operators are outside the monitored fragment (one level of "
                         f"always/eventually under and/or/not/implies): {shown(text)}")
    for node in _temporals(tree):
        if node.lo is not None:
            _check_interval(node.op, node.lo, node.hi, text)
    for b in _bounds(tree):
        sig = {n for n in _names(b, set()) if n not in SYMBOLS}
        if sig:
            raise UsageError(f"formula: an interval bound may use constants only, not {sorted(sig)[0]!r}, in {shown(text)}")
    return Formula(" ".join(text.split()), tree)
