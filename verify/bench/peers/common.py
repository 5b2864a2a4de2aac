"""What every peer of the bench shares: the tolerance ladder, the tight oracle each is judged
against, and the common form of a peer's result.

* **accuracy**: the largest difference of either gap from a tight oracle (scipy DOP853, rtol
  1e-13, atol 1e-4 x the kernel's, on the kernel's own vector field; :func:`reference`) on the
  1-ms grid over the whole horizon;
* **setting**: from the ladder :data:`RTOL_LADDER`, the loosest rung whose accuracy is <=
  :data:`TARGET_GAP_ERROR_M` (:func:`walk_ladder`);
* **time**: the median wall time at that setting, after a warm-up call (:func:`timed_peer`).
"""

from __future__ import annotations

import json
import math
import time
import traceback
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping

import numpy as np

from maglev import layout as L
from maglev.experiments import experiment, hold_scenario
from maglev.integrate import NMAX
from maglev.oracle import oracle
from maglev.params import Scenario
from maglev.simulate import kernel, pack

from ..harness import median_time

__all__ = ["RTOL_LADDER", "TARGET_GAP_ERROR_M", "ORACLE_METHOD", "ORACLE_RTOL", "ORACLE_ATOL_FACTOR",
           "ORACLE_CHECK_RTOL", "INSTALL_HINT", "Reference", "reference", "default_scenarios", "batch_scenarios",
           "breakpoints", "gaps_of", "atol_vector", "atol_scale", "peer_setting", "walk_ladder", "peer_result",
           "unavailable", "failed_result", "timed_peer", "scenario_key", "recording_grid"]

RTOL_LADDER = (1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12)
#: Accuracy every peer's setting must meet: max |gap - oracle gap| on the 1-ms grid [m].
TARGET_GAP_ERROR_M = 1e-9
#: The oracle the peers are measured against.
ORACLE_METHOD, ORACLE_RTOL, ORACLE_ATOL_FACTOR = "DOP853", 1e-13, 1e-4
#: Its self-check: the same oracle one decade looser (their difference estimates its own error).
ORACLE_CHECK_RTOL = 1e-12

INSTALL_HINT = "pip install -e '.[peers]'"
_INSTALL = {
    "numbalsoda": f"numbalsoda is not installed: {INSTALL_HINT} (numbalsoda builds from source "
                  "and needs a Fortran compiler, Debian: apt-get install gfortran)",
    "jax": f"jax/diffrax are not installed: {INSTALL_HINT}",
    "diffrax": f"jax/diffrax are not installed: {INSTALL_HINT}",
}


def scenario_key(sc: Scenario) -> str:
    return json.dumps(sc.to_dict(), sort_keys=True, default=str)


def recording_grid(sc: Scenario) -> np.ndarray:
    """The recording grid k * record_dt, k = 0 .. t_end / record_dt (as the kernel records)."""
    dt = sc.solver.record_dt
    m = int(math.floor(sc.solver.t_end / dt + 1e-9)) + 1
    return np.arange(m) * dt


def atol_scale(sc: Scenario, rtol: float) -> float:
    return rtol / sc.solver.rtol


def atol_vector(sc: Scenario, rtol: float) -> np.ndarray:
    """Per-state atol at ``rtol``: the scenario's own (as the kernel packs it) scaled by
    rtol / solver.rtol."""
    pk = pack(sc)
    n = pk.plant.n_states + pk.law.n_states
    return np.asarray(pk.P[0]["atol"][:n], dtype=float) * atol_scale(sc, rtol)


def peer_setting(sc: Scenario, rtol: float, **extra) -> dict[str, Any]:
    pk = pack(sc)
    names = list(pk.plant.states) + pk.law.state_names()
    atol = atol_vector(sc, rtol)
    return {"rtol": rtol, "atol": {nm: float(a) for nm, a in zip(names, atol)}, **extra}


