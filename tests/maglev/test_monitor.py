"""The kernel's packed monitor atoms against the stack machine's semantics, bit for bit.

maglev.monitor packs an atom (a program of opcode pairs) as a chain of terms: the common
predicate shapes evaluated directly, any other expression by the kernel's stack machine. The
kernel's own per-sample function (maglev.monitoring._mon_apply, called here outside a run) must give
exactly what a plain evaluation of the atom's program gives (IEEE doubles, NaN propagating
through min and max, max(a, b) = -min(-a, -b)), on random expressions of every shape and rows
with zeros of both signs, infinities and NaNs.
"""

import math
import random

import numba as nb
import numpy as np
import pytest

from maglev import layout as L
from maglev import monitoring
from maglev import monitor as MON
from maglev import registry
from maglev.errors import ParameterError
from maglev.experiments import experiment
from maglev.simulate import signal_names

LAW = experiment(1, 2).law
NCOL = len(MON.signal_columns(LAW)) - len(MON.DERIVED_SIGNALS)  # v_rise: see tests/verify/test_stl.py
SPECIAL = [0.0, -0.0, 1.0, -1.0, 1e-9, 350.0, math.inf, -math.inf, math.nan]


def _nan_min(a, b):
    return math.nan if (a != a or b != b) else (a if a <= b else b)


def reference(code, row) -> float:
    """The atom program's value on one row: the stack machine's semantics, in numpy doubles."""
    st: list = []
    with np.errstate(all="ignore"):
        for op, arg in code:
            if op == "sig":
                st.append(np.float64(row[arg]))
            elif op == "const":
                st.append(np.float64(arg))
            elif op in ("abs", "neg"):
                a = st.pop()
                st.append(abs(a) if op == "abs" else -a)
            else:
                b, a = st.pop(), st.pop()
                if op == "min":
                    st.append(np.float64(_nan_min(a, b)))
                elif op == "max":
                    st.append(-np.float64(_nan_min(-a, -b)))
                else:
                    st.append({"add": a + b, "sub": a - b, "mul": a * b, "div": a / b}[op])
    return float(st[0])


def _leaf(rng):
    if rng.random() < 0.6:
        return [("sig", rng.randrange(NCOL))]
    return [("const", rng.choice(SPECIAL[:6] + [rng.uniform(-2, 2)]))]


def _expr(rng, depth):
    """A random arithmetic expression, postfix."""
    if depth == 0 or rng.random() < 0.3:
        return _leaf(rng)
    r = rng.random()
    if r < 0.15:
        return _expr(rng, depth - 1) + [(rng.choice(["abs", "neg"]), None)]
    op = rng.choice(["add", "sub", "mul", "div"])
    return _expr(rng, depth - 1) + _expr(rng, depth - 1) + [(op, None)]


def _predicate(rng):
    """Mostly the shapes the kernel evaluates directly (a <= b is b - a, a >= b is a - b)."""
    c = [("const", rng.choice(SPECIAL[:6] + [rng.uniform(-1, 1)]))]
    s1, s2 = [("sig", rng.randrange(NCOL))], [("sig", rng.randrange(NCOL))]
    shape = rng.randrange(6)
    if shape == 0:
        return s1 + c + [("sub", None)]                              # sig >= c
    if shape == 1:
        return c + s1 + [("sub", None)]                              # sig <= c
    if shape == 2:
        return c + s1 + s2 + [("sub", None), ("abs", None), ("sub", None)]  # |sig - sig| <= c
    if shape == 3:
        return c + s1 + s2 + [("add", None), ("abs", None), ("sub", None)]  # near miss: general
    return _expr(rng, 3) + _expr(rng, 2) + [("sub", None)]


def _formula(rng, depth=3):
    """'and' / 'or' / 'not' / 'implies' of predicates, nested either way."""
    if depth == 0 or rng.random() < 0.35:
        return _predicate(rng)
    r = rng.random()
    if r < 0.1:
        return _formula(rng, depth - 1) + [("neg", None)]
    if r < 0.2:
        return _formula(rng, depth - 1) + [("neg", None)] + _formula(rng, depth - 1) + [("max", None)]
    op = rng.choice(["min", "max"])
    out = _formula(rng, depth - 1)
    for _ in range(rng.randrange(1, 4)):
        out += _formula(rng, depth - 1) + [(op, None)]
    return out


def _depth(code) -> int:
    d = top = 0
    for op, _ in code:
        d += {"sig": 1, "const": 1, "abs": 0, "neg": 0}.get(op, -1)
        top = max(top, d)
    return top


def _row(rng):
    return [rng.choice(SPECIAL) if rng.random() < 0.25 else rng.gauss(0.0, 10.0 ** rng.randrange(-6, 4))
            for _ in range(NCOL)]


