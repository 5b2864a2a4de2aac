"""A finished study's outputs: summary.json, figures and a README.md written from the numbers.

Everything here reads ``samples.csv`` back (so the summary describes exactly the file on disk)
and is regenerated whole on every run; nothing is written by hand.
"""

from __future__ import annotations

import hashlib
import json
import math
import textwrap
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from maglev.output import (
    atomic_write_text,
    plain_log_ticks,
    provenance,
    repo_root,
    save_figure,
    write_json,
)
from maglev.vocabulary import label as vocabulary_label
from maglev.vocabulary import parameter_label

from . import analysis as A
from . import failures as F
from .rows import read_samples
from .spec import (
    Dimension,
    Figure,
    StudySpec,
    builtin_names,
    builtin_path,
    load_spec,
    updates_for,
)

__all__ = ["write_outputs", "summarize", "render_readme", "draw_figures", "CHECK_SAMPLES"]

#: samples stored in summary.json whole, so a test can re-simulate them and compare
CHECK_SAMPLES = 4
_STATUS_COLORS = {"ok": "tab:green", "contact": "tab:red", "drop": "tab:blue", "diverged": "tab:purple",
                  "step-limit": "tab:brown", "no-liftoff": "tab:olive", "law-nonfinite": "tab:gray",
                  "wall-limit": "tab:pink", "law-error": "tab:red", "error": "black",
                  # an ok run above the failure threshold, by its kind (studies/failures.py)
                  "slow convergence": "tab:orange", "persistent error": "gold", "diverging": "tab:purple",
                  "threshold missed": "tab:cyan", "undecided": "tab:brown", "threshold": "tab:orange"}


def _check_indices(n: int) -> list[int]:
    return sorted({int(round(k * (n - 1) / max(1, CHECK_SAMPLES - 1))) for k in range(CHECK_SAMPLES)}) if n else []


def windup_summary(rows: Sequence[dict]) -> dict[str, Any] | None:
    """Adaptation wind-up over the threshold failures that record it (studies/failures.py):
    zeta_hat's largest value against the true zeta, the time on the zero clip, and the kinds
    the same samples fail with under gains.adaptation = projection."""
    sel = [r for r in rows if r.get("failure_kind") and isinstance(r.get("windup_zeta_hat_max_kg"), float)
           and math.isfinite(r["windup_zeta_hat_max_kg"])]
    if not sel:
        return None
    ratio = np.array([r["windup_zeta_hat_max_kg"] / r["windup_zeta_kg"] for r in sel])
    clip = np.array([r["windup_zero_clip_s"] for r in sel])
    zmax = np.array([r["windup_zeta_hat_max_kg"] for r in sel])
    proj: dict[str, int] = {}
    for r in sel:
        k = r.get("kind_with_projection") or "-"
        proj[k] = proj.get(k, 0) + 1
    by_kind: dict[str, int] = {}
    for r in sel:
        by_kind[r["failure_kind"]] = by_kind.get(r["failure_kind"], 0) + 1
    wound = int(np.sum((clip > 0) & (ratio > 1.0)))
    below = int(np.sum(np.array([r.get("windup_zeta_hat_max_kg", 0.0) < r["windup_zeta_kg"] for r in sel])))
    return {"n": len(sel), "kinds": by_kind, "wound_up": wound, "below_zeta": below,
            "zeta_hat_max_kg": [float(zmax.min()), float(np.median(zmax)), float(zmax.max())],
            "zeta_hat_max_over_zeta": [float(ratio.min()), float(np.median(ratio)), float(ratio.max())],
            "zero_clip_s": [float(clip.min()), float(np.median(clip)), float(clip.max())],
            "with_projection": proj}


