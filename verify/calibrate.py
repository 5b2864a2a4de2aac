"""Calibration: which plausible non-idealities of the rig would explain the paper's fault errors?

The paper reports the air-gap error at the fault (varpi_1 = 0.5 at 5 s, eq 18) as 5.5 % (Exp 1)
and 7.1 % (Exp 2) for the adaptive law (eqs 19-21), 9.0 % and 7.8 % for the passive law (eq 27).
The design model (eq 12) gives much less. This module searches a small seeded grid over the
non-idealities of the realistic model (full model eq 9 with a chopper current loop, sampled
control, gap sensor; :data:`maglev.presets.REALISTIC` for everything not searched):

* ``full.loop_bandwidth`` — current-loop crossover [rad/s],
* ``limits.u_max`` — chopper voltage limit [V],
* ``control.delay_steps`` — computation delay in samples at ``control.rate_hz`` (preset: 10 kHz),
* ``sensor.noise_std`` — white gap-sensor noise [m],

for the values whose simulated errors (:func:`verify.reproduction.runs.error_at_fault_pct`: peak
|e_1| / x_d in the 1 s after the fault) match the paper's. The values found are FITTED, not
measured: nothing in the paper fixes them, and several combinations may fit equally well —
hence the profiles and the set of grid points within tolerance reported beside the best one.

Every grid point uses the same noise seed (common random numbers, so that the objective does not
jump between neighbours because of the draw); the best point is then re-run over seeds spawned
with ``numpy.random.SeedSequence`` to show how much of its error is the draw.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from maglev import output, simulate
from maglev.paper import REPORTED as PAPER_NUMBERS
from maglev.presets import REALISTIC
from maglev.seeds import spawn_seeds

from .reproduction.runs import TOLERANCE, case_scenario, error_at_fault_pct

#: The fitted quantities: (controller, experiment, key of PAPER_NUMBERS).
TARGETS = (
    ("adaptive", 1, "exp1_adaptive_error_pct_at_fault"),
    ("adaptive", 2, "exp2_adaptive_error_pct_at_fault"),
    ("passive-lmi", 1, "exp1_passive_error_pct_at_fault"),
    ("passive-lmi", 2, "exp2_passive_error_pct_at_fault"),
)

#: Units of the searched parameters, for the reports.
UNITS = {"full.loop_bandwidth": "rad/s", "limits.u_max": "V", "control.delay_steps": "samples",
         "sensor.noise_std": "m", "model.fault_channel": ""}


@dataclass(frozen=True)
class CalibrationGrid:
    """The searched values of each non-ideality (every combination is simulated).

    The ranges are what a suspension chopper and a dSPACE loop plausibly have: current-loop
    crossover 300-3000 rad/s, DC link 440 V (the preset) up to an unlimited supply, 0-0.6 ms of
    delay at 10 kHz, gap-sensor noise 0-30 um rms; denser where the closed loop turns unstable.
    ``fault_channel`` is not a non-ideality but the paper's own ambiguity: eq (18) scales the
    force by varpi (what the proof uses), eq (14) read on the current scales it by varpi^2.
    """

    loop_bandwidth: tuple[float, ...] = (300.0, 400.0, 500.0, 700.0, 1000.0, 2000.0, 3000.0)
    u_max: tuple[float, ...] = (440.0, 1200.0, 1600.0, 2000.0, math.inf)
    delay_steps: tuple[int, ...] = (0, 1, 2, 3, 4, 6)
    noise_std: tuple[float, ...] = (0.0, 1e-5, 1.5e-5, 2e-5, 2.5e-5, 3e-5)
    fault_channel: tuple[str, ...] = ("force", "current")
    seed_root: int = 20260613
    n_seed_check: int = 8
    max_survival_checks: int = 40
    one_at_a_time: bool = True  # also run the fine one-parameter scans of SCANS

    def axes(self) -> dict[str, tuple]:
        return {"full.loop_bandwidth": self.loop_bandwidth, "limits.u_max": self.u_max,
                "control.delay_steps": self.delay_steps, "sensor.noise_std": self.noise_std,
                "model.fault_channel": self.fault_channel}

    def points(self) -> list[dict[str, Any]]:
        names = list(self.axes())
        return [dict(zip(names, combo)) for combo in itertools.product(*self.axes().values())]


FULL_GRID = CalibrationGrid()
QUICK_GRID = CalibrationGrid(loop_bandwidth=(400.0, 500.0, 1000.0, 3000.0), u_max=(440.0, 1600.0, math.inf),
                             delay_steps=(0, 1, 5), noise_std=(0.0, 1e-5, 2e-5), n_seed_check=4,
                             max_survival_checks=10)


def _seeds(grid: CalibrationGrid, n: int) -> list[int]:
    """n independent scenario seeds from the grid's root (spawned, never root + i)."""
    # The scenario seed must lie in [0, 2^63): drop the top bit of the spawned 64-bit state.
    return spawn_seeds(grid.seed_root, n)


