"""Exact a-posteriori certificate of a passive gain K and Lyapunov matrix P (after rounding).

An OPTIMAL solver status certifies nothing; this module re-checks what is saved, in rational
arithmetic (:class:`fractions.Fraction`), for the linearised design model of eq (12) with the
force fault of eq (18) (:mod:`lmi.linearize`):

1. P - mu Diag(P) > 0,
2. for every vertex v of the box: M_v - mu Diag(M_v) > 0, with
   M_v = -(A_v' P + P A_v + 2 alpha P),  A_v = A + B_v K,

where "> 0" is decided exactly by a symmetric LDL' elimination (all pivots strictly positive,
i.e. Sylvester's criterion), and mu is the stated relative margin. X - mu Diag(X) > 0 says
that the Jacobi-scaled matrix Diag(X)^-1/2 X Diag(X)^-1/2 has every eigenvalue > mu: a margin
that does not depend on units (m or mm), which rescale X by a diagonal congruence.

A is exact (decimal parameters read as the decimals they are); the input entries
-k_ij varpi_j / M_j are irrational, so the vertices are taken at the rational enclosure
varpi_min * b_lo and b_hi of [varpi_min, 1] * k_ij / M_j (:func:`lmi.linearize.rational_model`):
a box that contains the true one. Since A + B(varpi) K is affine in the input entries, the
vertex inequalities then hold on the whole box.

What a pass proves: V = x' P x is a common Lyapunov function of the linearised closed loop for
every effectiveness varpi_1(t), varpi_2(t) in [varpi_min, 1], time-varying included, with
V' <= -2 alpha V, so ||x(t)|| <= sqrt(cond P) e^(-alpha t) ||x(0)||. It is a statement about
the linearisation at the 12-mm equilibrium, not about the nonlinear plant far from it, nor
about the constant force offset a fault adds (that sets the steady-state error).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from itertools import product

import numpy as np

from .linearize import LinearModel, RationalModel

__all__ = ["Certificate", "certify", "is_positive_definite", "ldl_pivots", "jacobi_margin",
           "vertex_eigenvalues", "DEFAULT_MARGIN"]

#: Relative (Jacobi-scaled) margin every definiteness test must clear.
DEFAULT_MARGIN = Fraction(1, 1000)

Matrix = list[list[Fraction]]


def _frac(x) -> Fraction:
    if isinstance(x, Fraction):
        return x
    return Fraction(float(x))  # the saved binary64 value, exactly


def _mat(a) -> Matrix:
    return [[_frac(v) for v in row] for row in np.asarray(a, dtype=float).tolist()]


def _mul(a: Matrix, b: Matrix) -> Matrix:
    return [[sum((a[i][k] * b[k][j] for k in range(len(b))), Fraction(0)) for j in range(len(b[0]))]
            for i in range(len(a))]


def _t(a: Matrix) -> Matrix:
    return [list(r) for r in zip(*a)]


def ldl_pivots(x: Matrix) -> list[Fraction]:
    """Pivots of the symmetric elimination x = L D L' (stops at the first pivot <= 0)."""
    n = len(x)
    a = [list(r) for r in x]
    piv = []
    for k in range(n):
        d = a[k][k]
        piv.append(d)
        if d <= 0:
            return piv
        for i in range(k + 1, n):
            f = a[i][k] / d
            if f:
                for j in range(k + 1, n):
                    a[i][j] -= f * a[k][j]
    return piv


def is_positive_definite(x: Matrix) -> bool:
    """Exact: symmetric and every LDL' pivot > 0 (Sylvester's criterion)."""
    n = len(x)
    if any(x[i][j] != x[j][i] for i in range(n) for j in range(n)):
        return False
    piv = ldl_pivots(x)
    return len(piv) == n and all(p > 0 for p in piv)


def _minus_margin(x: Matrix, mu: Fraction) -> Matrix:
    return [[x[i][j] - (mu * x[i][i] if i == j else 0) for j in range(len(x))] for i in range(len(x))]


