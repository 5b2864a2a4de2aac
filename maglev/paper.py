"""The paper's data, in one place at the bottom of the layering: everything else reads it.

Sun, Li, Lin, Xu, He, *Adaptive fault-tolerant control of high-speed maglev train suspension
system with partial actuator failure: design and experiments*, Section 5 (and eq 27). Nothing
here is computed; it is what the paper prints, in SI units, plus the passive baseline gains this
suite certifies with ``lmi/`` (read from ``maglev/data/passive_gains.json``, which
``maglev-ftc lmi --write-default`` writes together with ``results/lmi/gains.json``).

This module imports nothing from the rest of the suite.
"""

from __future__ import annotations

import json
from pathlib import Path
from types import MappingProxyType

__all__ = ["PLANT", "GAINS", "PASSIVE_KF", "INITIAL_GAP_M", "TARGET_GAP_M", "T_COMMAND_S",
           "FAULT", "SINE", "T_END_S", "REPORTED", "passive_gains", "PASSIVE_GAINS_PATH"]

#: Section 5: masses, spring, force constant (kappa = mu0 N^2 A / 4), gravity.
PLANT = MappingProxyType({
    "m1": 350.0,            # kg, left electromagnet M1
    "m2": 350.0,            # kg, right electromagnet M2
    "load_mass": 2100.0,    # kg, hover frame plus carriage M_h + M_c
    "ks": 1.236e7,          # N/m, Belleville spring K_s = K1 = K2
    "kappa": 0.004,         # N m^2 / A^2
    "g": 9.8,               # m/s^2
})

#: Section 5: gains of the adaptive law, eqs (19)-(21), the same for both magnets.
GAINS = MappingProxyType({"k": 200.0, "c": 500.0, "lam": 4000.0})

#: Eq (27): the passive fault-tolerant controller's gains as printed, K_f = [1233.1 897] (no units).
PASSIVE_KF = (1233.1, 897.0)

#: Section 5: both magnets start at rest on their skids at 20 mm; the target gap is 12 mm; the
#: suspension command comes at 2 s.
INITIAL_GAP_M = 0.02
TARGET_GAP_M = 0.012
T_COMMAND_S = 2.0

#: Case 2 of both experiments: the left actuator keeps half its effectiveness from 5 s on.
FAULT = MappingProxyType({"side": "left", "degree": 0.5, "time": 5.0})

#: Experiment 2: x_d = 0.012 + 0.002 sin(2 t) m.
SINE = MappingProxyType({"offset": 0.012, "amplitude": 0.002, "omega": 2.0})

#: Horizon of the simulated experiments (the paper's figures do not state theirs).
T_END_S = 15.0

#: What the paper reports, in its own words (Section 5, discussion after Fig. 17).
REPORTED = MappingProxyType({
    "exp1_liftoff_reach_s": 0.5,             # "reach the target air gap position within 0.5 s without overshooting"
    "exp1_passive_error_pct_at_fault": 9.0,  # "the air gap error is about 9.0% at 5 s in Fig. 6"
    "exp1_adaptive_error_pct_at_fault": 5.5,  # "only a 5.5% error of the suspension air gap at 5 s in Fig. 8"
    "exp2_liftoff_converge_s": 1.1,          # "the error of the air gap tends to 0 within 1.1 s"
    "exp2_passive_error_pct_at_fault": 7.8,  # "about 7.8% at 5 s in Fig. 13"
    "exp2_adaptive_error_pct_at_fault": 7.1,  # "a 7.1% error of the suspension air gap at 5 s in Fig. 15"
    "exp2_adaptive_converged_by_s": 9.0,     # "basically tends to 0 at 9 s"
})

#: The certified passive design (data, written by ``maglev-ftc lmi --write-default``).
PASSIVE_GAINS_PATH = Path(__file__).with_name("data") / "passive_gains.json"


def passive_gains() -> dict:
    """The certified LMI design of ``lmi/`` as ``{"kp", "kd", "kp_cross", "kd_cross"}`` [A/m, A s/m],
    with ``status``, ``varpi_min``, ``alpha`` and ``structure`` beside them."""
    doc = json.loads(PASSIVE_GAINS_PATH.read_text())
    return {**doc["gains"], "status": doc["status"], "varpi_min": doc["varpi_min"],
            "alpha": doc["alpha"], "structure": doc["structure"]}
