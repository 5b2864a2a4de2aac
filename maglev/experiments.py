"""The paper's experiments as scenarios (Section 5), from the data in :mod:`maglev.paper`.

Experiment 1 is static levitation (lift-off to 12 mm at 2 s), Experiment 2 tracking
(x_d = 0.012 + 0.002 sin 2t, blended in from 2 s); case 1 has no fault, case 2 has the left
actuator at half effectiveness from 5 s. Every package that simulates "the paper's experiment"
builds it here.
"""

from __future__ import annotations

from . import paper
from .params import Scenario

__all__ = ["experiment", "hold_scenario"]


def experiment(number: int, case: int, controller: str = "adaptive", base: Scenario | None = None,
               passive_gains: str = "paper") -> Scenario:
    """Experiment ``number`` (1 or 2), case 1 (no fault) or 2 (varpi_1 = 0.5 at 5 s), with
    ``controller``, on top of ``base`` (e.g. a realistic preset).

    With the passive controller, ``passive_gains`` picks its gains: ``"paper"`` (the paper's
    experiment: K_f of eq 27 read in SI) or ``"lmi"`` (the certified design of ``lmi/``, which is
    also the passive law's default).
    """
    if number not in (1, 2) or case not in (1, 2):
        raise ValueError("experiment number and case must each be 1 or 2")
    if passive_gains not in ("paper", "lmi"):
        raise ValueError("passive_gains must be 'paper' or 'lmi'")
    upd = {"controller": controller, "reference.kind": "liftoff" if number == 1 else "sine",
           "reference.target": paper.TARGET_GAP_M, "reference.t_command": paper.T_COMMAND_S,
           "reference.amplitude": paper.SINE["amplitude"], "reference.omega": paper.SINE["omega"],
           "solver.t_end": paper.T_END_S}
    if controller == "passive":
        g = paper.passive_gains()
        kp, kd, kpx, kdx = ((*paper.PASSIVE_KF, 0.0, 0.0) if passive_gains == "paper"
                            else (g["kp"], g["kd"], g["kp_cross"], g["kd_cross"]))
        upd.update({"passive.kp": kp, "passive.kd": kd, "passive.kp_cross": kpx, "passive.kd_cross": kdx})
    if case == 2:
        side = paper.FAULT["side"]
        upd.update({f"fault_{side}.kind": "abrupt", f"fault_{side}.degree": paper.FAULT["degree"],
                    f"fault_{side}.time": paper.FAULT["time"]})
    return (base or Scenario()).with_updates(upd)


def hold_scenario(t_end: float = paper.T_END_S) -> Scenario:
    """Both magnets held at the 12-mm target from t = 0 (a constant target: Assumption 1 holds),
    the paper's fault (varpi_1 = 0.5) at 5 s: the benchmark scenario of the peers' comparison."""
    g = paper.TARGET_GAP_M
    side = paper.FAULT["side"]
    return Scenario().with_updates({
        "reference.kind": "step", "reference.t_command": 0.0, "reference.target": g,
        "initial.gap1": g, "initial.gap2": g, f"fault_{side}.kind": "abrupt",
        f"fault_{side}.degree": paper.FAULT["degree"], f"fault_{side}.time": paper.FAULT["time"],
        "solver.t_end": t_end})
