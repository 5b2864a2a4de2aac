"""results/lmi/report.json: the limits of the passive LMI design, the designed gains in the
nonlinear design model (eq 12), and the paper's K_f (eq 27) under every unit reading.

Regenerate with ``maglev-ftc lmi --report``. Each simulated row carries the error-controlled
integrator's statistics (steps, rejected steps, right-hand-side evaluations, the smallest step)
instead of a fixed step.
"""

from __future__ import annotations

from pathlib import Path

from .design import DEFAULT, design_and_certify
from .limits import largest_alpha, smallest_varpi_min
from .paper_kf import evaluate_linear, evaluate_nonlinear, nonlinear_verdict, solver_stats

from maglev import output, simulate_batch
from maglev.experiments import experiment

__all__ = ["limits_table", "designed_gains_in_simulation", "build_report", "write_report", "REPORT_PATH",
           "LIMIT_ALPHAS", "LIMIT_VARPI_MINS", "SIM_FAULT_DEGREES"]

REPORT_PATH = Path("results/lmi/report.json")
LIMIT_ALPHAS = (0.0, 10.0)
LIMIT_VARPI_MINS = (0.4, 0.5)
#: Fault degrees varpi_1 (at 5 s) the designed gains are simulated with: the paper's, the box
#: edge, and two beyond it.
SIM_FAULT_DEGREES = (0.5, 0.4, 0.3, 0.2)


def limits_table() -> list[dict]:
    rows = []
    for st in ("decentralized", "full"):
        for a in LIMIT_ALPHAS:
            rows.append(smallest_varpi_min(a, st).to_dict())
        for w in LIMIT_VARPI_MINS:
            rows.append(largest_alpha(w, st).to_dict())
    return rows


def designed_gains_in_simulation(n_threads: int = 2) -> list[dict]:
    """Experiments 1 and 2 (:func:`maglev.experiments.experiment`) with the default design of
    each structure, the left actuator failing to each of SIM_FAULT_DEGREES at 5 s."""
    cases = []
    for st in ("decentralized", "full"):
        res = design_and_certify(spec=DEFAULT.with_(structure=st))
        if not res.certified:
            continue
        g = res.gains()
        for exp in (1, 2):
            for w in SIM_FAULT_DEGREES:
                sc = experiment(exp, 2, "passive").with_updates({
                    "passive.kp": g["kp"], "passive.kd": g["kd"], "passive.kp_cross": g["kp_cross"],
                    "passive.kd_cross": g["kd_cross"], "fault_left.degree": w})
                cases.append((st, exp, w, g, sc))
    recs = simulate_batch([c[-1] for c in cases], n_threads=n_threads)
    rows = []
    for (st, exp, w, g, sc), m in zip(cases, recs):
        rows.append({"structure": st, "experiment": exp, "varpi1": w, "gains": g, "status": m["status"],
                     "verdict": nonlinear_verdict(m),
                     "peak_error_pct_after_fault_left": m.get("peak_error_pct_after_fault_1"),
                     "final_error_m_left": m.get("final_error_m_1"),
                     "final_error_m_right": m.get("final_error_m_2"),
                     "max_current_a_left": m.get("max_current_a_1"), "min_gap_m_left": m.get("min_gap_m_1"),
                     "max_gap_m_left": m.get("max_gap_m_1"), "solver": solver_stats(m),
                     **({"error": m["error"]} if "error" in m else {})})
    return rows


def build_report(n_threads: int = 2) -> dict:
    res = design_and_certify(spec=DEFAULT)
    return {
        "default_design": {"structure": DEFAULT.structure, "varpi_min": DEFAULT.varpi_min,
                           "alpha": DEFAULT.alpha, "status": res.status, "gains": res.gains()},
        "limits": limits_table(),
        "limits_note": ("feasible = SDP solved with the current budget and rounded gains certified; "
                        "the SDP runs at alpha_design = alpha + max(0.05 alpha, 1 1/s)"),
        "designed_gains_nonlinear": designed_gains_in_simulation(n_threads),
        "paper_kf_linear": evaluate_linear(),
        "paper_kf_nonlinear_experiment1_case2": evaluate_nonlinear(n_threads),
        "provenance": output.provenance(command="maglev-ftc lmi --report", function="lmi.report.build_report"),
    }


def write_report(root: Path | None = None) -> Path:
    """Write ``root/results/lmi/report.json`` (``root`` default: the current directory)."""
    root = Path(root) if root is not None else Path.cwd()
    path = root / REPORT_PATH
    output.write_json(path, build_report())
    return path
