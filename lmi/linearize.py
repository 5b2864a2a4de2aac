"""Linearisation of the design model, eq (12), at the target gap, with the fault of eq (18).

Eq (12) with the hover frame eliminated by eq (10), written for the errors of eq (16) at a
constant target x_d = delta_0 on a flat track (delta_j = x_j):

    M_j e_j'' = M_j g + (M_h + M_c) g / 2 + K_s (x_other - x_j) / 2 - varpi_j kappa_j (i_j / delta_j)^2.

At the nominal equilibrium (varpi = 1, e = 0) each magnet carries W_j = (M_j + (M_h + M_c)/2) g,
so i_0j = delta_0 sqrt(W_j / kappa_j). With i_j = i_0j + Delta i_j and x = [e1, e1', e2, e2']:

    x' = A x + B Phi Delta i,     Phi = diag(varpi_1, varpi_2),

    A = [[0, 1, 0, 0], [(k_zj - K_s/2)/M_1, 0, K_s/(2 M_1), 0], [0, 0, 0, 1],
         [K_s/(2 M_2), 0, (k_z2 - K_s/2)/M_2, 0]],
    B = [[0, 0], [-k_i1/M_1, 0], [0, 0], [0, -k_i2/M_2]],

with the magnet's current gain k_ij = dF/di = 2 kappa_j i_0j / delta_0^2 = 2 W_j / i_0j [N/A] and
its negative stiffness k_zj = -dF/d(delta) = 2 kappa_j i_0j^2 / delta_0^3 = 2 W_j / delta_0 [N/m].

The fault model (the choice, and why it is sound): eq (18) scales the force, F_j = varpi_j F_cj.
Here varpi scales the input matrix only (the classic LMI fault model). The passive law does
not know varpi; the faulty magnet settles where its force again carries W_j, with
i* = i_0 / sqrt(varpi) if the gap returns near delta_0. Linearising there, the stiffness
2 W_j / delta is unchanged and the input gain is 2 W_j / i* = sqrt(varpi) k_ij: the true
effectiveness sqrt(varpi) lies inside [varpi_min, 1] whenever varpi does, so the box in varpi
covers it (conservatively). The constant force offset (1 - varpi) W_j of the fault is a
disturbance, not a change of the dynamics: it sets the passive law's steady-state error, not
its stability. Tests check both linearisations against the compiled kernel's own vector field
(:func:`kernel_jacobian`, through :class:`maglev.pointwise.ClosedLoop`).

:func:`rational_model` gives the same model in exact rational arithmetic from the decimal
parameters, with k_i enclosed between two rationals (it is irrational: sqrt(4 W kappa)/delta_0),
for the certificate (:mod:`lmi.certify`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from maglev import Scenario
from maglev.pointwise import ClosedLoop

__all__ = ["LinearModel", "linearize", "rational_model", "RationalModel", "kernel_jacobian", "reference_at"]


@dataclass(frozen=True)
class LinearModel:
    """x' = A x + B diag(varpi) Delta i at the target gap; SI units (m, m/s, A)."""

    A: np.ndarray            # 4x4 [1/s^2 and 1]
    B: np.ndarray            # 4x2 [m/s^2 per A]
    target_gap_m: float      # delta_0
    holding_current_a: tuple[float, float]   # i_0j
    current_gain_n_per_a: tuple[float, float]  # k_ij = dF/di
    negative_stiffness_n_per_m: tuple[float, float]  # k_zj = -dF/d(delta)
    masses_kg: tuple[float, float]
    ks_n_per_m: float

    def closed_loop(self, K: np.ndarray, varpi: tuple[float, float]) -> np.ndarray:
        """A + B diag(varpi) K for Delta i = K x."""
        return self.A + self.B @ np.diag(np.asarray(varpi, dtype=float)) @ np.asarray(K, dtype=float)

    def open_loop_eigenvalues(self) -> np.ndarray:
        return np.linalg.eigvals(self.A)


def _plant_numbers(sc: Scenario) -> dict:
    pl = sc.plant
    return {"m": (pl.m1, pl.m2), "kappa": (pl.kappa1, pl.kappa2), "load": pl.load_mass,
            "ks": pl.ks, "g": pl.g, "d0": sc.reference.target}