def summarize(run, rows: Sequence[dict], csv_sha256: str, bisected: list | None = None) -> dict[str, Any]:
    spec: StudySpec = run.spec
    failed = [r for r in rows if A.is_failure(spec, r)]
    succeeded = [r for r in rows if not A.is_failure(spec, r)]
    levels = {d.name: A.levels(spec, rows, d.name) for d in spec.dimensions}
    fdef = {"statuses": list(spec.failure.statuses)}
    if spec.failure.metric:
        fdef.update(metric=spec.failure.metric, above=spec.failure.above)
    return {
        "study": spec.name,
        "question": spec.question,
        "spec_hash": spec.hash(),
        "spec_full_hash": spec.full_hash(),
        "root_seed": spec.sampler.seed,
        "sampler": spec.sampler.kind,
        "n_samples": len(rows),
        "counts": A.status_counts(rows),
        "failure_definition": fdef,
        "n_failures": len(failed),
        "quantiles_succeeded": A.quantiles(succeeded, spec.metrics),
        "quantiles_failed": A.quantiles(failed, spec.metrics),
        "failure_kinds": F.counts(rows),
        "failure_kind_rates": F.rates(rows),
        "failure_boundary": A.failure_boundary(spec, rows),
        "failure_boundary_bisected": bisected,
        "windup": windup_summary(rows),
        "rank_correlations": A.rank_correlations(spec, rows, spec.primary),
        "levels": levels,
        "sobol": A.sobol(spec, rows),
        "figures": [f.filename for f in spec.figures],
        "check_samples": [rows[i] for i in _check_indices(len(rows))],
        "partial": run.partial is not None,
        "selection": run.partial,
        "samples_csv_sha256": csv_sha256,
        "spec": spec.canonical(),
        "run": _run_info(run),
        "provenance": provenance(),
    }


def _run_info(run) -> dict[str, Any]:
    """How the samples were computed. A resume that computed nothing (a re-analysis) keeps the
    figures of the run that did, when the previous summary is of the same spec."""
    info = {"wall_s": run.wall_s, "computed": run.computed, "n_jobs": run.n_jobs, "backend": run.backend}
    old = Path(run.out_dir) / "summary.json"
    if run.computed == 0 and old.exists():
        try:
            prev = json.loads(old.read_text())
            if prev.get("spec_hash") == run.spec.hash() and prev.get("run", {}).get("computed"):
                return {**prev["run"], "reanalysed": True}
        except (OSError, ValueError):
            pass
    return info


# ---------------------------------------------------------------------------------------------
# figures
# ---------------------------------------------------------------------------------------------


def _label(spec: StudySpec, name: str) -> str:
    """A dimension's axis label: words, unit and the spec's dotted name (maglev.vocabulary)."""
    return parameter_label(name)


def _metric_label(name: str) -> str:
    """A metric's label with its unit (maglev.vocabulary), e.g. ``peak error after fault (left)
    [% of target]`` for ``peak_error_pct_after_fault_1``; the name itself when it has none."""
    return vocabulary_label(name)


def _axis(dim: Dimension, rows):
    """(position of each row, cell edges, tick labels or None, log scale)."""
    if not dim.numeric:
        order = list(dict.fromkeys(dim.values))
        pos = np.array([order.index(r[dim.name]) for r in rows], dtype=float)
        return pos, np.arange(len(order) + 1) - 0.5, [str(v) for v in order], False
    x = np.array([float(r[dim.name]) for r in rows])
    u = np.unique(x)
    log = dim.log or (dim.values is not None and len(u) > 2 and u.min() > 0 and u.max() / u.min() > 10)
    if len(u) <= 30:
        if len(u) == 1:
            edges = np.array([u[0] * 0.9, u[0] * 1.1]) if log else np.array([u[0] - 0.5, u[0] + 0.5])
        elif log:
            mid = np.sqrt(u[1:] * u[:-1])
            edges = np.concatenate([[u[0] ** 2 / mid[0]], mid, [u[-1] ** 2 / mid[-1]]])
        else:
            mid = 0.5 * (u[1:] + u[:-1])
            edges = np.concatenate([[2 * u[0] - mid[0]], mid, [2 * u[-1] - mid[-1]]])
        return x, edges, None, log
    # the cells span the samples, not the declared range: a range 0-1 sampled from 0.02 on would
    # show an empty strip that reads as "no data below 0.02" but is "not asked"
    lo, hi = u.min(), u.max()
    edges = np.geomspace(lo, hi, 15) if log else np.linspace(lo, hi, 15)
    return x, edges, None, log


def _value_ticks(ax, dx: Dimension, dy: Dimension) -> None:
    """Explicit numeric values get their own ticks (a handful of levels, not a continuum)."""
    for dim, setter in ((dx, ax.set_xticks), (dy, ax.set_yticks)):
        if dim.values is not None and dim.numeric and len(dim.values) <= 12:
            setter(sorted(dim.values), [f"{v:g}" for v in sorted(dim.values)])


