"""``maglev-ftc bench``: speed, memory and accuracy, side by side with the peers, in one run.

Every figure is measured in this run, on this machine: timings are medians of repeats (the
machines are shared and noisy; the load average is recorded with each section) and the goals
are ratios against peers measured in the same run. Nothing here is asserted in tests.

Sections (``--only`` selects some; ``--quick`` shrinks every sample):

* ``compile``: time to an answer, each in a fresh process as a user meets it: a fresh
  installation's first ``simulate`` with empty caches (the kernel's core compiles, once per
  installation), a new law's first run with the core cached (its unit alone compiles), the same
  law's first run after an edit of one default value, and ``maglev-ftc verify`` (quick) with warm
  caches and with empty ones (not with ``--quick``). Goals: <= 60 s, <= 10 s, <= 10 s, <= 60 s,
  <= 120 s.

* ``single``: one trajectory, the hold scenario and Experiment 1 case 2, each integrator at the
  loosest tolerance that meets 1e-9 m against a tight oracle (:mod:`verify.peers`): this kernel,
  LSODA compiled in numba (numbalsoda) on the kernel's own vector field, scipy ``solve_ivp``
  (LSODA, DOP853), diffrax (JAX). Goals: >= 2x faster than numbalsoda, >= 100x than solve_ivp.
* ``batch``: trajectory-seconds per second of a batch of Experiment 1 case 2 variants, at the
  default tolerances and at the ladder's setting; numbalsoda's compiled loop and diffrax's vmap
  beside it. Goals: >= 20 000 traj-s/s on 2 cores, ahead of diffrax, 2 threads / 1 >= 1.8.
* ``memory``: peak RSS of a fresh process running 10 000 trajectories (goal <= 500 MB).
* ``transients``: cost per trajectory-second of the global space's violent transients, of the
  full model and of 10-kHz sampled control, against the design model's hold.
* ``agreement``: :mod:`verify.agreement` over random points of every space and study spec
  (target: 100 % agreement on status and convergence class).
* ``external-law``: the paper's law registered from a file outside the package against the same
  law built in (goal >= 0.9 of its throughput).
* ``testing``: a downstream property test of :mod:`verify.testing` against the bare kernel calls
  for the same examples (goal <= 1.2x).
* ``runner``: the study runner's throughput against the bare batch kernel and its scaling.
* ``lmi``: the LMI design and its exact certificate.
* ``stl``: the Monte Carlo batch with the kernel's compiled STL monitors of the claims' formulas
  over the theorem space against the same batch without them, on the integrator's accepted
  points (the default; goal: >= 0.9 of the throughput) and on a 1-ms uniform grid; RTAMT's own
  offline cost per trajectory beside it, for reference (:func:`verify.stl.measure_monitor_cost`).
"""

from __future__ import annotations

import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from maglev.output import atomic_write_text

SECTIONS = ("compile", "single", "batch", "memory", "transients", "agreement", "external-law", "testing", "runner",
            "lmi", "stl")

GOALS = {
    "first_simulate_s": 60.0,           # a fresh installation's first `simulate`, caches empty
    "law_compile_s": 10.0,              # a new law's first run (its unit), the core cached
    "verify_quick_s": 60.0,             # `maglev-ftc verify` (quick), caches warm
    "verify_quick_cold_s": 120.0,       # the same with empty caches
    "single_vs_numbalsoda": 1.0,        # numbalsoda time / kernel time, same accuracy (moonshot: 2)
    "batch_vs_numbalsoda": 1.0,         # kernel rate / numbalsoda's compiled loop, at 1e-9 m
    "single_vs_solve_ivp": 100.0,       # fastest solve_ivp time / kernel time
    "batch_traj_s_per_s": 20000.0,      # default tolerances, all cores
    "batch_vs_diffrax": 1.0,            # kernel rate / diffrax vmap rate
    "batch_scaling": 1.8,               # all threads / 1 thread
    "peak_rss_mb_10000": 500.0,
    "agreement_status_pct": 100.0,
    "agreement_class_pct": 100.0,
    "external_law_ratio": 0.9,
    "testing_overhead_ratio": 1.2,
    "runner_vs_kernel": 0.8,
    "runner_scaling": 1.8,
    "stl_monitor_throughput_ratio": 0.9,  # with the claims' monitors / without, accepted points
}


def _load() -> float:
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan


def _median(fn: Callable[[], Any], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


# ---------------------------------------------------------------------------------------------
# Sections
# ---------------------------------------------------------------------------------------------


# ---------------------------------------------------------------------------------------------
# Time to an answer: compiles and verify, in fresh processes
# ---------------------------------------------------------------------------------------------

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
    load0 = _load()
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
        "load_avg_before": load0, "load_avg": _load()}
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
    from . import peers

    doc = peers.compare_single(repeats=5 if quick else 9)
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
    from . import peers

    n = 300 if quick else 1000
    doc = peers.compare_batch(n=n, t_end=15.0, repeats=3)
    # ... and the kernel at the default tolerances, which is what every command uses
    scs = peers.batch_scenarios(n, 15.0)
    doc["kernel_default_tolerances"] = peers.kernel_batch(scs, rtol=None, repeats=3)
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
    from maglev.simulate import simulate_batch

    out = simulate_batch(scs[:4])  # compiled / loaded before timing
    out = simulate_batch(scs)
    counts: dict[str, int] = {}
    for m in out:
        counts[m["status"]] = counts.get(m["status"], 0) + 1
    sim_s = sum(m["t_event"] for m in out if math.isfinite(m.get("t_event", math.nan)))
    t = _median(lambda: simulate_batch(scs), repeats)
    return t / max(sim_s, 1e-12), counts


def bench_transients(quick: bool) -> dict[str, Any]:
    from maglev.experiments import experiment, hold_scenario

    from .space import FULL, GLOBAL, THEOREM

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
    return {"rows": rows, "load_avg": _load()}


def bench_agreement(quick: bool) -> dict[str, Any]:
    from . import agreement as A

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
    from maglev.laws import adaptive

    text = Path(adaptive.__file__).read_text()
    text = (text.replace("from .. import paper", "from maglev import paper")
            .replace("from ..registry import", "from maglev.registry import")
            .replace("from ..sections import", "from maglev.sections import")
            .replace("from ..errors import", "from maglev.errors import")
            .replace('SECTION = "gains"', 'SECTION = "extgains"')
            .replace('name="adaptive"', 'name="external-adaptive"')
            .replace("sc.gains.", 'sc.section("extgains").'))
    path = folder / "maglev_bench_external_law.py"
    path.write_text(text)
    return f"{path}:LAW"