def linearize(sc: Scenario | None = None) -> LinearModel:
    """The model above for the plant of ``sc`` (default: the paper's, 12 mm target)."""
    sc = sc or Scenario()
    n = _plant_numbers(sc)
    d0, ks = n["d0"], n["ks"]
    i0, ki, kz = [], [], []
    for m, kap in zip(n["m"], n["kappa"]):
        w = (m + 0.5 * n["load"]) * n["g"]
        i = d0 * math.sqrt(w / kap)
        i0.append(i)
        ki.append(2.0 * kap * i / d0 ** 2)
        kz.append(2.0 * kap * i ** 2 / d0 ** 3)
    m1, m2 = n["m"]
    A = np.array([[0.0, 1.0, 0.0, 0.0],
                  [(kz[0] - 0.5 * ks) / m1, 0.0, 0.5 * ks / m1, 0.0],
                  [0.0, 0.0, 0.0, 1.0],
                  [0.5 * ks / m2, 0.0, (kz[1] - 0.5 * ks) / m2, 0.0]])
    B = np.array([[0.0, 0.0], [-ki[0] / m1, 0.0], [0.0, 0.0], [0.0, -ki[1] / m2]])
    return LinearModel(A, B, d0, tuple(i0), tuple(ki), tuple(kz), (m1, m2), ks)


@dataclass(frozen=True)
class RationalModel:
    """A exactly, and B's nonzero entries -k_ij/M_j enclosed: b_lo[j] <= k_ij/M_j <= b_hi[j]."""

    A: tuple[tuple[Fraction, ...], ...]
    b_lo: tuple[Fraction, Fraction]
    b_hi: tuple[Fraction, Fraction]


def _q(x: float) -> Fraction:
    """A parameter as the decimal number it was written as (0.004, not its binary neighbour)."""
    return Fraction(repr(float(x)))


def _sqrt_enclosure(x: Fraction, rel: Fraction = Fraction(1, 10 ** 15)) -> tuple[Fraction, Fraction]:
    """Rationals lo <= sqrt(x) <= hi, proven by squaring."""
    guess = Fraction(math.sqrt(float(x)))
    lo, hi = guess * (1 - rel), guess * (1 + rel)
    while lo * lo > x:
        lo *= 1 - rel
    while hi * hi < x:
        hi *= 1 + rel
    return lo, hi


def rational_model(sc: Scenario | None = None) -> RationalModel:
    """The linear model in exact arithmetic; only k_i = sqrt(4 W kappa)/delta_0 is enclosed."""
    sc = sc or Scenario()
    n = _plant_numbers(sc)
    d0, ks, g, load = _q(n["d0"]), _q(n["ks"]), _q(n["g"]), _q(n["load"])
    rows = [[Fraction(0)] * 4 for _ in range(4)]
    rows[0][1] = rows[2][3] = Fraction(1)
    b_lo, b_hi = [], []
    for j, (m, kap) in enumerate(zip(n["m"], n["kappa"])):
        m, kap = _q(m), _q(kap)
        w = (m + load / 2) * g
        kz = 2 * w / d0
        r = 2 * j + 1
        rows[r][2 * j] = (kz - ks / 2) / m
        rows[r][2 * (1 - j)] = ks / (2 * m)
        lo, hi = _sqrt_enclosure(4 * w * kap / d0 ** 2)  # k_i = 2 sqrt(W kappa) / delta_0
        b_lo.append(lo / m)
        b_hi.append(hi / m)
    return RationalModel(tuple(tuple(r) for r in rows), tuple(b_lo), tuple(b_hi))


def kernel_jacobian(sc: Scenario, currents: tuple[float, float], t: float = 4.0,
                    eps_state: float = 1e-7, eps_current: float = 1e-5) -> tuple[np.ndarray, np.ndarray]:
    """Central-difference Jacobian of the compiled kernel's design-model vector field (eq 12)
    with respect to x = [e1, e1', e2, e2'] and the coil-current commands, at e = 0 and time t
    (after the lift-off, so x_d = target). The field is the kernel's own, evaluated through
    :meth:`maglev.pointwise.ClosedLoop.plant_rhs`: faults and current limits in ``sc`` act as
    in the closed loop."""
    if sc.model.plant != "simplified":
        raise ValueError(f"kernel_jacobian linearises the design model (model.plant=simplified), "
                         f"got model.plant={sc.model.plant!r}")
    cl = ClosedLoop(sc)
    xd = reference_at(cl, t)

    def f(x, cur):
        y = np.array([xd + x[0], x[1], xd + x[2], x[3]])
        return cl.plant_rhs(t, y, cur)

    x0 = np.zeros(4)
    c0 = np.asarray(currents, dtype=float)
    A = np.zeros((4, 4))
    for k in range(4):
        h = eps_state if k in (0, 2) else eps_state * 100.0
        dx = np.zeros(4)
        dx[k] = h
        A[:, k] = (f(x0 + dx, c0) - f(x0 - dx, c0)) / (2 * h)
    B = np.zeros((4, 2))
    for k in range(2):
        dc = np.zeros(2)
        dc[k] = eps_current
        B[:, k] = (f(x0, c0 + dc) - f(x0, c0 - dc)) / (2 * eps_current)
    return A, B


def reference_at(cl: ClosedLoop, t: float) -> float:
    """x_d(t) as the kernel computes it (the reference is exogenous: any state will do)."""
    return float(cl.outputs(t, cl.initial_state())["x_d"])
