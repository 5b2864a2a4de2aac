"""The two plant models of the paper, each a compiled vector field behind the same contract.

* ``simplified``: the design model, eq (12). The coil current is the input, the hover frame is
  eliminated by eq (10): M_j z_j'' = M_j g - F_j + K_s (z_other - z_j)/2 + (M_h + M_c) g / 2.
  States (z1, v1, z2, v2).
* ``full``: eq (9) with the coil resistance of eqs (3)/(4) restored, the hover frame H as a
  state (eq 7), Belleville damping (eq 5), and the coil voltage from a chopper PI loop on the
  current error (unipolar: the current cannot reverse), with a voltage limit and a
  conditionally frozen integrator. States (z1, v1, z2, v2, H, dH/dt, i1, i2, q1, q2).

Forces F_j = varpi_j kappa_j (i_j / delta_j)^2 (eqs 2, 18); gaps delta_j = z_j - z_gj (eq 1).
A load step (``plant.load_step``, not in the paper) adds its mass to the carriage from its time on.
Below the magnets' landing skids (gap >= rest_gap) a magnet cannot hang lower: the skid carries
any net downward force while it rests there.

Contract of ``deriv(p, t, y, act, zg, dy, aux)``: ``p`` the closed loop's parameter record,
``y`` the plant's states (the first four are always z1, v1, z2, v2), ``act`` = (coil current
reference 1, 2 [A], force effectiveness 1, 2) after the actuator faults and limits, ``zg`` =
(z_g1, z_g1', z_g2, z_g2'); writes dy[0:n] and ``aux`` = (actual currents 1, 2 [A], forces
1, 2 [N]). ``initialize(p, y, i1, i2)`` sets the plant's initial state beyond the four
positions and velocities, given the law's first commands.
"""

from __future__ import annotations

import math

from .integrate import leaf
from .interface import PlantModel

__all__ = ["design_deriv", "design_initialize", "full_deriv", "full_initialize"]


@leaf
def _skid(p, gap, v, a):
    """Landing skids at rest_gap: the magnet cannot hang lower than its skids, which carry any
    net downward force while it rests on them. Returns (dz/dt, dv/dt)."""
    if gap >= p.rest_gap and v >= 0.0:
        return 0.0, min(a, 0.0)
    return v, a


@leaf
def design_deriv(p, t, y, act, zg, dy, aux):
    """Eq (12)."""
    gap1 = y[0] - zg[0]
    gap2 = y[2] - zg[2]
    ia1 = act[0]
    ia2 = act[1]
    r1 = ia1 / gap1
    r2 = ia2 / gap2
    F1 = act[2] * p.kap1 * r1 * r1
    F2 = act[3] * p.kap2 * r2 * r2
    g1 = p.g_eq1
    g2 = p.g_eq2
    if t >= p.t_load:   # the load step: the carriage's share of weight on each magnet grows
        g1 += p.dg_eq1
        g2 += p.dg_eq2
    a1 = g1 - F1 * p.inv_m1 + p.ks_half1 * (y[2] - y[0])
    a2 = g2 - F2 * p.inv_m2 + p.ks_half2 * (y[0] - y[2])
    dy[0], dy[1] = _skid(p, gap1, y[1], a1)
    dy[2], dy[3] = _skid(p, gap2, y[3], a2)
    aux[0] = ia1
    aux[1] = ia2
    aux[2] = F1
    aux[3] = F2


@leaf
def design_initialize(p, y, i1, i2):
    return