def jacobi_margin(x: np.ndarray) -> float:
    """Smallest eigenvalue of Diag(x)^-1/2 x Diag(x)^-1/2 (floating point; what 'margin' means)."""
    x = np.asarray(x, dtype=float)
    d = np.diag(x)
    if np.any(d <= 0):
        return float("-inf")
    s = 1.0 / np.sqrt(d)
    return float(np.linalg.eigvalsh(x * np.outer(s, s)).min())


@dataclass(frozen=True)
class Certificate:
    passed: bool
    margin: float                  # the stated relative margin mu every test had to clear
    achieved_margin: float         # smallest Jacobi-scaled eigenvalue over P and all M_v (float)
    p_positive: bool
    vertex_passed: tuple[bool, ...]
    vertices_checked: tuple[tuple[str, str], ...]   # input entries b_1, b_2 (rationals as strings)
    alpha: float
    varpi_min: float

    def to_dict(self) -> dict:
        return {"passed": self.passed, "relative_margin": self.margin,
                "achieved_relative_margin": self.achieved_margin, "p_positive_definite": self.p_positive,
                "vertex_inequalities": list(self.vertex_passed),
                "method": "exact rational LDL^T (fractions.Fraction) of P - mu Diag(P) and of "
                          "M_v - mu Diag(M_v), M_v = -(A_v^T P + P A_v + 2 alpha P), at the 4 "
                          "vertices of a rational box enclosing [varpi_min, 1] k_i/M"}


def certify(K, P, rmodel: RationalModel, varpi_min: float, alpha: float,
            margin: Fraction = DEFAULT_MARGIN) -> Certificate:
    """The exact check of the module docstring for the K and P as given (already rounded)."""
    Kq, Pq = _mat(K), _mat(P)
    A = [list(r) for r in rmodel.A]
    wmin = Fraction(repr(float(varpi_min)))
    al = Fraction(repr(float(alpha)))
    p_ok = is_positive_definite(_minus_margin(Pq, margin))
    achieved = [jacobi_margin(np.array(P, dtype=float))]
    ok_v, checked = [], []
    for b1, b2 in product((wmin * rmodel.b_lo[0], rmodel.b_hi[0]), (wmin * rmodel.b_lo[1], rmodel.b_hi[1])):
        # A_v = A + B_v K with B_v = [[0,0],[-b1,0],[0,0],[0,-b2]]
        Av = [list(r) for r in A]
        for j in range(4):
            Av[1][j] -= b1 * Kq[0][j]
            Av[3][j] -= b2 * Kq[1][j]
        AtP = _mul(_t(Av), Pq)
        M = [[-(AtP[i][j] + AtP[j][i] + 2 * al * Pq[i][j]) for j in range(4)] for i in range(4)]
        ok_v.append(is_positive_definite(_minus_margin(M, margin)))
        achieved.append(jacobi_margin(np.array([[float(v) for v in r] for r in M])))
        checked.append((str(b1), str(b2)))
    passed = p_ok and all(ok_v)
    return Certificate(passed, float(margin), float(min(achieved)), p_ok, tuple(ok_v), tuple(checked),
                       float(alpha), float(varpi_min))


def vertex_eigenvalues(model: LinearModel, K, varpi_min: float) -> list[dict]:
    """Closed-loop eigenvalues of A + B diag(varpi) K at the four vertices (floating point)."""
    out = []
    for v in product((varpi_min, 1.0), repeat=2):
        ev = np.linalg.eigvals(model.closed_loop(np.asarray(K, dtype=float), v))
        ev = ev[np.lexsort((ev.imag, ev.real))]
        out.append({"varpi": [float(v[0]), float(v[1])], "max_real_eig": float(ev.real.max()),
                    "eigenvalues": [[float(e.real), float(e.imag)] for e in ev]})
    return out