def _outcome(spec: StudySpec, r) -> str:
    if r["status"] != "ok":
        return r["status"]
    if not A.is_failure(spec, r):
        return "ok"
    return r.get("failure_kind") or "threshold"  # "threshold": a samples.csv without the kind column


def cell_values(spec, rows, ix, iy, shape: tuple[int, int], metric: str):
    """A heatmap's cells: the failure fraction, or the median of ``metric`` over the ok runs in
    the cell; and the cells without a value, told apart: ``none_ok`` (samples, none of which
    ended ok: grey) and ``undefined`` (ok runs for which the metric is undefined, e.g. the
    error after a fault at ϖ = 1, where there is no fault: hatched). Cells with no sample at
    all are in neither (white)."""
    grid = np.full(shape, np.nan)
    none_ok = np.zeros(shape, bool)
    undefined = np.zeros(shape, bool)
    cells: dict[tuple[int, int], list] = {}
    for r, a, b in zip(rows, ix, iy):
        cells.setdefault((b, a), []).append(r)
    for (b, a), sel in cells.items():
        if metric == "failure":
            grid[b, a] = np.mean([A.is_failure(spec, r) for r in sel])
            continue
        ok = [r for r in sel if r["status"] == "ok"]
        v = [r[metric] for r in ok if A._finite(r[metric])]
        if v:
            grid[b, a] = np.median(v)
        elif ok:
            undefined[b, a] = True
        else:
            none_ok[b, a] = True
    return grid, none_ok, undefined


def _heatmap(spec, rows, fig_spec: Figure, ax, plt):
    from matplotlib import colors

    dx, dy = spec.dimension(fig_spec.x), spec.dimension(fig_spec.y)
    px, ex, tx, lx = _axis(dx, rows)
    py, ey, ty, ly = _axis(dy, rows)
    ix = np.clip(np.searchsorted(ex, px, side="right") - 1, 0, len(ex) - 2)
    iy = np.clip(np.searchsorted(ey, py, side="right") - 1, 0, len(ey) - 2)
    metric = fig_spec.metric
    grid, none_ok, undefined = cell_values(spec, rows, ix, iy, (len(ey) - 1, len(ex) - 1), metric)
    cmap = plt.get_cmap("viridis" if metric != "failure" else "Reds")
    finite = grid[np.isfinite(grid)]
    norm = colors.Normalize(0.0, 1.0) if metric == "failure" else None
    if metric != "failure" and finite.size and finite.min() > 0 and finite.max() / finite.min() > 100:
        norm = colors.LogNorm(finite.min(), finite.max())
    mesh = ax.pcolormesh(ex, ey, np.ma.masked_invalid(grid), cmap=cmap, norm=norm, shading="flat")
    if none_ok.any():
        ax.pcolormesh(ex, ey, np.ma.masked_where(~none_ok, np.ones(grid.shape)),
                      cmap=colors.ListedColormap(["0.7"]), shading="flat")
    if undefined.any():
        ax.pcolor(ex, ey, np.ma.masked_where(~undefined, np.ones(grid.shape)), hatch="//",
                  cmap=colors.ListedColormap(["white"]), edgecolor="0.5", linewidth=0.0)
    cb = plt.colorbar(mesh, ax=ax)
    cb.set_label("fraction failed" if metric == "failure" else f"median {_metric_label(metric)}, ok runs")
    for lab, ticks, setter, log, setscale in ((tx, ex, ax.set_xticks, lx, ax.set_xscale),
                                                (ty, ey, ax.set_yticks, ly, ax.set_yscale)):
        if log:
            setscale("log")
    if tx:
        ax.set_xticks(np.arange(len(tx)), tx)
    if ty:
        ax.set_yticks(np.arange(len(ty)), ty)
    plain_log_ticks(ax)
    _value_ticks(ax, dx, dy)  # after: a handful of explicit values keep their own ticks
    ax.set_xlabel(_label(spec, dx.name))
    ax.set_ylabel(_label(spec, dy.name))
    ax.set_title(f"{spec.name}: {'failure fraction' if metric == 'failure' else _metric_label(metric)}"
                 + ("" if metric == "failure" else
                    "\n(grey: samples, none ended ok; hatched: ok, metric undefined; white: no sample)"), fontsize=9)


