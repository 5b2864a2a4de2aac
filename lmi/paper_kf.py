"""The paper's passive gains K_f = [1233.1 897] (eq 27), under every unit reading found plausible.

The paper gives no units and writes eq (27) as K_f times a matrix of k_p x_1, k_d x_2 terms
whose own gains are not given. Read as a PD law on each magnet's [e, e'], the reading decides
everything. The interpretations evaluated (all mapped to the core's SI passive law
i_j = i_0(x_d) + kp e_j + kd e_j'):

* output: current (A), or force command (N) converted to current through the linearisation,
  Delta i = Delta F / k_i with k_i = dF/di = 2 kappa i_0 / delta_0^2 (about 1234.7 N/A at 12 mm);
* error: in m or in mm;
* error rate: in m/s or in mm/s.

That makes 8 readings; "SI" (A/m, A s/m) is the one the core's defaults use. Each is evaluated
by the linearisation (:mod:`lmi.linearize`) at varpi_1 in {1, 0.5} (varpi_2 = 1) and by the
nonlinear design model (Experiment 1, case 2 of :func:`maglev.experiments.experiment`). The model
is not adjusted.

An observation, not an interpretation: k_i = 2 kappa i_0 / delta_0^2 = 1234.68 N/A at 12 mm is
within 0.13 % of K_f[0] = 1233.1. If K_f[0] were that plant constant it would not be a gain.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np

from maglev import Scenario, simulate_batch
from maglev.experiments import experiment
from maglev.paper import PASSIVE_KF  # the one place the paper's numbers are written down

from .linearize import LinearModel, linearize

#: K_f of eq (27) as printed (the name this module has always exported).
PAPER_KF = PASSIVE_KF

__all__ = ["PAPER_KF", "Interpretation", "interpretations", "evaluate_linear", "evaluate_nonlinear",
           "nonlinear_verdict", "solver_stats", "SOLVER_KEYS"]


@dataclass(frozen=True)
class Interpretation:
    name: str
    output: str        # "current" | "force"
    error_unit: str    # "m" | "mm"
    rate_unit: str     # "m/s" | "mm/s"
    kp: float          # SI, A/m
    kd: float          # SI, A s/m


def interpretations(model: LinearModel | None = None, kf=PAPER_KF) -> list[Interpretation]:
    """The 8 readings, SI first."""
    model = model or linearize()
    ki = model.current_gain_n_per_a[0]
    out = []
    for output, eu, ru in product(("current", "force"), ("m", "mm"), ("m/s", "mm/s")):
        sp = 1e3 if eu == "mm" else 1.0
        sd = 1e3 if ru == "mm/s" else 1.0
        div = ki if output == "force" else 1.0
        unit_out = "A" if output == "current" else "N"
        name = f"{unit_out}/{eu}, {unit_out}/({ru})" + (" -> A via 1/k_i" if output == "force" else "")
        if output == "current" and eu == "m" and ru == "m/s":
            name = "SI: A/m, A s/m"
        out.append(Interpretation(name, output, eu, ru, kf[0] * sp / div, kf[1] * sd / div))
    return out


def _max_real(model: LinearModel, kp: float, kd: float, varpi) -> float:
    K = np.array([[kp, kd, 0.0, 0.0], [0.0, 0.0, kp, kd]])
    return float(np.linalg.eigvals(model.closed_loop(K, varpi)).real.max())


def evaluate_linear(model: LinearModel | None = None) -> list[dict]:
    """Per reading: max Re(eig) of the linearised loop at varpi_1 = 1 and 0.5, and a verdict."""
    model = model or linearize()
    rows = []
    for it in interpretations(model):
        nom = _max_real(model, it.kp, it.kd, (1.0, 1.0))
        flt = _max_real(model, it.kp, it.kd, (0.5, 1.0))
        rows.append({"interpretation": it.name, "kp_si": it.kp, "kd_si": it.kd,
                     "max_real_eig_nominal": nom, "max_real_eig_varpi1_0.5": flt,
                     "stabilizes": bool(nom < 0.0), "stabilizes_at_fault": bool(flt < 0.0)})
    return rows


#: Statuses of the core as the words of the report (the core itself says ``no-liftoff`` for a
#: run in which a magnet never left its skids).
_VERDICTS = {"no-liftoff": "never lifted off"}

#: Solver statistics reported per simulated row (steps are adaptive: there is no one dt).
SOLVER_KEYS = ("steps", "rejected_steps", "rhs_evaluations", "min_step_s", "error_controlled")


def nonlinear_verdict(metrics: dict) -> str:
    """The simulator's status in the report's words: ``ok``, ``contact``, ``drop``, ``diverged``,
    ``step-limit``, ``never lifted off``, or ``error`` (a scenario the core refused)."""
    return _VERDICTS.get(metrics["status"], metrics["status"])


def solver_stats(flat: dict) -> dict:
    """The solver statistics of one flat metric dict (None for a refused scenario)."""
    return {k: flat.get(k) for k in SOLVER_KEYS}


def evaluate_nonlinear(n_threads: int = 2, base: Scenario | None = None, stiff: bool = True) -> list[dict]:
    """Experiment 1 case 2 (varpi_1 = 0.5 at 5 s) with the passive law under every reading.

    ``stiff=False`` leaves out the two readings with the rate gain per mm/s (kd ~ 9e5 A s/m,
    closed-loop poles near 1e7 1/s). They once needed about 1e8 fixed RK4 steps; the core's
    error-controlled integrator (stiffness switching to Rodas4) now takes a few hundred."""
    model = linearize(base)
    its = [it for it in interpretations(model)
           if stiff or not (it.output == "current" and it.rate_unit == "mm/s")]
    scs = [experiment(1, 2, "passive", base=base).with_updates({"passive.kp": it.kp, "passive.kd": it.kd})
           for it in its]
    recs = simulate_batch(scs, n_threads=n_threads)
    rows = []
    for it, m in zip(its, recs):
        rows.append({"interpretation": it.name, "kp_si": it.kp, "kd_si": it.kd, "status": m["status"],
                     "verdict": nonlinear_verdict(m), "t_end_s": m.get("t_event"),
                     "peak_error_pct_after_fault_left": m.get("peak_error_pct_after_fault_1"),
                     "final_error_m_left": m.get("final_error_m_1"), "max_current_a_left": m.get("max_current_a_1"),
                     "min_gap_m_left": m.get("min_gap_m_1"), "max_gap_m_left": m.get("max_gap_m_1"),
                     "solver": solver_stats(m), **({"error": m["error"]} if "error" in m else {})})
    return rows
