"""Judging the reproduction: the paper's seven reported figures (:data:`ROWS`), each against the
simulated value of its run under :class:`~verify.reproduction.runs.Tolerance`, for the design and
the realistic model.
"""

from __future__ import annotations

import math
from typing import Any

from maglev.paper import REPORTED as PAPER_NUMBERS

from .runs import MODELS, TOLERANCE, CaseRun, Tolerance, run_key

#: Table rows: (row id, paper-number key, experiment, case, controller, quantity, kind, text).
#: kind: "pct" (relative tolerance), "bound" (simulated <= paper), "overshoot".
ROWS = (
    ("exp1_reach", "exp1_liftoff_reach_s", 1, 1, "adaptive", "reach_time_s", "bound",
     "Exp 1 case 1, adaptive (Figs 4-5): reaches 12 mm within [s]"),
    ("exp1_overshoot", None, 1, 1, "adaptive", "overshoot_pct", "overshoot",
     "Exp 1 case 1, adaptive (Fig 4): overshoot [% of travel]"),
    ("exp1_passive_lmi_err", "exp1_passive_error_pct_at_fault", 1, 2, "passive-lmi", "error_at_fault_pct",
     "pct", "Exp 1 case 2, passive, LMI gains (Fig 6): air-gap error at 5 s [%]"),
    ("exp1_passive_kf_err", "exp1_passive_error_pct_at_fault", 1, 2, "passive-paper-kf",
     "error_at_fault_pct", "pct", "Exp 1 case 2, passive, paper K_f in SI (Fig 6): air-gap error at 5 s [%]"),
    ("exp1_adaptive_err", "exp1_adaptive_error_pct_at_fault", 1, 2, "adaptive", "error_at_fault_pct",
     "pct", "Exp 1 case 2, adaptive (Fig 8): air-gap error at 5 s [%]"),
    ("exp2_converge", "exp2_liftoff_converge_s", 2, 1, "adaptive", "settling_time_s", "bound",
     "Exp 2 case 1, adaptive (Fig 11): tracking error ~0 within [s after command]"),
    ("exp2_passive_lmi_err", "exp2_passive_error_pct_at_fault", 2, 2, "passive-lmi", "error_at_fault_pct",
     "pct", "Exp 2 case 2, passive, LMI gains (Fig 13): air-gap error at 5 s [%]"),
    ("exp2_passive_kf_err", "exp2_passive_error_pct_at_fault", 2, 2, "passive-paper-kf",
     "error_at_fault_pct", "pct", "Exp 2 case 2, passive, paper K_f in SI (Fig 13): air-gap error at 5 s [%]"),
    ("exp2_adaptive_err", "exp2_adaptive_error_pct_at_fault", 2, 2, "adaptive", "error_at_fault_pct",
     "pct", "Exp 2 case 2, adaptive (Fig 15): air-gap error at 5 s [%]"),
    ("exp2_adaptive_converged", "exp2_adaptive_converged_by_s", 2, 2, "adaptive",
     "converged_after_fault_at_s", "bound", "Exp 2 case 2, adaptive (Fig 15): error ~0 again by [s]"),
)


def judge(kind: str, paper: float | None, sim: float | None, tol: Tolerance = TOLERANCE) -> bool:
    """Whether a simulated value reproduces the paper's under ``tol`` (False if there is none)."""
    if sim is None or (isinstance(sim, float) and not math.isfinite(sim)):
        return False
    if kind == "pct":
        return abs(sim - paper) <= tol.rel_error * abs(paper)
    if kind == "bound":
        return sim <= paper
    if kind == "overshoot":
        return sim <= tol.overshoot_max_pct
    raise ValueError(f"unknown row kind {kind!r}")


def _cell(run: CaseRun | None, quantity: str, kind: str, paper, tol: Tolerance) -> dict[str, Any]:
    if run is None:  # that model was not part of this matrix (run_matrix(models=...))
        return {"value": None, "status": "not-run", "reproduced": False}
    s = run.summary
    value = s.get(quantity)
    if quantity == "error_at_fault_pct" and tol.error_denominator == "target":
        value = s.get("error_at_fault_pct_of_target")
    if quantity == "error_at_fault_pct" and s.get("error_at_fault_status") == "ok":
        # The error in the window after the fault exists even if the magnet drops later; it is
        # shown with the full run's fate, and a run that does not end "ok" reproduces nothing.
        cell = {"value": value, "status": "ok" if s["status"] == "ok" else "ok-then-" + s["status"],
                "t_event_s": s.get("t_end_s"), "deviation_rel": value / paper - 1.0,
                "reproduced": s["status"] == "ok" and judge(kind, paper, value, tol)}
        if "error_at_fault_over_seeds" in s:
            cell["over_seeds"] = s["error_at_fault_over_seeds"]
        return cell
    if s["status"] != "ok":
        return {"value": None, "status": s["status"], "t_event_s": s.get("t_end_s"), "reproduced": False}
    cell = {"value": value, "status": "ok", "reproduced": judge(kind, paper, value, tol)}
    if quantity == "converged_after_fault_at_s" and s.get("settling_time_after_fault_s") == 0.0:
        cell["note"] = "the error never left the band"
    return cell


def claim_rows(runs: dict[str, CaseRun], tol: Tolerance = TOLERANCE) -> list[dict[str, Any]]:
    """One row per reported figure: paper value, design-model value, realistic-model value."""
    rows = []
    for rid, pkey, number, case, ctl, qty, kind, text in ROWS:
        paper = PAPER_NUMBERS[pkey] if pkey else 0.0
        row = {"id": rid, "text": text, "paper": paper if pkey else "no overshoot", "kind": kind,
               "quantity": qty, "experiment": number, "case": case, "controller": ctl}
        for model in MODELS:
            run = runs.get(run_key(number, case, ctl, model))
            row[model] = _cell(run, qty, kind, paper, tol)
            if kind == "pct" and run is not None and run.summary.get("error_at_fault_status") == "ok":
                # Both readings of the percentage, for the sensitivity line under the table.
                row[model]["of_target_pct"] = run.summary.get("error_at_fault_pct_of_target")
                row[model]["of_reference_pct"] = run.summary.get("error_at_fault_pct")
        rows.append(row)
    return rows


def design_column(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The design-model column, the part of table.json a test regenerates and compares."""
    return {r["id"]: r["design"] for r in rows}
