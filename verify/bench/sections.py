"""The sections of ``maglev-ftc bench``, each a function of ``quick`` returning its figures, and
:func:`run_all`, which runs the selected ones in order (:data:`verify.bench.goals.SECTIONS`).

What each section measures is listed in :mod:`verify.bench`; the peers' comparison is
:mod:`verify.bench.peers`, and the cost measurements that need more than a few lines have their
own modules here (:mod:`~verify.bench.runner`, :mod:`~verify.bench.stl`,
:mod:`~verify.bench.testing_overhead`).
"""

from __future__ import annotations

import math
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from lmi.design import design_and_certify
from maglev.experiments import experiment, hold_scenario
from maglev.laws import adaptive
from maglev.output import atomic_write_text, provenance, to_jsonable
from maglev.simulate import simulate, simulate_batch

from .. import agreement as A
from ..space import FULL, GLOBAL, THEOREM
from . import levers, runner, stl, testing_overhead
from .goals import GOALS, SECTIONS
from .harness import host_speed, load_average, median_time, median_times_interleaved
from .peers import compare
from .peers.common import batch_scenarios
from .peers.kernel import kernel_batch
from .report import headline

__all__ = ["run_all", "SECTIONS"]


_FIRST_RUN = ("import time; t0 = time.perf_counter(); from maglev import Scenario, simulate; "
              "r = simulate(Scenario().with_updates({{'solver.t_end': 3.0{extra}}}), record=False); "
              "print(time.perf_counter() - t0, r.status)")

_BENCH_LAW = """\
from dataclasses import dataclass
from maglev.registry import Law, law_function
from maglev.sections import Section, param

@dataclass(frozen=True)
class P(Section):
    SECTION = "benchpd"
    kp: float = param({kp}, "A/m", "proportional gain", ("range", 0.0, 1e7))
    kd: float = param(300.0, "A s/m", "derivative gain", ("range", 0.0, 1e7))

@law_function
def control(t, meas, ref, lp, xs, dxs, out):
    for j in range(2):
        e = meas[2 * j] - ref[0]
        out[j] = 22.2 * meas[4 + j] / 0.012 + lp.kp * e + lp.kd * (meas[2 * j + 1] - ref[1])

LAW = Law(name="benchpd", params=P, control=control)
"""


def _fresh_process(code: str, env: dict[str, str]) -> tuple[float, str, str]:
    """Wall time of ``python -c code`` in a fresh process, its stdout and stderr."""
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=3600)
    wall = time.perf_counter() - t0
    if res.returncode != 0:
        raise RuntimeError(f"bench compile: the child failed: {res.stderr.strip().splitlines()[-1:]}")
    return wall, res.stdout, res.stderr


def _compile_lines(stderr: str) -> list[str]:
    """The compiles a child said it did (only those that took longer than a notice's delay)."""
    return [ln for ln in stderr.splitlines() if ln.startswith("maglev-ftc: compiled")]


def bench_compile(quick: bool) -> dict[str, Any]:
    root = Path(tempfile.mkdtemp(prefix="maglev-bench-cache-"))
    env = {**os.environ, "MAGLEV_FTC_CACHE_DIR": str(root)}
    env.pop("NUMBA_CACHE_DIR", None)  # numba caches beside the generated modules, in root
    load0 = load_average()
    cold, _, err = _fresh_process(_FIRST_RUN.format(extra=""), env)
    warm, _, _ = _fresh_process(_FIRST_RUN.format(extra=""), env)
    law = root / "bench_law.py"
    spec = f"{law}:LAW"
    atomic_write_text(law, _BENCH_LAW.format(kp=2000.0))
    first_law, _, err_law = _fresh_process(_FIRST_RUN.format(extra=f", 'controller': {spec!r}"), env)
    atomic_write_text(law, _BENCH_LAW.format(kp=2500.0))  # an edit of one default value
    edited, _, err_edit = _fresh_process(_FIRST_RUN.format(extra=f", 'controller': {spec!r}"), env)
    again, _, _ = _fresh_process(_FIRST_RUN.format(extra=f", 'controller': {spec!r}"), env)
    out: dict[str, Any] = {
        "first_simulate_s": cold, "first_simulate_compiles": _compile_lines(err),
        "cached_simulate_s": warm,
        "new_law_first_run_s": first_law, "new_law_compiles": _compile_lines(err_law),
        "edited_law_first_run_s": edited, "edited_law_compiles": _compile_lines(err_edit),
        "law_cached_run_s": again,
        "note": "each a fresh Python process (import included); first_simulate: empty caches (a fresh "
                "installation); the laws: the core cached, the law's unit compiled",
        "load_avg_before": load0, "load_avg": load_average()}
    if not quick:
        # empty caches first (a cache directory of its own: every compile included), then the
        # same command again on what it left (warm caches)
        with tempfile.TemporaryDirectory(prefix="maglev-bench-verify-") as tmp:
            venv = {**env, "MAGLEV_FTC_CACHE_DIR": str(Path(tmp) / "cache")}
            for key, exit_key in (("verify_quick_cold_s", "verify_quick_cold_exit"),
                                  ("verify_quick_s", "verify_quick_exit")):
                t0 = time.perf_counter()
                res = subprocess.run([sys.executable, "-m", "maglev.cli", "-q", "verify", "--out", str(Path(tmp) / key)],
                                     capture_output=True, text=True, timeout=3600, env=venv)
                out[key] = time.perf_counter() - t0
                out[exit_key] = res.returncode
        out["verify_note"] = ("maglev-ftc verify (quick profile), in a fresh process: first with an empty cache "
                              "directory (every compile included), then again with the caches that run left")
    return out


