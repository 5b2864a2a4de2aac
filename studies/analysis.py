"""What a study's samples say: counts, quantiles, the failure boundary, rank correlations,
per-level tables and Sobol indices. Pure functions of the rows of ``samples.csv``.

Sobol indices: first-order (Saltelli 2010) and total (Jansen 1999) estimators, the formulas of
:func:`scipy.stats.sobol_indices` (checked against it in the tests), on the study's own A, B and
AB_i evaluations, with bootstrap 95 % confidence intervals.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from .spec import STATUS_VALUES, Dimension, StudySpec

__all__ = ["is_failure", "status_counts", "quantiles", "failure_boundary", "rank_correlations",
           "levels", "sobol", "saltelli_jansen", "QUANTILES"]

QUANTILES = (0.0, 0.05, 0.25, 0.5, 0.75, 0.95, 1.0)
_STATUS_ORDER = STATUS_VALUES   # the core's statuses, then "error" (a sample the core refused)


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def is_failure(spec: StudySpec, row: dict[str, Any]) -> bool:
    """The spec's failure definition: a listed status, or the threshold metric above its bound
    (or undefined) on a run that otherwise ended ok."""
    if row["status"] in spec.failure.statuses:
        return True
    f = spec.failure
    if f.metric is not None and row["status"] == "ok":
        v = row[f.metric]
        return not _finite(v) or v > f.above
    return False


def status_counts(rows: Sequence[dict]) -> dict[str, int]:
    out = {s: 0 for s in _STATUS_ORDER}
    for r in rows:
        out[r["status"]] = out.get(r["status"], 0) + 1
    return out


def quantiles(rows: Sequence[dict], metrics: Sequence[str]) -> dict[str, dict[str, Any]]:
    """Per metric: number of samples, number with a finite value, and quantiles of those."""
    out = {}
    for m in metrics:
        vals = np.array([r[m] for r in rows if _finite(r[m])], dtype=float)
        entry: dict[str, Any] = {"n": len(rows), "n_finite": int(vals.size)}
        if vals.size:
            qs = np.quantile(vals, QUANTILES)
            entry.update({f"q{int(round(100 * q)):02d}": float(v) for q, v in zip(QUANTILES, qs)})
            entry["mean"] = float(vals.mean())
        out[m] = entry
    return out


def _num_values(rows, name) -> np.ndarray:
    return np.array([float(r[name]) for r in rows], dtype=float)


def _is_discrete(dim: Dimension, vals: np.ndarray, limit: int = 16) -> bool:
    return (not dim.numeric) or len(np.unique(vals)) <= limit


def _groups_multi(spec: StudySpec, rows: Sequence[dict], by: Sequence[str], bins: int = 8):
    """Rows grouped by several dimensions (the product of their groups)."""
    groups = [({}, list(rows))]
    for name in by:
        groups = [({**key, **k2}, sel2) for key, sel in groups for k2, sel2 in _groups(spec, sel, name, bins)
                  if sel2]
    return groups


def _groups(spec: StudySpec, rows: Sequence[dict], by: str | None, bins: int = 8):
    """Rows grouped by a dimension: by distinct value when few, else by quantile bins."""
    if by is None:
        return [({"all": True}, list(rows))]
    dim = spec.dimension(by)
    if not dim.numeric:
        order = list(dict.fromkeys(dim.values))
        return [({by: v}, [r for r in rows if r[by] == v]) for v in order]
    vals = _num_values(rows, by)
    if _is_discrete(dim, vals):
        return [({by: float(v) if dim.kind != "int" else int(v)}, [r for r, x in zip(rows, vals) if x == v])
                for v in np.unique(vals)]
    edges = np.quantile(vals, np.linspace(0, 1, bins + 1))
    out = []
    for k in range(bins):
        lo, hi = edges[k], edges[k + 1]
        sel = [r for r, x in zip(rows, vals) if (lo <= x < hi) or (k == bins - 1 and x == hi)]
        out.append(({by: [float(lo), float(hi)]}, sel))
    return out


def _stump(x: np.ndarray, fail: np.ndarray, log: bool) -> dict[str, Any]:
    """The threshold on x that best separates failures from successes (a decision stump):
    'fail below t' or 'fail above t', with the number of samples it misclassifies."""
    n, nf = len(x), int(fail.sum())
    res: dict[str, Any] = {"n": n, "n_fail": nf}
    if nf == 0:
        return {**res, "threshold": None, "direction": "no failure", "misclassified": 0}
    if nf == n:
        return {**res, "threshold": None, "direction": "all fail", "misclassified": 0}
    order = np.argsort(x, kind="stable")
    xs, fs = x[order], fail[order].astype(int)
    # cut k: the first k samples (smallest x) on one side; only cuts between distinct values
    fails_left = np.concatenate([[0], np.cumsum(fs)])
    oks_left = np.arange(n + 1) - fails_left
    err_below = (oks_left) + (nf - fails_left)          # fail iff x < t
    err_above = (fails_left) + ((n - nf) - oks_left)    # fail iff x > t
    valid = np.ones(n + 1, bool)
    valid[1:n] = xs[1:] != xs[:-1]
    valid[0] = valid[n] = False
    best = None
    for errs, direction in ((err_below, "fail below"), (err_above, "fail above")):
        e = np.where(valid, errs, n + 1)
        k = int(np.argmin(e))
        if best is None or e[k] < best[0]:
            best = (int(e[k]), k, direction)
    e, k, direction = best
    lo, hi = float(xs[k - 1]), float(xs[k])
    t = math.sqrt(lo * hi) if (log and lo > 0) else 0.5 * (lo + hi)
    return {**res, "threshold": t, "bracket": [lo, hi], "direction": direction, "misclassified": e,
            "ok_intervals": _ok_intervals(xs, fs.astype(bool))}


def _ok_intervals(xs: np.ndarray, fail_sorted: np.ndarray) -> list[list[float]]:
    """Ranges [first, last] of x over which consecutive samples (sorted by x) all succeed; a
    value of x shared by a failing sample ends a range. Describes two-sided or fragmented
    boundaries that a single threshold cannot."""
    vals, inv = np.unique(xs, return_inverse=True)
    bad = np.zeros(len(vals), bool)
    np.logical_or.at(bad, inv, fail_sorted)
    out, start = [], None
    for i, b in enumerate(bad):
        if not b and start is None:
            start = i
        if b and start is not None:
            out.append([float(vals[start]), float(vals[i - 1])])
            start = None
    if start is not None:
        out.append([float(vals[start]), float(vals[-1])])
    return out


def failure_boundary(spec: StudySpec, rows: Sequence[dict]) -> list[dict[str, Any]] | None:
    """Per group of ``boundary.by``: the threshold of ``boundary.along`` between failure and
    success (decision stump), with the samples it misclassifies (0: a clean boundary)."""
    if spec.boundary is None:
        return None
    along, by = spec.boundary
    dim = spec.dimension(along)
    out = []
    for key, sel in _groups_multi(spec, rows, by):
        if not sel:
            continue
        x = _num_values(sel, along)
        fail = np.array([is_failure(spec, r) for r in sel])
        kinds: dict[str, int] = {}
        for r in sel:
            if r.get("failure_kind"):
                kinds[r["failure_kind"]] = kinds.get(r["failure_kind"], 0) + 1
        out.append({**key, "along": along, **_stump(x, fail, dim.log), "failure_kinds": kinds})
    return out


def rank_correlations(spec: StudySpec, rows: Sequence[dict], metric: str) -> dict[str, Any]:
    """Spearman rank correlation of each numeric dimension with ``metric`` over the samples
    that ended ok with a finite value (monotone influence, not variance share)."""
    from scipy.stats import spearmanr

    sel = [r for r in rows if r["status"] == "ok" and _finite(r[metric])]
    out = {}
    for d in spec.dimensions:
        if not d.numeric or len(sel) < 3:
            continue
        x = _num_values(sel, d.name)
        y = np.array([r[metric] for r in sel], dtype=float)
        if np.ptp(x) == 0 or np.ptp(y) == 0:
            out[d.name] = None
            continue
        rho = spearmanr(x, y).statistic
        out[d.name] = None if not math.isfinite(rho) else float(rho)
    return {"metric": metric, "n": len(sel), "spearman": out}


def levels(spec: StudySpec, rows: Sequence[dict], by: str) -> list[dict[str, Any]]:
    """Per level of one dimension: samples, failures, and the median of every kept metric over
    the samples that succeeded (not a failure by the spec's definition) and over the failed ones."""
    out = []
    for key, sel in _groups(spec, rows, by):
        if not sel:
            continue
        failed = [r for r in sel if is_failure(spec, r)]
        ok = [r for r in sel if not is_failure(spec, r)]
        med, med_f = {}, {}
        for m in spec.metrics:
            v = [r[m] for r in ok if _finite(r[m])]
            med[m] = float(np.median(v)) if v else None
            v = [r[m] for r in failed if _finite(r[m])]
            med_f[m] = float(np.median(v)) if v else None
        out.append({**key, "n": len(sel), "n_fail": len(failed), "median_succeeded": med, "median_failed": med_f})
    return out


def saltelli_jansen(f_a: np.ndarray, f_b: np.ndarray, f_ab: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First-order (Saltelli 2010) and total (Jansen 1999) Sobol indices from f_A, f_B (n,) and
    f_AB (d, n): the formulas of scipy.stats.sobol_indices' ``saltelli_2010`` method, here
    usable with any n (scipy requires a power of 2, which dropping failed runs would break).
    As there, the outputs are first centred on the mean of f_A and f_B (Sobol' and Levitan
    1999), which reduces the variance of the first-order estimator."""
    mean = np.mean(np.concatenate([f_a, f_b]))
    f_a, f_b, f_ab = f_a - mean, f_b - mean, f_ab - mean
    var = np.var(np.concatenate([f_a, f_b]))
    first = np.mean(f_b * (f_ab - f_a), axis=-1) / var
    total = 0.5 * np.mean((f_a - f_ab) ** 2, axis=-1) / var
    return first, total


def sobol(spec: StudySpec, rows: Sequence[dict], bootstrap: int = 500) -> dict[str, Any] | None:
    """First-order and total Sobol indices of each requested metric over the dimensions, with
    percentile-bootstrap 95 % intervals (resampling base samples; generator seeded from the
    study's root seed, so the summary is reproducible).

    Base samples whose A, B or any AB_i evaluation has no finite value (a failed run) are left
    out, all blocks together; how many is reported. At least 8 must remain."""
    if not spec.sobol_metrics:
        return None
    d = len(spec.dimensions)
    n = len(rows) // (d + 2)
    labels = ["A", "B"] + [f"AB{i + 1}" for i in range(d)]
    blocks = {lab: [r for r in rows if r["block"] == lab] for lab in labels}
    if any(len(v) != n for v in blocks.values()):
        raise ValueError("samples are not a complete Saltelli design")
    out: dict[str, Any] = {"n_base": n, "n_evaluations": len(rows), "dimensions": list(spec.dimension_names),
                           "estimator": "first order Saltelli (2010), total Jansen (1999); as scipy.stats.sobol_indices",
                           "bootstrap_resamples": bootstrap, "metrics": {}}
    rng = np.random.default_rng(np.random.SeedSequence(spec.sampler.seed, spawn_key=(2**32 + 1,)))
    for m in spec.sobol_metrics:
        fa = np.array([r[m] for r in blocks["A"]], dtype=float)
        fb = np.array([r[m] for r in blocks["B"]], dtype=float)
        fab = np.array([[r[m] for r in blocks[f"AB{i + 1}"]] for i in range(d)], dtype=float)
        keep = np.isfinite(fa) & np.isfinite(fb) & np.all(np.isfinite(fab), axis=0)
        entry: dict[str, Any] = {"n_used": int(keep.sum()), "n_dropped": int((~keep).sum())}
        fa, fb, fab = fa[keep], fb[keep], fab[:, keep]
        if keep.sum() >= 8 and np.var(np.concatenate([fa, fb])) > 0:
            first, total = saltelli_jansen(fa, fb, fab)
            names = spec.dimension_names
            entry["first_order"] = dict(zip(names, map(float, first)))
            entry["total_order"] = dict(zip(names, map(float, total)))
            if bootstrap:
                k = len(fa)
                boot_f, boot_t = np.empty((bootstrap, d)), np.empty((bootstrap, d))
                for b in range(bootstrap):
                    idx = rng.integers(0, k, k)
                    boot_f[b], boot_t[b] = saltelli_jansen(fa[idx], fb[idx], fab[:, idx])
                lo_f, hi_f = np.nanquantile(boot_f, [0.025, 0.975], axis=0)
                lo_t, hi_t = np.nanquantile(boot_t, [0.025, 0.975], axis=0)
                entry["first_order_ci95"] = {nm: [float(a), float(b)] for nm, a, b in zip(names, lo_f, hi_f)}
                entry["total_order_ci95"] = {nm: [float(a), float(b)] for nm, a, b in zip(names, lo_t, hi_t)}
        else:
            entry["note"] = "too few finite evaluations, or no variance, for the estimator"
        out["metrics"][m] = entry
    return out
