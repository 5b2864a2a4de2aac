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
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from maglev import integrate as I
from maglev.output import source_checkout
from maglev.simulate import simulate_batch

from ..deep import _point_scenario
from ..space import SPACES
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
    return out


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
    doc["deep_profile"] = committed_deep_run()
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