def bench_single(quick: bool) -> dict[str, Any]:
    doc = compare.compare_single(repeats=5 if quick else 9)
    for s in doc["scenarios"]:
        kern = next(p for p in s["peers"] if p["peer"].startswith("maglev-ftc"))
        nb = next((p for p in s["peers"] if p["peer"].startswith("numbalsoda") and p.get("time_s")), None)
        ivp = [p for p in s["peers"] if p["peer"].startswith("scipy") and p.get("time_s")]
        k = kern.get("time_s", math.nan)
        inter = (s.get("interleaved") or {}).get("ratios", {})

        def ratio(peer, base, blocks):
            """The median over the interleaved rounds where they ran, else the block medians'."""
            r = inter.get(f"{peer['peer']} / {base}") if peer else None
            return r["median"] if r else blocks

        s["ratios"] = {
            "numbalsoda_over_kernel": ratio(nb, "kernel", (nb["time_s"] / k) if nb else None),
            "numbalsoda_over_kernel_run_only": ratio(nb, "kernel_run_only",
                                                     (nb["time_s"] / kern["time_s_run_only"]) if nb else None),
            "numbalsoda_over_kernel_integration_only": ratio(
                nb, "kernel_integration_only", (nb["time_s"] / kern["time_s_integration_only"])
                if (nb and kern.get("time_s_integration_only")) else None),
            "fastest_solve_ivp_over_kernel": min(ratio(p, "kernel", p["time_s"] / k) for p in ivp) if ivp else None,
            "from_interleaved_rounds": bool(inter),
        }
    return doc


def bench_batch(quick: bool) -> dict[str, Any]:
    n = 300 if quick else 1000
    doc = compare.compare_batch(n=n, t_end=15.0, repeats=3)
    # ... and the kernel at the default tolerances, which is what every command uses
    scs = batch_scenarios(n, 15.0)
    doc["kernel_default_tolerances"] = kernel_batch(scs, rtol=None, repeats=3)
    return doc


_RSS_CHILD = """
import resource, sys
from maglev.experiments import experiment
from maglev.simulate import simulate_batch
import numpy as np
n = int(sys.argv[1])
base = experiment(1, 2).with_updates({"reference.t_command": 0.1, "reference.liftoff_duration": 0.3,
                                      "fault_left.time": 0.6, "solver.t_end": 1.0})
out = simulate_batch([base.with_updates({"fault_left.degree": float(d)}) for d in np.linspace(0.3, 1.0, n)])
assert len(out) == n and all(m["status"] == "ok" for m in out)
# VmHWM is this process image's own high-water mark. ru_maxrss is not: Linux carries the maximum
# of the image it replaced across exec, i.e. the parent's RSS at fork (672 MB measured inside the
# bench, with JAX loaded, for a batch that peaks at 234 MB).
try:
    with open("/proc/self/status") as fh:
        print(next(int(ln.split()[1]) for ln in fh if ln.startswith("VmHWM:")) / 1024.0)
except OSError:
    print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)
"""


