"""``maglev-ftc bench``'s ``levers`` section: where the deep profile's time goes, and which lever
would lower it (issue 25, item 3).

The deep profile spends its time integrating (the kernel's own run is >98 % of a chunk's time),
in the theorem, paper-gains and full-model spaces. Three measurements, each on the same sampled
points of those spaces:

* **held by stability or by accuracy?** Tsit5's steps at the default tolerances and at 100x
  looser ones. A step held by accuracy grows by 100^(1/5) = 2.5x when the tolerance is 100x
  looser; one held by the stability of the explicit pair does not grow at all.
* **what a higher-order explicit pair could buy.** The real stability interval of Tsit5 and of
  Verner's 7(6) pair (the "Vern7" of OrdinaryDiffEq, which it recommends for rtol 1e-8 to
  1e-12), each per evaluation of the vector field, computed from their tableaus: where the step
  is held by stability, evaluations scale with the inverse of that figure.
* **what a multistep stiff method with Jacobian reuse buys.** numbalsoda's LSODA (Adams/BDF,
  one Jacobian kept for many steps) on the kernel's own compiled vector field, at the kernel's
  default rtol and atol, against the kernel's run: evaluations and time, one thread each.
* **the kernel's own BDF** (``solver.method = bdf``, :mod:`maglev.integrate`) at a tenth of the
  space's rtol (``BDF_RTOL_FACTOR``: there its error against the oracle is no larger than the
  default method's, measured here on the theorem space), against the default method on the
  same points: time, evaluations, and whether every run ends with the same status.
* **the floor of the deep profile's Monte Carlo stages**: its samples per space times
  numbalsoda LSODA's measured time per run of that space, over the machine's cores: what a
  kernel that integrated at LSODA's speed and did nothing else (no observer, no re-run at a
  longer horizon, no falsifier or confirmation) would spend on those stages alone. Where it is
  above the 15-min goal, no kernel as fast as LSODA meets the goal at these sample sizes.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from maglev import integrate as I
from maglev.output import source_checkout
from maglev.simulate import simulate, simulate_batch

from ..deep import _point_scenario
from ..profiles import DEEP_BDF, PROFILES
from ..space import SPACES
from ..tolerances import EXTENDED_FACTOR, LONG_FACTOR
from .peers.common import reference
from .peers.numbalsoda_lsoda import _lsoda_runner

#: Verner's 7(6) "most efficient" pair (J. H. Verner, Numerically optimal Runge-Kutta pairs with
#: interpolants, Numer. Algorithms 53, 2010), the coefficients of OrdinaryDiffEq.jl's
#: ``Vern7Tableau`` rounded to doubles: a_ij by row (stages 2-10) and the 7th-order weights b_i.
#: Ten stages a step, none shared with the next (not FSAL).
VERN7_A = {
    2: {1: 0.005},
    3: {1: -1.07679012345679, 2: 1.185679012345679},
    4: {1: 0.04083333333333333, 3: 0.1225},
    5: {1: 0.6389139236255726, 3: -2.455672638223657, 4: 2.272258714598084},
    6: {1: -2.6615773750187572, 3: 10.804513886456137, 4: -8.3539146573962, 5: 0.820487594956657},
    7: {1: 6.067741434696771, 3: -24.711273635911084, 4: 20.427517930788895, 5: -1.9061579788166472,
        6: 1.006172249242068},
    8: {1: 12.054670076253203, 3: -49.75478495046899, 4: 41.142888638604674, 5: -4.461760149974004,
        6: 2.042334822239175, 7: -0.09834843665406108},
    9: {1: 10.138146522881808, 3: -42.6411360317175, 4: 35.76384003992257, 5: -4.3480228403929075,
        6: 2.0098622683770357, 7: 0.3487490460338272, 8: -0.27143900510483127},
    10: {1: -45.030072034298676, 3: 187.3272437654589, 4: -154.02882369350186, 5: 18.56465306347536,
         6: -7.141809679295079, 7: 1.3088085781613785},
}
VERN7_B = {1: 0.04715561848627222, 4: 0.25750564298434153, 5: 0.2621665397741262, 6: 0.15216092656738558,
           7: 0.49399691700324844, 8: -0.29430311714032503, 9: 0.0813174723249511}
VERN7_EVALUATIONS_PER_STEP = 10
TSIT5_EVALUATIONS_PER_STEP = 6  # seven stages, the last one the next step's first (FSAL)

SPACES_MEASURED = ("theorem", "paper-gains", "full-model")
#: The kernel's BDF is measured as the deep profile runs it (verify.profiles.DEEP_BDF), at this
#: fraction of every tolerance: at it, its largest and its median gap error against the oracle
#: on the theorem space are no larger than the default method's at the default rtol (the bench
#: measures both, ``oracle_*`` in bench.json); at the default rtol its median error is ~4 x the
#: default method's (a multistep method's global error grows with the number of steps).
BDF_RTOL_FACTOR = DEEP_BDF.tolerance_scale
#: Points of the theorem space compared with the oracle (the bench's reference: scipy LSODA at
#: rtol 1e-11 and its self-check at a tighter rtol, on the 1-ms grid, a Python call per evaluation:
#: ~10 s a point).
ORACLE_POINTS = 8


#: Passes over a space's points behind each time of the BDF rows (the median pass counts): one
#: pass of 8 points read 1.06 and 1.76 for the same code in two benches.
TIMED_PASSES = 3


def _timed(scs, passes: int = TIMED_PASSES) -> tuple[float, list[dict]]:
    """One thread, one call per scenario, after a first call that compiles: the median over
    ``passes`` passes of the seconds all the scenarios took, and the first pass's metrics."""
    simulate_batch(scs[:1], n_threads=1)
    totals = []
    ms: list[dict] = []
    for k in range(passes):
        total = 0.0
        for sc in scs:
            t = time.perf_counter()
            m = simulate_batch([sc], n_threads=1)[0]
            total += time.perf_counter() - t
            if k == 0:
                ms.append(m)
        totals.append(total)
    return float(np.median(totals)), ms