def _cdf(spec, rows, fig_spec: Figure, ax, plt):
    metric = fig_spec.metric
    groups = [(None, rows)]
    if fig_spec.group:
        d = spec.dimension(fig_spec.group)
        order = list(dict.fromkeys(d.values)) if d.values is not None else sorted({r[d.name] for r in rows})
        groups = [(v, [r for r in rows if r[d.name] == v]) for v in order]
    allv = []
    for v, sel in groups:
        x = np.sort([r[metric] for r in sel if r["status"] == "ok" and A._finite(r[metric])])
        allv.extend(x)
        if x.size == 0:
            continue
        label = f"{fig_spec.group} = {v}" if fig_spec.group else "ok runs"
        ax.step(x, np.arange(1, x.size + 1) / len(sel), where="post",
                label=f"{label} ({x.size} of {len(sel)})")
    allv = np.array(allv)
    if allv.size and allv.min() > 0 and allv.max() / allv.min() > 100:
        ax.set_xscale("log")
    ax.set_xlabel(_metric_label(metric))
    ax.set_ylabel("fraction of all samples")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title(f"{spec.name}: CDF of {_metric_label(metric)}\n(runs that did not end ok are missing from the curve)",
                 fontsize=9)


def _scatter(spec, rows, fig_spec: Figure, ax, plt):
    dx, dy = spec.dimension(fig_spec.x), spec.dimension(fig_spec.y)
    px, _, tx, lx = _axis(dx, rows)
    py, _, ty, ly = _axis(dy, rows)
    outc = np.array([_outcome(spec, r) for r in rows])
    # every outcome gets a marker: a status without a colour of its own (none today) in grey
    names = list(_STATUS_COLORS) + sorted(set(outc) - set(_STATUS_COLORS))
    for name in names:
        color = _STATUS_COLORS.get(name, "tab:gray")
        sel = outc == name
        if sel.any():
            label = name
            if spec.failure.metric is not None:  # a study with a threshold: name what it bounds
                what = _metric_label(spec.failure.metric)
                label = (f"ok but {what} > {spec.failure.above:g}" if name == "threshold" else
                         f"{name} ({what} > {spec.failure.above:g} at the horizon)"
                         if name in ("slow convergence", "persistent error", "threshold missed") else name)
            ax.scatter(px[sel], py[sel], s=10 if len(rows) > 300 else 22, c=color, alpha=0.7,
                       label="\n".join(textwrap.wrap(f"{label} ({int(sel.sum())})", 34)), edgecolors="none")
    if lx:
        ax.set_xscale("log")
    if ly:
        ax.set_yscale("log")
    if tx:
        ax.set_xticks(np.arange(len(tx)), tx)
    if ty:
        ax.set_yticks(np.arange(len(ty)), ty)
    plain_log_ticks(ax)
    _value_ticks(ax, dx, dy)  # after: a handful of explicit values keep their own ticks
    ax.set_xlabel(_label(spec, dx.name))
    ax.set_ylabel(_label(spec, dy.name))
    # beside the axes: inside, the legend covered the samples of a corner (draw_figures widens the figure)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    ax.set_title(f"{spec.name}: outcome of each sample", fontsize=9)


def draw_figures(spec: StudySpec, rows: Sequence[dict], out: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    drawn = []
    for f in spec.figures:
        # a scatter's legend stands beside its axes: the figure is wider by that much
        fig, ax = plt.subplots(figsize=(8.6 if f.kind == "failure-scatter" else 6.4, 4.8))
        sel = [r for r in rows if f.selects(r)]
        {"heatmap": _heatmap, "cdf": _cdf, "failure-scatter": _scatter}[f.kind](spec, sel, f, ax, plt)
        if f.where:
            ax.set_title(ax.get_title() + "\n" + ", ".join(f"{k} = {v}" for k, v in f.where), fontsize=8)
        fig.tight_layout()
        save_figure(fig, out / f.filename, dpi=100)   # temp + rename: never half a PNG under its name
        plt.close(fig)
        drawn.append(f.filename)
    return drawn


# ---------------------------------------------------------------------------------------------
# README
# ---------------------------------------------------------------------------------------------


def _g(v, digits=3) -> str:
    if v is None:
        return "–"
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_g(x, digits) for x in v) + ")"
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return str(v)
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    return str(v)


def _key_of(entry: dict, names: Sequence[str]):
    for n in names:
        if n in entry:
            return n, entry[n]
    return None, None


