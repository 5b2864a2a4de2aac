"""Study specs: a parameter study described as data (TOML), validated before anything runs.

A spec names a base scenario (dotted-name updates of :class:`maglev.Scenario`), the dimensions
to vary (any settable parameter: a range with a distribution, or explicit values), a sampler
(grid, uniform random, Sobol or Latin hypercube from :mod:`scipy.stats.qmc`), the number of
samples, the metrics to keep, what counts as a failure, the figures to draw and, optionally,
Sobol sensitivity indices. Format (every key but ``question`` and ``dimensions`` optional)::

    name = "fault-gain-map"            # default: the file name
    question = "For which fault degree and adaptation gain does the law still converge?"
    preset = "realistic"               # optional: a maglev.presets bundle under the base updates

    [base]                             # dotted-name updates of the paper's scenario
    "fault_left.kind" = "abrupt"

    [sampler]
    kind = "grid"                      # grid | random | sobol | lhs
    samples = 400                      # random/sobol/lhs: N; grid: total cap (points per dim)
    seed = 1                           # root seed: per-sample seeds via SeedSequence(seed).spawn(N)

    [dimensions."fault_left.degree"]   # a range...
    low = 0.05
    high = 1.0
    distribution = "uniform"           # uniform | log-uniform
    points = 20                        # grid only
    also = ["fault_right.degree"]      # optional: parameters tied to the same value
    [dimensions."reference.kind"]      # ...or explicit values
    values = ["liftoff", "step"]

    [output]                           # default: every metric of the law(s) simulated
    metrics = ["peak_error_pct_after_fault_1", "settling_time_after_fault_s_1"]
    primary = "peak_error_pct_after_fault_1"

    [failure]                          # default: any status but ok
    statuses = ["contact", "drop", "diverged", "step-limit", "no-liftoff", "law-nonfinite", "wall-limit", "error"]
    metric = "tail_error_m_1"          # optional: also a failure when this metric is above
    above = 6e-4                       # the threshold (or NaN)

    [boundary]                         # estimate the fail/ok threshold of `along` per value of `by`
    along = "fault_left.degree"
    by = ["gains.lam"]                 # zero or more dimensions to group by
    bisect = 6                         # optional: bisect each transition between grid values 6 times

    [[figures]]
    kind = "heatmap"                   # heatmap (x, y, metric) | cdf (metric, group) | failure-scatter (x, y)
    where = { "reference.kind" = "liftoff" }   # optional: only these samples
    x = "fault_left.degree"
    y = "gains.lam"
    metric = "peak_error_pct_after_fault_1"

    [sobol]                            # first-order and total indices (sampler kind sobol or random)
    metrics = ["peak_error_pct_after_fault_1"]

Metrics are the keys of the core's flat metric dict (:func:`maglev.simulate.simulate_batch`):
the kernel's metrics of the law (:func:`maglev.simulate.metric_names`), which depend on the law
(``zeta_hat_final_1`` is the adaptive law's), and ``assumption1_held``, ``max_abs_xdd``,
``method``, ``rtol``. A spec may name any metric of the law of its base scenario or of a value of
its ``controller`` dimension; a sample whose law has no such metric records NaN. A failure
threshold, a figure's metric and Sobol indices need a numeric metric (not a flag or ``method``).
Statuses: :data:`maglev.simulate.STATUS_NAMES` and ``error`` (a sample the core refused).

A bad spec raises :class:`SpecError` (a :class:`maglev.ParameterError`, one line naming the key).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
import tomllib
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from maglev.params import ParameterError, Scenario, section_classes, settable_parameters
from maglev.simulate import ERROR_STATUS, STATUS_NAMES

__all__ = ["SpecError", "Dimension", "Sampler", "Failure", "Figure", "StudySpec", "load_spec",
           "parse_spec", "result_metrics", "builtin_names", "builtin_path", "resolve_spec", "design", "sample_seeds",
           "SAMPLER_KINDS", "FIGURE_KINDS", "MAX_SAMPLES"]

SAMPLER_KINDS = ("grid", "random", "sobol", "lhs")
DISTRIBUTIONS = ("uniform", "log-uniform")
FIGURE_KINDS = ("heatmap", "cdf", "failure-scatter")
STATUS_VALUES = (*STATUS_NAMES, ERROR_STATUS)
# The sampler's own stream is a SeedSequence child that no per-sample spawn can reach: spawned
# children carry spawn keys (0,), (1,), ... (n-1,), this one (2**32,).
_SAMPLER_SPAWN_KEY = 2**32
#: The most samples a study may have (``design`` and the per-sample seeds of 1e6 samples take
#: about 1 GB and 15 s on the 2-core development machine).
MAX_SAMPLES = 1_000_000
_TOP_KEYS = {"name", "question", "description", "preset", "base", "sampler", "dimensions", "output",
             "failure", "boundary", "figures", "sobol"}


class SpecError(ParameterError):
    """A spec the runner refuses; ``str(err)`` is ``KEY: what is wrong`` on one line."""


def result_metrics(controllers) -> dict[str, bool]:
    """Every metric a sample of these controllers can record (the keys of the core's flat
    metric dict but ``status``), in the core's order, each with whether it is numeric (not a
    flag or a name). The flat dict's keys beyond the kernel's metrics come from the core's own
    :func:`maglev.simulate.flat_metrics`, applied to a placeholder row."""
    from maglev.simulate import flat_metrics, metric_names

    out: dict[str, bool] = {}
    for c in controllers:
        sc = Scenario().with_updates({"controller": c})
        names = metric_names(sc.law)
        for k, v in flat_metrics(np.zeros(len(names)), names, sc).items():
            if k != "status":
                out.setdefault(k, not isinstance(v, (bool, str)))
    return out


def _param_kinds() -> dict[str, str]:
    kinds = {r["name"]: r.get("kind", "float") for r in settable_parameters()}
    kinds["controller"] = "choice"
    kinds["seed"] = "int"
    return kinds


@dataclass(frozen=True)
class Dimension:
    """One varied parameter: a range (low, high, distribution) or explicit values."""

    name: str
    low: float | None = None
    high: float | None = None
    distribution: str = "uniform"
    points: int | None = None
    values: tuple | None = None
    also: tuple[str, ...] = ()
    kind: str = "float"          # float | int | choice | bool: how a drawn number becomes a value

    @property
    def is_range(self) -> bool:
        return self.values is None

    @property
    def log(self) -> bool:
        return self.is_range and self.distribution == "log-uniform"

    @property
    def numeric(self) -> bool:
        return self.is_range or all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in self.values)

    def from_unit(self, u: np.ndarray) -> list:
        """Map points of [0, 1) to parameter values (inverse CDF of the distribution)."""
        u = np.asarray(u, dtype=float)
        if self.values is not None:
            k = len(self.values)
            idx = np.minimum((u * k).astype(np.int64), k - 1)
            return [self.values[i] for i in idx]
        if self.log:
            x = np.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
        else:
            x = self.low + u * (self.high - self.low)
        return [self._cast(v) for v in x]

    def grid(self, points: int | None = None) -> list:
        if self.values is not None:
            return list(self.values)
        n = points or self.points
        if n == 1:
            x = np.array([self.low])
        elif self.log:
            x = np.geomspace(self.low, self.high, n)
        else:
            x = np.linspace(self.low, self.high, n)
        return [self._cast(v) for v in x]

    def _cast(self, v):
        return int(round(float(v))) if self.kind == "int" else float(v)


@dataclass(frozen=True)
class Sampler:
    kind: str = "random"
    samples: int | None = None
    seed: int = 0
    scramble: bool = True
    grid_total: int | None = None   # --samples on a grid: points per ranged dimension from this total


@dataclass(frozen=True)
class Failure:
    statuses: tuple[str, ...] = tuple(s for s in STATUS_VALUES if s != "ok")
    metric: str | None = None
    above: float | None = None


@dataclass(frozen=True)
class Figure:
    kind: str
    x: str | None = None
    y: str | None = None
    metric: str | None = None
    group: str | None = None
    file: str | None = None
    where: tuple[tuple[str, Any], ...] = ()   # only the samples with these dimension values

    def selects(self, row: dict[str, Any]) -> bool:
        return all(row[k] == v for k, v in self.where)

    @property
    def filename(self) -> str:
        if self.file:
            return self.file
        parts = [self.kind] + [p.replace(".", "_") for p in (self.metric, self.x, self.y) if p]
        parts += [f"{k.replace('.', '_')}={v}" for k, v in self.where]
        return "-".join(parts) + ".png"


@dataclass(frozen=True)
class StudySpec:
    name: str
    question: str
    base: dict[str, Any]
    dimensions: tuple[Dimension, ...]
    sampler: Sampler
    metrics: tuple[str, ...]
    primary: str
    failure: Failure = field(default_factory=Failure)
    boundary: tuple[str, tuple[str, ...]] | None = None
    #: bisection steps on each transition of the boundary between two grid values (0: none):
    #: the boundary then resolves (grid step) / 2^bisect, per failure kind (studies/failures.py)
    boundary_bisect: int = 0
    figures: tuple[Figure, ...] = ()
    sobol_metrics: tuple[str, ...] = ()
    description: str = ""
    source: str = ""
    preset: str | None = None     # a maglev.presets bundle, already merged into ``base``

    def dimension(self, name: str) -> Dimension:
        return next(d for d in self.dimensions if d.name == name)

    @property
    def dimension_names(self) -> tuple[str, ...]:
        return tuple(d.name for d in self.dimensions)

    def base_scenario(self) -> Scenario:
        return Scenario().with_updates(self.base)

    def n_samples(self) -> int:
        """Rows of the study: the grid size, N, or N (d + 2) for a Sobol-indices design (counted,
        not built: exact for any size)."""
        if self.sampler.kind == "grid":
            return math.prod(len(d.values) if d.values is not None else self._grid_points(d)
                             for d in self.dimensions)
        n = int(self.sampler.samples)
        return n * (len(self.dimensions) + 2) if self.sobol_metrics else n

    def _grid_points(self, d: Dimension) -> int | None:
        """Points of a ranged grid dimension: the spec's, or as many as ``--samples`` allows."""
        if d.values is not None:
            return None
        cap = self.sampler.grid_total
        if cap is None:
            return d.points
        fixed = math.prod(len(x.values) for x in self.dimensions if x.values is not None)
        ranged = sum(1 for x in self.dimensions if x.values is None)
        return max(2, int(math.floor((cap / fixed) ** (1.0 / ranged) + 1e-9)))

    def with_overrides(self, samples: int | None = None, seed: int | None = None) -> "StudySpec":
        """The spec with ``--samples``/``--seed`` applied (validated like the file's values)."""
        sm = self.sampler
        if samples is not None:
            _check_samples("--samples", samples)
            if self.sobol_metrics and sm.kind == "sobol" and not _pow2(samples):
                raise SpecError("--samples", f"a Sobol-indices study needs a power of 2, got {samples}")
            if sm.kind == "grid":
                sm = replace(sm, grid_total=int(samples))
            else:
                sm = replace(sm, samples=int(samples))
        if seed is not None:
            _check_seed("--seed", seed)
            sm = replace(sm, seed=int(seed))
        out = replace(self, sampler=sm)
        _check_size("--samples", out)
        return out

    def canonical(self) -> dict[str, Any]:
        """Everything that determines the samples, as JSON-ready data (hashed for resume)."""
        d = asdict(self)
        d.pop("source", None)
        return json.loads(json.dumps(d, default=str))

    def hash(self) -> str:
        """Hash of what determines the samples (base, dimensions, sampler, kept metrics, Sobol
        design): checkpoints with this hash can be resumed; editing the question, failure
        definition, boundary or figures keeps it (a resume then only re-analyses)."""
        c = self.canonical()
        design_part = {k: c[k] for k in ("base", "dimensions", "sampler", "metrics", "sobol_metrics")}
        return _digest(design_part)

    def full_hash(self) -> str:
        """Hash of the whole spec (analysis and figures included)."""
        return _digest(self.canonical())