def bench_memory(quick: bool) -> dict[str, Any]:
    """Peak RSS of a fresh process running an n-trajectory metrics-only batch (the kernel cached
    by the sections before). Memory does not grow with the horizon when only metrics are kept,
    so each trajectory is Experiment 1 case 2 compressed into 1 s (command at 0.1 s, fault at
    0.6 s)."""
    n = 10000
    res = subprocess.run([sys.executable, "-c", _RSS_CHILD, str(n)], capture_output=True, text=True, timeout=1800)
    if res.returncode != 0:
        return {"trajectories": n, "error": res.stderr.strip().splitlines()[-1] if res.stderr else "failed"}
    return {"trajectories": n, "peak_rss_mb": float(res.stdout.strip().splitlines()[-1])}


def _rate(scs, repeats: int) -> tuple[float, dict[str, int]]:
    """Median seconds per simulated second of a batch on all cores, and its status counts."""
    out = simulate_batch(scs[:4])  # compiled / loaded before timing
    out = simulate_batch(scs)
    counts: dict[str, int] = {}
    for m in out:
        counts[m["status"]] = counts.get(m["status"], 0) + 1
    sim_s = sum(m["t_event"] for m in out if math.isfinite(m.get("t_event", math.nan)))
    t = median_time(lambda: simulate_batch(scs), repeats)[0]
    return t / max(sim_s, 1e-12), counts