_bdf = DEEP_BDF.apply


def _gap_errors(sc) -> tuple[float, float]:
    """The largest gap error on the 1-ms grid against the bench's tight oracle
    (:func:`~verify.bench.peers.common.reference`, the accuracy ladder's), of the default method
    and of the kernel's BDF on ``sc`` [m]; infinite for a run that ends before the oracle's."""
    ref = reference(sc)
    out = []
    for s in (sc, _bdf(sc)):
        r = simulate(s, record=True).signals
        out.append(ref.error(r["t"], r["gap1"], r["gap2"]))
    return out[0], out[1]


def _tableau(rows: dict[int, dict[int, float]], weights: dict[int, float], stages: int):
    A = np.zeros((stages, stages))
    for i, row in rows.items():
        for j, a in row.items():
            A[i - 1, j - 1] = a
    b = np.zeros(stages)
    for i, w in weights.items():
        b[i - 1] = w
    return A, b


def tsit5_tableau():
    """The kernel's own Tsit5 tableau (maglev.integrate), as (A, b)."""
    rows = {i: {j: getattr(I, f"A{i}{j}") for j in range(1, i)} for i in range(2, 7)}
    return _tableau(rows, {i: getattr(I, f"B{i}") for i in range(1, 7)}, 6)


def stability_function(A: np.ndarray, b: np.ndarray, z: complex) -> complex:
    """R(z) = 1 + z b^T (I - z A)^-1 1 of the Runge-Kutta method (A, b)."""
    n = len(b)
    return 1.0 + z * b @ np.linalg.solve(np.eye(n) - z * A, np.ones(n))


def real_stability_interval(A: np.ndarray, b: np.ndarray, step: float = 1e-4, top: float = 20.0) -> float:
    """The largest r with |R(-x)| <= 1 on [0, r], to ``step``."""
    for x in np.arange(step, top, step):
        if abs(stability_function(A, b, -x)) > 1.0 + 1e-12:
            return float(x - step)
    return math.inf


def _points(space_name: str, n: int, seed: int = 11):
    """``n`` uniformly drawn points of a verify space, at the space's own horizon."""
    sp = SPACES[space_name].with_controller("adaptive")
    U = np.random.default_rng(seed).random((n, sp.ndim))
    return [_point_scenario(sp, u, None) for u in U]


def _space(space_name: str, n: int) -> dict[str, Any]:
    scs = _points(space_name, n)
    out: dict[str, Any] = {"points": n}
    for label, scale, method in (("tsit5", 1.0, "tsit5"), ("tsit5_loose100", 100.0, "tsit5")):
        ms = simulate_batch([s.with_tolerance_scale(scale).with_updates({"solver.method": method}) for s in scs],
                            n_threads=1)
        out[f"{label}_steps"] = int(sum(m.get("steps", 0) for m in ms))
    ms = simulate_batch(scs, n_threads=1)
    ok = [i for i, m in enumerate(ms) if m["status"] == "ok"]
    out["kernel_ok_runs"] = len(ok)
    out["kernel_evaluations"] = int(sum(ms[i]["rhs_evaluations"] for i in ok))
    kt = lt = 0.0
    lev = 0
    compared = 0
    kev = 0
    for i in ok:
        sc = scs[i]
        try:
            run = _lsoda_runner(sc, sc.solver.rtol)
        except ImportError:  # numbalsoda (the [peers] extra) is not installed
            out["numbalsoda"] = "not installed"
            return out
        try:
            run()  # the compiled loop's first call
            t = time.perf_counter()
            res = run()
            lt += time.perf_counter() - t
        except Exception:  # noqa: BLE001 - a point LSODA cannot integrate is left out of the comparison
            continue
        t = time.perf_counter()
        m = simulate_batch([sc], n_threads=1)[0]
        kt += time.perf_counter() - t
        kev += m["rhs_evaluations"]
        lev += res[3]
        compared += 1
    out.update(compared_with_numbalsoda=compared, kernel_evaluations_compared=int(kev),
               numbalsoda_evaluations=int(lev), kernel_s=kt, numbalsoda_s=lt)
    # the kernel's BDF against the default method, every point
    auto_s, ma = _timed(scs)
    bdf_s, mb = _timed([_bdf(s) for s in scs])
    out.update(auto_s=auto_s, bdf_s=bdf_s, bdf_rtol_factor=BDF_RTOL_FACTOR, timed_passes=TIMED_PASSES,
               auto_evaluations=int(sum(m["rhs_evaluations"] for m in ma)),
               bdf_evaluations=int(sum(m["rhs_evaluations"] for m in mb)),
               bdf_status_differs=int(sum(a["status"] != b["status"] for a, b in zip(ma, mb))))
    if space_name == "theorem":
        ea, eb = zip(*(_gap_errors(s) for s in scs[:ORACLE_POINTS]))
        out.update(oracle_points=ORACLE_POINTS, oracle_auto_max_m=float(np.max(ea)),
                   oracle_auto_median_m=float(np.median(ea)), oracle_bdf_max_m=float(np.max(eb)),
                   oracle_bdf_median_m=float(np.median(eb)))
    return out