def available_targets() -> list[tuple[str, int, str]]:
    """The fitted targets (every controller has its gains: the LMI ones are committed data)."""
    return list(TARGETS)


def evaluate(points: list[dict[str, Any]], targets, seed: int, n_threads: int | None = None) -> np.ndarray:
    """Simulated error at the fault [%] of each point (rows) and target (columns); NaN if the
    truncated run did not end "ok" (drop, contact, divergence)."""
    scs = [case_scenario(exp, 2, ctl, "realistic", {**pt, "seed": seed}) for pt in points for ctl, exp, _ in targets]
    res = error_at_fault_pct(scs, n_threads=n_threads)
    vals = np.array([np.nan if r["value"] is None else r["value"] for r in res], dtype=float)
    return vals.reshape(len(points), len(targets))


def residuals(errors: np.ndarray, targets) -> np.ndarray:
    """Relative residuals sim / paper - 1 (NaN where a run failed)."""
    paper = np.array([PAPER_NUMBERS[k] for _, _, k in targets])
    return errors / paper - 1.0


def objective(res: np.ndarray) -> np.ndarray:
    """RMS of the relative residuals over the targets; inf where any run failed."""
    rms = np.sqrt(np.mean(res ** 2, axis=-1))
    return np.where(np.isfinite(rms), rms, np.inf)


def _survives(point: dict[str, Any], targets, seed: int) -> list[str]:
    """Status of the full-horizon runs (case 2) at ``point``: does the suspension hold to the end?"""
    return [simulate(case_scenario(exp, 2, ctl, "realistic", {**point, "seed": seed}), record=False).status
            for ctl, exp, _ in targets]


def _pre_fault_error_pct(point: dict[str, Any], targets, seed: int) -> list[float | None]:
    """Peak |e_1| / x_d [%] in the second before the fault: the part of the error that noise and
    limit cycles cause without any fault, to set beside the error at the fault."""
    out = []
    for ctl, exp, _ in targets:
        # Case 1 is case 2 up to the fault (same seed, counter-based noise); end it at the onset.
        t_fault = case_scenario(exp, 2, ctl, "realistic", point).first_fault_time
        sc = case_scenario(exp, 1, ctl, "realistic", {**point, "seed": seed, "solver.t_end": t_fault})
        r = simulate(sc, record=True)
        s = r.signals
        w = (s["t"] >= t_fault - 1.0) & (s["t"] < t_fault)
        out.append(float(np.max(100.0 * np.abs(s["z1"][w] - s["x_d"][w]) / s["x_d"][w]))
                   if r.status == "ok" and w.any() else None)
    return out


