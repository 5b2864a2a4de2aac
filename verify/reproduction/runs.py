"""The runs of the paper's comparison: Experiments 1 and 2 (Section 5, Figs 4-17), cases 1 (no
fault) and 2 (varpi_1 = 0.5 at 5 s, eq 18), with the adaptive law (eqs 19-21) or the passive law
(eq 27) with the certified LMI gains or the paper's K_f read in SI, on the design model (eq 12)
and the realistic model (eq 9 + current loop + sampled control + sensor,
:data:`maglev.presets.REALISTIC`); their batch simulation and the numbers each run is judged by.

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

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from maglev import paper, simulate
from maglev.experiments import experiment
from maglev.paper import PASSIVE_KF as PAPER_KF
from maglev.params import Scenario
from maglev.presets import apply_preset
from maglev.seeds import spawn_seeds as _spawn
from maglev.simulate import simulate_batch

from .. import tolerances as T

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
    return _spawn(root, n)


def runs_document(runs: dict[str, CaseRun]) -> dict[str, Any]:
    """Every run's summary and parameters, for table.json."""
    doc = {}
    for k, r in runs.items():
        doc[k] = {"experiment": r.experiment, "case": r.case, "controller": r.controller, "model": r.model,
                  "summary": r.summary, "params": r.scenario.to_dict()}
    return doc
