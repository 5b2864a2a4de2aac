"""The algebra of Theorem 1's proof, checked symbolically (sympy): dV/dt along eq (12) under the
laws (20)-(21).

Per magnet j (the other magnet enters only through K_s (x_other − x_j), which γ_j carries):

* plant eq (12) with the fault eq (18): M_j ẍ_j = M_j g − ϖ_j κ i_j²/δ_j² + K_s (x_other − x_j)/2 + (M_h + M_c) g/2;
* sliding surface eq (19): s_j = c e_j + ė_j, e_j = x_j − x_d (eq 16);
* γ_j of eq (24), current law eq (20): κ i_j²/δ_j² = ζ̂_j γ_j where that is >= 0 (the square
  root is real); an electromagnet cannot push, so i_j = 0 where it is negative (the law's clip);
* update law eq (21): dζ̂_j/dt = λ s_j γ_j (sgn φ_j = 1);
* V of eq (23): Σ_j s_j²/2 + φ_j (ζ̂_j − ζ_j)²/(2λ), φ_j = ϖ_j/M_j, ζ_j = 1/φ_j.

:func:`lyapunov_derivative` returns dV/dt + k Σ s_j² in each regime of each magnet: it is 0
exactly (eq 25) where the square-root argument is >= 0, and φ_j ζ̂_j s_j γ_j where it is
negative: there ζ̂_j γ_j < 0, so V rises wherever s_j < 0 as well (the magnet above its target,
or rising towards the track). The law is assumed to hold exact copies of the plant's parameters
(the premise of Theorem 1 the suite names; maglev's ``nominal.*`` can break it on purpose).
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import sympy as sp


@lru_cache(maxsize=4)
def lyapunov_derivative(update_sign: int = 1) -> dict[str, Any]:
    """dV/dt + k Σ_j s_j² along eq (12) under (20)-(21), per magnet and regime, simplified.

    ``update_sign`` multiplies the update law (21): 1 is the paper's; -1 is there so that a test
    can show the check fails on a wrong law. Returns the residuals as sympy expressions and as
    strings, and whether the feasible one is identically zero."""
    t = sp.Symbol("t")
    g, kap, Ks, Mhc, k, c, lam = sp.symbols("g kappa K_s M_hc k c lambda", positive=True)
    M = sp.symbols("M1 M2", positive=True)
    w = sp.symbols("varpi1 varpi2", positive=True)
    x = [sp.Function("x1")(t), sp.Function("x3")(t)]
    zh = [sp.Function("zeta_hat1")(t), sp.Function("zeta_hat2")(t)]
    xd = sp.Function("x_d")(t)
    delta = sp.symbols("delta1 delta2", positive=True)

    def gamma(j: int):
        """eq (24)."""
        e, ed = x[j] - xd, sp.diff(x[j] - xd, t)
        s = c * e + ed
        other = x[1 - j]
        return k * s + c * ed + g + Ks * (other - x[j]) / (2 * M[j]) + Mhc * g / (2 * M[j]) - sp.diff(xd, t, 2)

    def s_of(j: int):
        return c * (x[j] - xd) + sp.diff(x[j] - xd, t)

    V = sum(s_of(j) ** 2 / 2 + (w[j] / M[j]) * (zh[j] - M[j] / w[j]) ** 2 / (2 * lam) for j in (0, 1))
    out: dict[str, Any] = {"V": V}
    residuals = {}
    for regime in ("feasible", "infeasible"):
        subs = {}
        for j in (0, 1):
            i_sq = delta[j] ** 2 * zh[j] * gamma(j) / kap if regime == "feasible" else sp.Integer(0)
            force = w[j] * kap * i_sq / delta[j] ** 2  # eq (18): F_e = varpi F_ce
            accel = g - force / M[j] + Ks * (x[1 - j] - x[j]) / (2 * M[j]) + Mhc * g / (2 * M[j])  # eq (12)
            subs[sp.diff(x[j], t, 2)] = accel
            subs[sp.diff(zh[j], t)] = update_sign * lam * s_of(j) * gamma(j)  # eq (21)
        vdot = sp.diff(V, t).subs(subs)
        residual = sp.expand(vdot + k * (s_of(0) ** 2 + s_of(1) ** 2))
        residuals[regime] = residual
    # the infeasible regime's residual, written in the proof's own terms: phi_j zeta_hat_j s_j gamma_j
    expected = sum((w[j] / M[j]) * zh[j] * s_of(j) * gamma(j) for j in (0, 1))
    out.update({
        "residual_feasible": residuals["feasible"],
        "residual_infeasible": residuals["infeasible"],
        "feasible_identity_holds": residuals["feasible"] == 0,  # expanded: a polynomial, 0 only if identically 0
        "infeasible_residual_is_phi_zeta_hat_s_gamma": sp.expand(residuals["infeasible"] - expected) == 0,
        "residual_infeasible_text": "sum_j (varpi_j / M_j) zeta_hat_j s_j gamma_j",
    })
    return out


def summary() -> dict[str, Any]:
    """JSON-ready: what the symbolic check found (claims.json's lyapunov-decrease details)."""
    d = lyapunov_derivative()
    return {"tool": f"sympy {sp.__version__}",
            "dV/dt + k sum s_j^2 where the square-root argument >= 0": str(d["residual_feasible"]),
            "identity_holds_where_feasible": bool(d["feasible_identity_holds"]),
            "dV/dt + k sum s_j^2 where it is < 0 (i_j = 0)": d["residual_infeasible_text"],
            "remaining_term_verified": bool(d["infeasible_residual_is_phi_zeta_hat_s_gamma"])}
