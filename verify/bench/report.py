"""The bench's report: every goal with its measured figure (the headline), as a table for
bench.md, for the terminal and for docs/core.md.

docs/core.md holds a generated copy of the headline table of the committed
``results/bench/bench.json`` between the markers :data:`DOCS_BLOCK` (``python3 -m verify.bench
--docs`` rewrites it); tests/test_documented_times.py holds the two equal.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from maglev.output import atomic_write_text

from .goals import GOALS

__all__ = ["headline", "headline_table", "markdown", "format_figure", "DOCS_BLOCK", "docs_block", "rewrite_docs"]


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

    # a section skipped (a peer not installed) or failed has no figures: it is read as absent,
    # and a failed one is a row of its own, so that the table cannot look complete
    absent = {name for name in doc.get("sections", {})
              if isinstance(doc.get(name), dict) and {"skipped", "failed"} & doc[name].keys()}
    for name in sorted(absent):
        if "failed" in doc[name]:
            add(f"section `{name}`: failed, its figures are missing (bench.md says why)", "failed", None, False)
    doc = {k: v for k, v in doc.items() if k not in absent}

    host = doc.get("host")
    if host and host.get("readings_ns"):  # the machine's own speed (verify.bench.harness.host_speed)
        r = host["readings_ns"]
        add(f"host speed: one load of a chain through 32 KiB, no code of this package (before and after each "
            f"section, {len(r)} readings: median, range; what its levels have meant on this host: docs/core.md)",
            f"{host['median_ns']:.3g} ns, {min(r):.3g} - {max(r):.3g}", None, None)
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
                    # a difference of two medians: below 0 it is the rounds' noise, not a time
                    python_s = times["simulate"] - times["run"]
                    add(f"single {sc['name']}: time split: integration / observer / Python (ms)",
                        " / ".join(f"{1e3 * x:.3f}" for x in (
                            times["integration"], times["run"] - times["integration"], python_s)), None, None)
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
                        what = (f"single {sc['name']}: simulate()'s Python part alone / numbalsoda time "
                                f"(the goal needs the whole of simulate() below {1 / g:g})")
                        if python_s > 0:
                            add(what, python_s / nb_t, None, None)
                        else:
                            add(what, f"not resolved: simulate()'s median is {1e3 * -python_s:.3f} ms below the "
                                "run alone's (the rounds' noise exceeds the Python part)", None, None)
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
        rounds = f" (median of {e['rounds']} interleaved rounds)" if e.get("rounds") else ""
        add(f"law from outside / built in, throughput{rounds}", e["throughput_ratio"], f">= {g:g}",
            e["throughput_ratio"] >= g)
        if e.get("round_ratios_quartiles"):
            lo, hi = e["round_ratios_quartiles"]
            add("... the rounds' quartiles", f"{lo:.3g} - {hi:.3g}", None, None)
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
        if r.get("kernel_scaling_2_over_1") is not None:
            add("... the bare kernel's own 2 threads / 1 thread, same scenarios, same rounds (what the machine allowed)",
                r["kernel_scaling_2_over_1"], None, None)
            add("... runner scaling / the kernel's, per round (the runner's own share)", r["scaling_vs_kernel"], None, None)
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
    lv = doc.get("levers")
    if lv and "spaces" in lv:
        dp = lv.get("deep_profile")
        if dp:
            g = GOALS["deep_profile_s"]
            load = dp.get("load_average_at_start") or [math.nan]
            add(f"`verify --profile deep`, the committed run's own wall time ({str(dp.get('git_commit'))[:10]}, "
                f"{str(dp.get('date'))[:10]}, load {load[0]:.2g} at its start)", dp["wall_s"], f"<= {g:g} s",
                dp["wall_s"] <= g, "s")
        add("levers: real stability interval per evaluation, Vern7 / Tsit5 (from their tableaus)",
            lv["vern7_interval_per_evaluation"] / lv["tsit5_interval_per_evaluation"], None, None)
        for name, sp in lv["spaces"].items():
            add(f"levers, {name} space ({sp['points']} points): Tsit5 steps at 100x looser tolerances / at "
                "the default (2.5^-1 = 0.40 if held by accuracy, 1 if by stability)",
                sp["tsit5_loose100_steps"] / sp["tsit5_steps"], None, None)
            if sp.get("numbalsoda_evaluations"):
                add(f"levers, {name} space: kernel evaluations / numbalsoda LSODA's, same rtol and atol "
                    f"({sp['compared_with_numbalsoda']} runs)", sp["kernel_evaluations_compared"] / sp["numbalsoda_evaluations"],
                    None, None)
                add(f"levers, {name} space: kernel time / numbalsoda LSODA time (one thread each)",
                    sp["kernel_s"] / sp["numbalsoda_s"], None, None)
            if sp.get("bdf_s"):
                f = sp["bdf_rtol_factor"]
                add(f"levers, {name} space: default method time / the kernel's BDF time (bdf at {f:g} x rtol, "
                    f"median of {sp.get('timed_passes', 1)} passes; runs ending with another status: "
                    f"{sp['bdf_status_differs']} of {sp['points']})",
                    sp["auto_s"] / sp["bdf_s"], None, None)
                add(f"levers, {name} space: the kernel's BDF evaluations / the default method's",
                    sp["bdf_evaluations"] / sp["auto_evaluations"], None, None)
            if sp.get("oracle_points"):
                add(f"levers, {name} space: largest gap error against the oracle ({sp['oracle_points']} points), "
                    "default method / BDF", f"{sp['oracle_auto_max_m']:.2g} / {sp['oracle_bdf_max_m']:.2g}", None,
                    None, "m")
        for lk in lv.get("longer_looks") or []:
            add(f"levers, theorem space at {lk['factor']:g}x its horizon ({lk['points']} points, median of "
                f"{lk.get('timed_passes', 1)} passes): default method time / the kernel's BDF time (runs ending "
                f"with another status: {lk['bdf_status_differs']})",
                lk["auto_s"] / lk["bdf_s"], None, None)
        fl = lv.get("deep_floor")
        if fl:
            g = GOALS["deep_profile_s"]
            n = sum(fl["samples"].values())
            add(f"the deep profile's floor: its Monte Carlo stages ({n:,} runs of {', '.join(fl['samples'])}) "
                f"at numbalsoda LSODA's time per run, on {fl['cores']} cores (integration alone, no re-run, "
                "no falsifier)", fl["lsoda_s"], f"<= {g:g} s", fl["lsoda_s"] <= g, "s")
            add("... the same stages at the kernel's BDF's time per run (observer and metrics included)",
                fl["kernel_bdf_s"], None, None, "s")
    return rows


def format_figure(v, unit: str) -> str:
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
        lines.append(f"| {r['what']} | {format_figure(r['measured'], r['unit'])} | {r['goal'] or '-'} | {met} |")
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
        atomic_write_text(path, new)
    return new != text


def markdown(doc: dict[str, Any]) -> str:
    lines = ["# maglev-ftc bench", "", *headline_table(doc)]
    for name in doc["sections"]:
        sec = doc.get(name) or {}
        if "skipped" in sec:
            lines.append(f"\n`{name}` skipped: {sec['skipped']}")
        if "failed" in sec:
            lines.append(f"\n`{name}` **failed** (its rows are missing above): {sec['failed']}")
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