def bench_external_law(quick: bool) -> dict[str, Any]:
    from maglev.experiments import experiment
    from maglev.simulate import simulate, simulate_batch

    n = 200 if quick else 600
    folder = Path(tempfile.mkdtemp(prefix="maglev-bench-law-"))
    spec = _external_copy(folder)
    degrees = np.linspace(0.3, 1.0, n)
    built = [experiment(1, 2).with_updates({"fault_left.degree": float(d)}) for d in degrees]
    ext = [b.with_updates({"controller": spec}) for b in built]
    same = simulate(built[n // 2], record=False).flat, simulate(ext[n // 2], record=False).flat
    simulate_batch(built[:4])
    simulate_batch(ext[:4])
    tb, te = [], []
    # interleaved; 5 pairs: with 3, one run at load 1.1 read 0.83 where a quiet re-run of the
    # same batches read 1.00 (1 and 2 threads), so the spread of the pairs is reported too
    for _ in range(3 if quick else 5):
        tb.append(_median(lambda: simulate_batch(built), 1))
        te.append(_median(lambda: simulate_batch(ext), 1))
    keys = ("t_event", "peak_error_pct_after_fault_1", "tail_error_m_1", "steps")
    pairs = sorted(b / e for b, e in zip(tb, te))
    return {"trajectories": n, "built_in_s": statistics.median(tb), "external_s": statistics.median(te),
            "throughput_ratio": statistics.median(tb) / statistics.median(te),
            "pair_ratios_min_max": [pairs[0], pairs[-1]],
            "same_metrics": all(same[0][k] == same[1][k] for k in keys), "external_spec": "file.py:LAW (a copy of "
            "maglev/laws/adaptive.py with its own name and section)", "load_avg": _load()}


def bench_testing(quick: bool) -> dict[str, Any]:
    from .testing._bench import measure_overhead

    return measure_overhead(n_examples=25, t_end=20.0, repeats=3 if quick else 7)


def bench_runner(quick: bool) -> dict[str, Any]:
    from studies import runner

    return runner.benchmark(n_samples=600 if quick else 2000, t_end=15.0)


def bench_lmi(quick: bool) -> dict[str, Any]:
    from lmi.design import design_and_certify

    design_and_certify()
    return {"design_and_certify_s": _median(design_and_certify, 2 if quick else 3)}


def bench_stl(quick: bool) -> dict[str, Any]:
    from .stl import measure_monitor_cost

    return measure_monitor_cost(n=300 if quick else 1000, repeats=3 if quick else 5)


_RUNNERS = {"compile": bench_compile, "single": bench_single, "batch": bench_batch, "memory": bench_memory, "transients": bench_transients,
            "agreement": bench_agreement, "external-law": bench_external_law, "testing": bench_testing,
            "runner": bench_runner, "lmi": bench_lmi, "stl": bench_stl}


# ---------------------------------------------------------------------------------------------
# The summary: every goal with its measured figure
# ---------------------------------------------------------------------------------------------


def _peer(doc, prefix):
    return next((p for p in doc.get("peers", []) if p.get("peer", "").startswith(prefix)), None)


def _evaluations(sc: dict[str, Any], kern: dict[str, Any], nb: dict[str, Any] | None) -> dict[str, float]:
    """Right-hand-side evaluations of the kernel's integration, numbalsoda's LSODA and the
    fastest solve_ivp, each at its own setting (those that ran)."""
    out = {}
    n = (kern.get("integration_only_stats") or {}).get("rhs_evaluations")
    if n:
        out["kernel"] = n
    if nb and (nb.get("solver_stats") or {}).get("rhs_evaluations"):
        out["numbalsoda"] = nb["solver_stats"]["rhs_evaluations"]
    ivp = [p for p in sc.get("peers", []) if p.get("peer", "").startswith("scipy") and p.get("time_s")
           and (p.get("solver_stats") or {}).get("rhs_evaluations")]
    if ivp:
        fastest = min(ivp, key=lambda p: p["time_s"])
        out[f"solve_ivp {fastest['setting'].get('method', fastest['peer'].split()[2])}"] = \
            fastest["solver_stats"]["rhs_evaluations"]
    return out


def headline(doc: dict[str, Any]) -> list[dict[str, Any]]:
    """Rows (what, measured, goal, met) from the sections that ran."""
    rows: list[dict[str, Any]] = []

    def add(what, value, goal, met, unit=""):
        rows.append({"what": what, "measured": value, "unit": unit, "goal": goal, "met": met})

    cp = doc.get("compile")
    if cp:
        g = GOALS["first_simulate_s"]
        add("fresh installation, empty caches: first `simulate` (3 s run), wall", cp["first_simulate_s"],
            f"<= {g:g} s", cp["first_simulate_s"] <= g, "s")
        add("... the same, caches warm (a fresh process)", cp["cached_simulate_s"], None, None, "s")
        g = GOALS["law_compile_s"]
        add("a new law's first run (its unit compiles; core cached), wall", cp["new_law_first_run_s"],
            f"<= {g:g} s", cp["new_law_first_run_s"] <= g, "s")
        add("... after an edit of one of its default values", cp["edited_law_first_run_s"], f"<= {g:g} s",
            cp["edited_law_first_run_s"] <= g, "s")
        if "verify_quick_s" in cp:
            g = GOALS["verify_quick_s"]
            add("`maglev-ftc verify` (quick), warm caches, wall", cp["verify_quick_s"], f"<= {g:g} s",
                cp["verify_quick_s"] <= g and cp.get("verify_quick_exit") == 0, "s")
        if "verify_quick_cold_s" in cp:
            g = GOALS["verify_quick_cold_s"]
            add("`maglev-ftc verify` (quick), empty caches, wall", cp["verify_quick_cold_s"], f"<= {g:g} s",
                cp["verify_quick_cold_s"] <= g and cp.get("verify_quick_cold_exit") == 0, "s")

    s = doc.get("single")
    if s:
        for sc in s["scenarios"]:
            r = sc["ratios"]
            kern = _peer(sc, "maglev-ftc")
            inter = sc.get("interleaved") or {}
            med = inter.get("median_time_s")
            if med:  # the kernel's three figures as timed in the rounds, else in their own blocks
                times = {"simulate": med["kernel"], "run": med["kernel_run_only"],
                         "integration": med["kernel_integration_only"]}
            elif kern:
                times = {"simulate": kern["time_s"], "run": kern.get("time_s_run_only"),
                         "integration": kern.get("time_s_integration_only")}
            how = f" (medians of {inter['rounds']} interleaved rounds)" if med else ""
            if kern:
                add(f"single {sc['name']}: kernel time (simulate, at 1e-9 m){how}", 1e3 * times["simulate"], None, None, "ms")
            if r["numbalsoda_over_kernel"] is not None:
                g = GOALS["single_vs_numbalsoda"]
                add(f"single {sc['name']}: numbalsoda LSODA time / kernel time", r["numbalsoda_over_kernel"], f">= {g:g}",
                    r["numbalsoda_over_kernel"] >= g)
                nb = _peer(sc, "numbalsoda")
                rng = inter.get("ratios", {}).get(f"{nb['peer']} / kernel") if nb else None
                if rng:
                    add("... the rounds' range", " - ".join(f"{x:.3g}" for x in rng["min_max"]), None, None)
                add(f"single {sc['name']}: ... / kernel's compiled run alone", r["numbalsoda_over_kernel_run_only"],
                    f">= {g:g}", r["numbalsoda_over_kernel_run_only"] >= g)
                if r.get("numbalsoda_over_kernel_integration_only") is not None:
                    # like for like: numbalsoda integrates and nothing else; the kernel's run also
                    # observes (located extrema, V, the band); simulate() also packs and unpacks
                    add(f"single {sc['name']}: ... / kernel's integration alone (no observer, no metrics)",
                        r["numbalsoda_over_kernel_integration_only"], None, None)
                    add(f"single {sc['name']}: time split: integration / observer / Python (ms)",
                        " / ".join(f"{1e3 * x:.3f}" for x in (
                            times["integration"], times["run"] - times["integration"],
                            times["simulate"] - times["run"])), None, None)
                    # what the single-run goal is up against, measured: every solver pays the
                    # same rhs per evaluation, and simulate() pays its Python part on top
                    counts = _evaluations(sc, kern, nb)
                    if kern.get("rhs_evaluation_s") and counts:
                        add(f"single {sc['name']}: one rhs evaluation (compiled loop) / evaluations: "
                            + ", ".join(counts),
                            f"{1e9 * kern['rhs_evaluation_s']:.1f} ns / "
                            + ", ".join(f"{v:.0f}" for v in counts.values()), None, None)
                    nb_t = (inter.get("median_time_s") or {}).get(nb["peer"]) if nb else None
                    if nb_t:
                        add(f"single {sc['name']}: simulate()'s Python part alone / numbalsoda time "
                            f"(the goal needs the whole of simulate() below {1 / g:g})",
                            (times["simulate"] - times["run"]) / nb_t, None, None)
            if r["fastest_solve_ivp_over_kernel"] is not None:
                g = GOALS["single_vs_solve_ivp"]
                add(f"single {sc['name']}: fastest solve_ivp time / kernel time", r["fastest_solve_ivp_over_kernel"],
                    f">= {g:g}", r["fastest_solve_ivp_over_kernel"] >= g)
            dx = _peer(sc, "diffrax")
            if dx and dx.get("time_s") and kern:
                add(f"single {sc['name']}: diffrax time / kernel time", dx["time_s"] / kern["time_s"], None, None)
    b = doc.get("batch")
    if b:
        kd = b.get("kernel_default_tolerances", {}).get("by_threads", {})
        if kd:
            top = kd[max(kd, key=int)]
            g = GOALS["batch_traj_s_per_s"]
            add(f"batch, default tolerances, {top['threads']} threads", top["traj_seconds_per_s"], f">= {g:g}",
                top["traj_seconds_per_s"] >= g, "traj-s/s")
            sc_ = b["kernel_default_tolerances"].get("scaling_all_vs_1")
            if sc_ is not None:
                g = GOALS["batch_scaling"]
                add("batch scaling, all threads / 1 thread", sc_, f">= {g:g}", sc_ >= g)
        kl = _peer(b, "maglev-ftc")
        dx = _peer(b, "diffrax")
        nbp = _peer(b, "numbalsoda")
        if kl and kl.get("by_threads"):
            ktop = kl["by_threads"][max(kl["by_threads"], key=int)]["traj_seconds_per_s"]
            if dx and dx.get("traj_seconds_per_s"):
                g = GOALS["batch_vs_diffrax"]
                ratio = ktop / dx["traj_seconds_per_s"]
                add("batch at 1e-9 m: kernel rate / diffrax vmap rate", ratio, f">= {g:g}", ratio >= g)
            if nbp and nbp.get("by_threads"):
                ntop = nbp["by_threads"][max(nbp["by_threads"], key=int)]["traj_seconds_per_s"]
                g = GOALS["batch_vs_numbalsoda"]
                add("batch at 1e-9 m: kernel rate / numbalsoda rate", ktop / ntop, f">= {g:g}", ktop / ntop >= g)
    m = doc.get("memory")
    if m and "peak_rss_mb" in m:
        g = GOALS["peak_rss_mb_10000"]
        add("peak RSS, 10 000 trajectories", m["peak_rss_mb"], f"<= {g:g}", m["peak_rss_mb"] <= g, "MB")
    t = doc.get("transients")
    if t:
        for label, r in t["rows"].items():
            add(f"cost per trajectory-second: {label}", r["ms_per_trajectory_second"], None, None, "ms")
    a = doc.get("agreement")
    if a:
        al = a["by_source"]["all"]
        for crit, key in (("status", "agreement_status_pct"), ("convergence class", "agreement_class_pct")):
            g = GOALS[key]
            add(f"agreement with the oracle: {crit} ({al[crit]['compared']} points)", al[crit]["pct"], f"{g:g} %",
                al[crit]["pct"] >= g, "%")
        add("agreement: largest gap difference at equal times", al["max_gap_difference_m"], None, None, "m")
        if "max_gap_distance_m" in al:
            add("agreement: largest gap distance (within CONFIRM_SHIFT_S)", al["max_gap_distance_m"], None, None, "m")
        for crit, key, unit in (("velocity within CONFIRM_VELOCITY_MPS", "max_velocity_distance_mps", "m/s"),
                                ("zeta_hat within CONFIRM_ZETA_REL", "max_zeta_relative_difference", "1")):
            if crit in al:
                add(f"agreement: {crit} ({al[crit]['compared']} points)", al[crit]["pct"], None, None, "%")
                add(f"agreement: largest {key.removeprefix('max_').replace('_', ' ')}", al.get(key, math.nan),
                    None, None, unit)
    e = doc.get("external-law")
    if e:
        g = GOALS["external_law_ratio"]
        add("law from outside / built in, throughput", e["throughput_ratio"], f">= {g:g}", e["throughput_ratio"] >= g)
    te = doc.get("testing")
    if te and "ratio_to_kernel" in te:
        g = GOALS["testing_overhead_ratio"]
        what = f"downstream property test ({te['n_examples']} examples, {te['t_end_s']:g} s) / bare kernel calls"
        add(what, te["ratio_to_kernel"], f"<= {g:g}", te["ratio_to_kernel"] <= g)
        add("... the floor: hypothesis alone (same draws, empty body) + kernel calls / kernel calls",
            te["hypothesis_floor_ratio"], None, None)
    r = doc.get("runner")
    if r:
        g = GOALS["runner_vs_kernel"]
        pairs = f" ({r['repeats']} interleaved pairs)" if r.get("repeats") else ""
        add(f"study runner / bare batch kernel throughput{pairs}", r["throughput_ratio"], f">= {g:g}",
            r["throughput_ratio"] >= g)
        g = GOALS["runner_scaling"]
        add(f"study runner 2 jobs / 1 job{pairs}", r["scaling_2_over_1"], f">= {g:g}", r["scaling_2_over_1"] >= g)
        if r.get("scaling_pairs_min_max"):
            lo, hi = r["scaling_pairs_min_max"]
            add("... 2 jobs / 1 job, the pairs' range", f"{lo:.3g} - {hi:.3g}", None, None)
    lm = doc.get("lmi")
    if lm:
        add("LMI design + exact certificate", lm["design_and_certify_s"], None, None, "s")
    st = doc.get("stl")
    if st and "modes" in st:
        add(f"STL: batch without monitors, kernel time per trajectory ({st['threads']} threads x wall / n)",
            1e3 * st["kernel_s_per_trajectory_without_monitors"], None, None, "ms")
        for mode in st["modes"]:
            ratio = mode["throughput_ratio_with_over_without"]
            g = GOALS["stl_monitor_throughput_ratio"] if mode["monitor_dt_s"] is None else None
            add(f"STL: {len(st['formulas'])} claim monitors on {mode['trace']} ({mode['samples_per_trajectory']} "
                "samples), throughput with / without", ratio, f">= {g:g}" if g else None,
                (ratio >= g) if g else None)
            if mode.get("rtamt_s_per_trajectory") is not None:
                add("STL: RTAMT offline on the same trace, per trajectory (reference)",
                    1e3 * mode["rtamt_s_per_trajectory"], None, None, "ms")
    return rows


def run_all(quick: bool = False, only: list[str] | None = None, log: Callable[[str], None] | None = None) -> dict[str, Any]:
    from maglev.output import provenance, to_jsonable

    doc: dict[str, Any] = {"quick": quick, "load_avg_start": _load(), "cores": os.cpu_count(), "sections": {}}
    for name in only or SECTIONS:
        if log:
            log(f"bench: {name} ...")
        t0 = time.perf_counter()
        try:
            doc[name] = _RUNNERS[name](quick)
        except ImportError as exc:  # an optional peer or extra that is not installed
            doc[name] = {"skipped": f"{exc} (pip install -e '.[peers]')"}
        doc["sections"][name] = {"wall_s": time.perf_counter() - t0, "load_avg_after": _load()}
    doc["headline"] = headline(doc)
    doc["goals"] = GOALS
    doc["load_avg_end"] = _load()
    doc["provenance"] = provenance(command="maglev-ftc bench" + (" --quick" if quick else "")
                                   + (f" --only {' '.join(only)}" if only else ""))
    return to_jsonable(doc)


def _fmt(v, unit: str) -> str:
    if isinstance(v, str):
        return f"{v} {unit}".strip()
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if unit == "m":
        return f"{v:.2e} m"
    if abs(v) >= 1000:
        return f"{v:,.0f} {unit}".strip()
    return f"{v:.3g} {unit}".strip()


def headline_table(doc: dict[str, Any]) -> list[str]:
    """The bench's figures against its goals, as a markdown table: in bench.md, and copied
    verbatim into docs/core.md between ``<!-- bench-table -->`` markers (DOCS_BLOCK), where
    tests/test_documented_times.py holds it to the committed bench.json."""
    prov = doc.get("provenance") or {}
    lines = [f"`{prov.get('command', 'maglev-ftc bench')}` at {str(prov.get('git_commit', '?'))[:12]}, "
             f"{str(prov.get('date', ''))[:10]}, on {doc['cores']} cores; load average "
             f"{doc['load_avg_start']:.2f} at the start, {doc['load_avg_end']:.2f} at the end (the machine is shared: "
             "medians and ratios measured in the same run).", "",
             "| what | measured | goal | met |", "|---|---|---|---|"]
    for r in doc["headline"]:
        met = "-" if r["met"] is None else ("yes" if r["met"] else "**no**")
        lines.append(f"| {r['what']} | {_fmt(r['measured'], r['unit'])} | {r['goal'] or '-'} | {met} |")
    return lines


#: The markers of the generated copy of the headline table in docs/core.md.
DOCS_BLOCK = ("<!-- bench-table: generated from results/bench/bench.json by `python3 -m verify.bench --docs`; do not edit -->",
              "<!-- /bench-table -->")


def docs_block(doc: dict[str, Any]) -> str:
    return "\n".join([DOCS_BLOCK[0], *headline_table(doc), DOCS_BLOCK[1]])


def rewrite_docs(doc: dict[str, Any], path: Path) -> bool:
    """Replace the generated block of ``path`` with the table of ``doc``; True if it changed."""
    text = path.read_text()
    a, b = text.find(DOCS_BLOCK[0]), text.find(DOCS_BLOCK[1])
    if a < 0 or b < a:
        raise ValueError(f"{path}: no generated bench block ({DOCS_BLOCK[0][:30]}...)")
    new = text[:a] + docs_block(doc) + text[b + len(DOCS_BLOCK[1]):]
    if new != text:
        path.write_text(new)
    return new != text


def markdown(doc: dict[str, Any]) -> str:
    lines = ["# maglev-ftc bench", "", *headline_table(doc)]
    for name in doc["sections"]:
        sec = doc.get(name) or {}
        if "skipped" in sec:
            lines.append(f"\n`{name}` skipped: {sec['skipped']}")
    a = doc.get("agreement")
    if a and a.get("disagreements"):
        lines += ["", "## Disagreements with the oracle", "",
                  "Each is re-run through the oracle at a tenth of its rtol (`verify.agreement.SELF_CHECK_RTOL_FACTOR`): "
                  "*ill-conditioned* where the oracle's own two runs disagree on the same criterion (no integration "
                  "at these tolerances pins the point down), *the kernel's* where they agree.", ""]
        for d in a["disagreements"]:
            sc_ = d.get("oracle_self_check") or {}
            why = (f"ill-conditioned: the oracle at rtol {sc_.get('rtol', math.nan):g} fails {', '.join(sc_['failed'])} too"
                   if d.get("ill_conditioned") else "the kernel's")
            lines.append(f"- `{d['label']}` ({', '.join(d['criteria'])}; {why}): `{d['command']}`")
    lines += ["", "Details (every peer's setting, accuracy ladder, solver statistics): `bench.json`.", ""]
    return "\n".join(lines)


def _cmd_bench(args) -> int:
    from maglev import output, progress
    from maglev.errors import UsageError

    only = args.only
    if only:
        bad = [s for s in only if s not in SECTIONS]
        if bad:
            raise UsageError(f"--only: unknown section {bad[0]!r} (allowed: {', '.join(SECTIONS)})")
    sections = [s for s in SECTIONS if not only or s in only]
    partial = {k: v for k, v in (("quick", args.quick), ("only", sections if only and len(sections) < len(SECTIONS)
                                                         else None)) if v} or None
    default = output.default_out_dir("bench")
    out_dir = output.check_out_dir(args.out if args.out is not None else
                                   (output.partial_dir(default, partial) if partial else default), "--out")
    output.refuse_partial_over_complete(out_dir, "bench.json", partial is not None)
    with output.locked(out_dir, "bench"), progress.bar(len(sections), "bench", unit="section") as bar:
        started = []

        def log(message: str) -> None:  # run_all calls it before each section
            if started:
                bar.update(1)
            started.append(message)
            bar.set_description_str(message.rstrip(" ."))
            progress.say(message)

        doc = run_all(quick=args.quick, only=only, log=log)
        bar.update(len(sections) - bar.n)
        bar.set_description_str("bench", refresh=False)
        doc["partial"] = partial is not None
        doc["selection"] = partial
        output.write_json(out_dir / "bench.json", doc)
        output.atomic_write_text(out_dir / "bench.md", markdown(doc))
    if args.json:
        print(json.dumps(doc, indent=2))
    else:
        for r in doc["headline"]:
            met = "" if r["met"] is None else ("  ok" if r["met"] else "  NOT MET")
            print(f"{r['what'][:70]:70s} {_fmt(r['measured'], r['unit']):>16s}  {r['goal'] or '':>8s}{met}")
        print(f"wrote {out_dir}/bench.md and bench.json" + (" (a partial run)" if partial else ""))
    return 0


def register(sub) -> None:
    from maglev import progress

    p = sub.add_parser("bench", help="speed, memory and accuracy against the peers, measured in one run",
                       description=__doc__.split("\n\n")[0].replace("``maglev-ftc bench``: ", "")
                       + "\nWithout --out: ./results/bench of the current directory; a partial run (--quick, "
                         "--only) goes to partial-<selection>/ there\nand says so in bench.json (\"partial\": true).",
                       epilog="examples:\n  maglev-ftc bench\n  maglev-ftc bench --quick --only single batch\n"
                              "  maglev-ftc bench --only lmi --json --out /tmp/bench")
    p.add_argument("--quick", action="store_true",
                   help="smaller samples and fewer repeats, minutes not tens of minutes; a partial run (default: off)")
    p.add_argument("--only", nargs="+", metavar="SECTION",
                   help=f"run only these sections, a partial run ({', '.join(SECTIONS)}) (default: all)")
    p.add_argument("--json", action="store_true", help="print the whole document as JSON, no progress bar (default: a table)")
    p.add_argument("--out", metavar="DIR",
                   help="where bench.md and bench.json go (default: ./results/bench of the current directory)")
    progress.add_arguments(p)
    p.set_defaults(func=_cmd_bench)


if __name__ == "__main__":  # python3 -m verify.bench --docs: docs/core.md's table from the committed bench
    import argparse

    ap = argparse.ArgumentParser(prog="python3 -m verify.bench")
    ap.add_argument("--docs", action="store_true", help="rewrite docs/core.md's bench table from results/bench/bench.json")
    ns = ap.parse_args()
    if ns.docs:
        root = Path(__file__).resolve().parents[1]
        committed = json.loads((root / "results" / "bench" / "bench.json").read_text())
        print("docs/core.md", "rewritten" if rewrite_docs(committed, root / "docs" / "core.md") else "unchanged")
