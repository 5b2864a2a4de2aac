"""A downstream team's law that must fail the documented property test: PD around the holding
current, i_j = i_hold(x_d) + kp e_j + kd de_j/dt, with kp = 10 A/m.

Clearly unstable: the magnet's negative stiffness at 12 mm is 2.3e6 N/m (docs/lmi.md) and one
ampere buys 1.2e3 N, so a proportional gain below about 1.9e3 A/m cannot hold the gap against a
disturbance (the certified LMI design has 9.3e3 A/m). From the paper's undisturbed start its
feed-forward alone keeps e = 0 until the fault, which is how it passed a property test whose every
example started at zero error. kd is the LMI design's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from maglev.registry import Law, law_function
from maglev.sections import Section
from maglev.sections import param as _p


@dataclass(frozen=True)
class KP10(Section):
    """PD around the holding current with kp = 10 A/m (tests/testing/laws/kp10.py)."""

    SECTION = "kp10"
    kp: float = _p(10.0, "A/m", "Gain on e_j.", ("range", -1e7, 1e7))
    kd: float = _p(109.202, "A s/m", "Gain on de_j/dt.", ("range", -1e7, 1e7))


@law_function
def control(t, meas, ref, lp, xs, dxs, out):
    for j in range(2):
        m, kap = (lp.nm1, lp.nkap1) if j == 0 else (lp.nm2, lp.nkap2)
        i_hold = ref[0] * math.sqrt((m + 0.5 * lp.nload) * lp.ng / kap)
        i = i_hold + lp.kp * (meas[2 * j] - ref[0]) + lp.kd * (meas[2 * j + 1] - ref[1])
        out[j] = i
        out[2 + j] = i


LAW = Law(name="kp10-downstream", params=KP10, control=control, diagnostics=("command",),
          diagnostic_units=("A",), description="a downstream PD law with kp = 10 A/m (a test's)")
