"""The agreement harness: the kernel against the oracle over random points of every space.

A verdict rests on trajectories whose accuracy is established. The paper's scenarios are easy;
the regions a verification suite exists to explore (large initial errors, step commands, ζ̂
wind-up, the realism layer) are not. This module draws random points from

* every verify space (:data:`verify.space.SPACES`: theorem, paper-gains, full-model, global),
* every built-in study spec (``studies/specs/*.toml``: its dimensions drawn uniformly in the
  unit cube, log-uniform where the spec says so, its base scenario otherwise),
* the realistic preset (:data:`maglev.presets.REALISTIC`: full model, sampled control, sensor
  noise, track) on the paper's experiments with the fault degree and time drawn,

and compares, for each point, the kernel (``simulate``) with the oracle (:mod:`maglev.oracle`,
scipy LSODA at rtol 1e-11 on the kernel's own vector field, through
:func:`verify.confirm.compare`) on:

* **status** (ok, contact, drop, ...), and the **event time** when both stop
  (:data:`verify.tolerances.CONFIRM_EVENT_S`);
* **convergence class**: tail error within :data:`verify.tolerances.TOL_ERROR_M` or not (only
  where both runs reach the horizon);
* **feasibility** of the eq (20) square root: the smallest margin >= 0 or not (laws with one);
* the **largest gap distance** on the 1-ms grid up to the earlier end, against
  :data:`verify.tolerances.CONFIRM_GAP_M`: each recorded gap against the range of the oracle's
  within :data:`verify.tolerances.CONFIRM_SHIFT_S` of the same time
  (:func:`verify.confirm.shift_distance`; the difference at equal times is reported beside it);
* the states a gap does not show, on the same grid: the **velocities** (the same distance)
  against :data:`verify.tolerances.CONFIRM_VELOCITY_MPS` and the **adaptive estimates** zeta_hat_j,
  relative, against :data:`verify.tolerances.CONFIRM_ZETA_REL` (laws that have them, in
  continuous time: a sampled law's states jump at its samples, on which the record falls).

Cost control, stated here once: the oracle makes a Python call per evaluation and a
``solve_ivp`` call per segment (one per controller sample), so a sampled controller costs it
about a millisecond per sample, and a wound-up ζ̂ makes the loop stiff enough that it needs
~40 s per simulated second. A point with more than :data:`MAX_SAMPLES` samples or a horizon
longer than :data:`MAX_T_END` is **time-compressed** (:func:`compress`): the same events
(command, lift-off, fault) in the same order, earlier, over the shorter horizon; the point's
record says so (``compressed``) and its command reproduces the compressed scenario.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from maglev.experiments import experiment
from maglev.oracle import ORACLE_RTOL, oracle
from maglev.params import Scenario
from maglev.presets import REALISTIC
from maglev.seeds import streams
from studies.runner import map_chunks, resolve_n_jobs
from studies.spec import builtin_names, resolve_spec

from . import tolerances as T
from .commands import command
from .confirm import _gap_distance, _state_difference, _state_distance, compare
from .space import SPACES

__all__ = ["Point", "points", "compare_point", "run", "summarize", "compress", "MAX_SAMPLES", "MAX_T_END", "SOURCES"]

#: The most controller samples a point's horizon may hold before it is time-compressed.
MAX_SAMPLES = 10_000

#: The longest horizon of a point [s] before it is time-compressed. On a wound-up ζ̂ (the
#: global space: ζ̂ ~ 3e5 kg) the closed loop is stiff and the oracle (LSODA at rtol 1e-11,
#: a Python call per evaluation) needs ~40 s of wall time per simulated second on this
#: machine, while the violent part of such a run (contact or capture) is over in < 0.1 s.
MAX_T_END = 2.0

#: A point the kernel and the oracle disagree on is run through the oracle once more, at its
#: rtol times this factor: where the oracle's two runs disagree on a criterion the kernel
#: failed, the point is **ill-conditioned** (an event time or a state that no integration at
#: these tolerances pins down: a grazing skid landing, a wound-up chaotic contact), which says
#: nothing about the kernel; where they agree, the disagreement is the kernel's.
SELF_CHECK_RTOL_FACTOR = 0.1

#: The kinds of source a point is drawn from.
SOURCES = ("space", "study", "realistic")


@dataclass(frozen=True)
class Point:
    """One scenario of the harness and where it came from."""

    source: str          # "space", "study" or "realistic"
    name: str            # the space's or spec's name ("realistic": the experiment)
    index: int           # its draw number within that source
    scenario: Scenario
    compressed: bool = False

    @property
    def label(self) -> str:
        return f"{self.source}:{self.name}#{self.index}"


def compress(sc: Scenario, max_samples: int = MAX_SAMPLES, max_t_end: float | None = None) -> tuple[Scenario, bool]:
    """``sc`` if its horizon holds at most ``max_samples`` controller samples and is at most
    ``max_t_end`` long; otherwise the same scenario over the shorter horizon T (max_samples /
    rate, or max_t_end) with its events moved earlier, in order: the command at <= 0.1 T, the
    lift-off over <= 0.3 T, each fault at <= 0.5 T (faults keep their kind, degree and shape;
    the track starts with the run), the convergence window at <= 0.2 T."""
    rate = sc.control.rate_hz
    T = max_samples / rate if rate else math.inf
    if max_t_end is not None:
        T = min(T, max_t_end)
    if sc.solver.t_end <= T:
        return sc, False
    r = sc.reference
    t_cmd = min(r.t_command, 0.1 * T)
    upd: dict[str, object] = {"solver.t_end": T, "reference.t_command": t_cmd,
                              "reference.liftoff_duration": min(r.liftoff_duration, 0.3 * T)}
    for side in ("fault_left", "fault_right"):
        f = getattr(sc, side)
        if f.kind != "none":
            upd[f"{side}.time"] = min(f.time, 0.5 * T)
    if sc.track.t_start > 0:
        upd["track.t_start"] = min(sc.track.t_start, 0.5 * T)
    upd["solver.tail_window"] = min(sc.solver.tail_window, 0.2 * T)
    return sc.with_updates(upd), True


def _space_points(n: int, rng: np.random.Generator, max_samples: int, max_t_end: float | None) -> list[Point]:
    out = []
    for name, sp in SPACES.items():
        seed = int(rng.integers(2**63))
        for i, u in enumerate(sp.sample(n, seed)):
            sc, cut = compress(sp.scenario(u), max_samples, max_t_end)
            out.append(Point("space", name, i, sc, cut))
    return out


def _study_points(n: int, rng: np.random.Generator, max_samples: int, max_t_end: float | None) -> list[Point]:
    out = []
    for name in builtin_names():
        spec = resolve_spec(name)
        base = spec.base_scenario()
        dims = spec.dimensions
        u = rng.random((n, len(dims)))
        for i in range(n):
            upd: dict[str, Any] = {}
            for k, d in enumerate(dims):
                v = d.from_unit(np.array([u[i, k]]))[0]
                upd[d.name] = v
                for other in d.also:
                    upd[other] = v
            if base.sensor.noise_std > 0 or "sensor.noise_std" in upd:
                upd["seed"] = int(rng.integers(2**31))
            try:
                sc = base.with_updates(upd)
            except Exception:  # noqa: BLE001 - an invalid combination of the spec: not a point
                continue
            sc, cut = compress(sc, max_samples, max_t_end)
            out.append(Point("study", name, i, sc, cut))
    return out


def _realistic_points(n: int, rng: np.random.Generator, max_samples: int, max_t_end: float | None) -> list[Point]:
    out = []
    for i in range(n):
        number = 1 + i % 2
        sc = experiment(number, 2).with_updates(REALISTIC).with_updates({
            "fault_left.degree": float(rng.uniform(0.3, 1.0)),
            "seed": int(rng.integers(2**31)),
        })
        sc, cut = compress(sc, max_samples, max_t_end)
        out.append(Point("realistic", f"experiment{number}", i, sc, cut))
    return out


def points(n_space: int = 8, n_study: int = 2, n_realistic: int = 2, seed: int = 2026,
           max_samples: int = MAX_SAMPLES, max_t_end: float | None = MAX_T_END) -> list[Point]:
    """``n_space`` points of every verify space, ``n_study`` of every built-in study spec and
    ``n_realistic`` realistic-preset runs, drawn from one seed (each source from its own
    stream: adding points to one source does not move the others); sampled-control points
    time-compressed to ``max_samples`` samples and every point to ``max_t_end`` seconds
    (:func:`compress`; None: the full horizon)."""
    ss = streams(seed, 3)
    return (_space_points(n_space, np.random.default_rng(ss[0]), max_samples, max_t_end)
            + _study_points(n_study, np.random.default_rng(ss[1]), max_samples, max_t_end)
            + _realistic_points(n_realistic, np.random.default_rng(ss[2]), max_samples, max_t_end))


def _class(tail: float) -> str | None:
    if not math.isfinite(tail):
        return None
    return "converged" if tail <= T.TOL_ERROR_M else "not-converged"


def compare_point(p: Point) -> dict[str, Any]:
    """The kernel and the oracle at one point, and which of the criteria they agree on."""
    t0 = time.perf_counter()
    row: dict[str, Any] = {"label": p.label, "source": p.source, "name": p.name, "index": p.index,
                           "compressed": p.compressed, "t_end_s": p.scenario.solver.t_end,
                           "command": command(p.scenario)}
    try:
        c = compare(p.scenario)
    except Exception as exc:  # noqa: BLE001 - a point that cannot be compared is reported, not lost
        row.update({"error": f"{type(exc).__name__}: {exc}", "wall_s": time.perf_counter() - t0})
        return row
    k, o = c["kernel"], c["oracle"]
    both_ok = k["status"] == "ok" and o["status"] == "ok"
    kc, oc = (_class(k["tail_error_m"]), _class(o["tail_error_m"])) if both_ok else (None, None)
    km, om = k["min_feasibility_margin"], o["min_feasibility_margin"]
    has_feas = math.isfinite(km) and math.isfinite(om)
    dt = c["event_time_difference_s"]
    dv, dz = c["max_velocity_distance_mps"], c["max_zeta_relative_difference"]
    row.update({
        "kernel_status": k["status"], "oracle_status": o["status"],
        "status_agrees": k["status"] == o["status"],
        "event_time_difference_s": dt,
        "event_time_agrees": (not math.isfinite(dt)) or dt <= T.CONFIRM_EVENT_S,
        "kernel_tail_error_m": k["tail_error_m"], "oracle_tail_error_m": o["tail_error_m"],
        "class_compared": kc is not None and oc is not None,
        "class_agrees": kc == oc,
        "kernel_min_feasibility_margin": km, "oracle_min_feasibility_margin": om,
        "feasibility_compared": has_feas,
        "feasibility_agrees": (not has_feas) or ((km >= 0.0) == (om >= 0.0)),
        "max_gap_difference_m": c["max_gap_difference_m"],
        "max_gap_distance_m": c["max_gap_distance_m"],
        "gap_agrees": c["max_gap_distance_m"] <= T.CONFIRM_GAP_M,
        "max_velocity_difference_mps": c["max_velocity_difference_mps"],
        "max_velocity_distance_mps": dv,
        "velocity_agrees": not dv > T.CONFIRM_VELOCITY_MPS,
        "max_zeta_relative_difference": dz,
        "zeta_compared": math.isfinite(dz),
        "zeta_agrees": not dz > T.CONFIRM_ZETA_REL,
        "kernel_steps": k["steps"],
    })
    failed = [flag for _, flag, compared in _CRITERIA if (compared is None or row[compared]) and not row[flag]]
    if failed:
        row["oracle_self_check"] = _oracle_self_check(p.scenario, c, failed)
        row["ill_conditioned"] = bool(row["oracle_self_check"]["failed"])
    row["wall_s"] = time.perf_counter() - t0
    return row


def _oracle_self_check(sc: Scenario, c: dict[str, Any], failed: list[str]) -> dict[str, Any]:
    """The oracle at rtol x SELF_CHECK_RTOL_FACTOR against the oracle, on the criteria the
    kernel ``failed``: which of them the oracle's own two runs fail too."""
    o, om, op = c["_oracle_shifted"]
    rtol = ORACLE_RTOL * SELF_CHECK_RTOL_FACTOR
    o2 = oracle(sc, o.t, rtol=rtol)
    g1, g2 = o2.gaps(sc)
    sig = {**{name: o2[name] for name in o2.states}, "gap1": g1, "gap2": g2}  # o2 in the kernel's place
    gap = _gap_distance(sc, sig, o, om, op)
    vel = _state_distance(sig, o, om, op, ("v1", "v2"))
    zeta = _state_difference(sig, o, ("zeta_hat1", "zeta_hat2"), floor=1.0) if "zeta_agrees" in failed else math.nan
    both = o.status != "ok" and o2.status != "ok"
    dt = abs(o2.t_end - o.t_end) if both else math.nan
    checks = {"status_agrees": o2.status == o.status,
              "event_time_agrees": (not math.isfinite(dt)) or dt <= T.CONFIRM_EVENT_S,
              "gap_agrees": gap <= T.CONFIRM_GAP_M,
              "velocity_agrees": not vel > T.CONFIRM_VELOCITY_MPS,
              "zeta_agrees": not zeta > T.CONFIRM_ZETA_REL}
    return {"rtol": rtol, "status": o2.status, "event_time_difference_s": dt, "max_gap_distance_m": gap,
            "max_velocity_distance_mps": vel, "max_zeta_relative_difference": zeta,
            "failed": [f for f in failed if f in checks and not checks[f]]}