def bench_transients(quick: bool) -> dict[str, Any]:
    n = 60 if quick else 200
    rows = {}
    hold = [hold_scenario().with_updates({"fault_left.degree": float(d)}) for d in np.linspace(0.3, 1.0, n)]
    cases = {
        "hold (design model, paper's gains)": hold,
        "global space (large initial errors, step targets)": [GLOBAL.scenario(u) for u in GLOBAL.sample(n, 1)],
        "theorem space (gains, masses, faults drawn)": [THEOREM.scenario(u) for u in THEOREM.sample(n, 2)],
        "full model eq (9), full-model space": [FULL.scenario(u) for u in FULL.sample(n, 3)],
        "Experiment 1 case 2, 10-kHz sampled control": [
            experiment(1, 2).with_updates({"control.rate_hz": 10000.0, "fault_left.degree": float(d)})
            for d in np.linspace(0.3, 1.0, max(4, n // 10))],
    }
    base = None
    for label, scs in cases.items():
        per_s, counts = _rate(scs, 3)
        rows[label] = {"trajectories": len(scs), "ms_per_trajectory_second": 1e3 * per_s, "statuses": counts}
        if base is None:
            base = per_s
        rows[label]["cost_vs_hold"] = per_s / base
    return {"rows": rows, "load_avg": load_average()}


def bench_agreement(quick: bool) -> dict[str, Any]:
    sample = {"per_space": 3 if quick else 10, "per_study": 1 if quick else 3,
              "realistic": 2 if quick else 6, "seed": 2026, "max_t_end_s": 0.5 if quick else 1.0}
    pts = A.points(n_space=sample["per_space"], n_study=sample["per_study"], n_realistic=sample["realistic"],
                   seed=sample["seed"], max_t_end=sample["max_t_end_s"])
    t0 = time.perf_counter()
    rows = A.run(pts)
    s = A.summarize(rows)
    s["wall_s"] = time.perf_counter() - t0
    s["sample"] = sample
    return s


def _external_copy(folder: Path) -> str:
    """The built-in adaptive law's module, copied into ``folder`` as a user's file (its own
    name and section prefix): a law registered from outside the package."""
    text = Path(adaptive.__file__).read_text()
    # every relative import made absolute (a file law is one file, imported outside the package:
    # listing them by name broke when the law's module moved an import to maglev.interface)
    text = re.sub(r"^(\s*)from \.\.(\w*) import", lambda m: f"{m[1]}from maglev{'.' + m[2] if m[2] else ''} import",
                  text, flags=re.M)
    text = (text.replace('SECTION = "gains"', 'SECTION = "extgains"')
            .replace('name="adaptive"', 'name="external-adaptive"')
            .replace("sc.gains.", 'sc.section("extgains").'))
    path = folder / "maglev_bench_external_law.py"
    path.write_text(text)
    return f"{path}:LAW"


def bench_external_law(quick: bool) -> dict[str, Any]:
    n = 100 if quick else 200
    folder = Path(tempfile.mkdtemp(prefix="maglev-bench-law-"))
    spec = _external_copy(folder)
    degrees = np.linspace(0.3, 1.0, n)
    built = [experiment(1, 2).with_updates({"fault_left.degree": float(d)}) for d in degrees]
    ext = [b.with_updates({"controller": spec}) for b in built]
    same = simulate(built[n // 2], record=False).flat, simulate(ext[n // 2], record=False).flat
    simulate_batch(built[:4])
    simulate_batch(ext[:4])
    # Rounds of one batch each, the order alternating, the ratio the median of the rounds': the
    # host switches every few seconds between two speeds about 2x apart (the host row), and 5
    # pairs of 600-trajectory batches, built-in first, read 0.84 in one bench and 0.94-1.10 in
    # four runs of this section alone right after it (pairs 0.70-1.34), for the same code.
    rounds = 9 if quick else 25
    timed = median_times_interleaved({"built": lambda: simulate_batch(built), "ext": lambda: simulate_batch(ext)},
                                     rounds, alternate=True)
    (tb_med, tb), (te_med, te) = timed["built"], timed["ext"]
    ratios = [b / e for b, e in zip(tb, te)]
    keys = ("t_event", "peak_error_pct_after_fault_1", "tail_error_m_1", "steps")
    q1, q3 = np.quantile(ratios, [0.25, 0.75])
    return {"trajectories": n, "rounds": rounds, "built_in_s": tb_med, "external_s": te_med,
            "throughput_ratio": statistics.median(ratios),
            "round_ratios_quartiles": [float(q1), float(q3)],
            "note": "built-in time / external time per round, one batch of each per round, the order alternating",
            "same_metrics": all(same[0][k] == same[1][k] for k in keys), "external_spec": "file.py:LAW (a copy of "
            "maglev/laws/adaptive.py with its own name and section)", "load_avg": load_average()}


def bench_testing(quick: bool) -> dict[str, Any]:
    return testing_overhead.measure_overhead(n_examples=25, t_end=20.0, repeats=3 if quick else 7)


def bench_runner(quick: bool) -> dict[str, Any]:
    return runner.benchmark(n_samples=600 if quick else 2000, t_end=15.0)


def bench_lmi(quick: bool) -> dict[str, Any]:
    design_and_certify()
    return {"design_and_certify_s": median_time(design_and_certify, 2 if quick else 3)[0]}


def bench_stl(quick: bool) -> dict[str, Any]:
    return stl.measure_monitor_cost(n=300 if quick else 1000, repeats=3 if quick else 5)


def bench_levers(quick: bool) -> dict[str, Any]:
    return levers.bench_levers(quick)


_RUNNERS = {"compile": bench_compile, "single": bench_single, "batch": bench_batch, "memory": bench_memory, "transients": bench_transients,
            "agreement": bench_agreement, "external-law": bench_external_law, "testing": bench_testing,
            "runner": bench_runner, "lmi": bench_lmi, "stl": bench_stl, "levers": bench_levers}


def run_all(quick: bool = False, only: list[str] | None = None, log: Callable[[str], None] | None = None) -> dict[str, Any]:
    doc: dict[str, Any] = {"quick": quick, "load_avg_start": load_average(), "cores": os.cpu_count(), "sections": {}}
    host = [host_speed()["ns_per_load"]]  # the host's speed before and after every section
    for name in only or SECTIONS:
        if log:
            log(f"bench: {name} ...")
        t0 = time.perf_counter()
        try:
            doc[name] = _RUNNERS[name](quick)
        except ImportError as exc:  # an optional peer or extra that is not installed
            doc[name] = {"skipped": f"{exc} (pip install -e '.[peers]')"}
        except Exception as exc:  # noqa: BLE001 - one section's defect must not cost the others' measurements
            doc[name] = {"failed": f"{type(exc).__name__}: {exc}"}
        wall = time.perf_counter() - t0
        host.append(host_speed()["ns_per_load"])
        doc["sections"][name] = {"wall_s": wall, "load_avg_after": load_average(), "host_ns_after": host[-1]}
    doc["host"] = {"probe": "verify.bench.harness.host_speed: one load of a dependent chain through 32 KiB, ns",
                   "readings_ns": host, "median_ns": statistics.median(host)}
    doc["headline"] = headline(doc)
    doc["goals"] = GOALS
    doc["load_avg_end"] = load_average()
    doc["provenance"] = provenance(command="maglev-ftc bench" + (" --quick" if quick else "")
                                   + (f" --only {' '.join(only)}" if only else ""))
    return to_jsonable(doc)

