"""The paper's adaptive fault-tolerant law, eqs (19)-(21), with the Lyapunov function eq (23).

Per magnet j, with the controller's nominal parameters (``nominal.*``):

* sliding surface s_j = c e_j + de_j/dt (eq 19), e_j = x_j - x_d (eq 16);
* gamma_j = k s_j + c de_j/dt + g + K_s (x_other - x_j) / (2 M_j) + (M_h + M_c) g / (2 M_j) - x_d''
  (the bracket of eqs 20, 21, 24);
* current i_j = [delta_j^2 zeta_hat_j gamma_j / kappa_j]^(1/2) (eq 20);
* update law d zeta_hat_j / dt = lambda s_j gamma_j (eq 21, sgn(phi_j) = 1 since varpi_j > 0).

Where the square root's argument is negative the law has no real value (the proof never says
what happens then): an electromagnet cannot push, so the command is zero and the diagnostic
``sqrt_arg`` (the argument, in A^2) records the infeasibility. ``adaptation = projection`` is an
anti-windup variant the paper does not have: zeta_hat stays in [zeta_min, zeta_max] and is
frozen while the law is infeasible or the current saturates.

V (eq 23) = s_1^2/2 + s_2^2/2 + sum_j |phi_j| zeta_tilde_j^2 / (2 lambda), with the true
zeta_j = M_j / varpi_j and phi_j = varpi_j / M_j; eq (25) says it never increases.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .. import paper
from ..interface import Law, law_function
from ..sections import Section
from ..sections import param as _p


@dataclass(frozen=True)
class Gains(Section):
    """The adaptive fault-tolerant law, eqs (19)-(21); the same gains for both magnets."""

    SECTION = "gains"
    k: float = _p(paper.GAINS["k"], "1/s", "Reaching gain k_1 = k_2 of eq (20) (paper: 200).", ("range", 0.0, 1e6, "open_lo"))
    c: float = _p(paper.GAINS["c"], "1/s", "Sliding-surface slope c_1 = c_2 of eq (19) (paper: 500).", ("range", 0.0, 1e6, "open_lo"))
    lam: float = _p(paper.GAINS["lam"], "kg s^3/m^2", "Adaptation gain lambda_1 = lambda_2 of eq (21) (paper: 4000).",
                    ("range", 0.0, 1e10, "open_lo"))
    zeta_hat0: float | None = _p(
        None, "kg",
        "Initial estimate zeta_hat(0) of zeta = M_j/varpi_j; unset: the fault-free value (nominal M_j). "
        "The paper does not give it.",
        ("range", 0.0, 1e7, "open_lo", "optional"))
    adaptation: str = _p(
        "paper", "",
        "Update law: 'paper' is eq (21) as printed (no anti-windup); 'projection' keeps zeta_hat in "
        "[zeta_min, zeta_max] and freezes it while the law is infeasible or the current saturates.",
        ("choice", ("paper", "projection")))
    zeta_min: float = _p(1.0, "kg", "Lower bound of zeta_hat under adaptation=projection.", ("range", 0.0, 1e7, "open_lo"))
    zeta_max: float = _p(1.0e5, "kg", "Upper bound of zeta_hat under adaptation=projection.", ("range", 0.0, 1e9, "open_lo"))

    def _check_fields(self) -> None:
        from ..errors import ParameterError

        if self.zeta_min >= self.zeta_max:
            raise ParameterError("gains.zeta_min", f"must be < gains.zeta_max = {self.zeta_max:g} kg")


@law_function
def _one(c, k, lam, g_eq, ks_half, inv_kap, projection, zmin, zmax, i_max,
         x, v, x_other, gap, zh, xd, xd1, xd2):
    e = x - xd
    ed = v - xd1
    s = c * e + ed
    gamma = k * s + c * ed + g_eq + ks_half * (x_other - x) - xd2
    arg = gap * gap * zh * gamma * inv_kap
    i = math.sqrt(arg) if arg > 0.0 else 0.0
    rate = lam * s * gamma
    if projection == 1:
        if (arg < 0.0 or i >= i_max or (zh <= zmin and rate < 0.0) or (zh >= zmax and rate > 0.0)):
            rate = 0.0
    return i, arg, rate


@law_function
def control(t, meas, ref, lp, xs, dxs, out):
    """Eqs (19)-(21) for both magnets."""
    i1, a1, r1 = _one(lp.c, lp.k, lp.lam, lp.ng_eq1, lp.nks_half1, lp.ninv_kap1, lp.adaptation,
                      lp.zeta_min, lp.zeta_max, lp.i_max, meas[0], meas[1], meas[2], meas[4], xs[0],
                      ref[0], ref[1], ref[2])
    i2, a2, r2 = _one(lp.c, lp.k, lp.lam, lp.ng_eq2, lp.nks_half2, lp.ninv_kap2, lp.adaptation,
                      lp.zeta_min, lp.zeta_max, lp.i_max, meas[2], meas[3], meas[0], meas[5], xs[1],
                      ref[0], ref[1], ref[2])
    out[0] = i1
    out[1] = i2
    out[2] = a1
    out[3] = a2
    dxs[0] = r1
    dxs[1] = r2


@law_function
def lyapunov(t, meas, ref, lp, xs, truth):
    """V of eq (23) with the true zeta_j = M_j / varpi_j (infinite for a dead actuator)."""
    s1 = lp.c * (meas[0] - ref[0]) + meas[1] - ref[1]
    s2 = lp.c * (meas[2] - ref[0]) + meas[3] - ref[1]
    v = 0.5 * s1 * s1 + 0.5 * s2 * s2
    w1, w2, m1, m2 = truth[0], truth[1], truth[2], truth[3]
    if w1 <= 0.0 or w2 <= 0.0:
        return math.inf
    v += (w1 * xs[0] - m1) ** 2 / (w1 * m1) / (2.0 * lp.lam)
    v += (w2 * xs[1] - m2) ** 2 / (w2 * m2) / (2.0 * lp.lam)
    return v


def _derived(sc) -> dict:
    nv = sc.nominal_value
    out = {}
    for j in (1, 2):
        m, kap, load, g = nv(f"m{j}"), nv(f"kappa{j}"), nv("load_mass"), nv("g")
        out[f"ng_eq{j}"] = g * (1.0 + load / (2.0 * m))
        out[f"nks_half{j}"] = nv("ks") / (2.0 * m)
        out[f"ninv_kap{j}"] = 1.0 / kap
    return out


def _initial(sc) -> tuple:
    z0 = sc.gains.zeta_hat0
    return ((sc.nominal_value("m1") if z0 is None else z0,), (sc.nominal_value("m2") if z0 is None else z0,))


def _rates(sc) -> list[float]:
    """c and k, and the adaptation loop's frequency sqrt(lambda phi) gamma_eq (eqs 20-21
    linearised about the equilibrium)."""
    pl, gn = sc.plant, sc.gains
    m_min = min(pl.m1, pl.m2)
    gamma_eq = pl.g * (1.0 + pl.load_mass / (2.0 * m_min))
    zeta0 = gn.zeta_hat0 or min(sc.nominal_value("m1"), sc.nominal_value("m2"))
    return [gn.c, gn.k, math.sqrt(gn.lam / m_min) * gamma_eq * max(1.0, math.sqrt(zeta0 / m_min))]


LAW = Law(
    name="adaptive",
    params=Gains,
    control=control,
    states=("zeta_hat",),
    state_classes=("zeta",),
    initial_states=_initial,
    diagnostics=("sqrt_arg",),
    diagnostic_units=("A^2",),
    feasibility="sqrt_arg",
    lyapunov=lyapunov,
    derived=_derived,
    derived_fields=("ng_eq1", "ng_eq2", "nks_half1", "nks_half2", "ninv_kap1", "ninv_kap2"),
    rate=_rates,
    tags=frozenset({"paper-law", "estimate", "lyapunov"}),
    description="the paper's adaptive fault-tolerant law, eqs (19)-(21)",
)