@dataclass
class Reference:
    """The oracle's gaps on the 1-ms grid, and how much the oracle itself can be trusted."""

    t: np.ndarray
    gap1: np.ndarray
    gap2: np.ndarray
    seconds: float
    self_check_m: float
    status: str

    def error(self, t: np.ndarray, gap1: np.ndarray, gap2: np.ndarray) -> float:
        """max |gap - oracle gap| of a peer's gaps at the grid times ``t`` (every grid time must
        be present; missing ones make the error infinite)."""
        t = np.asarray(t, dtype=float)
        idx = np.searchsorted(t, self.t)
        idx = np.minimum(idx, len(t) - 1)
        if len(t) == 0 or not np.all(np.abs(t[idx] - self.t) <= 1e-12 * np.maximum(1.0, self.t)):
            return math.inf
        d1 = np.abs(np.asarray(gap1)[idx] - self.gap1)
        d2 = np.abs(np.asarray(gap2)[idx] - self.gap2)
        e = float(max(np.max(d1), np.max(d2)))
        return e if math.isfinite(e) else math.inf

    def summary(self) -> dict[str, Any]:
        return {"method": ORACLE_METHOD, "rtol": ORACLE_RTOL, "atol_factor": ORACLE_ATOL_FACTOR,
                "grid_points": int(len(self.t)), "status": self.status, "seconds": self.seconds,
                "self_check_m": self.self_check_m,
                "self_check": f"max gap difference to the same oracle at rtol {ORACLE_CHECK_RTOL:g}"}


_REFERENCES: dict[str, Reference] = {}


def reference(sc: Scenario) -> Reference:
    """The tight oracle of ``sc`` on the 1-ms grid (cached per scenario)."""
    k = scenario_key(sc)
    ref = _REFERENCES.get(k)
    if ref is not None:
        return ref
    grid = recording_grid(sc)
    t0 = time.perf_counter()
    res = oracle(sc, grid, method=ORACLE_METHOD, rtol=ORACLE_RTOL, atol_factor=ORACLE_ATOL_FACTOR)
    seconds = time.perf_counter() - t0
    g1, g2 = res.gaps(sc)
    chk = oracle(sc, grid, method=ORACLE_METHOD, rtol=ORACLE_CHECK_RTOL, atol_factor=ORACLE_ATOL_FACTOR)
    c1, c2 = chk.gaps(sc)
    m = min(len(g1), len(c1))
    self_check = float(max(np.max(np.abs(g1[:m] - c1[:m])), np.max(np.abs(g2[:m] - c2[:m])))) if m else math.inf
    ref = Reference(np.asarray(res.t), g1, g2, seconds, self_check, res.status)
    _REFERENCES[k] = ref
    return ref


