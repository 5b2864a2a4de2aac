"""Every tolerance a verdict depends on, in one place, with the reason for its value.

"→ 0" (eq 22) is asymptotic; a finite simulation can only show that an error is below a
tolerance at the end of a horizon. The tolerances below are tied to what the integrator
resolves, measured, not assumed: on the paper's scenarios (Experiments 1 and 2, case 2, the
design and the full model) the error-controlled kernel at its default tolerances (solver.rtol
1e-8, solver.atol.*) differs from the scipy oracle (LSODA, rtol 1e-11, on the same vector field)
by at most ~1e-10 m in gap. ``tests/verify/test_tolerances.py`` re-measures this and fails if the
margin to the tolerances below shrinks under a factor 100.
"""

from __future__ import annotations

import contextlib
import math

#: Integrator accuracy on the paper's scenarios at the default tolerances [m] (measured, above).
KERNEL_GAP_ERROR_M = 1.0e-10

#: An error "→ 0" when its largest magnitude over the last ``TAIL_WINDOW_S`` of the horizon is
#: at most this [m]: ~100x the integrator's error, 0.008 % of the 12-mm target gap.
TOL_ERROR_M = 1.0e-6

#: Window at the end of the horizon over which the tail error is taken [s] (solver.tail_window).
TAIL_WINDOW_S = 1.0

#: Horizon of the randomized checks [s]; faults are drawn in [2.5, 10] s, so every trajectory
#: has at least 10 s after its last fault event to converge.
HORIZON_S = 20.0

#: A trajectory above TOL_ERROR_M at HORIZON_S is re-run over EXTENDED_FACTOR times the horizon
#: (a first longer look; slow but converging runs are not failures).
EXTENDED_FACTOR = 4.0
#: A trajectory still above TOL_ERROR_M at the extended horizon counts as ``converging`` (the
#: theorem states no rate) when its tail error there is at most this fraction of the one at the
#: horizon, at the rate the two give; otherwise its recorded signals are classified
#: (maglev/asymptotic.py).
SLOW_DECAY = 0.5
#: A run that is still above TOL_ERROR_M at the extended horizon, whose error fell there but by
#: less than SLOW_DECAY, is re-run once more over LONG_FACTOR times the horizon (the long look).
#: This is strength of evidence, never a verdict: a longer look moves runs from ``converging``
#: (a measured decay, or V falling with a bounded integral of k s^2) to ``converged``; a claim
#: about lim e = 0 is refuted only by a run classified persistent, diverging or stopped
#: (docs/verify.md, "Verdicts on limits"). The thorough profile met a run (varpi_1 = 0.012,
#: lambda = 607: zeta_hat climbing at ~200 kg/s towards 27 000 kg) whose error went from 0.29 to
#: 0.17 mm between 20 and 80 s.
LONG_FACTOR = 16.0

#: zeta_hat "converged" to zeta = M/varpi: relative error at the end of the horizon.
TOL_ZETA_REL = 1.0e-3

#: Largest rise of V (eq 23) inside a constant-fault segment that counts as "does not increase"
#: [m^2/s^2], as a floor: V right after the paper's fault is ~2e-2, so 1e-9 is ~1e-7 of it.
TOL_V_INCREASE = 1.0e-9

#: ... and a rise must also exceed this many times the kernel's own resolution of V where it
#: rose (``v_rise_resolution``: how far V moves for state errors within the integration
#: tolerance there). With large gains V is large and steep, and the absolute floor above can fall
#: below what the integration resolves: at a measured theorem-space point (c = 3478, a 1-% fault)
#: V = 20 right after the fault is resolved only to 2.7e-6 at the default tolerances (1.2e-7 at
#: V = 0.58, 7e-9 at V = 2e-3). On the paper's scenarios the kernel's rises are ~1e-18 and this
#: bound is ~1e-9. A reported rise must also show in the oracle's states (:mod:`verify.confirm`).
V_RESOLUTION_FACTOR = 10.0

#: A number the paper reports ("about 9.0 %") is reproduced when the simulated value lies within
#: this relative band of it: the paper reads its numbers off hardware traces to two digits and
#: says "about"; 20 % is about one digit of that. The one reproduction tolerance of the suite:
#: the claims here and ``maglev-ftc reproduce`` (verify/reproduce.py) both use it.
REPORTED_REL = 0.20

#: "Without overshooting": overshoot below this percentage of the travel.
OVERSHOOT_PCT = 1.0

#: Chattering index of a current (total variation / total variation of its 20-ms moving average)
#: above which the current counts as chattering. A smooth current gives ~1.0; a current switching
#: at high frequency gives >> 1. See :func:`verify.checks.chattering_index`.
CHATTER_INDEX_MAX = 1.5
CHATTER_SMOOTH_S = 0.02