def _same(a: float, b: float) -> bool:
    return (a != a and b != b) or (a == b and math.copysign(1.0, a) == math.copysign(1.0, b))


def _kernel_atoms(program, rows) -> list[float]:
    """The atoms' accumulators after the kernel's per-sample function ran on ``rows``."""
    P = np.zeros(1, dtype=L.PARAM_DTYPE)
    for name, value in MON.pack_fields(program, LAW).items():
        P[0][name] = value
    P[0]["n_law"], P[0]["n_diag"] = LAW.n_states, len(LAW.diagnostics)
    w = np.zeros(L.NW)
    _apply_rows(P, w, np.array(rows, dtype=float).reshape(len(rows), NCOL))
    return list(w[L.W_MON_ACC:L.W_MON_ACC + len(program.atoms)])


@nb.njit(cache=False)
def _apply_rows(P, w, rows):
    """The kernel's own functions, called from compiled code as the kernel calls them (they
    have no Python wrapper)."""
    p = P[0]
    monitoring._mon_start(p, w)
    for r in range(rows.shape[0]):
        for j in range(rows.shape[1]):
            w[L.W_MON_ROW + j] = rows[r, j]
        monitoring._mon_apply(p, w, 0.0, 0.0)


def test_packed_atoms_are_the_stack_machine_bit_for_bit():
    rng = random.Random(20261214)
    checked = direct = 0
    for _ in range(300):
        atoms = []
        while len(atoms) < rng.randrange(1, L.MON_ATOMS + 1):
            code = tuple(_formula(rng))
            if _depth(code) <= L.MON_STACK and len(code) <= 24:
                atoms.append(MON.Atom(rng.choice(["min", "max"]), -math.inf, math.inf, code))
        program = MON.Program(0.0, -1, tuple(atoms))
        try:
            MON.pack_fields(program, LAW)
        except ParameterError as err:  # too long for one run: draw another
            assert "numbers" in str(err)
            continue
        rows = [_row(rng) for _ in range(3)]
        got = _kernel_atoms(program, rows)
        for atom, value in zip(atoms, got):
            acc = math.inf if atom.kind == "min" else -math.inf
            for row in rows:
                v = reference(atom.code, row)
                if v != v or acc != acc:
                    acc = math.nan
                elif (atom.kind == "min" and v < acc) or (atom.kind == "max" and v > acc):
                    acc = v
            assert _same(value, acc), (atom, rows, value, acc)
            checked += 1
            direct += sum(t[0] != L.MT_PROG for t in MON._terms(atom.code)[1])
    assert checked > 500 and direct > 300  # both kinds of term were exercised


def test_the_common_predicates_are_terms_evaluated_directly():
    c = ("const", 1e-6)
    chain, terms = MON._terms((c, ("sig", 1), ("sig", 7), ("sub", None), ("abs", None), ("sub", None),
                               ("sig", 21), ("const", 0.0), ("sub", None), ("min", None),
                               ("const", 2.0), ("sig", 23), ("sub", None), ("min", None)))
    assert chain == "min"
    assert terms == [(L.MT_C_ABSDIFF, 1, 7, 1e-6), (L.MT_SIG_C, 21, 0, 0.0), (L.MT_C_SIG, 23, 0, 2.0)]
    # a chain on the right is not reassociated (min is not associative on signed zeros): one term
    chain, terms = MON._terms((("sig", 1), ("sig", 2), ("sig", 3), ("min", None), ("min", None)))
    assert terms == [(L.MT_PROG, (("sig", 1),)), (L.MT_PROG, (("sig", 2), ("sig", 3), ("min", None)))]


@pytest.mark.parametrize("n_atoms, ops", [(12, 8), (1, 126)])
def test_every_program_the_pairs_format_held_still_fits(n_atoms, ops):
    # 12 atoms of 8 opcode pairs, or one of 126, filled 256 numbers packed as bare pairs
    code = (("sig", 1),) + (("sig", 2), ("add", None)) * ((ops - 1) // 2)
    code += (("abs", None),) * (ops - len(code))
    assert len(code) == ops
    program = MON.Program(0.0, -1, tuple(MON.Atom("min", -math.inf, math.inf, code) for _ in range(n_atoms)))
    assert n_atoms * (4 + 2 * ops) <= 256
    fields = MON.pack_fields(program, LAW)
    assert fields["mon_nat"] == n_atoms


def test_a_monitor_samples_the_signals_in_the_order_simulate_records_them():
    """monitor.py reads the recorded signals' order from the loop and the law (simulate imports
    it, so it cannot ask simulate): the two must agree for every registered law."""
    for name in registry.law_names():
        law = registry.get_law(name)
        assert MON.signal_columns(law) == signal_names(law) + list(MON.DERIVED_SIGNALS), name
