"""Compiled monitors: the kernel's streaming minima and maxima of per-sample expressions.

The core's half of the Signal Temporal Logic monitors of ``verify/stl.py``. A :class:`Program`
is a list of :class:`Atom` s; an atom is an 'always' (the minimum) or an 'eventually' (the
maximum), over the samples of a window, of an arithmetic expression of one sample's signals,
written for the kernel's stack machine (:data:`maglev.layout.MOP_SIG` ...). The kernel evaluates
the atoms while it integrates (:func:`maglev.monitoring._mon_step`), with or without recorded
signals, and returns each atom's value in the monitors' block of the metric vector
(:data:`maglev.layout.MONITOR_METRICS`).

What the samples are (the trace the atoms are computed on; ``verify/stl.py`` gives RTAMT the
same one):

* ``solver.monitor_dt`` unset (the default): **the integrator's accepted points**: the run's
  start, then the end of every accepted step (a step's end, a breakpoint's left limit, a located
  event), as a variable-step simulator's output trace is; an atom's window is an interval of
  time [lo, hi] [s] and holds the samples whose time lies in it;
* ``solver.monitor_dt = dt``: **a uniform grid** t_k = k dt, k = 0 .. kend (kend dt = the
  horizon, which must be a whole number of samples): sample k is the row the recorder writes at
  t_k with ``solver.record_dt = dt``; an atom's window is a range of sample indices lo..hi.

Each sample is the row the recorder would write there (:func:`maglev.recorder._record`'s values). A
run that ends before its horizon holds its final state to the horizon: on the grid, for every
sample after its end; at the accepted points, for every window that meets [t_final, t_end].
``v_rise`` (:data:`DERIVED_SIGNALS`) is V minus its running minimum since the current segment
started; a segment is a stretch of samples over which varpi1, varpi2 and, for a step reference,
x_d stay the same (NaN propagates).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from . import layout as L
from .errors import ParameterError

__all__ = ["Atom", "Program", "MonitorSet", "DERIVED_SIGNALS", "signal_columns", "grid", "pack_fields",
           "no_monitor_fields", "OPCODES"]

#: Signals the monitors derive from the recorded ones (columns after the law's signals).
DERIVED_SIGNALS = ("v_rise",)

#: Opcode names of the kernel's stack machine.
OPCODES = {"sig": L.MOP_SIG, "const": L.MOP_CONST, "add": L.MOP_ADD, "sub": L.MOP_SUB, "mul": L.MOP_MUL,
           "div": L.MOP_DIV, "abs": L.MOP_ABS, "neg": L.MOP_NEG, "min": L.MOP_MIN, "max": L.MOP_MAX}
_ARITY = {L.MOP_SIG: 0, L.MOP_CONST: 0, L.MOP_ABS: 1, L.MOP_NEG: 1}

#: What each core signal needs beyond the state (maglev.layout.MON_NEED_*).
_CORE_NEED = {
    "t": 0, "z1": 0, "z2": 0, "v1": 0, "v2": 0,
    "gap1": L.MON_NEED_EXO, "gap2": L.MON_NEED_EXO, "x_d": L.MON_NEED_EXO, "varpi1": L.MON_NEED_EXO,
    "varpi2": L.MON_NEED_EXO, "z_g1": L.MON_NEED_EXO, "z_g2": L.MON_NEED_EXO,
    "i_cmd1": L.MON_NEED_RHS, "i_cmd2": L.MON_NEED_RHS, "i_act1": L.MON_NEED_RHS, "i_act2": L.MON_NEED_RHS,
    "force1": L.MON_NEED_RHS, "force2": L.MON_NEED_RHS, "V": L.MON_NEED_V,
}
assert set(_CORE_NEED) == set(L.CORE_SIGNALS)


@dataclass(frozen=True)
class Atom:
    """'min' (always) or 'max' (eventually) of ``code`` over the samples of the window lo..hi
    (inclusive): sample indices on a grid, times [s] at the accepted points."""

    kind: str
    lo: int
    hi: int
    code: tuple[tuple[str, Any], ...]

    def __post_init__(self):
        if self.kind not in ("min", "max"):
            raise ValueError(f"atom kind must be 'min' or 'max', got {self.kind!r}")


@dataclass(frozen=True)
class Program:
    """The atoms of one trajectory: on a grid (``dt`` [s] > 0, samples 0..``kend``) or at the
    integrator's accepted points (``dt`` = 0, ``kend`` = -1)."""

    dt: float
    kend: int
    atoms: tuple[Atom, ...]

    @property
    def on_grid(self) -> bool:
        return self.dt > 0.0