def _compare_many(pts: Sequence[Point]) -> list[dict[str, Any]]:
    return [compare_point(p) for p in pts]


def run(pts: Sequence[Point], n_jobs: int | None = None, progress: Callable[[int, int], None] | None = None
        ) -> list[dict[str, Any]]:
    """:func:`compare_point` over ``pts`` in ``n_jobs`` processes (joblib; default: all cores),
    rows in the order of ``pts``. ``progress(done, total)`` is called as chunks finish."""
    n_jobs = resolve_n_jobs(n_jobs)
    if n_jobs == 1 or len(pts) < 2:
        rows = []
        for i, p in enumerate(pts):
            rows.append(compare_point(p))
            if progress:
                progress(i + 1, len(pts))
        return rows
    # Interleaved chunks: the expensive sources (sampled control) spread over the workers.
    chunks = [list(pts[i::n_jobs * 4]) for i in range(min(len(pts), n_jobs * 4))]
    order = [list(range(i, len(pts), n_jobs * 4)) for i in range(len(chunks))]
    rows: list[dict[str, Any] | None] = [None] * len(pts)
    done = 0
    for idx, res in map_chunks(_compare_many, [(c,) for c in chunks], n_jobs=n_jobs):
        for j, r in zip(order[idx], res):
            rows[j] = r
        done += len(res)
        if progress:
            progress(done, len(pts))
    return [r for r in rows if r is not None]