def fit(grid: CalibrationGrid, points: list[dict[str, Any]], errs: np.ndarray, targets, seed: int,
        tol_rel: float, n_threads: int | None = None, label: str = "") -> dict[str, Any]:
    """Grid search for one target set (the columns ``errs`` holds for ``targets``): best point,
    residuals, profiles, and the points within tolerance that also keep the magnet up for 15 s."""
    res = residuals(errs, targets)
    obj = objective(res)
    within = np.all(np.abs(res) <= tol_rel, axis=1) & np.isfinite(obj)
    doc: dict[str, Any] = {
        "label": label, "targets": [{"controller": c, "experiment": e, "paper_pct": PAPER_NUMBERS[k]}
                                    for c, e, k in targets],
        "n_points": len(points), "n_failed": int(np.sum(~np.isfinite(obj))), "common_seed": seed,
        "n_within_tolerance": int(within.sum()),
    }
    if not np.any(np.isfinite(obj)):
        doc["best"] = None
        return doc
    # A point whose errors match but whose magnet falls later (the window is only 1 s) explains
    # nothing: check the full horizon of the matching points, best first.
    order = [int(i) for i in np.argsort(obj) if within[i]]
    checked = {i: _survives(points[i], targets, seed) for i in order[:grid.max_survival_checks]}
    surviving = [i for i, st in checked.items() if all(x == "ok" for x in st)]
    doc["n_within_tolerance_checked"] = len(checked)
    doc["n_within_tolerance_surviving_15s"] = len(surviving)
    ib = surviving[0] if surviving else int(np.argmin(obj))
    best = points[ib]
    doc["best"] = {"values": best, "simulated_pct": errs[ib].tolist(), "residual_rel": res[ib].tolist(),
                   "rms_rel": float(obj[ib]), "within_tolerance": bool(within[ib])}
    # Profiles: the best objective reachable with one parameter held at each of its values.
    prof = {}
    for name, values in grid.axes().items():
        col = [p[name] for p in points]
        prof[name] = []
        for v in values:
            sel = np.array([c == v for c in col])
            prof[name].append({"value": v, "best_rms_rel": float(np.min(obj[sel])) if sel.any() else None,
                               "n_points": int(sel.sum()), "n_failed": int(np.sum(sel & ~np.isfinite(obj))),
                               "n_within_tolerance": int(np.sum(within & sel))})
    doc["profiles"] = prof
    ranges = {}
    for name, values in grid.axes().items():
        present = {points[i][name] for i in surviving}
        vals = [v for v in values if v in present]
        ranges[name] = {"values_within_tolerance": vals, "min": vals[0] if vals else None,
                        "max": vals[-1] if vals else None}
    doc["ranges_within_tolerance"] = ranges
    # Does the best point keep the magnet suspended over the whole 15 s, how large is its error
    # before any fault, and how much does the error depend on the noise draw?
    doc["best"]["full_run_status"] = checked.get(ib) or _survives(best, targets, seed)
    doc["best"]["pre_fault_error_pct"] = _pre_fault_error_pct(best, targets, seed)
    if best["sensor.noise_std"] > 0 and grid.n_seed_check > 1:
        seeds = _seeds(grid, 1 + grid.n_seed_check)[1:]
        e = np.vstack([evaluate([best], targets, s, n_threads)[0] for s in seeds])
        doc["best"]["over_seeds"] = {"n": len(seeds), "mean_pct": np.nanmean(e, axis=0).tolist(),
                                     "std_pct": np.nanstd(e, axis=0).tolist(),
                                     "n_failed": int(np.sum(~np.isfinite(e)))}
    top = np.argsort(obj)[:10]
    doc["top10"] = [{"values": points[i], "simulated_pct": errs[i].tolist(), "rms_rel": float(obj[i])}
                    for i in top if np.isfinite(obj[i])]
    # The largest error each target reaches on the grid with the magnet kept up for the whole run:
    # whether the paper's value is reachable at all (the largest errors are often a falling magnet).
    doc["max_simulated_pct_surviving"] = []
    for k, t in enumerate(targets):
        cand = [int(i) for i in np.argsort(-np.nan_to_num(errs[:, k], nan=-1.0)) if np.isfinite(errs[i, k])]
        found = None
        for i in cand[:grid.max_survival_checks]:
            if _survives(points[i], [t], seed) == ["ok"]:
                found = {"value_pct": float(errs[i, k]), "values": points[i]}
                break
        doc["max_simulated_pct_surviving"].append(found)
    return doc


#: One-at-a-time scans (fine), around the preset with its voltage limit lifted: where the error
#: at the fault stops growing smoothly and the loop is lost instead.
SCAN_BASE = {"limits.u_max": math.inf}
SCANS: dict[str, tuple] = {
    "full.loop_bandwidth": (300.0, 350.0, 380.0, 400.0, 410.0, 420.0, 430.0, 450.0, 500.0, 700.0, 1000.0, 3000.0),
    "limits.u_max": (440.0, 800.0, 1200.0, 1300.0, 1400.0, 1450.0, 1500.0, 1600.0, 2000.0, math.inf),
    "control.delay_steps": (0, 1, 2, 3, 4, 5, 6, 7, 8, 10),
    "sensor.noise_std": (0.0, 5e-6, 1e-5, 1.5e-5, 2e-5, 2.2e-5, 2.3e-5, 2.35e-5, 2.4e-5, 2.5e-5, 3e-5),
}


def scan_one_at_a_time(targets, seed: int, n_threads: int | None = None, quick: bool = False,
                       channels=("force", "current")) -> dict[str, Any]:
    """Error at the fault for each parameter varied alone (the others at the preset, voltage
    limit lifted), per fault channel; NaN where the run fails within the window."""
    out: dict[str, Any] = {"base": {**SCAN_BASE}, "channels": list(channels), "scans": {}}
    for name, values in SCANS.items():
        vals = values[::2] + ((values[-1],) if len(values) % 2 == 0 else ()) if quick else values
        pts = [{**SCAN_BASE, "model.fault_channel": ch, name: v} for ch in channels for v in vals]
        e = evaluate(pts, targets, seed, n_threads).reshape(len(channels), len(vals), len(targets))
        out["scans"][name] = {"values": list(vals),
                              **{ch: [[None if not np.isfinite(x) else float(x) for x in row] for row in e[c]]
                                 for c, ch in enumerate(channels)}}
    return out


