"""``maglev-ftc bench``: speed and memory, as ratios against scipy measured in the same run.

The machines are shared and noisy, so every timing is the median of several repeats and the
headline figures are ratios. Nothing here is asserted in tests.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time
from typing import Any, Callable

import numpy as np

GOALS = {"speedup_vs_solve_ivp": 50.0, "max_gap_diff_m": 1e-7, "traj_seconds_per_s": 5000.0,
         "scaling_2_vs_1": 1.8, "peak_rss_mb": 500.0, "full_vs_design_cost": 3.0, "lmi_design_s": 2.0,
         "runner_vs_kernel": 0.8, "runner_scaling_2_vs_1": 1.8}


def _median_time(fn: Callable[[], Any], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bench_single(repeats: int = 7) -> dict[str, float]:
    """Experiment 1 with the fault at 5 s (15 s): kernel vs solve_ivp LSODA rtol 1e-9 atol 1e-12."""
    from .oracle import oracle_trajectory
    from .simulate import simulate
    from verify.paper import experiment

    sc = experiment(1, 2)
    res = simulate(sc)  # compiled (or loaded from cache) before timing
    t_kernel = _median_time(lambda: simulate(sc, record=False), repeats)
    t_scipy = _median_time(lambda: oracle_trajectory(sc, res.signals["t"], method="LSODA", rtol=1e-9, atol=1e-12),
                           max(3, repeats // 2))
    ref = oracle_trajectory(sc, res.signals["t"], method="LSODA", rtol=1e-9, atol=1e-12)
    diff = max(float(np.max(np.abs(res.signals[k] - ref[k]))) for k in ("z1", "z2"))
    return {"kernel_s": t_kernel, "solve_ivp_s": t_scipy, "speedup_vs_solve_ivp": t_scipy / t_kernel,
            "max_gap_diff_m": diff, "kernel_ms_per_traj_second": 1e3 * t_kernel / sc.solver.t_end}


def _batch(n: int, t_end: float, threads: int, updates: dict | None = None, repeats: int = 3) -> float:
    """Median wall time of an n-trajectory metrics-only batch of Experiment 1 case 2 variants."""
    from .simulate import pack, simulate_batch
    from verify.paper import experiment

    base = experiment(1, 2).with_updates({"solver.t_end": t_end, **(updates or {})})
    degrees = np.linspace(0.3, 1.0, n)
    params = pack([base.with_updates({"fault_left.degree": float(d)}) for d in degrees])
    simulate_batch(params[:2], n_threads=threads)
    return _median_time(lambda: simulate_batch(params, n_threads=threads), repeats)


def bench_batch(n: int = 2000, t_end: float = 15.0) -> dict[str, float]:
    import numba

    cores = numba.config.NUMBA_NUM_THREADS
    t_all = _batch(n, t_end, cores)
    t_one = _batch(n, t_end, 1)
    return {"trajectories": n, "t_end_s": t_end, "threads": cores,
            "traj_seconds_per_s": n * t_end / t_all, "traj_seconds_per_s_1_thread": n * t_end / t_one,
            "scaling_2_vs_1": t_one / t_all}


def bench_models(n: int = 200, t_end: float = 15.0) -> dict[str, float]:
    """Cost per trajectory-second of the full model and of sampled-data control, vs the design model."""
    design = _batch(n, t_end, 1) / (n * t_end)
    full = _batch(n, t_end, 1, {"model.plant": "full"}) / (n * t_end)
    sampled = _batch(n, t_end, 1, {"control.rate_hz": 10000.0}) / (n * t_end)
    return {"design_ms_per_traj_second": 1e3 * design, "full_ms_per_traj_second": 1e3 * full,
            "sampled_10khz_ms_per_traj_second": 1e3 * sampled, "full_vs_design_cost": full / design,
            "sampled_vs_design_cost": sampled / design}


_RSS_CHILD = """
import resource, sys
import numpy as np
from maglev.simulate import pack, simulate_batch
from verify.paper import experiment
n = int(sys.argv[1])
base = experiment(1, 2).with_updates({"reference.t_command": 0.1, "fault_left.time": 0.6, "solver.t_end": 1.0})
params = pack([base.with_updates({"fault_left.degree": float(d)}) for d in np.linspace(0.3, 1.0, n)])
out = simulate_batch(params)
assert len(out) == n
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)
"""


def bench_memory(n: int = 10000) -> dict[str, float]:
    """Peak RSS of a fresh process running an n-trajectory metrics-only batch (memory does not
    depend on the horizon when only metrics are kept, so each trajectory is Experiment 1 case 2
    compressed into 1 s: command at 0.1 s, fault at 0.6 s)."""
    res = subprocess.run([sys.executable, "-c", _RSS_CHILD, str(n)], capture_output=True, text=True, check=True)
    return {"trajectories": n, "peak_rss_mb": float(res.stdout.strip().splitlines()[-1])}


def bench_lmi(repeats: int = 3) -> dict[str, float] | None:
    try:
        import lmi
    except ImportError:
        return None
    fn = getattr(lmi, "design_and_certify", None)
    if fn is None:
        return None
    fn()
    return {"lmi_design_s": _median_time(fn, repeats)}


def bench_runner() -> dict[str, float] | None:
    try:
        from studies import runner
    except ImportError:
        return None
    fn = getattr(runner, "benchmark", None)
    return None if fn is None else fn(n_samples=2000, t_end=15.0)


def run_all(quick: bool = False) -> dict[str, Any]:
    from . import output

    n = 600 if quick else 2000
    doc: dict[str, Any] = {
        "single": bench_single(3 if quick else 7),
        "batch": bench_batch(n=n),
        "models": bench_models(n=60 if quick else 200),
        "peak_rss_mb": bench_memory()["peak_rss_mb"],
    }
    lmi_res = bench_lmi()
    if lmi_res:
        doc["lmi"] = lmi_res
    runner_res = bench_runner()
    if runner_res:
        doc["runner"] = runner_res
    doc["goals"] = GOALS
    doc["provenance"] = output.provenance()
    return doc


def _print_table(doc: dict[str, Any]) -> None:
    s, b, m = doc["single"], doc["batch"], doc["models"]
    rows = [
        ("single 15-s run, kernel", f"{1e3 * s['kernel_s']:.2f} ms", ""),
        ("single 15-s run, solve_ivp LSODA 1e-9", f"{1e3 * s['solve_ivp_s']:.1f} ms", ""),
        ("speedup vs solve_ivp", f"{s['speedup_vs_solve_ivp']:.1f}x", f">= {GOALS['speedup_vs_solve_ivp']:g}x"),
        ("max gap difference", f"{s['max_gap_diff_m']:.2e} m", f"<= {GOALS['max_gap_diff_m']:g} m"),
        (f"batch throughput ({b['threads']} threads)", f"{b['traj_seconds_per_s']:.0f} traj-s/s",
         f">= {GOALS['traj_seconds_per_s']:g}"),
        ("batch scaling all / 1 thread", f"{b['scaling_2_vs_1']:.2f}", f">= {GOALS['scaling_2_vs_1']:g}"),
        ("peak RSS, 10 000-trajectory batch", f"{doc['peak_rss_mb']:.0f} MB", f"<= {GOALS['peak_rss_mb']:g} MB"),
        ("full model cost / design model", f"{m['full_vs_design_cost']:.2f}x", f"<= {GOALS['full_vs_design_cost']:g}x"),
        ("10-kHz sampled cost / design model", f"{m['sampled_vs_design_cost']:.2f}x", ""),
    ]
    if "lmi" in doc:
        rows.append(("LMI design + certificate", f"{doc['lmi']['lmi_design_s']:.2f} s", f"<= {GOALS['lmi_design_s']:g} s"))
    if "runner" in doc:
        r = doc["runner"]
        for key, val in r.items():
            if isinstance(val, (int, float)):
                rows.append((f"runner: {key}", f"{val:.3g}", ""))
    for label, value, goal in rows:
        print(f"{label:42s} {value:>18s}   {goal}")


def _cmd_bench(args) -> int:
    from . import output

    doc = run_all(quick=args.quick)
    if args.out:
        output.write_json(args.out, doc)
    if args.json:
        print(json.dumps(output.to_jsonable(doc), indent=2))
    else:
        _print_table(doc)
    return 0


def register(sub) -> None:
    p = sub.add_parser("bench", help="speed and memory against scipy, measured in the same run")
    p.add_argument("--json", action="store_true")
    p.add_argument("--quick", action="store_true", help="fewer repeats and smaller batches")
    p.add_argument("--out", metavar="FILE", help="also write the JSON here")
    p.set_defaults(func=_cmd_bench)