def longer_looks(n: int) -> list[dict[str, Any]]:
    """The default method and the kernel's BDF on ``n`` theorem-space points at the asymptotic
    rule's longer horizons (EXTENDED_FACTOR and LONG_FACTOR times the space's), where the deep
    profile re-runs its slow samples: seconds (one thread) and statuses that differ."""
    out = []
    for factor in (EXTENDED_FACTOR, LONG_FACTOR):
        scs = [s.with_updates({"solver.t_end": s.solver.t_end * factor}) for s in _points("theorem", n, seed=5)]
        auto_s, ma = _timed(scs)
        bdf_s, mb = _timed([_bdf(s) for s in scs])
        out.append({"factor": factor, "points": n, "auto_s": auto_s, "bdf_s": bdf_s, "timed_passes": TIMED_PASSES,
                    "bdf_status_differs": int(sum(a["status"] != b["status"] for a, b in zip(ma, mb)))})
    return out


def deep_floor(spaces: dict[str, dict[str, Any]], cores: int) -> dict[str, Any] | None:
    """The deep profile's Monte Carlo stages at numbalsoda LSODA's measured time per run (and at
    the kernel's BDF's), over ``cores``: the spaces measured only (global's 1-s runs are cheap)."""
    samples = PROFILES["deep"].mc
    lsoda = bdf = 0.0
    for name, sp in spaces.items():
        if not sp.get("compared_with_numbalsoda") or name not in samples:
            return None
        lsoda += samples[name] * sp["numbalsoda_s"] / sp["compared_with_numbalsoda"]
        bdf += samples[name] * sp["bdf_s"] / sp["points"]
    return {"cores": cores, "samples": {k: samples[k] for k in spaces},
            "lsoda_s": lsoda / cores, "kernel_bdf_s": bdf / cores}


def bench_levers(quick: bool) -> dict[str, Any]:
    A, b = tsit5_tableau()
    At, bt = _tableau(VERN7_A, VERN7_B, 10)
    r_tsit5, r_vern7 = real_stability_interval(A, b), real_stability_interval(At, bt)
    doc: dict[str, Any] = {
        "tsit5_real_stability_interval": r_tsit5,
        "vern7_real_stability_interval": r_vern7,
        "tsit5_interval_per_evaluation": r_tsit5 / TSIT5_EVALUATIONS_PER_STEP,
        "vern7_interval_per_evaluation": r_vern7 / VERN7_EVALUATIONS_PER_STEP,
        "spaces": {name: _space(name, 8 if quick else 32) for name in SPACES_MEASURED},
    }
    doc["longer_looks"] = longer_looks(4 if quick else 8)
    doc["deep_profile"] = committed_deep_run()
    doc["deep_floor"] = deep_floor(doc["spaces"], os.cpu_count() or 1)
    return doc


def committed_deep_run(root: Path | None = None) -> dict[str, Any] | None:
    """The committed deep profile's own record of its cost (results/verify/deep/claims.json of
    the source checkout): the bench cannot afford to run it, so it reports the run's own wall
    time with its commit, date and load, or None where there is none."""
    root = source_checkout() if root is None else root
    path = None if root is None else Path(root) / "results" / "verify" / "deep" / "claims.json"
    if path is None or not path.is_file():
        return None
    d = json.loads(path.read_text())
    deep = d["run"].get("deep") or {}
    prov = d.get("provenance") or {}
    return {"wall_s": d["run"]["seconds"], "simulations": d["run"]["simulations"],
            "git_commit": prov.get("git_commit"), "date": prov.get("date"),
            "load_average_at_start": deep.get("load_average_at_start"),
            "load_average_at_end": deep.get("load_average_at_end")}