def _kind_rates(rates: dict[str, dict[str, float]]) -> str:
    """The README's clause on the measured envelope rates of the failures of each kind."""
    parts = [f"{k}: error envelope decay rate {_g(r['min'], 3)}–{_g(r['max'], 3)} 1/s (median {_g(r['median'], 3)})"
             for k, r in rates.items()]
    return (" Measured over the second half of the horizon after the last event (maglev/asymptotic.py): "
            + "; ".join(parts) + ".") if parts else ""


def _bisected_lines(spec: StudySpec, s: dict[str, Any]) -> list[str]:
    """The README's section on the boundary bisected between grid values, per failure kind."""
    bis = s.get("failure_boundary_bisected")
    if not bis:
        return []
    along, by = spec.boundary
    lines = ["## Boundaries between grid points, by failure kind", "",
             f"Each change of outcome (ok, or a failure kind) between two neighbouring grid values of `{along}` was "
             f"bisected {spec.boundary_bisect} times (each probe simulated and given its kind as the samples are).", "",
             "| " + " | ".join(f"`{b}`" for b in by) + f" | below | above | grid bracket | `{along}` boundary | resolution |",
             "|" + "---|" * (len(by) + 5)]
    for e in bis:
        if "boundary" not in e:
            continue
        lines.append("| " + " | ".join(_g(e[b]) for b in by) + f" | {e['below']} | {e['above']} | "
                     f"[{_g(e['grid_bracket'][0], 4)}, {_g(e['grid_bracket'][1], 4)}] | {_g(e['boundary'], 6)} | "
                     f"{_g(e['resolution'], 2)} |")
    return lines + [""]


def _windup_lines(s: dict[str, Any]) -> list[str]:
    """The README's section on adaptation wind-up, said only of the runs that show it."""
    w = s.get("windup")
    if not w:
        return []
    zr, zm, cl = w["zeta_hat_max_over_zeta"], w["zeta_hat_max_kg"], w["zero_clip_s"]
    lines = ["## The estimate in the threshold failures", "",
             f"Over the {w['n']} failed runs that ended ok ({', '.join(f'{v} {k}' for k, v in w['kinds'].items())}): "
             f"zeta_hat peaked at {_g(zm[0], 3)}–{_g(zm[2], 3)} kg (median {_g(zm[1], 3)}), {_g(zr[0], 3)}–{_g(zr[2], 3)} "
             f"times the true zeta = M/varpi (median {_g(zr[1], 3)}); the commanded current sat on its zero clip for "
             f"{_g(cl[0], 3)}–{_g(cl[2], 3)} s (median {_g(cl[1], 3)})."]
    nw, nu = w.get("wound_up", 0), w.get("below_zeta", 0)
    if nw:
        lines[-1] += (f" {nw} of them wound up (time on the clip, and zeta_hat above zeta): eq (21) integrates "
                      "lambda s gamma while the square root of eq (20) has no real value and the magnet cannot be "
                      "pulled; afterwards the wound-up estimate holds the error near the plateau where zeta_hat gamma "
                      "carries the weight (gamma small, e ≈ -g_eq / (k c) at rest) and unwinds only at the rate eq (21) "
                      "allows there: a property of eqs (20)-(21) with a unilateral actuator that the paper does not "
                      "discuss.")
    if nu:
        lines[-1] += (f" {nu} of them end with zeta_hat still below zeta: the estimate is slow to climb (no "
                      "wind-up).")
    lines[-1] += (" The same samples with the law's projection option (gains.adaptation = projection: zeta_hat frozen "
                  "while the law is infeasible; not the paper's law): "
                  + ", ".join(f"{v} {k}" for k, v in w["with_projection"].items()) + ".")
    return lines + [""]