class MonitorSet(Protocol):
    """What :func:`maglev.simulate.simulate` and ``simulate_batch`` take as ``monitors``:
    ``program(sc)`` the atoms for one scenario (raising ParameterError for a scenario they
    cannot monitor), ``outputs(values, sc)`` the entries it adds to the flat metric dict from
    the monitors' block of the metric vector (``values[0]``: samples, ``values[1 + a]``: atom a)."""

    def program(self, sc) -> Program: ...

    def outputs(self, values: np.ndarray, sc) -> dict[str, Any]: ...


def signal_columns(law) -> list[str]:
    """The columns a monitor sample has, in order: the recorded signals (the loop's own, then
    the law's: the order of ``maglev.simulate.signal_names``, which tests/maglev/test_monitor.py
    holds), then the derived. Read here from the loop and the law, not from simulate, which
    imports this module."""
    return list(L.CORE_SIGNALS) + list(law.signal_names()) + list(DERIVED_SIGNALS)


def grid(sc) -> tuple[float, int]:
    """The monitor trace of a scenario: (dt, kend) with kend dt = solver.t_end on a grid, or
    (0.0, -1) for the integrator's accepted points (solver.monitor_dt unset)."""
    so = sc.solver
    if so.monitor_dt is None:
        return 0.0, -1
    dt = so.monitor_dt
    q = so.t_end / dt
    kend = int(round(q))
    if abs(q - kend) > 1e-9 * max(1.0, q):
        raise ParameterError("solver.monitor_dt", f"must divide the horizon solver.t_end = {so.t_end:g} s into a "
                             f"whole number of samples, got {dt:g} s")
    return dt, kend


def _need(law, cols: list[str], code) -> tuple[int, bool]:
    need, vrise = 0, False
    n_core_law = len(cols) - len(DERIVED_SIGNALS)
    states = set(law.state_names())
    for op, arg in code:
        if op != "sig":
            continue
        name = cols[int(arg)]
        if name in _CORE_NEED:
            need |= _CORE_NEED[name]
        elif name in states:
            pass
        elif int(arg) < n_core_law:  # a diagnostic of the law
            need |= L.MON_NEED_RHS
        else:  # v_rise
            need |= L.MON_NEED_V | L.MON_NEED_EXO
            vrise = True
    return need, vrise


_PACKED: dict[tuple, dict[str, Any]] = {}
_LAST: tuple = (None, None, None)  # the latest call's (program, law's key, fields)


def pack_fields(program: Program, law) -> dict[str, Any]:
    """The parameter-record fields (``mon_*`` of :data:`maglev.layout.PARAM_DTYPE`) of a program,
    each atom packed as a chain of terms (:data:`maglev.layout.MON_HEAD`; cached: the scenarios of
    a batch mostly share their programs, mostly the same object, which is recognised before the
    program is hashed)."""
    global _LAST
    law_key = (law.name, law.origin)
    last_program, last_law, fields = _LAST
    if last_program is not program or last_law != law_key:
        key = (program,) + law_key
        fields = _PACKED.get(key)
        if fields is None:
            fields = _pack_fields(program, law)
            if len(_PACKED) > 4096:
                _PACKED.clear()
            _PACKED[key] = fields
        _LAST = (program, law_key, fields)
    return dict(fields)


def _parse(code) -> tuple:
    """The expression tree of a well-formed atom program: nodes (op, arg, children, start, end),
    code[start:end] the node's own program."""
    stack: list[tuple] = []
    for k, (op, arg) in enumerate(code):
        arity = _ARITY.get(OPCODES[op], 2)
        kids = tuple(stack[len(stack) - arity:]) if arity else ()
        del stack[len(stack) - arity:]
        stack.append((op, arg, kids, kids[0][3] if kids else k, k + 1))
    return stack[0]


def _term(node, code) -> tuple:
    """One term of an atom as the kernel evaluates it: (MT_*, i, j, c) for the common shapes,
    or (MT_PROG, its program) for any other expression."""
    op, _, kids, start, end = node
    if op == "sub":
        a, b = kids
        if a[0] == "sig" and b[0] == "const":
            return (L.MT_SIG_C, int(a[1]), 0, float(b[1]))
        if a[0] == "const" and b[0] == "sig":
            return (L.MT_C_SIG, int(b[1]), 0, float(a[1]))
        if a[0] == "const" and b[0] == "abs" and b[2][0][0] == "sub":
            u, v = b[2][0][2]
            if u[0] == "sig" and v[0] == "sig":
                return (L.MT_C_ABSDIFF, int(u[1]), int(v[1]), float(a[1]))
    return (L.MT_PROG, code[start:end])