def calibrate(quick: bool = False, n_threads: int | None = None, grid: CalibrationGrid | None = None) -> dict[str, Any]:
    """Fit the adaptive targets, the passive (LMI) targets and all four jointly (one rig)."""
    grid = grid or (QUICK_GRID if quick else FULL_GRID)
    t0 = time.perf_counter()
    avail = available_targets()
    doc: dict[str, Any] = {
        "label": "FITTED values (not measured): non-idealities that make the realistic model's errors "
                 "at the fault match the paper's",
        "grid": {**{k: list(v) for k, v in grid.axes().items()}, "seed_root": grid.seed_root,
                 "n_seed_check": grid.n_seed_check, "quick": quick},
        "units": UNITS,
        "base": "maglev.presets.REALISTIC, searched parameters overridden",
        "base_values": {k: REALISTIC.get(k) for k in (*UNITS, "control.rate_hz")},
        "tolerance_rel": TOLERANCE.rel_error,
        "objective": "RMS over the targets of (simulated / paper - 1); a point whose run fails is excluded",
        "fits": {},
    }
    points = grid.points()
    seed = _seeds(grid, 1)[0]
    errs = evaluate(points, avail, seed, n_threads) if avail else np.zeros((len(points), 0))
    for name in ("adaptive", "passive-lmi"):
        cols = [k for k, t in enumerate(avail) if t[0] == name]
        if cols:
            doc["fits"][name] = fit(grid, points, errs[:, cols], [avail[k] for k in cols], seed,
                                    TOLERANCE.rel_error, n_threads, name)
    if {t[0] for t in avail} >= {"adaptive", "passive-lmi"}:
        doc["fits"]["joint"] = fit(grid, points, errs, avail, seed, TOLERANCE.rel_error, n_threads, "joint")
    if avail and grid.one_at_a_time:
        doc["one_at_a_time"] = scan_one_at_a_time(avail, seed, n_threads, quick)
        doc["one_at_a_time"]["targets"] = [{"controller": c, "experiment": e} for c, e, _ in avail]
    main = doc["fits"].get("joint") or doc["fits"].get("adaptive")
    doc["best"] = None if main is None or main.get("best") is None else {
        "fit": main["label"], **{k: main["best"][k] for k in ("values", "simulated_pct", "residual_rel", "rms_rel")}}
    doc["elapsed_s"] = time.perf_counter() - t0
    return doc


def _fmt(v) -> str:
    if isinstance(v, float):
        if math.isinf(v):
            return "unlimited"
        return f"{v:.3g}"
    return str(v)


def _unit(u: str, style: str = "[]") -> str:
    return "" if not u else (f" {u}" if style == " " else f" [{u}]")


def _fmt_rms(v) -> str:
    return "all failed" if v is None or math.isinf(v) else f"{v:.2f}"