def render_readme(spec: StudySpec, s: dict[str, Any], command: str) -> str:
    n = s["n_samples"]
    c = {k: v for k, v in s["counts"].items() if v}
    lines = [f"# Study `{spec.name}`", ""]
    if s.get("partial"):
        changed = ", ".join(f"{k} {v}" for k, v in s["selection"].items())
        lines += [f"**Partial run**: the spec's design changed on the command line ({changed}); not the study "
                  "the spec defines.", ""]
    lines += [f"**Question.** {spec.question}", ""]
    if spec.description:
        lines += [spec.description, ""]
    dims = []
    for d in spec.dimensions:
        if d.values is not None:
            dims.append(f"`{d.name}` ∈ {{{', '.join(map(str, d.values))}}}")
        else:
            dims.append(f"`{d.name}` ∈ [{d.low:g}, {d.high:g}] ({d.distribution}"
                        + (f", {len(d.grid(spec._grid_points(d)))} points" if spec.sampler.kind == 'grid' else "") + ")")
        if d.also:
            dims[-1] += f" (also sets {', '.join('`' + a + '`' for a in d.also)})"
    base = ", ".join(f"`{k}` = {v}" for k, v in spec.base.items()) or "the paper's defaults"
    if spec.preset:
        base = f"preset `{spec.preset}` (maglev.presets), with: {base}"
    lines += ["## Setup", "",
              f"- Base scenario: {base}.",
              f"- Dimensions: {'; '.join(dims)}.",
              f"- Sampler: {spec.sampler.kind}, {n} samples, root seed {spec.sampler.seed} "
              f"(per-sample seeds `SeedSequence({spec.sampler.seed}).spawn({n})`), spec hash `{s['spec_hash']}`.",
              f"- Failure: status in {{{', '.join(spec.failure.statuses)}}}"
              + (f", or an ok run with `{spec.failure.metric}` > {spec.failure.above:g} (or undefined)" if spec.failure.metric else "") + ".",
              f"- Reproduce: `{command}`", ""]

    lines += ["## What the data answer", ""]
    nf = s["n_failures"]
    lines.append(f"- {n} samples: " + ", ".join(f"{v} {k}" for k, v in c.items())
                 + f"; {nf} failures by the definition above ({100.0 * nf / n:.1f} %)." if n else "- no samples.")
    fk = s.get("failure_kinds")
    if fk:
        lines.append("- failures by kind (studies/failures.py): " + ", ".join(f"{v} {k}" for k, v in fk.items())
                     + "." + _kind_rates(s.get("failure_kind_rates") or {}))
    fb = s.get("failure_boundary")
    if fb:
        along = spec.boundary[0]
        by = spec.boundary[1]
        for e in fb:
            where = ""
            if by:
                where = "at " + ", ".join(f"`{b}` = {_g(e[b])}" for b in by) + ": "
            if e.get("failure_kinds"):
                where += "(" + ", ".join(f"{v} {k}" for k, v in e["failure_kinds"].items()) + ") "
            if e["threshold"] is None:
                lines.append(f"- {where}{e['direction']} ({e['n_fail']} of {e['n']} failed).")
            elif e["misclassified"] == 0:
                lines.append(f"- {where}{e['direction']} `{along}` ≈ {_g(e['threshold'], 4)} "
                             f"(between {_g(e['bracket'][0], 4)} and {_g(e['bracket'][1], 4)}; "
                             f"{e['n_fail']} of {e['n']} failed; a clean single threshold).")
            else:
                iv = e.get("ok_intervals", [])
                ivs = ", ".join(f"[{_g(a, 4)}, {_g(b, 4)}]" for a, b in iv[:4]) + (" …" if len(iv) > 4 else "")
                lines.append(f"- {where}{e['n_fail']} of {e['n']} failed; no single threshold separates them "
                             f"(best: {e['direction']} {_g(e['threshold'], 4)}, {e['misclassified']} samples on the "
                             f"wrong side); `{along}` ranges where every sample succeeded: {ivs or 'none'}.")
    q = s["quantiles_succeeded"].get(spec.primary, {})
    if q.get("n_finite"):
        lines.append(f"- `{spec.primary}` over the runs that succeeded ({q['n_finite']} with a value): "
                     f"median {_g(q['q50'], 4)}, 5–95 % {_g(q['q05'], 4)} – {_g(q['q95'], 4)}, "
                     f"max {_g(q['q100'], 4)}.")
    qf = s["quantiles_failed"].get(spec.primary, {})
    if qf.get("n_finite"):
        lines.append(f"- `{spec.primary}` over the failed runs ({qf['n_finite']} with a value; a run that "
                     f"ended early stops its metrics there): median {_g(qf['q50'], 4)}, "
                     f"5–95 % {_g(qf['q05'], 4)} – {_g(qf['q95'], 4)}, max {_g(qf['q100'], 4)}.")
    rc = s["rank_correlations"]["spearman"]
    ranked = sorted(((k, v) for k, v in rc.items() if v is not None), key=lambda kv: -abs(kv[1]))
    if ranked:
        lines.append(f"- Monotone influence on `{spec.primary}` (Spearman ρ over ok runs): "
                     + ", ".join(f"`{k}` {v:+.2f}" for k, v in ranked) + ".")
    sob = s.get("sobol")
    if sob:
        for m, e in sob["metrics"].items():
            if "total_order" not in e:
                lines.append(f"- Sobol indices of `{m}`: {e.get('note')}.")
                continue
            parts = []
            for k in sob["dimensions"]:
                lo, hi = e.get("total_order_ci95", {}).get(k, (None, None))
                ci = f" [{_g(lo, 2)}, {_g(hi, 2)}]" if lo is not None else ""
                parts.append(f"`{k}` S1 = {e['first_order'][k]:.2f}, ST = {e['total_order'][k]:.2f}{ci}")
            lines.append(f"- Sobol indices of `{m}` ({e['n_used']} base samples used, {e['n_dropped']} "
                         f"dropped for a failed run): " + "; ".join(parts) + " (ST with its bootstrap 95 % interval).")
    lines.append("")

    lines += ["## Per level", "", "Median of each kept metric over the runs that succeeded, by level of "
              "one dimension (ranges are quantile bins of a continuous dimension); the last column is "
              f"the median of `{spec.primary}` over the failed runs.", ""]
    for dname, lev in s["levels"].items():
        shown = list(spec.metrics)[:5]
        lines.append(f"`{dname}`:")
        lines.append("")
        lines.append("| level | n | failed | " + " | ".join(shown) + f" | {spec.primary} (failed) |")
        lines.append("|---|---|---|" + "---|" * (len(shown) + 1))
        for e in lev:
            _, val = _key_of(e, [dname])
            med = e["median_succeeded"]
            lines.append(f"| {_g(val, 4)} | {e['n']} | {e['n_fail']} | "
                         + " | ".join(_g(med[m], 3) for m in shown)
                         + f" | {_g(e['median_failed'][spec.primary], 3)} |")
        lines.append("")
    if spec.figures:
        lines += ["## Figures", ""]
        for f in spec.figures:
            lines.append(f"![{f.kind}]({f.filename})")
        lines.append("")
    lines += _bisected_lines(spec, s) + _windup_lines(s)
    lines += ["Files: `summary.json` (counts, quantiles, boundary, indices, provenance); `samples.csv` "
              "(one row per sample; regenerate with the command above).", ""]
    return "\n".join(lines)


