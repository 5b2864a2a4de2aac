"""Every peer side by side (:mod:`verify.bench.peers`): one run per peer and scenario
(:func:`compare_single`), and batch rates (:func:`compare_batch`), as JSON-ready dicts.
"""

from __future__ import annotations

import math
import os
import statistics
import time
from importlib.metadata import version
from typing import Any, Callable, Iterable, Mapping

from maglev.experiments import experiment
from maglev.output import provenance, to_jsonable
from maglev.params import Scenario

from ..harness import machine_load, median_time
from .common import (
    RTOL_LADDER,
    TARGET_GAP_ERROR_M,
    batch_scenarios,
    breakpoints,
    default_scenarios,
    reference,
    unavailable,
    walk_ladder,
)
from .diffrax_jax import diffrax_batch, diffrax_error, jax_with_float64, peer_diffrax
from .kernel import kernel_batch, kernel_error, peer_kernel
from .numbalsoda_lsoda import numbalsoda_batch, numbalsoda_error, peer_numbalsoda
from .scipy_ivp import peer_scipy

__all__ = ["compare_single", "compare_batch", "INTERLEAVED_ROUNDS", "INTERLEAVED_BLOCK"]


def _named(scenarios) -> dict[str, Scenario]:
    if scenarios is None:
        return default_scenarios()
    if isinstance(scenarios, Scenario):
        return {"scenario": scenarios}
    if isinstance(scenarios, Mapping):
        return dict(scenarios)
    return {f"scenario{i}": s for i, s in enumerate(scenarios)}


def _versions() -> dict[str, str | None]:
    out = {}
    for mod in ("numpy", "scipy", "numba", "numbalsoda", "jax", "jaxlib", "diffrax"):
        try:
            out[mod] = version(mod)
        except Exception:  # noqa: BLE001
            out[mod] = None
    return out


def _with_load(fn: Callable[[], dict]) -> dict:
    before = machine_load()
    out = fn()
    out["load_avg_before"] = before
    out["load_avg_after"] = machine_load()
    return out


#: The single-run ratios against numbalsoda are medians over this many rounds; a round times
#: the kernel (simulate, compiled run, integration alone) and numbalsoda in turn, each the
#: median of INTERLEAVED_BLOCK calls at its chosen setting (the first call of a block warms the
#: caches the one before it used). Timed in one block per peer, one after the other, a slow
#: minute of the shared machine fell on one peer and moved the ratio by half: numbalsoda /
#: kernel on the hold read 0.36, 0.47 and 0.67 in three runs of the same code. scipy is timed
#: in its own block: one call allocates enough to trigger the garbage collector in the next
#: peer's call (interleaved call by call, the kernel's simulate() read 0.64 ms for 0.17).
INTERLEAVED_ROUNDS = 15
INTERLEAVED_BLOCK = 5


def _interleaved(peers: list[dict[str, Any]], rounds: int, block: int = INTERLEAVED_BLOCK) -> dict[str, Any] | None:
    """The kernel's three figures and numbalsoda in turn, ``rounds`` times, each the median of
    ``block`` calls; the medians of each one's times and of the ratios round by round."""
    by = {p["peer"]: p for p in peers if p.get("_run") is not None}
    kern = next((p for name, p in by.items() if name.startswith("maglev-ftc")), None)
    if kern is None:
        return None
    fns: dict[str, Callable[[], Any]] = {"kernel": kern["_run"], "kernel_run_only": kern["_run_only"],
                                         "kernel_integration_only": kern["_integration_only"]}
    for name, p in by.items():
        if name.startswith("numbalsoda"):
            fns[name] = p["_run"]
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(max(1, rounds)):
        for k, fn in fns.items():
            times[k].append(median_time(fn, block)[0])
    ratios = {}
    for name in fns:
        if name.startswith("kernel"):
            continue
        for base in ("kernel", "kernel_run_only", "kernel_integration_only"):
            r = sorted(a / b for a, b in zip(times[name], times[base]))
            ratios[f"{name} / {base}"] = {"median": statistics.median(r), "min_max": [r[0], r[-1]]}
    return {"rounds": rounds, "block": block, "median_time_s": {k: statistics.median(v) for k, v in times.items()},
            "ratios": ratios}


