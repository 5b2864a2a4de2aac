"""``maglev-ftc reproduce``: the paper's Experiments 1 and 2 (Section 5, Figs 4-17) side by side
with the design model (eq 12) and the realistic model (eq 9 + current loop + sampled control +
sensor, :data:`maglev.presets.REALISTIC`).

Every run is one of: Experiment 1 (static levitation to 12 mm) or 2 (tracking
0.012 + 0.002 sin(2t) m), case 1 (no fault) or 2 (varpi_1 = 0.5 at 5 s, eq 18), with the
adaptive law (eqs 19-21) or the passive law (eq 27) with the certified LMI gains or with the
paper's K_f read in SI. The table compares the paper's seven reported figures with the
simulated ones under the tolerances of :data:`TOLERANCE` (one place, chosen from the paper's
precision, not from the simulated values); :mod:`verify.calibrate` fits the non-idealities that
would explain the rest.

Choices where the paper is silent (all here, all configurable through :class:`Tolerance`):

* "air-gap error at 5 s" is the largest |e_1| / x_d (eq 16, left magnet) in the
  ``fault_window_s`` = 1 s after the fault onset: the kernel's ``peak_error_pct_after_fault``
  of a run that ends at t_fault + 1 s (the horizon is a breakpoint and every step before it is
  the full run's, the noise counter-based: the same trajectory up to its end). Of x_d(t) or of
  the 12-mm target: ``error_denominator``.
* "reach the target within 0.5 s" is the kernel's ``reach_time_s`` (first entry into the
  ``solver.band`` = 2 % band around the settled reference after the command, the same metric
  the claim ``exp1-liftoff`` uses); "tends to 0 within 1.1 s" is ``settling_time_s`` (from the
  command to the last entry into that band); "basically tends to 0 at 9 s" is
  t_fault + ``settling_time_after_fault_s`` with the same band.
* "without overshooting": overshoot past the target at most ``overshoot_max_pct`` of the travel.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from maglev import paper
from maglev.errors import UsageError
from maglev.experiments import experiment
from maglev.params import Scenario
from maglev.paper import PASSIVE_KF as PAPER_KF
from maglev.paper import REPORTED as PAPER_NUMBERS

from . import tolerances as T

#: Controllers of the comparison: label -> description.
CONTROLLERS = {
    "adaptive": "adaptive FTC, eqs (19)-(21), paper gains k=200, c=500, lambda=4000",
    "passive-lmi": "passive FTC, eq (27), certified LMI gains (maglev/data/passive_gains.json)",
    "passive-paper-kf": "passive FTC, eq (27), the paper's K_f = [1233.1 897] read as SI (A/m, A s/m)",
}
#: Plant models: label -> preset name of maglev.presets.
MODELS = {"design": "ideal", "realistic": "realistic"}
EXPERIMENTS = (1, 2)
CASES = (1, 2)


@dataclass(frozen=True)
class Tolerance:
    """What counts as "reproduced", in one place; chosen from the paper's precision, not tuned to
    the simulated values (a verdict near the edge is reported as such, not moved across it).

    rel_error : float
        A simulated percentage error reproduces the paper's if within this fraction of it
        (``verify.tolerances.REPORTED_REL`` = 0.2: 5.5 % is reproduced by 4.4-6.6 %). The paper
        reads its numbers off hardware traces to two digits and says "about"; 20 % is about one
        digit of that. The claims registry uses the same value.
    overshoot_max_pct : float
        "Without overshooting": overshoot past the target at most this % of the lift-off travel
        (1 % of 8 mm = 80 um, eight times the realistic model's sensor-noise std).
    fault_window_s : float
        Window after the fault onset in which the "error at 5 s" is the peak |e_1| / x_d. [s]
    error_denominator : str
        What the percentage is of: "reference" (x_d(t), as the kernel's metrics; 10.9 mm at 5 s in
        Exp 2) or "target" (the 12-mm target gap; then taken from the 1-ms recorded signals). The
        paper does not say; the other reading is always stored beside (``..._of_target``).

    The paper's times are bounds ("within 0.5 s", "by 9 s"): reproduced if the simulated time is
    at most the paper's, with no slack.
    """

    rel_error: float = T.REPORTED_REL
    overshoot_max_pct: float = 1.0
    fault_window_s: float = 1.0
    error_denominator: str = "reference"

    def __post_init__(self):
        if not 0.0 < self.rel_error < 1.0:
            raise ValueError(f"rel_error must be in (0, 1), got {self.rel_error!r}")
        if not self.fault_window_s > 0.0:
            raise ValueError(f"fault_window_s must be > 0 s, got {self.fault_window_s!r}")
        if self.error_denominator not in ("reference", "target"):
            raise ValueError(f"error_denominator must be reference|target, got {self.error_denominator!r}")

    def describe(self) -> str:
        den = "x_d(t)" if self.error_denominator == "reference" else "the 12-mm target"
        return (f"percentage errors: within {100 * self.rel_error:.0f} % of the paper's value (relative); "
                f"times: at most the paper's bound; no overshoot: at most {self.overshoot_max_pct:g} % of "
                f"the lift-off travel; error at 5 s: peak |e1| / {den} in the {self.fault_window_s:g} s after "
                f"the fault; settling band: solver.band of the target gap")


TOLERANCE = Tolerance()


# ---------------------------------------------------------------------------------------------
# Where the passive gains come from
# ---------------------------------------------------------------------------------------------


def lmi_gains() -> dict[str, float]:
    """The certified LMI gains (maglev/data/passive_gains.json) as passive.* updates."""
    g = paper.passive_gains()
    return {"passive.kp": float(g["kp"]), "passive.kd": float(g["kd"]),
            "passive.kp_cross": float(g["kp_cross"]), "passive.kd_cross": float(g["kd_cross"])}


def controller_updates(controller: str) -> dict[str, Any]:
    """Scenario updates that select ``controller``."""
    if controller == "adaptive":
        return {"controller": "adaptive"}
    if controller == "passive-lmi":
        return {"controller": "passive", **lmi_gains()}
    if controller == "passive-paper-kf":
        return {"controller": "passive", "passive.kp": PAPER_KF[0], "passive.kd": PAPER_KF[1],
                "passive.kp_cross": 0.0, "passive.kd_cross": 0.0}
    raise ValueError(f"controller must be one of {'|'.join(CONTROLLERS)}, got {controller!r}")


def case_scenario(number: int, case: int, controller: str, model: str,
                  extra: dict[str, Any] | None = None) -> Scenario:
    """The scenario of one run."""
    from maglev.presets import apply_preset

    upd = controller_updates(controller)
    if model not in MODELS:
        raise ValueError(f"model must be one of {'|'.join(MODELS)}, got {model!r}")
    base = apply_preset(Scenario(), MODELS[model])
    sc = experiment(number, case, "adaptive", base=base).with_updates(upd)
    return sc.with_updates(extra) if extra else sc


# ---------------------------------------------------------------------------------------------
# Runs
# ---------------------------------------------------------------------------------------------


@dataclass
class CaseRun:
    """One simulated run: its key, scenario, full result (with signals) and summary numbers."""

    experiment: int
    case: int
    controller: str
    model: str
    scenario: Scenario
    result: Any = field(default=None, repr=False)
    summary: dict[str, Any] = field(default_factory=dict)

    @property
    def key(self) -> str:
        return run_key(self.experiment, self.case, self.controller, self.model)


def run_key(number: int, case: int, controller: str, model: str) -> str:
    return f"exp{number}-case{case}-{controller}-{model}"


def error_at_fault_pct(scenarios: list[Scenario], tol: Tolerance = TOLERANCE,
                       n_threads: int | None = None) -> list[dict[str, Any]]:
    """Peak |e_1| / x_d [%] in the ``tol.fault_window_s`` after the fault, for each scenario.

    Each run ends at t_fault + window: the horizon is a breakpoint, every step before it is the
    full run's, so it is the same trajectory up to there, and the kernel's (located)
    ``peak_error_pct_after_fault`` is exactly the windowed peak. Returns dicts with the value
    (None unless the truncated run ended "ok") and the status.
    """
    from maglev.simulate import simulate_batch

    trunc = []
    for sc in scenarios:
        tf = sc.first_fault_time
        if tf is None:
            raise ValueError("error_at_fault_pct needs a scenario with a fault")
        trunc.append(sc.with_updates({"solver.t_end": tf + tol.fault_window_s}))
    res = []
    for sc, m in zip(scenarios, simulate_batch(trunc, n_threads=n_threads)):
        ok = m["status"] == "ok"
        v = m["peak_error_pct_after_fault_1"]
        # The other reading of the paper's percentage: of the target gap, not of x_d(t). Both
        # are located peaks (the kernel's observer), not samples of the recorded signals.
        vt = 100.0 * m["peak_error_m_after_fault_1"] / sc.reference.target
        res.append({"value": v if ok and math.isfinite(v) else None,
                    "of_target": vt if ok and math.isfinite(vt) else None,
                    "status": m["status"], "t_event_s": m["t_event"]})
    return res


def summarize(run: CaseRun, tol: Tolerance = TOLERANCE) -> dict[str, Any]:
    """The numbers of one run that the table and the figures use (left magnet, SI units)."""
    res = run.result
    m = res.metrics
    left = m["magnets"][0]
    sc = run.scenario
    out = {
        "status": res.status,
        "t_end_s": m["t_end_s"],
        "solver": m["solver"],
        "settling_time_s": left["settling_time_s"],
        "reach_time_s": left["reach_time_s"],
        "overshoot_pct": left["overshoot_pct"],
        "peak_error_pct_after_fault_whole_run": left["peak_error_pct_after_fault"],
        "settling_time_after_fault_s": left["settling_time_after_fault_s"],
        "tail_error_m": left["tail_error_m"],
        "max_current_a": left["max_current_a"],
        "min_gap_m": left["min_gap_m"],
        "max_gap_m": left["max_gap_m"],
        "zeta_hat_final_kg": left.get("zeta_hat_final"),
        "infeasible_time_s": left["infeasible_time_s"],
    }
    tf = sc.first_fault_time
    sf = left["settling_time_after_fault_s"]
    out["converged_after_fault_at_s"] = (tf + sf) if (tf is not None and sf is not None
                                                       and res.status == "ok") else None
    return out


def run_matrix(models=tuple(MODELS), controllers=tuple(CONTROLLERS), tol: Tolerance = TOLERANCE,
               n_threads: int | None = None, n_seeds: int = 8) -> dict[str, CaseRun]:
    """Every run of the comparison, keyed by :func:`run_key`."""
    from maglev import simulate

    runs: dict[str, CaseRun] = {}
    faulted: list[CaseRun] = []
    for model in models:
        for number in EXPERIMENTS:
            for case in CASES:
                for ctl in controllers:
                    sc = case_scenario(number, case, ctl, model)
                    run = CaseRun(number, case, ctl, model, sc)
                    run.result = simulate(sc, record=True)
                    run.summary = summarize(run, tol)
                    if case == 2:
                        faulted.append(run)
                    runs[run.key] = run
    if faulted:
        errs = error_at_fault_pct([r.scenario for r in faulted], tol, n_threads)
        for run, e in zip(faulted, errs):
            run.summary["error_at_fault_pct"] = e["value"]
            run.summary["error_at_fault_pct_of_target"] = e["of_target"]
            run.summary["error_at_fault_status"] = e["status"]
        # With sensor noise the error depends on the draw: the table's value is the drawn run's
        # (seed of the scenario, the one in the figures); its spread over other seeds is shown beside.
        noisy = [r for r in faulted if r.scenario.sensor.noise_std > 0 and n_seeds > 0]
        seeds = spawn_seeds(n_seeds)
        if noisy:
            batch = [r.scenario.with_updates({"seed": sd}) for r in noisy for sd in seeds]
            vals = error_at_fault_pct(batch, tol, n_threads)
            for k, run in enumerate(noisy):
                v = np.array([np.nan if x["value"] is None else x["value"]
                              for x in vals[k * n_seeds:(k + 1) * n_seeds]])
                ok = v[np.isfinite(v)]
                run.summary["error_at_fault_over_seeds"] = {
                    "n": n_seeds, "seed_root": SEED_ROOT, "n_failed": int(n_seeds - ok.size),
                    "mean": float(ok.mean()) if ok.size else None, "std": float(ok.std()) if ok.size else None,
                    "min": float(ok.min()) if ok.size else None, "max": float(ok.max()) if ok.size else None}
    return runs


#: Root of the extra noise seeds of the realistic runs (spawned, never root + i).
SEED_ROOT = 20260614


def spawn_seeds(n: int, root: int = SEED_ROOT) -> list[int]:
    """n independent scenario seeds from ``root`` (:func:`maglev.seeds.spawn_seeds`)."""
    from maglev.seeds import spawn_seeds as _spawn

    return _spawn(root, n)


# ---------------------------------------------------------------------------------------------
# The table: the paper's reported figures against the simulated ones
# ---------------------------------------------------------------------------------------------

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


def _fmt_cell(c: dict[str, Any]) -> str:
    t = c.get("t_event_s")
    if c["status"].startswith("ok-then-"):
        return f"{c['value']:.3g} (then {c['status'][8:]} at {t:.2f} s)"
    if c["status"] != "ok":
        return f"{c['status']}" + (f" at {t:.2f} s" if t is not None else "")
    v = c["value"]
    if v is None:
        return "never settled"
    txt = f"{v:.3g}"
    if "deviation_rel" in c:
        txt += f" ({100 * c['deviation_rel']:+.1f} %)"
    if "note" in c:
        txt += f" ({c['note']})"
    o = c.get("over_seeds")
    if o:
        txt += (f" [{o['n']} other noise seeds: {o['mean']:.3g} +- {o['std']:.2g}"
                + (f", {o['n_failed']} failed" if o["n_failed"] else "") + "]")
    return txt


def _verdict(c: dict[str, Any]) -> str:
    return "yes" if c["reproduced"] else "no"


def render_table_md(rows: list[dict[str, Any]], tol: Tolerance = TOLERANCE) -> str:
    lines = ["| paper's figure | paper | design model (eq 12) | reproduced | realistic model | reproduced |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        p = r["paper"]
        ptxt = ("<= 1 % (none)" if r["kind"] == "overshoot" else
                (f"<= {p:g}" if r["kind"] == "bound" else f"{p:g}"))
        lines.append(f"| {r['text']} | {ptxt} | {_fmt_cell(r['design'])} | {_verdict(r['design'])} | "
                     f"{_fmt_cell(r['realistic'])} | {_verdict(r['realistic'])} |")
    lines.append("")
    other = "target" if tol.error_denominator == "reference" else "reference"
    sens = []
    for r in rows:
        if r["kind"] != "pct":
            continue
        vals = []
        for model in MODELS:
            v = r[model].get("of_target_pct" if other == "target" else "of_reference_pct")
            vals.append(f"{model} {'-' if v is None else format(v, '.3g')}")
        sens.append(f"{r['id']}: {', '.join(vals)}")
    if sens:
        lines.append(f"The error at 5 s read as % of {'the 12-mm target gap' if other == 'target' else 'x_d(t)'} "
                     "instead (the paper does not say which; `Tolerance.error_denominator`): " + "; ".join(sens) + ".")
        lines.append("")
    lines.append(f"Reproduction tolerance (fixed in `verify/reproduce.py:TOLERANCE`): {tol.describe()}. "
                 "In brackets after a percentage: its deviation from the paper's value. "
                 "With sensor noise (realistic model) the verdict is on the drawn run shown in the figures; "
                 "the spread over other seeds is given beside it.")
    return "\n".join(lines) + "\n"


def runs_document(runs: dict[str, CaseRun]) -> dict[str, Any]:
    """Every run's summary and parameters, for table.json."""
    doc = {}
    for k, r in runs.items():
        doc[k] = {"experiment": r.experiment, "case": r.case, "controller": r.controller, "model": r.model,
                  "summary": r.summary, "params": r.scenario.to_dict()}
    return doc


def design_column(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The design-model column, the part of table.json a test regenerates and compares."""
    return {r["id"]: r["design"] for r in rows}


# ---------------------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------------------


def reproduce(out_dir: Path, quick: bool = False, figures: bool = True, calibrate: bool = True,
              n_threads: int | None = None, log=print) -> dict[str, Any]:
    """Run everything, write table.md/table.json (+ figures, calibration) to ``out_dir``."""
    from maglev import output

    t0 = time.perf_counter()
    runs = run_matrix(n_threads=n_threads)
    rows = claim_rows(runs)
    t_runs = time.perf_counter() - t0
    log(f"simulated {len(runs)} runs in {t_runs:.1f} s")
    doc: dict[str, Any] = {
        "tolerance": {**asdict(TOLERANCE), "text": TOLERANCE.describe()},
        "paper_numbers": dict(PAPER_NUMBERS),
        "controllers": CONTROLLERS,
        "lmi_gains": lmi_gains(),
        "models": {"design": "eq (12), current as input (maglev defaults)",
                   "realistic": "maglev.presets.REALISTIC applied with apply_preset(sc, 'realistic')"},
        "rows": rows,
        "runs": runs_document(runs),
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    if figures:
        from verify.figures import draw_all

        t1 = time.perf_counter()
        doc["figures"] = draw_all(runs, out_dir)
        log(f"drew {len(doc['figures'])} figures in {time.perf_counter() - t1:.1f} s")
    if not calibrate and (out_dir / "calibration.json").exists():
        # Keep pointing at the calibration already there (its own provenance says what made it).
        from verify.calibrate import load_calibration

        doc["calibration"] = {"file": "calibration.json",
                              "best": load_calibration(out_dir / "calibration.json").get("best"), "rerun": False}
    if calibrate:
        from verify.calibrate import calibrate as run_calibration, write_calibration

        t1 = time.perf_counter()
        cal = run_calibration(quick=quick, n_threads=n_threads)
        write_calibration(cal, out_dir)
        doc["calibration"] = {"file": "calibration.json", "best": cal.get("best")}
        log(f"calibration ({'quick' if quick else 'full'} grid) in {time.perf_counter() - t1:.1f} s")
    flags = [f for f, on in ((" --quick", quick), (" --no-figures", not figures),
                             (" --no-calibrate", not calibrate)) if on]
    doc["provenance"] = output.provenance(command="maglev-ftc reproduce" + "".join(flags),
                                          elapsed_s=time.perf_counter() - t0)
    output.write_json(out_dir / "table.json", doc)
    output.atomic_write_text(out_dir / "table.md", "# Paper reproduction: the paper's figures against simulation\n\n"
                             + render_table_md(rows))
    return doc


README_FIGURES = (8, 13)  # the adaptive law's fault transient (Exp 1) and the passive one's (Exp 2)
README_BEGIN, README_END = "<!-- BEGIN reproduce -->", "<!-- END reproduce -->"


def readme_block(out_dir: Path, interpretation: str) -> str:
    """The README's ``reproduce`` block: how to run, the table, the calibration, two figures and
    ``interpretation`` (the paragraph on what the comparison means)."""
    table = (out_dir / "table.md").read_text().split("\n", 2)[2].strip()
    cal_path = out_dir / "calibration.json"
    cal_lines = []
    if cal_path.exists():
        cal = json.loads(cal_path.read_text())
        for name, f in cal["fits"].items():
            b = f.get("best")
            if not b:
                cal_lines.append(f"- {name}: no grid point keeps the magnet up through the fault window")
                continue
            vals = ", ".join(f"`{k}` = {v}" for k, v in b["values"].items())
            res = ", ".join(f"{100 * r:+.0f} %" for r in b["residual_rel"])
            cal_lines.append(f"- {name}: best {vals}; residuals {res} (RMS {b['rms_rel']:.2f}); "
                             f"{f['n_within_tolerance']} of {f['n_points']} grid points within tolerance")
    try:  # links relative to the README (the checkout's root) when the results live inside it
        rel = out_dir.resolve().relative_to(output_root())
    except ValueError:
        rel = out_dir.resolve()
    figs = "\n".join(f"![Fig. {n} simulated]({rel.as_posix()}/fig{n:02d}.png)" for n in README_FIGURES)
    parts = [
        "## Paper reproduction (`maglev-ftc reproduce`)", "",
        "`maglev-ftc reproduce` (about 70 s on 2 cores, most of it the calibration grid; `--quick`: coarse grid, "
        "about 15 s; `--no-calibrate`: about 6 s) "
        "runs Experiments 1 and 2, cases 1 and 2, with the adaptive law and the passive law (certified LMI "
        "gains; the paper's K_f read in SI) on the design model (eq 12) and the realistic model "
        "(`maglev.presets.REALISTIC`), and writes `results/paper/`: `table.md`/`table.json`, `fig04.png` ... "
        "`fig17.png` (one per paper figure), `calibration.md`/`calibration.json`.", "",
        table, "",
        "Calibration (FITTED values, not measured; `results/paper/calibration.md` has the profiles and ranges):", "",
        *cal_lines, "",
        figs, "",
        interpretation.strip(), "",
    ]
    return "\n".join(parts)


def output_root() -> Path:
    from maglev import output

    return output.repo_root()


def update_readme(block: str, readme: Path | None = None) -> None:
    """Replace only the ``reproduce`` block of README.md (read, replace, write in one step)."""
    from maglev import output

    readme = readme or output.repo_root() / "README.md"
    text = readme.read_text()
    i, j = text.find(README_BEGIN), text.find(README_END)
    if i < 0 or j < i:
        raise ValueError(f"{readme}: no {README_BEGIN} ... {README_END} block")
    output.atomic_write_text(readme, text[:i + len(README_BEGIN)] + "\n" + block.strip() + "\n" + text[j:])


def _cmd_reproduce(args) -> int:
    from maglev import output

    if args.threads is not None and args.threads < 1:
        raise UsageError("--threads: must be a positive integer")
    out = Path(args.out) if args.out else output.repo_root() / "results" / "paper"
    if args.readme_only:
        interp = out / "interpretation.md"
        if not (out / "table.md").exists() or not interp.exists():
            raise UsageError(f"--readme-only: needs {out}/table.md (run 'maglev-ftc reproduce') and a "
                             f"hand-written {interp}")
        update_readme(readme_block(out.resolve(), interp.read_text()))
        print("updated the reproduce block of README.md")
        return 0
    log = (lambda *a, **k: None) if args.json else print
    doc = reproduce(out, quick=args.quick, figures=not args.no_figures, calibrate=not args.no_calibrate,
                    n_threads=args.threads, log=log)
    if args.json:
        print(json.dumps(output.to_jsonable({k: doc[k] for k in ("tolerance", "rows", "calibration")
                                             if k in doc}), indent=2))
    else:
        print(render_table_md(doc["rows"]))
        print(f"wrote {out}/table.md, table.json" + (", fig*.png" if not args.no_figures else "")
              + (", calibration.json/.md" if not args.no_calibrate else ""))
    return 0


def register(sub) -> None:
    p = sub.add_parser("reproduce", help="the paper's Experiments 1-2 against the design and realistic models",
                       description=__doc__.splitlines()[0])
    p.add_argument("--out", metavar="DIR", help="output directory (default: results/paper/ of the checkout)")
    p.add_argument("--json", action="store_true", help="print the table (and calibration) as JSON")
    p.add_argument("--quick", action="store_true", help="coarse calibration grid (<= 2 min on 2 cores)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--no-calibrate", action="store_true", help="skip the calibration search")
    p.add_argument("--threads", type=int, default=None, help="threads for batch runs (default: numba's)")
    p.add_argument("--readme-only", action="store_true",
                   help="only rebuild README.md's reproduce block from the results in --out and their "
                        "interpretation.md")
    p.set_defaults(func=_cmd_reproduce)