def write_outputs(run) -> dict[str, Any]:

    out = Path(run.out_dir)
    csv_path = out / "samples.csv"
    digest = hashlib.sha256(csv_path.read_bytes()).hexdigest()
    _, rows = read_samples(csv_path)
    bisected = None
    if run.spec.boundary is not None and run.spec.boundary_bisect:
        base = run.spec.base_scenario()
        along = run.spec.boundary[0]

        def scenario_at(row: dict, x: float):
            return base.with_updates(updates_for(run.spec, {**row, along: x}, int(row["seed"])))

        bisected = F.bisect_boundaries(run.spec, rows, scenario_at, run.spec.boundary_bisect)
    summary = summarize(run, rows, digest, bisected)
    write_json(out / "summary.json", summary)
    drawn = set(draw_figures(run.spec, rows, out))
    for old in out.glob("*.png"):  # figures an earlier version of the spec drew
        if old.name not in drawn:
            old.unlink()
    atomic_write_text(out / "README.md", render_readme(run.spec, summary, reproduce_command(run.spec)))
    return summary


def reproduce_command(spec: StudySpec) -> str:
    src = spec.source
    builtin = src and Path(src).resolve() == builtin_path(spec.name).resolve()
    cmd = f"maglev-ftc study {spec.name if builtin else (src or spec.name)}"
    sm = spec.sampler
    if sm.grid_total is not None:
        cmd += f" --samples {sm.grid_total}"
    elif sm.kind != "grid":
        cmd += f" --samples {sm.samples}"
    return cmd + f" --seed {sm.seed}"




# ---------------------------------------------------------------------------------------------
# the overview of the built-in studies (the generated block of docs/studies.md), from their summaries
# ---------------------------------------------------------------------------------------------