def compare_single(scenarios=None, repeats: int = 7, ladder: Iterable[float] = RTOL_LADDER,
                   scipy_repeats: int | None = None, rounds: int = INTERLEAVED_ROUNDS) -> dict[str, Any]:
    """Every peer on every scenario (default :func:`default_scenarios`) in this process, as a
    JSON-ready dict. ``scipy_repeats`` (default min(repeats, 3)): scipy is slow. Besides each
    peer's own median, ``interleaved`` holds the kernel and numbalsoda timed in turn over
    ``rounds`` rounds (:func:`_interleaved`), and the ratios' medians over the rounds."""
    ladder = tuple(ladder)
    sr = min(repeats, 3) if scipy_repeats is None else scipy_repeats
    doc: dict[str, Any] = {"target_gap_error_m": TARGET_GAP_ERROR_M, "ladder_rtol": list(ladder),
                           "atol_rule": "each state's atol = the scenario's solver.atol.* x rtol / solver.rtol",
                           "repeats": repeats, "scipy_repeats": sr, "load_avg_start": machine_load(),
                           "versions": _versions(), "scenarios": []}
    for name, sc in _named(scenarios).items():
        t0 = time.perf_counter()
        try:
            ref = reference(sc).summary()
        except Exception as exc:  # noqa: BLE001
            ref = {"error": str(exc)}
        ref["wall_s_with_self_check"] = time.perf_counter() - t0
        peers = [
            _with_load(lambda: peer_kernel(sc, name, repeats, ladder)),
            _with_load(lambda: peer_numbalsoda(sc, name, repeats, ladder)),
            _with_load(lambda: peer_scipy(sc, "LSODA", name, sr, ladder)),
            _with_load(lambda: peer_scipy(sc, "DOP853", name, sr, ladder)),
            _with_load(lambda: peer_diffrax(sc, name, repeats, ladder)),
        ]
        inter = _interleaved(peers, rounds) if rounds > 0 else None
        for p in peers:
            for key in [k for k in p if k.startswith("_")]:
                del p[key]
        k_time = peers[0].get("time_s", math.nan)
        k_run = peers[0].get("time_s_run_only", math.nan)
        for p in peers:
            t = p.get("time_s", math.nan)
            ok = math.isfinite(t)
            p["time_vs_kernel"] = t / k_time if (ok and k_time and math.isfinite(k_time)) else math.nan
            p["time_vs_kernel_run_only"] = t / k_run if (ok and k_run and math.isfinite(k_run)) else math.nan
        doc["scenarios"].append({"name": name, "t_end_s": sc.solver.t_end, "breakpoints": breakpoints(sc),
                                 "reference": ref, "peers": peers, "interleaved": inter})
    doc["load_avg_end"] = machine_load()
    doc["provenance"] = provenance()
    return to_jsonable(doc)


def compare_batch(n: int = 1000, t_end: float = 15.0, repeats: int = 3,
                  ladder: Iterable[float] = RTOL_LADDER, threads: Iterable[int] | None = None) -> dict[str, Any]:
    """Batch rates side by side: n variants of Experiment 1 case 2 over ``t_end`` with
    varpi_1 in [0.3, 1.0]; the kernel's ``simulate_batch`` and numbalsoda's compiled loop on 1
    thread and on all cores, and diffrax under ``jax.vmap``. Each peer's setting is the loosest rung meeting the target on
    the paper's case (varpi_1 = 0.5 over the same horizon); its accuracy at that setting is
    re-measured on the batch's two extremes (varpi_1 = 0.3 and 1.0)."""
    ladder = tuple(ladder)
    scs = batch_scenarios(n, t_end)
    base = experiment(1, 2).with_updates({"solver.t_end": t_end})
    probes = [scs[0], scs[-1]] if n > 1 else [scs[0]]
    doc: dict[str, Any] = {"trajectories": n, "t_end_s": t_end, "fault_degrees": [0.3, 1.0],
                           "target_gap_error_m": TARGET_GAP_ERROR_M, "repeats": repeats,
                           "load_avg_start": machine_load(), "cores": os.cpu_count(),
                           "versions": _versions(), "peers": []}

    def spot(err_fn, rtol):
        try:
            return max(err_fn(s, rtol) for s in probes)
        except Exception as exc:  # noqa: BLE001
            return f"failed: {exc}"

    def kernel_part():
        rtol, err, tried = walk_ladder(lambda r: kernel_error(base, r), ladder)
        out = kernel_batch(scs, rtol, threads, repeats)
        out.update({"setting_from": {"rtol": rtol, "max_gap_error_m": err, "ladder": tried},
                    "max_gap_error_m_extremes": spot(kernel_error, rtol)})
        return out

    def diffrax_part():
        try:
            jax_with_float64()
            import diffrax  # noqa: F401
        except ImportError as exc:
            return unavailable("diffrax Tsit5 vmap batch", "", "diffrax" if "diffrax" in str(exc) else "jax")
        rtol, err, tried = walk_ladder(lambda r: diffrax_error(base, r), ladder)
        out = diffrax_batch(scs, rtol, repeats)
        out.update({"setting_from": {"rtol": rtol, "max_gap_error_m": err, "ladder": tried},
                    "max_gap_error_m_extremes": spot(diffrax_error, rtol)})
        return out

    def numbalsoda_part():
        try:
            import numbalsoda  # noqa: F401
        except ImportError:
            return unavailable("numbalsoda LSODA batch (compiled loop)", "", "numbalsoda")
        rtol, err, tried = walk_ladder(lambda r: numbalsoda_error(base, r), ladder)
        out = numbalsoda_batch(scs, rtol, threads, repeats)
        out.update({"setting_from": {"rtol": rtol, "max_gap_error_m": err, "ladder": tried},
                    "max_gap_error_m_extremes": spot(numbalsoda_error, rtol)})
        return out

    doc["peers"].append(_with_load(kernel_part))
    doc["peers"].append(_with_load(numbalsoda_part))
    doc["peers"].append(_with_load(diffrax_part))
    doc["load_avg_end"] = machine_load()
    doc["provenance"] = provenance()
    return to_jsonable(doc)
