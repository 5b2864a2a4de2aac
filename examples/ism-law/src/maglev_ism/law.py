"""An integral sliding-mode suspension law with a boundary layer and anti-windup, for the
paper's join-structure, written only against maglev-ftc's public law interface.

Per magnet j (the plant of eq 12 as the controller sees it, with its nominal parameters):

    x_j'' = F_j - varpi_j kappa_j (i_j / gap_j)^2 / M_j,   F_j = g (1 + (M_h + M_c)/(2 M_j)) + K_s (x_other - x_j)/(2 M_j)

* sliding variable  sigma_j = e_j' + 2 Lambda e_j + Lambda^2 z_j,  with the integral state z_j' = e_j
  (e_j = x_j - x_d): on sigma = 0 the error obeys a critically damped second-order law;
* demanded deceleration  Gamma_j = F_j - x_d'' + 2 Lambda e_j' + Lambda^2 e_j + eta sat(sigma_j / phi);
* current  i_j = gap_j sqrt(M_j Gamma_j / kappa_j)  (zero where Gamma_j < 0: a magnet cannot push);
* anti-windup: z_j is frozen while the command saturates at limits.i_max or Gamma_j < 0.

With an actuator that keeps only varpi_j of its effectiveness, sigma_j' = -eta sat(sigma_j/phi)
+ (1 - varpi_j) Gamma_j: sigma reaches the boundary layer if eta exceeds the loss (1 - varpi_j)
Gamma_j (about 20 m/s^2 at varpi = 0.5 and the paper's masses), and inside it the integral state
removes the constant offset, so e_j -> 0 after an abrupt partial loss. No estimate of varpi is
kept: this law has no adaptation and no Lyapunov certificate in the kernel (the claims tied to
the paper's law, its estimate or its V do not apply to it).

Defaults (chosen for the paper's plant on Experiment 1 case 2 before any claim was run, not
fitted to one): Lambda = 40 1/s (error poles at -40); eta = 60 m/s^2 (three times the loss at
varpi = 0.5); phi = 0.2 m/s (inside the layer sigma decays at eta/phi = 300 1/s). The layer
trades the fault transient against robustness to the realism layer (maglev.presets.REALISTIC:
sampling at 5 kHz, a 1-kHz current loop, sensor noise), measured on Experiment 1 case 2:
phi = 0.5 peaks at 13.4 % after the fault (design model), 0.2 at 7.5 % (8.9 % realistic),
0.08 still holds under the realistic preset (8.3 %), 0.05 peaks at 2.3 % in the design model
but drops onto the skids under the realistic preset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from maglev.registry import Law, law_function
from maglev.sections import Section
from maglev.sections import param as _p


@dataclass(frozen=True)
class ISM(Section):
    """Integral sliding-mode law with a boundary layer and anti-windup (maglev-ftc example)."""

    SECTION = "ism"
    lam: float = _p(40.0, "1/s", "Lambda: the sliding surface's double pole, -Lambda.", ("range", 0.0, 1e5, "open_lo"))
    eta: float = _p(60.0, "m/s^2", "Switching gain: the largest deceleration loss the law rejects.",
                    ("range", 0.0, 1e6))
    phi: float = _p(0.2, "m/s", "Boundary-layer width in sigma (sat(sigma/phi) replaces sign(sigma)).",
                    ("range", 0.0, 1e3, "open_lo"))
    anti_windup: bool = _p(True, "", "Freeze the integral state while the current saturates or the law is infeasible.",
                           ("bool",))


@law_function
def _one(lam, eta, phi, aw, g_eq, ks_half, m_over_kap, i_max, x, v, x_other, gap, z, xd, xd1, xd2):
    e = x - xd
    ed = v - xd1
    sigma = ed + 2.0 * lam * e + lam * lam * z
    r = sigma / phi
    sat = r if abs(r) <= 1.0 else (1.0 if r > 0.0 else -1.0)
    demand = g_eq + ks_half * (x_other - x) - xd2 + 2.0 * lam * ed + lam * lam * e + eta * sat
    i = gap * math.sqrt(m_over_kap * demand) if demand > 0.0 else 0.0
    rate = e
    if aw == 1 and (demand <= 0.0 or i >= i_max):
        rate = 0.0
    return i, demand, rate


@law_function
def control(t, meas, ref, lp, xs, dxs, out):
    """The law for both magnets: commands, the demanded deceleration (feasibility), z' ."""
    i1, d1, r1 = _one(lp.lam, lp.eta, lp.phi, lp.anti_windup, lp.ng_eq1, lp.nks_half1, lp.nm_over_kap1,
                      lp.i_max, meas[0], meas[1], meas[2], meas[4], xs[0], ref[0], ref[1], ref[2])
    i2, d2, r2 = _one(lp.lam, lp.eta, lp.phi, lp.anti_windup, lp.ng_eq2, lp.nks_half2, lp.nm_over_kap2,
                      lp.i_max, meas[2], meas[3], meas[0], meas[5], xs[1], ref[0], ref[1], ref[2])
    out[0] = i1
    out[1] = i2
    out[2] = d1
    out[3] = d2
    dxs[0] = r1
    dxs[1] = r2


def _derived(sc) -> dict:
    """The controller's nominal plant, from the scenario's ``nominal.*`` (defaults: the plant's)."""
    nv = sc.nominal_value
    out = {}
    for j in (1, 2):
        m = nv(f"m{j}")
        out[f"ng_eq{j}"] = nv("g") * (1.0 + nv("load_mass") / (2.0 * m))
        out[f"nks_half{j}"] = nv("ks") / (2.0 * m)
        out[f"nm_over_kap{j}"] = m / nv(f"kappa{j}")
    return out


def _rates(sc) -> list[float]:
    """Fastest closed-loop rates (for the fixed-step RK4 only): the surface's poles and the
    boundary layer's eta / phi."""
    p = sc.section("ism")
    return [2.0 * p.lam, p.eta / p.phi]


LAW = Law(
    name="ism",
    params=ISM,
    control=control,
    states=("z_int",),
    state_classes=("law",),
    initial_states=lambda sc: ((0.0,), (0.0,)),
    diagnostics=("demand",),
    diagnostic_units=("m/s^2",),
    feasibility="demand",
    derived=_derived,
    derived_fields=("ng_eq1", "ng_eq2", "nks_half1", "nks_half2", "nm_over_kap1", "nm_over_kap2"),
    rate=_rates,
    tags=frozenset(),
    description="integral sliding mode with a boundary layer and anti-windup (examples/ism-law)",
)