def _compact_boundary(spec: StudySpec, fb: list[dict]) -> str:
    along, by = spec.boundary
    parts = []
    for e in fb:
        key = ", ".join(f"{b.split('.')[-1]} = {_g(e[b])}" for b in by) or "all"
        if e["threshold"] is None:
            parts.append(f"{key}: {e['direction']}")
        elif e["misclassified"] == 0:
            parts.append(f"{key}: {e['direction']} {_g(e['threshold'], 3)}")
        else:
            iv = e.get("ok_intervals", [])
            parts.append(f"{key}: ok only on " + ", ".join(f"[{_g(a, 3)}, {_g(b, 3)}]" for a, b in iv[:3])
                         + (" …" if len(iv) > 3 else ""))
    # consecutive groups with the same result are listed once: "lam = 100 … lam = 1e+06: no failure"
    merged: list[list[str]] = []
    for p in parts:
        key, _, res = p.partition(": ")
        if merged and merged[-1][2] == res:
            merged[-1][1] = key
        else:
            merged.append([key, key, res])
    text = "; ".join(f"{a}: {r}" if a == b else f"{a} … {b}: {r}" for a, b, r in merged)
    return f"`{along}` boundary — " + text


def overview_markdown(results_dir: Path | None = None) -> str:
    """One paragraph per built-in study with committed results: the question and what the
    committed summary says (counts, boundary, Sobol indices, the primary metric). Links are
    relative to ``docs/`` (the page the block lives in)."""
    root = Path(results_dir) if results_dir else repo_root() / "results" / "studies"
    out = []
    for name in builtin_names():
        p = root / name / "summary.json"
        if not p.exists():
            out.append(f"- **{name}**: not run yet.")
            continue
        s = json.loads(p.read_text())
        spec = load_spec(builtin_path(name))
        c = ", ".join(f"{v} {k}" for k, v in s["counts"].items() if v)
        kinds = ", ".join(f"{v} {k}" for k, v in (s.get("failure_kinds") or {}).items())
        bits = [f"{s['n_samples']} samples ({s['sampler']}): {c}; {s['n_failures']} failures"
                + (f" ({kinds})" if kinds else "")]
        if s.get("failure_boundary"):
            bits.append(_compact_boundary(spec, s["failure_boundary"]))
        bis = [e for e in (s.get("failure_boundary_bisected") or []) if "boundary" in e]
        if bis:
            seen = {}
            for e in bis:  # one per pair of kinds (groups that agree are one statement)
                seen.setdefault((e["below"], e["above"], round(e["boundary"], 9)), e)
            bits.append(f"`{spec.boundary[0]}` bisected to {_g(bis[0]['resolution'], 2)}: " + ", ".join(
                f"{e['below']} / {e['above']} at {_g(e['boundary'], 5)}" for e in seen.values()))
        if s.get("sobol"):
            for m, e in s["sobol"]["metrics"].items():
                if "total_order" in e:
                    bits.append(f"total Sobol indices of `{m}`: " + ", ".join(
                        f"{k.split('.')[-1]} {v:.2f}" for k, v in e["total_order"].items()))
        q = s["quantiles_succeeded"].get(spec.primary, {})
        if q.get("n_finite"):
            bits.append(f"`{spec.primary}` (succeeded runs) median {_g(q['q50'], 3)}, 95 % {_g(q['q95'], 3)}, "
                        f"max {_g(q['q100'], 3)}")
        out.append(f"- **[{name}](../results/studies/{name}/README.md)** — {spec.question}\n  "
                   + "; ".join(bits) + ".")
    return "\n".join(out)


OVERVIEW_BEGIN, OVERVIEW_END = "<!-- BEGIN studies-overview -->", "<!-- END studies-overview -->"


def update_overview(page: Path | None = None, results_dir: Path | None = None) -> None:
    """Rewrite only the generated block of ``docs/studies.md`` (between :data:`OVERVIEW_BEGIN`
    and :data:`OVERVIEW_END`) with :func:`overview_markdown` of the committed summaries. A
    developer action, run from the checkout's root after the built-in studies were re-run."""
    page = Path(page) if page else repo_root() / "docs" / "studies.md"
    text = page.read_text()
    i, j = text.find(OVERVIEW_BEGIN), text.find(OVERVIEW_END)
    if i < 0 or j < i:
        raise ValueError(f"{page}: no {OVERVIEW_BEGIN} ... {OVERVIEW_END} block")
    atomic_write_text(page, text[:i + len(OVERVIEW_BEGIN)] + "\n" + overview_markdown(results_dir) + "\n" + text[j:])