#: With gap-sensor noise (sensor.noise_std = sigma) the error cannot fall below the noise the law
#: feeds back: "→ 0" then means tail error <= TOL_ERROR_M + NOISE_SIGMAS * sigma.
NOISE_SIGMAS = 6.0

#: A counterexample is confirmed only if the kernel's gaps agree with the oracle's to this [m]
#: at every sample up to the failure: the claims' own resolution (TOL_ERROR_M). Runs that pass
#: near an unstable manifold amplify any integration error (a global-space point measured here
#: grows 2e-10 m to 7e-7 m over 5 s at the default tolerances, 8e-10 m at rtol 1e-10), so a
#: tighter bound would reject real counterexamples for a property of the dynamics, not of the
#: integration.
CONFIRM_GAP_M = 1.0e-6

#: ... compared as trajectories that may be shifted in time by up to this [s]: a recorded gap
#: agrees when it lies within CONFIRM_GAP_M of the range the oracle's gap takes within
#: CONFIRM_SHIFT_S of the same time (the (tau, eps)-closeness of conformance testing, Abbas,
#: Fainekos et al.; one-sided: the kernel's samples against the oracle's). Near a contact at
#: 7 m/s the two trajectories, the same motion 5e-7 s apart, differed by 3.5e-6 m at equal
#: times; a velocity reset at a skid landing a few microseconds apart differs by the landing
#: speed. 1e-6 s is the event resolution the suite promises (issue 10: "located to 1e-6 s").
CONFIRM_SHIFT_S = 1.0e-6

#: ... and, when both runs end in an event, their end times agree to this [s] (events are
#: located to 1e-12 s; contact at 7 m/s moves 0.1 mm in 1.4e-5 s).
CONFIRM_EVENT_S = 1.0e-4


#: Where the oracle shows the failure but the kernel's trajectory at the scenario's own
#: tolerances does not agree with it, the kernel is run again with every tolerance (rtol and
#: each atol) times each of these factors in turn, the oracle unchanged; the first run that
#: agrees is the one confirmed and reported, its tolerances in its command. The failure is then
#: the dynamics', and the default tolerances were too loose to follow it. The last factor puts
#: the kernel at the oracle's own tolerances (maglev.oracle: rtol 1e-11, atol 1e-3 x the
#: kernel's): two integrators at the same tolerance, nothing tighter to ask. Measured on a
#: falsifier's input in an open-loop fall to contact at 3.79 s (end times apart / largest gap
#: distance): 3.7e-5 s / 9.7e-5 m at the defaults, 3.7e-6 s / 9.2e-6 m at 0.1, 9.4e-7 s /
#: 1.6e-6 m at 0.01, 1.1e-7 s / 1.4e-7 m at 0.001. None agreeing: not confirmed, every
#: attempt reported.
CONFIRM_TOLERANCE_SCALES = (0.1, 0.01, 0.001)


#: The agreement harness (verify/agreement.py) also compares the states a gap does not show:
#: the magnets' velocities to this [m/s] (CONFIRM_GAP_M at 100 rad/s, above the closed loop's
#: bandwidth) ...
CONFIRM_VELOCITY_MPS = 1.0e-4

#: ... and the adaptive estimates zeta_hat_j to this fraction of their size (floor: 1 kg). A
#: defect of the stiff steps' dense output once moved v2 by 0.026 m/s and zeta_hat2 by 1.6e-4 of
#: itself while the gaps agreed to 1e-8 m. Reported by the harness, not part of a confirmation.
CONFIRM_ZETA_REL = 1.0e-5


#: The choices a user may change for one run (verify --long-factor): name -> (least, largest).
#: LONG_FACTOR sets how long the last look at a slow run is: how many converging runs are seen
#: converged (the verdicts do not depend on it), so it is offered.
OVERRIDABLE = {"LONG_FACTOR": (EXTENDED_FACTOR, 4096.0)}


@contextlib.contextmanager
def overridden(**values: float):
    """Run a block with some of these choices changed (names of OVERRIDABLE), restored after."""
    g = globals()
    for name, v in values.items():
        if name not in OVERRIDABLE:
            raise KeyError(f"{name} is not an overridable tolerance (allowed: {', '.join(OVERRIDABLE)})")
        lo, hi = OVERRIDABLE[name]
        if not (isinstance(v, (int, float)) and math.isfinite(v) and lo < v <= hi):
            raise ValueError(f"{name}: must be a number in ({lo:g}, {hi:g}], got {v!r}")
    old = {name: g[name] for name in values}
    g.update({name: float(v) for name, v in values.items()})
    try:
        yield
    finally:
        g.update(old)


def as_dict() -> dict[str, float]:
    """The tolerances as written into the report."""
    return {k: v for k, v in globals().items() if k.isupper() and isinstance(v, (int, float))}