def gaps_of(sc: Scenario, t: np.ndarray, z1: np.ndarray, z2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """z_j - z_gj at the times t (the kernel's track)."""
    pk = pack(sc)
    if int(pk.P[0]["track_on"]) == 0:
        return np.asarray(z1, dtype=float).copy(), np.asarray(z2, dtype=float).copy()
    k = kernel(sc)
    w = np.zeros(L.NW)
    k.prepare(pk.P, pk.L, w, np.zeros(L.NMS), np.zeros(NMAX))
    g1 = np.empty(len(t))
    g2 = np.empty(len(t))
    for i, ti in enumerate(t):
        zg1, _, zg2, _ = k.track_at(pk.P, w, float(ti))
        g1[i], g2[i] = z1[i] - zg1, z2[i] - zg2
    return g1, g2


def walk_ladder(accuracy: Callable[[float], float], ladder: Iterable[float]) -> tuple[float, float, list[dict]]:
    """Walk the ladder loosest first: the first rung whose error meets the target (or the
    tightest), its error, and every rung tried."""
    tried = []
    chosen, err_chosen = None, math.inf
    for rtol in ladder:
        try:
            err = float(accuracy(rtol))
            note = None
        except Exception as exc:  # noqa: BLE001 - a rung that fails is reported, not raised
            err, note = math.inf, f"{type(exc).__name__}: {exc}"
        row = {"rtol": rtol, "max_gap_error_m": err}
        if note:
            row["note"] = note
        tried.append(row)
        chosen, err_chosen = rtol, err
        if err <= TARGET_GAP_ERROR_M:
            break
    return chosen, err_chosen, tried


def peer_result(peer: str, sc_name: str, **fields) -> dict[str, Any]:
    out = {"peer": peer, "scenario": sc_name, "available": True, "note": "", "setting": None,
           "time_s": math.nan, "max_gap_error_m": math.nan, "meets_target": False,
           "target_gap_error_m": TARGET_GAP_ERROR_M}
    out.update(fields)
    return out


def unavailable(peer: str, sc_name: str, module: str) -> dict[str, Any]:
    return peer_result(peer, sc_name, available=False, note=_INSTALL.get(module, f"{module} is not installed: {INSTALL_HINT}"))


def failed_result(peer: str, sc_name: str, exc: BaseException, **fields) -> dict[str, Any]:
    tb = traceback.format_exception_only(type(exc), exc)[-1].strip()
    return peer_result(peer, sc_name, note=f"failed: {tb}", error=tb, **fields)


def timed_peer(peer: str, sc: Scenario, name: str, accuracy: Callable[[float], float],
                runner: Callable[[float], Callable[[], Any]], repeats: int, ladder: Iterable[float],
                setting_extra: Mapping[str, Any] | None = None, stats: Callable[[float], dict] | None = None,
                **fields) -> dict[str, Any]:
    """The common pattern: ladder on accuracy, then the median time at the chosen rung of
    ``runner(rtol)()`` (``runner`` does the setup that is not timed: packing, lookups)."""
    rtol, err, tried = walk_ladder(accuracy, ladder)
    if rtol is None:
        return peer_result(peer, name, note="empty tolerance ladder", **fields)
    run = runner(rtol)
    run()  # warm (compilation, caches) before timing
    t_med, times = median_time(run, repeats)
    meets = err <= TARGET_GAP_ERROR_M
    note = "" if meets else (f"no rung of the ladder (down to rtol {rtol:g}) meets "
                             f"{TARGET_GAP_ERROR_M:g} m; timed at the tightest")
    out = peer_result(peer, name, setting=peer_setting(sc, rtol, **(setting_extra or {})), time_s=t_med,
                  times_s=times, max_gap_error_m=err, meets_target=meets, note=note, ladder=tried,
                  ms_per_simulated_second=1e3 * t_med / sc.solver.t_end, **fields)
    out["_run"] = run  # for the interleaved timing of compare_single (not part of the report)
    if stats is not None:
        try:
            out["solver_stats"] = stats(rtol)
        except Exception as exc:  # noqa: BLE001
            out["solver_stats"] = {"error": str(exc)}
    return out


def default_scenarios() -> dict[str, Scenario]:
    """The comparison's scenarios: Experiment 1 case 2 and the held-at-12-mm benchmark."""
    return {"experiment1_case2": experiment(1, 2), "hold": hold_scenario()}


def breakpoints(sc: Scenario) -> list[float]:
    """The kernel's breakpoints in (0, t_end)."""
    k = kernel(sc)
    pk = pack(sc)
    t_end = sc.solver.t_end
    out, t = [], 0.0
    while True:
        b = float(k.next_breakpoint(pk.P, t))
        if not b > t or b >= t_end:
            return out
        out.append(b)
        t = b


def batch_scenarios(n: int, t_end: float, base: Scenario | None = None) -> list[Scenario]:
    """Experiment 1 case 2 over ``t_end`` with varpi_1 in [0.3, 1.0] (n values)."""
    base = (base or experiment(1, 2)).with_updates({"solver.t_end": t_end})
    return [base.with_updates({"fault_left.degree": float(d)}) for d in np.linspace(0.3, 1.0, n)]
