"""The paper's experiments as scenarios, and the numbers the paper reports (Section 5).

One place for both, so that the claim checks and the reproduction use the same definitions.
"""

from __future__ import annotations

from maglev.params import Scenario

#: What the paper reports, in its own words (Section 5, discussion after Fig. 17).
PAPER_NUMBERS = {
    "exp1_liftoff_reach_s": 0.5,            # "reach the target air gap position within 0.5 s without overshooting"
    "exp1_passive_error_pct_at_fault": 9.0,  # "the air gap error is about 9.0% at 5 s in Fig. 6"
    "exp1_adaptive_error_pct_at_fault": 5.5,  # "only a 5.5% error of the suspension air gap at 5 s in Fig. 8"
    "exp2_liftoff_converge_s": 1.1,          # "the error of the air gap tends to 0 within 1.1 s"
    "exp2_passive_error_pct_at_fault": 7.8,  # "about 7.8% at 5 s in Fig. 13"
    "exp2_adaptive_error_pct_at_fault": 7.1,  # "a 7.1% error of the suspension air gap at 5 s in Fig. 15"
    "exp2_adaptive_converged_by_s": 9.0,     # "basically tends to 0 at 9 s"
}

#: The passive gains of eq (27), K_f = [1233.1 897], read in SI (A/m, A s/m).
PAPER_KF = (1233.1, 897.0)

#: Horizon of the simulated experiments (the paper's figures do not state theirs).
T_END = 15.0


def experiment(number: int, case: int, controller: str = "adaptive", base: Scenario | None = None,
               passive_gains: str = "paper") -> Scenario:
    """Experiment ``number`` (1 static levitation, 2 tracking), case 1 (no fault) or 2
    (varpi_1 = 0.5 at 5 s), on top of ``base`` (e.g. a realistic preset).

    With the passive controller, ``passive_gains`` picks the gains: ``"paper"`` (the paper's
    experiment: K_f of eq 27 read in SI) or ``"lmi"`` (the certified design of ``lmi/``, which
    is also the core's default).
    """
    if number not in (1, 2) or case not in (1, 2):
        raise ValueError("experiment number and case must each be 1 or 2")
    if passive_gains not in ("paper", "lmi"):
        raise ValueError("passive_gains must be 'paper' or 'lmi'")
    upd = {"controller": controller, "reference.kind": "liftoff" if number == 1 else "sine",
           "reference.target": 0.012, "reference.t_command": 2.0, "solver.t_end": T_END}
    if controller == "passive":
        from maglev import lmi_gains

        kp, kd, kpx, kdx = ((*PAPER_KF, 0.0, 0.0) if passive_gains == "paper"
                            else (lmi_gains.KP, lmi_gains.KD, lmi_gains.KP_CROSS, lmi_gains.KD_CROSS))
        upd.update({"passive.kp": kp, "passive.kd": kd, "passive.kp_cross": kpx, "passive.kd_cross": kdx})
    if case == 2:
        upd.update({"fault_left.kind": "abrupt", "fault_left.degree": 0.5, "fault_left.time": 5.0})
    return (base or Scenario()).with_updates(upd)
