"""The passive fault-tolerant baseline, eq (27), read as state feedback around the holding current.

i_j = i_hold,j(x_d) + kp e_j + kd de_j/dt (+ kp_cross e_other + kd_cross de_other/dt for a
full-state design), with i_hold,j(x_d) = x_d sqrt((M_j + (M_h + M_c)/2) g / kappa_j) from the
controller's nominal parameters. The paper prints K_f = [1233.1 897] without units; the default
here is the certified LMI design of ``lmi/`` (``maglev/data/passive_gains.json``) in SI units
(A/m, A s/m); the paper's values are one setting away (``passive.kp=1233.1 passive.kd=897``).
The diagnostic ``command`` is the unclipped command [A]: negative means the law asks the magnet
to push, which it cannot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .. import paper
from ..interface import Law, law_function
from ..sections import Section
from ..sections import param as _p

_LMI = paper.passive_gains()


@dataclass(frozen=True)
class Passive(Section):
    """The passive fault-tolerant baseline, eq (27), in SI (A/m, A s/m) around the holding current.

    Defaults: the certified LMI design of ``lmi/``. The paper's K_f = [1233.1 897] is
    ``passive.kp=1233.1 passive.kd=897``; ``lmi/`` evaluates it under several unit readings.
    """

    SECTION = "passive"
    kp: float = _p(_LMI["kp"], "A/m", "Gain on e_j (default: the certified LMI design; the paper's K_f[0] is 1233.1).", ("range", -1e7, 1e7))
    kd: float = _p(_LMI["kd"], "A s/m", "Gain on de_j/dt (default: the certified LMI design; the paper's K_f[1] is 897).", ("range", -1e7, 1e7))
    kp_cross: float = _p(_LMI["kp_cross"], "A/m", "Gain on the other magnet's error (full-state LMI designs; 0 in eq 27).", ("range", -1e7, 1e7))
    kd_cross: float = _p(_LMI["kd_cross"], "A s/m", "Gain on the other magnet's error rate (full-state LMI designs).", ("range", -1e7, 1e7))


@law_function
def control(t, meas, ref, lp, xs, dxs, out):
    e1 = meas[0] - ref[0]
    e2 = meas[2] - ref[0]
    ed1 = meas[1] - ref[1]
    ed2 = meas[3] - ref[1]
    i1 = ref[0] * lp.n_ihold1 + lp.kp * e1 + lp.kd * ed1 + lp.kp_cross * e2 + lp.kd_cross * ed2
    i2 = ref[0] * lp.n_ihold2 + lp.kp * e2 + lp.kd * ed2 + lp.kp_cross * e1 + lp.kd_cross * ed1
    out[0] = i1
    out[1] = i2
    out[2] = i1
    out[3] = i2


def holding_current_a(gap: float, mass: float, load_mass: float, kappa: float, g: float) -> float:
    """Current that holds a magnet at ``gap``: kappa (i/gap)^2 = (M_j + (M_h + M_c)/2) g."""
    return gap * math.sqrt((mass + 0.5 * load_mass) * g / kappa)


def _derived(sc) -> dict:
    nv = sc.nominal_value
    return {f"n_ihold{j}": holding_current_a(1.0, nv(f"m{j}"), nv("load_mass"), nv(f"kappa{j}"), nv("g"))
            for j in (1, 2)}


def _mode_rate(a: float, b: float, c: float) -> float:
    """Largest |root| of a s^2 + b s + c (a > 0), weighting lightly damped modes double, in
    closed form (no exceptions for any finite input)."""
    b, c = b / a, c / a
    disc = b * b - 4.0 * c
    if disc >= 0.0:
        r = math.sqrt(disc)
        return max(abs(0.5 * (-b + r)), abs(0.5 * (-b - r)))
    mag = math.sqrt(max(c, 0.0))
    damping = (b / (2.0 * mag)) if mag > 0 else 1.0
    return mag * (2.0 if damping < 0.7 else 1.0)


def _rates(sc) -> list[float]:
    """Poles of the loop linearised at the target, per magnet: the symmetric mode (e1 = e2) and
    the antisymmetric one (e1 = -e2, where the springs add K_s)."""
    pl, ps = sc.plant, sc.passive
    d0 = sc.reference.target
    out = []
    for m, kap in ((pl.m1, pl.kappa1), (pl.m2, pl.kappa2)):
        i0 = holding_current_a(d0, m, pl.load_mass, kap, pl.g)
        ki = 2.0 * kap * i0 / d0 ** 2          # dF/di [N/A]
        kz = 2.0 * kap * i0 ** 2 / d0 ** 3      # -dF/d(delta) [N/m]
        for kp, kd, spring in ((ps.kp + ps.kp_cross, ps.kd + ps.kd_cross, 0.0),
                               (ps.kp - ps.kp_cross, ps.kd - ps.kd_cross, pl.ks)):
            out.append(_mode_rate(m, ki * kd, ki * kp - kz + spring))
    return out


LAW = Law(
    name="passive",
    params=Passive,
    control=control,
    diagnostics=("command",),
    diagnostic_units=("A",),
    derived=_derived,
    derived_fields=("n_ihold1", "n_ihold2"),
    rate=_rates,
    tags=frozenset({"passive"}),
    description="the passive fault-tolerant baseline, eq (27), state feedback around the holding current",
)