_CRITERIA = (("status", "status_agrees", None), ("event time", "event_time_agrees", None),
             ("convergence class", "class_agrees", "class_compared"),
             ("feasibility", "feasibility_agrees", "feasibility_compared"),
             ("gap within CONFIRM_GAP_M", "gap_agrees", None),
             ("velocity within CONFIRM_VELOCITY_MPS", "velocity_agrees", None),
             ("zeta_hat within CONFIRM_ZETA_REL", "zeta_agrees", "zeta_compared"))


def summarize(rows: Iterable[dict[str, Any]]) -> dict[str, Any]:
    """Agreement percentages per source and criterion, the worst gap differences, and every
    disagreement with the command that reproduces it."""
    rows = list(rows)
    out: dict[str, Any] = {"points": len(rows), "errors": [r for r in rows if "error" in r],
                           "tolerances": {"CONFIRM_GAP_M": T.CONFIRM_GAP_M, "CONFIRM_EVENT_S": T.CONFIRM_EVENT_S,
                                          "TOL_ERROR_M": T.TOL_ERROR_M,
                                          "CONFIRM_SHIFT_S": T.CONFIRM_SHIFT_S,
                                          "CONFIRM_VELOCITY_MPS": T.CONFIRM_VELOCITY_MPS,
                                          "CONFIRM_ZETA_REL": T.CONFIRM_ZETA_REL},
                           "by_source": {}, "disagreements": [], "worst_gap": []}
    good = [r for r in rows if "error" not in r]
    groups: dict[str, list] = {"all": good}
    for r in good:
        groups.setdefault(f"{r['source']}:{r['name']}", []).append(r)
    for key, rs in groups.items():
        g: dict[str, Any] = {"points": len(rs)}
        for label, flag, compared in _CRITERIA:
            sel = [r for r in rs if compared is None or r[compared]]
            agree = sum(bool(r[flag]) for r in sel)
            g[label] = {"compared": len(sel), "agree": agree,
                        "pct": 100.0 * agree / len(sel) if sel else math.nan}
        gaps = [r["max_gap_difference_m"] for r in rs]
        g["max_gap_difference_m"] = max(gaps) if gaps else math.nan
        g["median_gap_difference_m"] = float(np.median(gaps)) if gaps else math.nan
        dists = [r["max_gap_distance_m"] for r in rs]
        g["max_gap_distance_m"] = max(dists) if dists else math.nan
        for key_ in ("max_velocity_difference_mps", "max_velocity_distance_mps", "max_zeta_relative_difference"):
            vals = [r[key_] for r in rs if math.isfinite(r.get(key_, math.nan))]
            g[key_] = max(vals) if vals else math.nan
        g["wall_s"] = sum(r["wall_s"] for r in rs)
        out["by_source"][key] = g
    for r in good:
        bad = [label for label, flag, _ in _CRITERIA if not r[flag]]
        if bad:
            out["disagreements"].append({"label": r["label"], "criteria": bad, "command": r["command"],
                                         "kernel_status": r["kernel_status"], "oracle_status": r["oracle_status"],
                                         "max_gap_difference_m": r["max_gap_difference_m"],
                                         "max_gap_distance_m": r["max_gap_distance_m"],
                                         "max_velocity_difference_mps": r["max_velocity_difference_mps"],
                                         "max_velocity_distance_mps": r["max_velocity_distance_mps"],
                                         "max_zeta_relative_difference": r["max_zeta_relative_difference"],
                                         "kernel_tail_error_m": r["kernel_tail_error_m"],
                                         "oracle_tail_error_m": r["oracle_tail_error_m"],
                                         "event_time_difference_s": r["event_time_difference_s"],
                                         "ill_conditioned": r.get("ill_conditioned", False),
                                         "oracle_self_check": r.get("oracle_self_check")})
    out["ill_conditioned"] = sum(bool(d["ill_conditioned"]) for d in out["disagreements"])
    worst = sorted(good, key=lambda r: -r["max_gap_difference_m"])[:5]
    out["worst_gap"] = [{"label": r["label"], "max_gap_difference_m": r["max_gap_difference_m"],
                         "kernel_status": r["kernel_status"], "command": r["command"]} for r in worst]
    return out
