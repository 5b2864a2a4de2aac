"""Where the failures of a sampled claim live: a small exact decision tree on the space's cube.

For a claim whose Monte Carlo sample has failures, :func:`describe` fits a classification tree
of depth <= 3 on the random samples' cube coordinates (failure / success), exactly: at each node
every coordinate and every threshold between two neighbouring sample values is tried, and the
split with the smallest weighted Gini impurity is kept. The classes are weighted to balance
(failures are rare), so that a leaf counts as a *failure leaf* when its share of the failures
exceeds its share of the successes, i.e. when failures are denser there than in the space as a
whole. The failure region is the union of the failure leaves; each is a box of per-coordinate
intervals, given in the space's own units. Its measure under the sampling measure is exactly
the box's volume in the cube (the sampling measure is uniform there; a claim about part of the
space, e.g. both sides faulty, measures within that part); the counts give the
failure rate inside it with an exact 95 % interval.

A choice coordinate (sides, reference) is split only between its choices. A leaf has at least
:data:`MIN_LEAF` samples (or a thousandth of the sample, if more), so that the tree describes a
region rather than the single points in it.

:func:`plot` draws the failures and successes on the two coordinates the tree found most
informative (largest impurity decrease), with the failure leaves' projections.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from maglev.output import plain_log_ticks, save_figure
from maglev.paper import PLANT as _PAPER

from .binomial import interval
from .space import Dim, Space

MAX_DEPTH = 3
MIN_LEAF = 5


@dataclass
class Node:
    lo: np.ndarray
    hi: np.ndarray
    n: int
    k: int
    dim: int | None = None
    threshold: float | None = None
    children: list["Node"] = field(default_factory=list)


def _coords(space: Space, U: np.ndarray) -> np.ndarray:
    """Cube coordinates with each choice coordinate snapped to its choice's bin centre."""
    X = np.array(U, dtype=float, copy=True)
    for j, d in enumerate(space.dims):
        if d.scale == "choice":
            L = len(d.choices)
            X[:, j] = (np.minimum(np.floor(X[:, j] * L), L - 1) + 0.5) / L
    return X


def _gini(wf: np.ndarray, wo: np.ndarray) -> np.ndarray:
    tot = wf + wo
    with np.errstate(invalid="ignore", divide="ignore"):
        g = np.where(tot > 0, tot * (1.0 - (wf / tot) ** 2 - (wo / tot) ** 2), 0.0)
    return g


def _best_split(X: np.ndarray, y: np.ndarray, w_fail: float, w_ok: float, min_leaf: int):
    """(impurity decrease, coordinate, threshold) of the best split of these samples, or None."""
    n = len(y)
    if n < 2 * min_leaf:
        return None
    wf_all, wo_all = y.sum() * w_fail, (n - y.sum()) * w_ok
    parent = float(_gini(np.array(wf_all), np.array(wo_all)))
    best = None
    for j in range(X.shape[1]):
        order = np.argsort(X[:, j], kind="stable")
        xs, ys = X[order, j], y[order]
        cf = np.cumsum(ys) * w_fail
        co = np.cumsum(~ys) * w_ok
        pos = np.arange(min_leaf - 1, n - min_leaf)  # left = first pos+1 samples
        if len(pos) == 0:
            continue
        pos = pos[xs[pos] < xs[pos + 1]]
        if len(pos) == 0:
            continue
        imp = _gini(cf[pos], co[pos]) + _gini(wf_all - cf[pos], wo_all - co[pos])
        m = int(np.argmin(imp))
        gain = parent - float(imp[m])
        if gain > 1e-12 * max(parent, 1.0) and (best is None or gain > best[0]):
            p = pos[m]
            best = (gain, j, 0.5 * (xs[p] + xs[p + 1]))
    return best