def render_md(doc: dict[str, Any]) -> str:
    lines = ["# Calibration: FITTED non-idealities (not measured)", "",
             f"Base: {doc['base']}. Grid: " + "; ".join(
                 f"`{k}`{_unit(doc['units'][k])} in {{{', '.join(_fmt(x) for x in v)}}}"
                 for k, v in doc["grid"].items() if k in doc["units"]) + ".",
             f"Objective: {doc['objective']}. Tolerance: every |residual| <= {doc['tolerance_rel']:g}.", ""]
    for name, f in doc["fits"].items():
        lines.append(f"## Fit: {name}")
        lines.append("")
        lines.append(f"{f['n_points']} grid points, {f['n_failed']} with a run that failed within 1 s of the fault "
                     f"(drop/contact) excluded; {f['n_within_tolerance']} within tolerance, of which "
                     f"{f.get('n_within_tolerance_surviving_15s', 0)} of the {f.get('n_within_tolerance_checked', 0)} "
                     "checked keep the magnet up for the whole 15 s.")
        for t, m in zip(f["targets"], f.get("max_simulated_pct_surviving", [])):
            lines.append(f"Largest error at the fault on the grid with the suspension kept for 15 s, "
                         f"{t['controller']} Exp {t['experiment']}: "
                         + ("none found" if m is None else f"{m['value_pct']:.3g} % (paper {t['paper_pct']:g} %) at "
                            + ", ".join(f"`{k}` = {_fmt(v)}" for k, v in m["values"].items())) + ".")
        b = f.get("best")
        if b is None:
            lines.append("No grid point keeps the magnet suspended through the fault window.")
            lines.append("")
            continue
        lines.append("")
        lines.append("| target | paper [%] | fitted model [%] | residual |")
        lines.append("|---|---|---|---|")
        for t, s, r in zip(f["targets"], b["simulated_pct"], b["residual_rel"]):
            lines.append(f"| {t['controller']} Exp {t['experiment']} | {t['paper_pct']:g} | {s:.3g} | {100 * r:+.0f} % |")
        lines.append("")
        lines.append("Best point (fitted): " + ", ".join(f"`{k}` = {_fmt(v)}{_unit(doc['units'][k], ' ')}"
                                                       for k, v in b["values"].items())
                     + f"; RMS relative residual {b['rms_rel']:.3g}; full 15-s runs: {', '.join(b['full_run_status'])}; "
                     "peak error in the second before the fault (no fault yet): "
                     + ", ".join("-" if v is None else f"{v:.2g} %" for v in b["pre_fault_error_pct"]) + ".")
        if "over_seeds" in b:
            o = b["over_seeds"]
            lines.append(f"Over {o['n']} other noise seeds at the best point: "
                         + ", ".join(f"{m:.3g} +- {s:.2g} %" for m, s in zip(o["mean_pct"], o["std_pct"]))
                         + f" ({o['n_failed']} failed runs).")
        lines.append("")
        lines.append("How well determined (profile: best RMS residual with the parameter held at each value; "
                     "failed = points whose run fails; n = grid points within tolerance):")
        lines.append("")
        for k, prof in f["profiles"].items():
            cells = ", ".join(f"{_fmt(p['value'])}: {_fmt_rms(p['best_rms_rel'])} "
                              f"(failed {p['n_failed']}/{p['n_points']}, n={p['n_within_tolerance']})" for p in prof)
            rng = f["ranges_within_tolerance"][k]
            span = ("no checked point within tolerance keeps the magnet up" if rng["min"] is None
                    else f"range over the checked points within tolerance that keep the magnet up: "
                         f"{_fmt(rng['min'])} to {_fmt(rng['max'])}")
            lines.append(f"- `{k}`{_unit(doc['units'][k])}: {cells}; {span}")
        lines.append("")
    oat = doc.get("one_at_a_time")
    if oat:
        names = [f"{t['controller']} Exp {t['experiment']}" for t in oat["targets"]]
        lines.append("## One at a time (the preset, voltage limit lifted, one parameter varied)")
        lines.append("")
        lines.append("Error at the fault [%] per target (" + ", ".join(names) + "); `x` = the run failed "
                     "(drop/contact) within 1 s of the fault.")
        lines.append("")
        for name, sc in oat["scans"].items():
            lines.append(f"`{name}`{_unit(doc['units'][name])}:")
            lines.append("")
            lines.append("| value | " + " | ".join(f"{ch}: {n}" for ch in oat["channels"] for n in names) + " |")
            lines.append("|---|" + "---|" * (len(names) * len(oat["channels"])))
            for k, v in enumerate(sc["values"]):
                cells = [("x" if sc[ch][k][m] is None else f"{sc[ch][k][m]:.3g}")
                         for ch in oat["channels"] for m in range(len(names))]
                lines.append(f"| {_fmt(v)} | " + " | ".join(cells) + " |")
            lines.append("")
    return "\n".join(lines) + "\n"


def load_calibration(path: Path) -> dict[str, Any]:
    """calibration.json back as the dict :func:`calibrate` returned (JSON stores inf as "inf")."""
    import json

    def back(x):
        if isinstance(x, dict):
            return {k: back(v) for k, v in x.items()}
        if isinstance(x, list):
            return [back(v) for v in x]
        return math.inf if x == "inf" else (-math.inf if x == "-inf" else x)

    return back(json.loads(Path(path).read_text()))


def write_calibration(doc: dict[str, Any], out_dir: Path) -> None:
    output.write_json(Path(out_dir) / "calibration.json", {**doc, "provenance": output.provenance(
        command="verify.calibrate.calibrate", grid=asdict(FULL_GRID) if not doc["grid"]["quick"] else asdict(QUICK_GRID))})
    output.atomic_write_text(Path(out_dir) / "calibration.md", render_md(doc))