@leaf
def full_deriv(p, t, y, act, zg, dy, aux):
    """Eq (9), resistance restored; H = y[4], dH/dt = y[5], coil currents y[6:8], PI states y[8:10]."""
    gap1 = y[0] - zg[0]
    gap2 = y[2] - zg[2]
    if p.ideal_loop == 1:
        ia1 = act[0]
        ia2 = act[1]
    else:
        ia1 = max(y[6], 0.0)
        ia2 = max(y[7], 0.0)
    r1 = ia1 / gap1
    r2 = ia2 / gap2
    F1 = act[2] * p.kap1 * r1 * r1
    F2 = act[3] * p.kap2 * r2 * r2
    # Springs and dampers to the hover frame (eqs 5-7), the carriage as a constant force.
    fs1 = p.ks * (y[4] - y[0]) + p.damp * (y[5] - y[1])
    fs2 = p.ks * (y[4] - y[2]) + p.damp * (y[5] - y[3])
    a1 = p.g - F1 * p.inv_m1 + fs1 * p.inv_m1
    a2 = p.g - F2 * p.inv_m2 + fs2 * p.inv_m2
    dy[0], dy[1] = _skid(p, gap1, y[1], a1)
    dy[2], dy[3] = _skid(p, gap2, y[3], a2)
    dy[4] = y[5]
    load = p.load + p.dload if t >= p.t_load else p.load   # the load step, on the hover frame
    dy[5] = p.g * load / p.mh - (fs1 + fs2) / p.mh
    aux[0] = ia1
    aux[1] = ia2
    aux[2] = F1
    aux[3] = F2
    if p.ideal_loop == 1:
        for j in range(6, 10):
            dy[j] = 0.0
        return
    # Coil (eqs 3/4 with R): L(delta) di/dt = u - R i + (2 kappa i / delta^2) ddelta/dt,
    # L = 2 kappa / delta; chopper PI with kp = L w, ki = R w and a conditionally frozen integrator.
    for side in range(2):
        ii = 6 + side
        qi = 8 + side
        gap = gap1 if side == 0 else gap2
        gapd = (y[1] - zg[1]) if side == 0 else (y[3] - zg[3])
        kap = p.kap1 if side == 0 else p.kap2
        iref = act[side]
        ind = 2.0 * kap / gap
        err = iref - y[ii]
        u = ind * p.wbw * err + p.res * p.wbw * y[qi]
        if u > p.u_max:
            u = p.u_max
            dy[qi] = min(err, 0.0)
        elif u < -p.u_max:
            u = -p.u_max
            dy[qi] = max(err, 0.0)
        else:
            dy[qi] = err
        di = (u - p.res * y[ii]) / ind + y[ii] * gapd / gap
        if y[ii] <= 0.0 and di < 0.0:  # unipolar chopper: the current cannot reverse
            di = 0.0
        dy[ii] = di


@leaf
def full_initialize(p, y, i1, i2):
    """The hover frame at static equilibrium (eq 10), the coils carrying the first commands and
    the PI integrators at the matching steady state."""
    load = p.load + p.dload if p.t_load <= 0.0 else p.load   # a load step at t = 0 is there from the start
    y[4] = 0.5 * (y[0] + y[2]) + load * p.g / (2.0 * p.ks)
    y[5] = 0.0
    y[6] = max(i1, 0.0)
    y[7] = max(i2, 0.0)
    y[8] = y[6] / p.wbw
    y[9] = y[7] / p.wbw
    if not math.isfinite(y[8]):
        y[8] = 0.0


# ---------------------------------------------------------------------------------------------
# Registry entries
# ---------------------------------------------------------------------------------------------

_OSCILLATORY_WEIGHT = 2.0  # lightly damped modes count double in the RK4 step bound


def _design_rates(sc) -> list[float]:
    # The spring mode sqrt(K_s / M), which the adaptive law cancels only with exact nominal values.
    m_min = min(sc.plant.m1, sc.plant.m2)
    return [_OSCILLATORY_WEIGHT * math.sqrt(sc.plant.ks / m_min)]


def _full_rates(sc) -> list[float]:
    rates = _design_rates(sc) + [_OSCILLATORY_WEIGHT * math.sqrt(2.0 * sc.plant.ks / sc.full.hover_mass)]
    if sc.full.current_loop == "pi":
        rates.append(sc.full.loop_bandwidth)
    return rates


def _registry_entries():
    return (
        PlantModel("simplified", design_deriv, design_initialize, ("z1", "v1", "z2", "v2"),
                   ("position", "velocity", "position", "velocity"), _design_rates,
                   "design model eq (12): current input, hover frame eliminated by eq (10)"),
        PlantModel("full", full_deriv, full_initialize,
                   ("z1", "v1", "z2", "v2", "H", "dH", "i1", "i2", "q1", "q2"),
                   ("position", "velocity", "position", "velocity", "position", "velocity",
                    "current", "current", "filter", "filter"), _full_rates,
                   "full model eq (9): coil dynamics with resistance, hover frame, PI chopper loop"),
    )


PLANTS = _registry_entries()