def _digest(obj) -> str:
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# ---------------------------------------------------------------------------------------------
# parsing and validation
# ---------------------------------------------------------------------------------------------


def _pow2(n: int) -> bool:
    return n > 0 and (n & (n - 1)) == 0


def _check_samples(key: str, n) -> None:
    if isinstance(n, bool) or not isinstance(n, int) or not 0 < n <= MAX_SAMPLES:
        raise SpecError(key, f"must be a positive integer number of samples, at most {MAX_SAMPLES:.0e}, got {n!r}")


def _check_size(key: str, spec: "StudySpec") -> None:
    n = spec.n_samples()
    if n > MAX_SAMPLES:
        raise SpecError(key, f"the study has {n:.3g} samples, at most {MAX_SAMPLES:.0e} (its design alone "
                        "takes about 1 GB and 15 s at that size): split it into several studies")


def _check_seed(key: str, s) -> None:
    if isinstance(s, bool) or not isinstance(s, int) or not 0 <= s < 2**63:
        raise SpecError(key, f"must be an integer in [0, 2^63), got {s!r}")


def _num(key: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise SpecError(key, f"must be a finite number, got {v!r}")
    return float(v)


def _table(key: str, v) -> dict:
    if not isinstance(v, dict):
        raise SpecError(key, f"must be a table, got {type(v).__name__}")
    return v


def _unknown(key: str, table: dict, allowed: set[str]) -> None:
    extra = sorted(set(table) - allowed)
    if extra:
        raise SpecError(f"{key}.{extra[0]}" if key else extra[0],
                        f"unknown key (allowed: {', '.join(sorted(allowed))})")


def _check_param(key: str, name: str, base: Scenario, value=None) -> None:
    """The parameter exists and, if a value is given, its own field accepts it.

    Only the field's own constraint is checked here; rules between fields (e.g. a delay needs
    a sample rate) depend on the other dimensions' values and are checked per sample, where a
    violation becomes that sample's recorded error."""
    if not isinstance(name, str):
        raise SpecError(key, f"parameter names are strings, got {name!r}")
    try:
        base.get(name)
        if value is None:
            return
        if name in ("controller", "seed"):
            base.with_updates({name: value})
            return
        section, field_name = _split(name)
        try:
            dataclasses.replace(base.section(section), **{field_name: value})
        except ParameterError as err:
            raise ParameterError(f"{section}.{err.name.rpartition('.')[2]}", err.detail) from None
    except ParameterError as err:
        raise SpecError(key, str(err)) from None


def _split(name: str) -> tuple[str, str]:
    """A dotted parameter name as (section prefix, field): the longest registered prefix, so
    ``solver.atol.position`` is field ``position`` of section ``solver.atol``."""
    for prefix in sorted(section_classes(), key=len, reverse=True):
        if name.startswith(prefix + "."):
            return prefix, name[len(prefix) + 1:]
    section, _, field_name = name.partition(".")
    return section, field_name


def _parse_dimension(name: str, t: dict, base: Scenario, kinds: dict[str, str], sampler_kind: str) -> Dimension:
    key = f"dimensions.{name}"
    _table(key, t)
    _unknown(key, t, {"low", "high", "distribution", "points", "values", "also"})
    if name == "seed":
        raise SpecError(key, "per-sample seeds come from sampler.seed via SeedSequence spawning; "
                        "vary a physical parameter instead")
    _check_param(key, name, base)
    also = t.get("also", [])
    if not isinstance(also, list):
        raise SpecError(f"{key}.also", "must be a list of parameter names")
    for a in also:
        _check_param(f"{key}.also", a, base)
    kind = kinds.get(name, "float")
    if "values" in t:
        if "low" in t or "high" in t:
            raise SpecError(f"{key}.values", "give either values or low/high, not both")
        vals = t["values"]
        if not isinstance(vals, list) or not vals:
            raise SpecError(f"{key}.values", "must be a non-empty list")
        for v in vals:
            for p in (name, *also):
                _check_param(f"{key}.values", p, base, v)
        return Dimension(name=name, values=tuple(vals), also=tuple(also), kind=kind)
    for k in ("low", "high"):
        if k not in t:
            raise SpecError(f"{key}.{k}", "missing (a range needs low and high, or give values)")
    if kind not in ("float", "int"):
        raise SpecError(key, f"{name} takes one of a set of values: give them as values = [...]")
    low, high = _num(f"{key}.low", t["low"]), _num(f"{key}.high", t["high"])
    if not low < high:
        raise SpecError(f"{key}.high", f"the range is empty or inverted: low = {low:g} must be < high = {high:g}")
    dist = t.get("distribution", "uniform")
    if dist not in DISTRIBUTIONS:
        raise SpecError(f"{key}.distribution", f"must be {'|'.join(DISTRIBUTIONS)}, got {dist!r}")
    if dist == "log-uniform" and low <= 0:
        raise SpecError(f"{key}.low", f"a log-uniform range needs low > 0, got {low:g}")
    points = t.get("points")
    if points is not None and (isinstance(points, bool) or not isinstance(points, int) or not 1 <= points <= MAX_SAMPLES):
        raise SpecError(f"{key}.points", f"must be a positive integer, at most {MAX_SAMPLES:.0e}, got {points!r}")
    if sampler_kind == "grid" and points is None:
        raise SpecError(f"{key}.points", "a grid needs the number of points of each ranged dimension")
    for k, v in (("low", low), ("high", high)):
        cast = int(round(v)) if kind == "int" else v
        for p in (name, *also):
            _check_param(f"{key}.{k}", p, base, cast)
    return Dimension(name=name, low=low, high=high, distribution=dist, points=points,
                     also=tuple(also), kind=kind)


def _a(v) -> str:
    """What a TOML value is, for a message: 'an integer', 'a table', ..."""
    for types, what in ((bool, "a boolean"), (int, "an integer"), (float, "a float"), (dict, "a table"),
                        (list, "an array"), (str, "a string")):
        if isinstance(v, types):
            return what
    return "a date or time" if hasattr(v, "isoformat") else type(v).__name__


def _string(key: str, v, meaning: str) -> str:
    if not isinstance(v, str):
        raise SpecError(key, f"must be a string ({meaning}), got {_a(v)}: {v!r}")
    return v


def parse_spec(doc: dict[str, Any], default_name: str = "study", source: str = "",
               samples: int | None = None) -> StudySpec:
    """Validate a parsed TOML document into a :class:`StudySpec` (raises :class:`SpecError`).

    ``samples`` (the command line's ``--samples``) supplies ``sampler.samples`` to a random,
    Sobol or LHS sampler whose spec states none; a spec's own value stays (``--samples`` then
    overrides it through :meth:`StudySpec.with_overrides`)."""
    _unknown("", doc, _TOP_KEYS)
    name = _string("name", doc.get("name", default_name), "the study's name")
    if not name or any(c in name for c in "/\\ "):
        raise SpecError("name", f"must be a non-empty name without spaces or slashes, got {name!r}")
    if "question" not in doc:
        raise SpecError("question", "missing: state the question the study answers")
    question = _string("question", doc["question"], "the question the study answers")
    if not question.strip():
        raise SpecError("question", "is empty: state the question the study answers")
    description = _string("description", doc.get("description", ""), "what the study does")

    preset = doc.get("preset")
    preset_upd: dict[str, Any] = {}
    if preset is not None:
        from maglev.presets import PRESETS

        _string("preset", preset, f"one of {'|'.join(PRESETS)}")
        if preset not in PRESETS:
            raise SpecError("preset", f"must be one of {'|'.join(PRESETS)}, got {preset!r}")
        preset_upd = dict(PRESETS[preset])
    base_upd = _table("base", doc.get("base", {}))
    for k, v in base_upd.items():
        if k == "seed":
            raise SpecError("base.seed", "per-sample seeds come from sampler.seed")
        _check_param(f"base.{k}", k, Scenario())
    base_upd = {**preset_upd, **base_upd}   # the spec's own base entries override the preset's
    try:
        base = Scenario().with_updates(base_upd)
    except ParameterError as err:
        raise SpecError(f"base.{err.name}", err.detail) from None

    st = _table("sampler", doc.get("sampler", {}))
    _unknown("sampler", st, {"kind", "samples", "seed", "scramble"})
    kind = st.get("kind", "random")
    if kind not in SAMPLER_KINDS:
        raise SpecError("sampler.kind", f"must be {'|'.join(SAMPLER_KINDS)}, got {kind!r}")
    cli_samples, samples = samples, st.get("samples")
    samples_key = "sampler.samples" if samples is not None or cli_samples is None else "--samples"
    if samples is not None:
        _check_samples("sampler.samples", samples)
        if kind == "grid":
            raise SpecError("sampler.samples", "a grid's size is the product of its dimensions' points "
                            "(set points per dimension; --samples rescales them)")
    elif kind != "grid":
        if cli_samples is None:
            raise SpecError("sampler.samples", f"a {kind} sampler needs the number of samples: set "
                            "sampler.samples in the spec or give --samples N")
        _check_samples("--samples", cli_samples)
        samples = int(cli_samples)
    seed = st.get("seed", 0)
    _check_seed("sampler.seed", seed)
    scramble = st.get("scramble", True)
    if not isinstance(scramble, bool):
        raise SpecError("sampler.scramble", "must be true or false")
    sampler = Sampler(kind=kind, samples=samples, seed=seed, scramble=scramble)

    dims_t = _table("dimensions", doc.get("dimensions", {}))
    if not dims_t:
        raise SpecError("dimensions", "missing: vary at least one parameter")
    kinds = _param_kinds()
    dims = tuple(_parse_dimension(n, t, base, kinds, kind) for n, t in dims_t.items())
    tied = [a for d in dims for a in d.also]
    names = [d.name for d in dims]
    dup = next((n for n in names + tied if (names + tied).count(n) > 1), None)
    if dup:
        raise SpecError(f"dimensions.{dup}", "set by more than one dimension")

    controllers = [base.controller] + [v for d in dims if d.name == "controller" for v in d.values]
    known = result_metrics(dict.fromkeys(controllers))
    numeric = {m for m, is_num in known.items() if is_num}
    out_t = _table("output", doc.get("output", {}))
    _unknown("output", out_t, {"metrics", "primary"})
    metrics = out_t.get("metrics", list(known))
    if not isinstance(metrics, list) or not metrics:
        raise SpecError("output.metrics", "must be a non-empty list of metric names")
    for m in metrics:
        if not isinstance(m, str) or m not in known:
            raise SpecError("output.metrics", f"unknown metric {m!r} for controller "
                            f"{'|'.join(dict.fromkeys(controllers))} (see maglev.simulate.metric_names)")
    primary = out_t.get("primary", metrics[0])
    if primary not in metrics:
        raise SpecError("output.primary", f"must be one of output.metrics, got {primary!r}")

    ft = _table("failure", doc.get("failure", {}))
    _unknown("failure", ft, {"statuses", "metric", "above"})
    statuses = ft.get("statuses", list(Failure().statuses))
    if not isinstance(statuses, list) or any(s not in STATUS_VALUES or s == "ok" for s in statuses):
        raise SpecError("failure.statuses", f"must list statuses among {', '.join(STATUS_VALUES[1:])}")
    fmetric, above = ft.get("metric"), ft.get("above")
    if (fmetric is None) != (above is None):
        raise SpecError("failure.above" if above is None else "failure.metric",
                        "a metric threshold needs both metric and above")
    if fmetric is not None:
        if fmetric not in metrics:
            raise SpecError("failure.metric", f"must be one of output.metrics, got {fmetric!r}")
        if fmetric not in numeric:
            raise SpecError("failure.metric", f"a threshold needs a numeric metric, {fmetric!r} is not")
        above = _num("failure.above", above)
    failure = Failure(statuses=tuple(statuses), metric=fmetric, above=above)

    bt = _table("boundary", doc.get("boundary", {})) if "boundary" in doc else None
    boundary = None
    bisect = 0
    if bt is not None:
        _unknown("boundary", bt, {"along", "by", "bisect"})
        bisect = bt.get("bisect", 0)
        if isinstance(bisect, bool) or not isinstance(bisect, int) or not 0 <= bisect <= 20:
            raise SpecError("boundary.bisect", f"must be an integer number of bisection steps in [0, 20], got {bisect!r}")
        along, by = bt.get("along"), bt.get("by", [])
        by = [by] if isinstance(by, str) else by
        if along not in names:
            raise SpecError("boundary.along", f"must name a dimension ({', '.join(names)}), got {along!r}")
        if not isinstance(by, list) or any(b not in names for b in by):
            raise SpecError("boundary.by", f"must name dimensions ({', '.join(names)}), got {bt.get('by')!r}")
        if not next(d for d in dims if d.name == along).numeric:
            raise SpecError("boundary.along", f"{along} is not numeric")
        if along in by:
            raise SpecError("boundary.by", "must differ from boundary.along")
        boundary = (along, tuple(by))

    figs = doc.get("figures", [])
    if not isinstance(figs, list):
        raise SpecError("figures", "must be an array of tables ([[figures]])")
    figures = []
    for i, ft_ in enumerate(figs):
        key = f"figures[{i}]"
        _table(key, ft_)
        _unknown(key, ft_, {"kind", "x", "y", "metric", "group", "file", "where"})
        where = _table(f"{key}.where", ft_.get("where", {}))
        for wk, wv in where.items():
            if wk not in names:
                raise SpecError(f"{key}.where", f"must name dimensions ({', '.join(names)}), got {wk!r}")
            wd = next(d for d in dims if d.name == wk)
            if wd.values is None or wv not in wd.values:
                raise SpecError(f"{key}.where.{wk}", f"must be one of the dimension's explicit values, got {wv!r}")
        fk = ft_.get("kind")
        if fk not in FIGURE_KINDS:
            raise SpecError(f"{key}.kind", f"must be {'|'.join(FIGURE_KINDS)}, got {fk!r}")
        need = {"heatmap": ("x", "y", "metric"), "cdf": ("metric",), "failure-scatter": ("x", "y")}[fk]
        for k in need:
            if k not in ft_:
                raise SpecError(f"{key}.{k}", f"a {fk} figure needs {', '.join(need)}")
        file = ft_.get("file")
        if file is not None and not (isinstance(file, str) and re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.=+-]*\.png", file)):
            raise SpecError(f"{key}.file", f"must be a plain file name ending in .png (letters, digits, _.=+-; "
                            f"no directories), got {file!r}")
        for k in ("x", "y", "group"):
            if k in ft_ and ft_[k] not in names:
                raise SpecError(f"{key}.{k}", f"must name a dimension ({', '.join(names)}), got {ft_[k]!r}")
        if "metric" in ft_ and ft_["metric"] not in (*metrics, "failure"):
            raise SpecError(f"{key}.metric", f"must be one of output.metrics or 'failure', got {ft_['metric']!r}")
        if "metric" in ft_ and ft_["metric"] != "failure" and ft_["metric"] not in numeric:
            raise SpecError(f"{key}.metric", f"a {fk} figure needs a numeric metric, {ft_['metric']!r} is not")
        figures.append(Figure(kind=fk, x=ft_.get("x"), y=ft_.get("y"), metric=ft_.get("metric"),
                              group=ft_.get("group"), file=ft_.get("file"), where=tuple(where.items())))

    sob = _table("sobol", doc.get("sobol", {})) if "sobol" in doc else None
    sobol_metrics: tuple[str, ...] = ()
    if sob is not None:
        _unknown("sobol", sob, {"metrics"})
        sm = sob.get("metrics")
        if not isinstance(sm, list) or not sm:
            raise SpecError("sobol.metrics", "must be a non-empty list of metric names")
        for m in sm:
            if m not in metrics:
                raise SpecError("sobol.metrics", f"must be among output.metrics, got {m!r}")
            if m not in numeric:
                raise SpecError("sobol.metrics", f"Sobol indices need a numeric metric, {m!r} is not")
        if kind not in ("sobol", "random"):
            raise SpecError("sampler.kind", "Sobol indices need a sobol or random sampler (Saltelli design)")
        if kind == "sobol" and not _pow2(samples):
            raise SpecError(samples_key, f"Sobol indices on a Sobol sequence need a power of 2, got {samples}")
        if any(not d.numeric for d in dims):
            raise SpecError("sobol", "every dimension must be numeric for Sobol indices")
        sobol_metrics = tuple(sm)

    spec = StudySpec(name=name, question=question.strip(), base=dict(base_upd), preset=preset, dimensions=dims,
                     sampler=sampler, metrics=tuple(metrics), primary=primary, failure=failure,
                     boundary=boundary, boundary_bisect=bisect, figures=tuple(figures), sobol_metrics=sobol_metrics,
                     description=description.strip(), source=source)
    if kind == "grid" and spec.n_samples() < 1:
        raise SpecError("dimensions", "the grid is empty")
    _check_size("dimensions" if kind == "grid" else samples_key, spec)
    return spec


def load_spec(path: str | Path, samples: int | None = None) -> StudySpec:
    """A spec file, validated (``samples``: see :func:`parse_spec`)."""
    from maglev.errors import UsageError
    from maglev.output import read_input

    path = Path(path)
    try:
        data = read_input(path, "spec")   # a regular file of bounded size (not /dev/zero, a FIFO, ...)
    except UsageError as err:
        raise SpecError("spec", str(err).removeprefix("spec: ")) from None
    try:
        text = data.decode("utf-8-sig")   # an editor's byte-order mark is not part of the TOML
    except UnicodeDecodeError as err:
        raise SpecError(path.name, f"not a TOML text file (not UTF-8 at byte {err.start})") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SpecError(path.name, f"malformed TOML: {err}") from None
    try:
        return parse_spec(doc, default_name=path.stem, source=str(path), samples=samples)
    except SpecError as err:
        if err.name.startswith("--"):   # a flag, not a key of this file
            raise
        raise SpecError(f"{path.name}: {err.name}", err.detail) from None


_SPECS_DIR = Path(__file__).resolve().parent / "specs"   # package data (pyproject: studies/specs/*.toml)


def builtin_names() -> list[str]:
    return sorted(p.stem for p in _SPECS_DIR.glob("*.toml"))


def builtin_path(name: str) -> Path:
    return _SPECS_DIR / f"{name}.toml"


def resolve_spec(name_or_path: str, samples: int | None = None) -> StudySpec:
    """A built-in study by name, or a spec file by path (``samples``: see :func:`parse_spec`)."""
    if name_or_path in builtin_names():
        return load_spec(builtin_path(name_or_path), samples=samples)
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        return load_spec(p, samples=samples)
    raise SpecError("study", f"no built-in study or file {name_or_path!r} (built-in: {', '.join(builtin_names())})")


# ---------------------------------------------------------------------------------------------
# the design: which parameter values each sample gets
# ---------------------------------------------------------------------------------------------


def sample_seeds(root: int, n: int) -> list[int]:
    """One independent seed per sample: ``SeedSequence(root).spawn(n)``, each child's first
    64-bit word shifted into [0, 2^63) (the range a Scenario seed accepts)."""
    children = np.random.SeedSequence(root).spawn(n)
    return [int(c.generate_state(1, np.uint64)[0] >> np.uint64(1)) for c in children]


def _sampler_rng(root: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(root, spawn_key=(_SAMPLER_SPAWN_KEY,)))


def _unit_points(kind: str, n: int, d: int, rng: np.random.Generator, scramble: bool) -> np.ndarray:
    import warnings

    from scipy.stats import qmc

    if kind == "random":
        return rng.random((n, d))
    if kind == "sobol":
        eng = qmc.Sobol(d, scramble=scramble, rng=rng)
        with warnings.catch_warnings():  # a non-power-of-2 N loses balance; the user chose N
            warnings.simplefilter("ignore", UserWarning)
            return eng.random(n)
    if kind == "lhs":
        return qmc.LatinHypercube(d, scramble=scramble, rng=rng).random(n)
    raise ValueError(kind)


def design(spec: StudySpec) -> tuple[list[dict[str, Any]], list[str]]:
    """The samples' parameter values (one dict per row, dimension name -> value) and each row's
    block label ("" outside a Sobol-indices design; "A", "B", "AB1".."ABd" inside one)."""
    dims = spec.dimensions
    d = len(dims)
    sm = spec.sampler
    if sm.kind == "grid":
        axes = [dim.grid(spec._grid_points(dim)) for dim in dims]
        mesh = np.array(np.meshgrid(*[np.arange(len(a)) for a in axes], indexing="ij")).reshape(d, -1).T
        rows = [{dim.name: axes[j][idx[j]] for j, dim in enumerate(dims)} for idx in mesh]
        return rows, [""] * len(rows)
    n = int(sm.samples)
    rng = _sampler_rng(sm.seed)
    if not spec.sobol_metrics:
        u = _unit_points(sm.kind, n, d, rng, sm.scramble)
        cols = [dim.from_unit(u[:, j]) for j, dim in enumerate(dims)]
        return [{dim.name: cols[j][i] for j, dim in enumerate(dims)} for i in range(n)], [""] * n
    # Saltelli design as scipy.stats.sobol_indices builds it: A and B from one 2d-dimensional
    # sequence, AB_i = A with column i taken from B.
    u = _unit_points(sm.kind, n, 2 * d, rng, sm.scramble)
    a_u, b_u = u[:, :d], u[:, d:]
    blocks_u = [a_u, b_u]
    labels = ["A"] * n + ["B"] * n
    for i in range(d):
        ab = a_u.copy()
        ab[:, i] = b_u[:, i]
        blocks_u.append(ab)
        labels += [f"AB{i + 1}"] * n
    allu = np.vstack(blocks_u)
    cols = [dim.from_unit(allu[:, j]) for j, dim in enumerate(dims)]
    return [{dim.name: cols[j][i] for j, dim in enumerate(dims)} for i in range(len(allu))], labels


def updates_for(spec: StudySpec, row: dict[str, Any], seed: int) -> dict[str, Any]:
    """The dotted-name updates (on top of the base) that make one sample's scenario."""
    upd: dict[str, Any] = {"seed": seed}
    for dim in spec.dimensions:
        v = row[dim.name]
        upd[dim.name] = v
        for a in dim.also:
            upd[a] = v
    return upd