def fit_tree(space: Space, U: np.ndarray, failed: np.ndarray, depth: int = MAX_DEPTH,
             min_leaf: int | None = None) -> tuple[Node, np.ndarray]:
    """The exact depth-limited tree; returns the root and each coordinate's impurity decrease."""
    X = _coords(space, U)
    y = np.asarray(failed, dtype=bool)
    n, k = len(y), int(y.sum())
    min_leaf = min_leaf or max(MIN_LEAF, n // 1000)
    w_fail = n / (2.0 * k) if k else 0.0
    w_ok = n / (2.0 * (n - k)) if n > k else 0.0
    importance = np.zeros(space.ndim)

    def grow(idx: np.ndarray, lo: np.ndarray, hi: np.ndarray, level: int) -> Node:
        node = Node(lo, hi, len(idx), int(y[idx].sum()))
        if level >= depth or node.k == 0 or node.k == node.n:
            return node
        split = _best_split(X[idx], y[idx], w_fail, w_ok, min_leaf)
        if split is None:
            return node
        gain, j, t = split
        importance[j] += gain
        node.dim, node.threshold = j, float(t)
        left = idx[X[idx, j] <= t]
        right = idx[X[idx, j] > t]
        hi_l, lo_r = hi.copy(), lo.copy()
        hi_l[j], lo_r[j] = t, t
        node.children = [grow(left, lo, hi_l, level + 1), grow(right, lo_r, hi, level + 1)]
        return node

    root = grow(np.arange(n), np.zeros(space.ndim), np.ones(space.ndim), 0)
    return root, importance


def leaves(node: Node) -> list[Node]:
    return [node] if not node.children else [lf for c in node.children for lf in leaves(c)]


def _fmt_value(d: Dim, u: float) -> str:
    v = d.value(u)
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def conditions(space: Space, lo: np.ndarray, hi: np.ndarray) -> list[str]:
    """The box [lo, hi] of the cube as conditions in the space's units (unbounded sides left out)."""
    out = []
    for j, d in enumerate(space.dims):
        a, b = float(lo[j]), float(hi[j])
        if a <= 0.0 and b >= 1.0:
            continue
        if d.scale == "choice":
            L = len(d.choices)
            chosen = [c for m, c in enumerate(d.choices) if a < (m + 0.5) / L <= b]
            out.append(f"{d.name} in {{{', '.join(map(str, chosen))}}}")
        elif a <= 0.0:
            out.append(f"{d.name} <= {_fmt_value(d, b)}")
        elif b >= 1.0:
            out.append(f"{d.name} > {_fmt_value(d, a)}")
        else:
            out.append(f"{_fmt_value(d, a)} < {d.name} <= {_fmt_value(d, b)}")
    return out


def _volume(space: Space, lo: np.ndarray, hi: np.ndarray, present: dict[int, list[int]]) -> float:
    """The box's measure under the sampling measure (uniform on the cube), within the claim's
    population: a choice coordinate counts the share of the choices present in the sample
    (``present``: coordinate -> choice indices; e.g. only 'both' for a claim about two faulty
    sides) that lie in the box."""
    vol = 1.0
    for j, d in enumerate(space.dims):
        if d.scale == "choice":
            L = len(d.choices)
            seen = present[j]
            vol *= sum(lo[j] < (m + 0.5) / L <= hi[j] for m in seen) / len(seen)
        else:
            vol *= max(0.0, min(1.0, hi[j]) - max(0.0, lo[j]))
    return vol


def _ci(k: int, n: int) -> list[float] | None:
    ci = interval(k, n)
    return None if ci is None else [ci[0], ci[1]]


def describe(space: Space, U: np.ndarray, failed: np.ndarray, violated: list[tuple[str, ...]],
             population: str = "every sample of the space") -> dict[str, Any]:
    """The failure region of one claim on one space from its random samples ``U`` (rows of the
    cube), their failure flags and the implicit premises each violated."""
    U = np.asarray(U, dtype=float)
    y = np.asarray(failed, dtype=bool)
    n, k = len(y), int(y.sum())
    root, imp = fit_tree(space, U, y)
    X = _coords(space, U)
    present = {j: sorted({int(x * len(d.choices)) for x in X[:, j]}) for j, d in enumerate(space.dims)
               if d.scale == "choice"}
    regions = []
    base = k / n if n else 0.0
    in_region = np.zeros(n, dtype=bool)
    for lf in leaves(root):
        if lf.k == 0 or lf.k / lf.n <= base:
            continue
        inside = np.all((X > lf.lo) | (lf.lo <= 0.0), axis=1) & np.all(X <= lf.hi, axis=1)
        in_region |= inside
        prem: dict[str, int] = {}
        for i in np.flatnonzero(inside & y):
            for p in violated[i] or ("none (meets every implicit premise)",):
                prem[p] = prem.get(p, 0) + 1
        regions.append({"conditions": conditions(space, lf.lo, lf.hi) or ["the whole space"],
                        "measure": _volume(space, lf.lo, lf.hi, present), "samples": lf.n,
                        "sample_share": lf.n / n, "sample_share_ci95": _ci(lf.n, n),
                        "failures": lf.k, "failure_rate": lf.k / lf.n, "failure_rate_ci95": _ci(lf.k, lf.n),
                        "share_of_failures": lf.k / k if k else None, "violated_premises": prem})
    regions.sort(key=lambda r: -r["failures"])
    order = [int(j) for j in np.argsort(-imp) if imp[j] > 0]
    # The failures' range on each coordinate the tree split on (the others are not informative).
    intervals = {}
    for j in order:
        d = space.dims[j]
        if d.scale == "choice":
            intervals[d.name] = sorted({str(d.value(u)) for u in U[y, j]})
        else:
            intervals[d.name] = [float(f"{d.value(float(U[y, j].min())):.4g}"),
                                 float(f"{d.value(float(U[y, j].max())):.4g}")]
    prem_all: dict[str, int] = {}
    for i in np.flatnonzero(y):
        for p in violated[i] or ("none (meets every implicit premise)",):
            prem_all[p] = prem_all.get(p, 0) + 1
    return {
        "space": space.name, "population": population, "samples": n, "failures": k,
        "failure_measure": base, "failure_measure_ci95": _ci(k, n),
        "tree": {"max_depth": MAX_DEPTH, "min_leaf": max(MIN_LEAF, n // 1000), "criterion": "Gini, classes balanced"},
        "regions": regions,
        "region_measure": sum(r["measure"] for r in regions),
        "failures_in_region": int((in_region & y).sum()),
        "samples_in_region": int(in_region.sum()),
        "failure_intervals": intervals,
        "informative_coordinates": [space.dims[j].name for j in order],
        "violated_premises": prem_all,
        "_plot": {"importance": imp.tolist(), "leaves": [(lf.lo.tolist(), lf.hi.tolist()) for lf in leaves(root)
                                                          if lf.k and lf.k / lf.n > base]},
    }


def _axis_values(d: Dim, u: np.ndarray) -> np.ndarray:
    if d.scale == "choice":
        L = len(d.choices)
        return np.minimum(np.floor(u * L), L - 1)
    return np.array([d.value(x) for x in u])


#: The claim spaces' coordinates (verify/space.py) in words, with their units.
COORDINATE_LABELS = {
    "sides": "faulty side(s)", "varpi_left": "left effectiveness varpi_1", "varpi_right": "right effectiveness varpi_2",
    "fault_time": "fault time [s]", "m1_scale": f"M1 / the paper's {_PAPER['m1']:g} kg",
    "m2_scale": f"M2 / the paper's {_PAPER['m2']:g} kg", "load_scale": f"M_h + M_c / the paper's {_PAPER['load_mass']:g} kg",
    "ks_scale": f"K_s / the paper's {_PAPER['ks']:g} N/m", "k": "gain k [1/s]",
    "c": "sliding slope c [1/s]", "lam": "adaptation gain lambda [kg s^3/m^2]", "reference": "reference",
    "target": "target gap [m]", "liftoff_duration": "lift-off duration [s]", "amplitude": "sine amplitude [m]",
    "omega": "sine frequency [rad/s]", "gap1": "initial left gap [m]", "gap2": "initial right gap [m]",
    "velocity1": "initial left velocity [m/s]", "velocity2": "initial right velocity [m/s]",
}


def coordinate_label(d) -> str:
    """A coordinate's axis label: its meaning and unit, and "(log scale)" where it is drawn so."""
    return COORDINATE_LABELS.get(d.name, d.name) + (" (log scale)" if d.scale == "log" else "")


def plot(space: Space, U: np.ndarray, failed: np.ndarray, region: dict, path, title: str,
         max_successes: int = 20000, seed: int = 0) -> None:
    """Failures and successes on the two most informative coordinates (written atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    U = np.asarray(U, dtype=float)
    y = np.asarray(failed, dtype=bool)
    names = [d.name for d in space.dims]
    top = list(region["informative_coordinates"][:2])
    if len(top) < 2:
        # only one coordinate split: pair it with the one whose failures span least of its range
        rest = [n for n in names if n not in top]
        spread = {n: float(np.ptp(U[y, names.index(n)])) if y.any() else 1.0 for n in rest}
        top += sorted(rest, key=lambda n: spread[n])[: 2 - len(top)]
    ja, jb = names.index(top[0]), names.index(top[1])
    da, db = space.dims[ja], space.dims[jb]
    ok = np.flatnonzero(~y)
    if len(ok) > max_successes:
        ok = np.sort(np.random.default_rng(seed).choice(ok, max_successes, replace=False))
    fig, ax = plt.subplots(figsize=(7.8, 5.0))  # the legend stands beside the axes
    jitter = np.random.default_rng(seed + 1)

    def xy(idx):
        x, v = _axis_values(da, U[idx, ja]), _axis_values(db, U[idx, jb])
        if da.scale == "choice":
            x = x + jitter.uniform(-0.3, 0.3, len(x))
        if db.scale == "choice":
            v = v + jitter.uniform(-0.3, 0.3, len(v))
        return x, v

    ax.scatter(*xy(ok), s=4, c="0.45", alpha=0.5, lw=0,
               label=f"success ({(~y).sum()}{', %d shown' % len(ok) if len(ok) < (~y).sum() else ''})")
    ax.scatter(*xy(np.flatnonzero(y)), s=9, c="tab:red", lw=0, label=f"failure ({y.sum()})")
    from matplotlib.patches import Rectangle

    for lo, hi in region["_plot"]["leaves"]:
        def edge(d, u):  # a choice's thresholds lie between bin centres: u L - 1/2 in index units
            return u * len(d.choices) - 0.5 if d.scale == "choice" else d.value(u)
        x0, x1 = edge(da, lo[ja]), edge(da, hi[ja])
        y0, y1 = edge(db, lo[jb]), edge(db, hi[jb])
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec="tab:red", lw=1.0, ls="--"))
    for d, setter, lim in ((da, ax.set_xscale, ax.set_xlim), (db, ax.set_yscale, ax.set_ylim)):
        if d.scale == "log":
            setter("log")
            lim(d.lo, d.hi)
        elif d.scale == "choice":
            lim(-0.5, len(d.choices) - 0.5)
        else:
            lim(d.lo, d.hi)
    if da.scale == "choice":
        ax.set_xticks(range(len(da.choices)), [str(c) for c in da.choices])
    if db.scale == "choice":
        ax.set_yticks(range(len(db.choices)), [str(c) for c in db.choices])
    ax.set_xlabel(coordinate_label(da))
    ax.set_ylabel(coordinate_label(db))
    plain_log_ticks(ax)  # 0.5 1 2, not 6x10^-1 2x10^0
    if da.scale == "choice":
        ax.set_xticks(range(len(da.choices)), [str(c) for c in da.choices])
    if db.scale == "choice":
        ax.set_yticks(range(len(db.choices)), [str(c) for c in db.choices])
    ax.set_title(title, fontsize=9)
    # beside the axes: inside, "best" still sat on failures in a corner of the space
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, fontsize=8, markerscale=2)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