def _terms(code) -> tuple[str, list[tuple]]:
    """An atom's expression as a chain of terms: ('min' | 'max', terms) such that combining the
    terms from the left with that operation is the expression, evaluated in the same order
    (the operands along the left spine of a chain of the same operation; an expression that is
    no 'min' or 'max' is one term)."""
    root = _parse(code)
    if root[0] not in ("min", "max"):
        return "min", [_term(root, code)]
    chain, node, right = root[0], root, []
    while node[0] == chain:
        right.append(node[2][1])
        node = node[2][0]
    return chain, [_term(n, code) for n in [node] + right[::-1]]


def _pack_fields(program: Program, law) -> dict[str, Any]:
    if not program.atoms:
        return no_monitor_fields()
    if len(program.atoms) > L.MON_ATOMS:
        raise ParameterError("monitors", f"{len(program.atoms)} atoms, at most {L.MON_ATOMS} per run")
    cols = signal_columns(law)
    prog = np.zeros(L.MON_PROG)
    o = 0
    need, vrise = 0, False
    lo, hi = program.kend + 1, -1  # the grid's samples some atom looks at
    for atom in program.atoms:
        depth = 0
        for op, arg in atom.code:
            if op not in OPCODES:
                raise ValueError(f"unknown monitor opcode {op!r}")
            code = OPCODES[op]
            depth += 1 - _ARITY.get(code, 2)
            if depth < 1 or depth > L.MON_STACK:
                raise ValueError(f"monitor atom program is not a well-formed expression (stack {depth})")
            if op == "sig" and not 0 <= int(arg) < len(cols):
                raise ValueError(f"monitor signal column {arg} out of range")
        if depth != 1:
            raise ValueError("monitor atom program leaves more than one value")
        chain, terms = _terms(atom.code)
        size = L.MON_HEAD + sum(2 + 2 * len(t[1]) if t[0] == L.MT_PROG else L.MON_TERM for t in terms)
        if o + size > L.MON_PROG:
            raise ParameterError("monitors", f"the atoms' programs need more than {L.MON_PROG} numbers")
        prog[o:o + L.MON_HEAD] = (L.MON_MIN if atom.kind == "min" else L.MON_MAX, atom.lo, atom.hi,
                                  L.MOP_MIN if chain == "min" else L.MOP_MAX, len(terms), size)
        q = o + L.MON_HEAD
        for term in terms:
            if term[0] == L.MT_PROG:
                prog[q:q + 2] = (L.MT_PROG, len(term[1]))
                for i, (op, arg) in enumerate(term[1]):
                    prog[q + 2 + 2 * i] = OPCODES[op]
                    prog[q + 3 + 2 * i] = float(arg) if arg is not None else 0.0
                q += 2 + 2 * len(term[1])
            else:
                prog[q:q + L.MON_TERM] = term
                q += L.MON_TERM
        o += size
        n_, v_ = _need(law, cols, atom.code)
        need |= n_
        vrise |= v_
        if program.on_grid and atom.lo <= atom.hi and atom.hi >= 0 and atom.lo <= program.kend:
            lo, hi = min(lo, max(int(atom.lo), 0)), max(hi, min(int(atom.hi), program.kend))
    if vrise:
        lo = 0  # v_rise's running minimum starts with the run
    if not program.on_grid:
        lo, hi = 0, -1  # unused: every accepted point is a sample
    return {"mon_dt": program.dt, "mon_kend": program.kend, "mon_klo": lo, "mon_khi": hi,
            "mon_need": need, "mon_vrise": int(vrise), "mon_nat": len(program.atoms), "mon_rec": 0,
            "mon_prog": prog}


def no_monitor_fields() -> dict[str, Any]:
    """The ``mon_*`` fields of a run without monitors."""
    return {"mon_dt": math.nan, "mon_kend": -1, "mon_klo": 0, "mon_khi": -1, "mon_need": 0, "mon_vrise": 0,
            "mon_nat": 0, "mon_rec": 0, "mon_prog": np.zeros(L.MON_PROG)}
