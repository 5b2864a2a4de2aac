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
    statuses = ["contact", "drop", "diverged", "step-limit", "no-liftoff", "law-nonfinite", "wall-limit", "law-error", "error"]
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
Each table is declared as a schema (:data:`DOCUMENT`, :data:`SAMPLER`, :data:`DIMENSION`,
:data:`OUTPUT`, :data:`FAILURE`, :data:`BOUNDARY`, :data:`FIGURE`, :data:`SOBOL`; the machinery is
:mod:`studies.schema`): its keys, their types, own ranges and defaults. :func:`parse_spec` reads
the tables through them, then states the rules between keys and tables one by one.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tomllib
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from maglev import lawfiles
from maglev.errors import UsageError
from maglev.output import read_input
from maglev.params import ParameterError, Scenario, section_classes, settable_parameters
from maglev.presets import PRESETS
from maglev.simulate import ERROR_STATUS, STATUS_NAMES, flat_metrics, metric_names

from .design import design, sample_seeds, updates_for
from .schema import (REQUIRED, Key, SpecError, Table, any_value, boolean, choice, count, file_name, name_list,
                     nonempty_list, number, points, seed, string, table)

__all__ = ["SpecError", "Dimension", "Sampler", "Failure", "Figure", "StudySpec", "load_spec",
           "parse_spec", "result_metrics", "builtin_names", "builtin_path", "resolve_spec", "design", "sample_seeds", "updates_for",
           "SAMPLER_KINDS", "FIGURE_KINDS", "MAX_SAMPLES", "check_limits", "MAX_SPEC_DEPTH", "MAX_SPEC_LIST",
           "MAX_SPEC_ENTRIES", "MAX_SPEC_STRING"]

SAMPLER_KINDS = ("grid", "random", "sobol", "lhs")
DISTRIBUTIONS = ("uniform", "log-uniform")
FIGURE_KINDS = ("heatmap", "cdf", "failure-scatter")
STATUS_VALUES = (*STATUS_NAMES, ERROR_STATUS)
#: The most samples a study may have (``design`` and the per-sample seeds of 1e6 samples take
#: about 1 GB and 15 s on the 2-core development machine).
MAX_SAMPLES = 1_000_000
#: Shape limits of a spec document, checked right after it is read (:func:`check_limits`) and
#: before any validation or work: the deepest nesting of arrays and tables (a spec needs 4:
#: ``dimensions.X.also``), the longest array (a dimension's ``values``, ``output.metrics``),
#: the most entries in all, the longest string.
MAX_SPEC_DEPTH = 8
MAX_SPEC_LIST = 10_000
MAX_SPEC_ENTRIES = 100_000
MAX_SPEC_STRING = 10_000
_TOP_KEYS = {"name", "question", "description", "preset", "base", "sampler", "dimensions", "output",
             "failure", "boundary", "figures", "sobol"}


def result_metrics(controllers) -> dict[str, bool]:
    """Every metric a sample of these controllers can record (the keys of the core's flat
    metric dict but ``status``), in the core's order, each with whether it is numeric (not a
    flag or a name). The flat dict's keys beyond the kernel's metrics come from the core's own
    :func:`maglev.simulate.flat_metrics`, applied to a placeholder row."""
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
# the schema: each table's keys, their types and own ranges, their defaults (studies/schema.py)
# ---------------------------------------------------------------------------------------------

_PRESET_CHOICES = "|".join(PRESETS)
_FIGURES_ARRAY = "must be an array of tables ([[figures]])"
_METRIC_LIST = "must be a non-empty list of metric names"

#: The document's own keys; the tables are read through their own schemas below.
DOCUMENT = Table((
    Key("name", string("the study's name")),
    Key("question", string("the question the study answers"), REQUIRED,
        missing="missing: state the question the study answers"),
    Key("description", string("what the study does"), ""),
    Key("preset", string(f"one of {_PRESET_CHOICES}")),
    Key("base", table, dict),
    Key("sampler", any_value, dict),
    Key("dimensions", table, dict),
    Key("output", any_value, dict),
    Key("failure", any_value, dict),
    Key("boundary", any_value),
    Key("figures", any_value, list),
    Key("sobol", any_value),
))
SAMPLER = Table((
    Key("kind", choice(SAMPLER_KINDS), "random"),
    Key("samples", count(MAX_SAMPLES)),
    Key("seed", seed, 0),
    Key("scramble", boolean, True),
))
DIMENSION = Table((
    Key("low", number),
    Key("high", number),
    Key("distribution", choice(DISTRIBUTIONS), "uniform"),
    Key("points", points(MAX_SAMPLES)),
    Key("values", nonempty_list("must be a non-empty list")),
    Key("also", name_list("must be a list of parameter names"), list),
))
OUTPUT = Table((
    Key("metrics", nonempty_list(_METRIC_LIST)),   # default: every metric of the law(s)
    Key("primary", any_value),                     # default: the first metric
))
FAILURE = Table((
    Key("statuses", any_value),                    # default: every status but ok
    Key("metric", any_value),
    Key("above", any_value),
))
def _bisect_steps(key: str, n) -> int:
    """Bisection steps on each transition of the boundary between two grid values: 0 to 20."""
    if isinstance(n, bool) or not isinstance(n, int) or not 0 <= n <= 20:
        raise SpecError(key, f"must be an integer number of bisection steps in [0, 20], got {n!r}")
    return n


BOUNDARY = Table((
    Key("along", any_value),
    Key("by", any_value, list),
    Key("bisect", _bisect_steps, 0),
))
FIGURE = Table((
    Key("kind", choice(FIGURE_KINDS), REQUIRED, missing=f"missing: must be {'|'.join(FIGURE_KINDS)}"),
    Key("x", any_value),
    Key("y", any_value),
    Key("metric", any_value),
    Key("group", any_value),
    Key("file", file_name),
    Key("where", table, dict),
))
SOBOL = Table((
    Key("metrics", nonempty_list(_METRIC_LIST), REQUIRED, missing=_METRIC_LIST),
))
#: What each kind of figure must be given.
FIGURE_NEEDS = {"heatmap": ("x", "y", "metric"), "cdf": ("metric",), "failure-scatter": ("x", "y")}


# ---------------------------------------------------------------------------------------------
# the rules between keys and tables, one by one after the schema has read them
# ---------------------------------------------------------------------------------------------


def _pow2(n: int) -> bool:
    return n > 0 and (n & (n - 1)) == 0


def _check_samples(key: str, n) -> None:
    count(MAX_SAMPLES)(key, n)


def _check_size(key: str, spec: "StudySpec") -> None:
    n = spec.n_samples()
    if n > MAX_SAMPLES:
        raise SpecError(key, f"the study has {n:.3g} samples, at most {MAX_SAMPLES:.0e} (its design alone "
                        "takes about 1 GB and 15 s at that size): split it into several studies")


def _check_seed(key: str, s) -> None:
    seed(key, s)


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
    t_in = table(key, t)
    t = DIMENSION.read(key, t)
    if name == "seed":
        raise SpecError(key, "per-sample seeds come from sampler.seed via SeedSequence spawning; "
                        "vary a physical parameter instead")
    _check_param(key, name, base)
    also = t["also"]
    for a in also:
        _check_param(f"{key}.also", a, base)
    kind = kinds.get(name, "float")
    if t["values"] is not None:
        if "low" in t_in or "high" in t_in:
            raise SpecError(f"{key}.values", "give either values or low/high, not both")
        vals = t["values"]
        if name == "controller":
            vals = [_admitted(f"{key}.values", v) for v in vals]
        for v in vals:
            for p in (name, *also):
                _check_param(f"{key}.values", p, base, v)
        return Dimension(name=name, values=tuple(vals), also=tuple(also), kind=kind)
    for k in ("low", "high"):
        if t[k] is None:
            raise SpecError(f"{key}.{k}", "missing (a range needs low and high, or give values)")
    if kind not in ("float", "int"):
        raise SpecError(key, f"{name} takes one of a set of values: give them as values = [...]")
    low, high, dist = t["low"], t["high"], t["distribution"]
    if not low < high:
        raise SpecError(f"{key}.high", f"the range is empty or inverted: low = {low:g} must be < high = {high:g}")
    if dist == "log-uniform" and low <= 0:
        raise SpecError(f"{key}.low", f"a log-uniform range needs low > 0, got {low:g}")
    if sampler_kind == "grid" and t["points"] is None:
        raise SpecError(f"{key}.points", "a grid needs the number of points of each ranged dimension")
    for k, v in (("low", low), ("high", high)):
        cast = int(round(v)) if kind == "int" else v
        for p in (name, *also):
            _check_param(f"{key}.{k}", p, base, cast)
    return Dimension(name=name, low=low, high=high, distribution=dist, points=t["points"],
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


def check_limits(doc: dict[str, Any]) -> None:
    """Refuse a document beyond the shape limits (:data:`MAX_SPEC_DEPTH`, ...), walking it
    without recursion, before anything looks at its meaning."""
    entries = 0
    stack: list[tuple[str, Any, int]] = [("", doc, 0)]
    while stack:
        key, node, depth = stack.pop()
        where = key or "spec"
        if isinstance(node, (dict, list)):
            if depth > MAX_SPEC_DEPTH:
                raise SpecError(where, f"nested more than {MAX_SPEC_DEPTH} levels deep (arrays and tables)")
            if len(node) > MAX_SPEC_LIST:
                raise SpecError(where, f"holds {len(node)} entries, at most {MAX_SPEC_LIST} (split the study)")
            entries += len(node)
            if entries > MAX_SPEC_ENTRIES:
                raise SpecError(where, f"the spec holds more than {MAX_SPEC_ENTRIES} entries in all")
            items = node.items() if isinstance(node, dict) else enumerate(node)
            for k, v in items:
                if isinstance(k, str) and len(k) > MAX_SPEC_STRING:
                    raise SpecError(where, f"a key of {len(k)} characters, at most {MAX_SPEC_STRING}")
                sub = f"{key}.{k}" if isinstance(k, str) else f"{key}[{k}]"
                stack.append((sub.lstrip(".")[:120], v, depth + 1))
        elif isinstance(node, str) and len(node) > MAX_SPEC_STRING:
            raise SpecError(where, f"a string of {len(node)} characters, at most {MAX_SPEC_STRING}")


def parse_spec(doc: dict[str, Any], default_name: str = "study", source: str = "",
               samples: int | None = None) -> StudySpec:
    """Validate a parsed TOML document into a :class:`StudySpec` (raises :class:`SpecError`):
    each table through its schema, then the rules between them.

    A spec is data: the law its base or its ``controller`` dimension names must be built in or
    an installed entry point, unless the user trusts it (``--trust-law``, :mod:`maglev.lawfiles`);
    a relative law path means the spec's folder."""
    if not isinstance(doc, dict):
        raise SpecError("spec", f"must be a table of keys, got {_a(doc)}")
    check_limits(doc)
    base = Path(source).resolve().parent if source else None
    with lawfiles.reading_data(f"spec {source or default_name}", base=base):
        return _parse_spec(doc, default_name, source, samples)


def _admitted(key: str, name):
    """A law a spec names, as the registry loads it (a trusted file by its absolute path)."""
    if not isinstance(name, str):
        return name
    try:
        return lawfiles.admit(name)
    except ParameterError as err:
        raise SpecError(key, err.detail) from None


def _parse_spec(doc: dict[str, Any], default_name: str = "study", source: str = "",
                samples: int | None = None) -> StudySpec:
    """Validate a parsed TOML document into a :class:`StudySpec` (raises :class:`SpecError`).

    ``samples`` (the command line's ``--samples``) supplies ``sampler.samples`` to a random,
    Sobol or LHS sampler whose spec states none; a spec's own value stays (``--samples`` then
    overrides it through :meth:`StudySpec.with_overrides`)."""
    top = DOCUMENT.read("", doc)
    name = default_name if top["name"] is None else top["name"]
    if not name or any(c in name for c in "/\\ "):
        raise SpecError("name", f"must be a non-empty name without spaces or slashes, got {name!r}")
    question = top["question"]
    if not question.strip():
        raise SpecError("question", "is empty: state the question the study answers")
    description = top["description"]

    preset = top["preset"]
    preset_upd: dict[str, Any] = {}
    if preset is not None:
        if preset not in PRESETS:
            raise SpecError("preset", f"must be one of {_PRESET_CHOICES}, got {preset!r}")
        preset_upd = dict(PRESETS[preset])
    base_upd = top["base"]
    for k in base_upd:
        if k == "seed":
            raise SpecError("base.seed", "per-sample seeds come from sampler.seed")
        _check_param(f"base.{k}", k, Scenario())
    base_upd = {**preset_upd, **base_upd}   # the spec's own base entries override the preset's
    if "controller" in base_upd:
        base_upd["controller"] = _admitted("base.controller", base_upd["controller"])
    try:
        base = Scenario().with_updates(base_upd)
    except ParameterError as err:
        raise SpecError(f"base.{err.name}", err.detail) from None

    st = SAMPLER.read("sampler", top["sampler"])
    kind = st["kind"]
    cli_samples, samples = samples, st["samples"]
    samples_key = "sampler.samples" if samples is not None or cli_samples is None else "--samples"
    if samples is not None:
        if kind == "grid":
            raise SpecError("sampler.samples", "a grid's size is the product of its dimensions' points "
                            "(set points per dimension; --samples rescales them)")
    elif kind != "grid":
        if cli_samples is None:
            raise SpecError("sampler.samples", f"a {kind} sampler needs the number of samples: set "
                            "sampler.samples in the spec or give --samples N")
        _check_samples("--samples", cli_samples)
        samples = int(cli_samples)
    sampler = Sampler(kind=kind, samples=samples, seed=st["seed"], scramble=st["scramble"])

    dims_t = top["dimensions"]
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
    out_t = OUTPUT.read("output", top["output"])
    metrics = list(known) if out_t["metrics"] is None else out_t["metrics"]
    for m in metrics:
        if not isinstance(m, str) or m not in known:
            raise SpecError("output.metrics", f"unknown metric {str(m)[:80]!r} for controller "
                            f"{'|'.join(dict.fromkeys(controllers))} (see maglev.simulate.metric_names)")
    seen: set[str] = set()
    twice = next((m for m in metrics if m in seen or seen.add(m)), None)
    if twice is not None:
        raise SpecError("output.metrics", f"names {twice!r} twice: each metric once")
    primary = metrics[0] if out_t["primary"] is None else out_t["primary"]
    if primary not in metrics:
        raise SpecError("output.primary", f"must be one of output.metrics, got {primary!r}")

    ft = FAILURE.read("failure", top["failure"])
    statuses = list(Failure().statuses) if ft["statuses"] is None else ft["statuses"]
    if not isinstance(statuses, list) or any(s not in STATUS_VALUES or s == "ok" for s in statuses):
        raise SpecError("failure.statuses", f"must list statuses among {', '.join(STATUS_VALUES[1:])}")
    fmetric, above = ft["metric"], ft["above"]
    if (fmetric is None) != (above is None):
        raise SpecError("failure.above" if above is None else "failure.metric",
                        "a metric threshold needs both metric and above")
    if fmetric is not None:
        if fmetric not in metrics:
            raise SpecError("failure.metric", f"must be one of output.metrics, got {fmetric!r}")
        if fmetric not in numeric:
            raise SpecError("failure.metric", f"a threshold needs a numeric metric, {fmetric!r} is not")
        above = number("failure.above", above)
    failure = Failure(statuses=tuple(statuses), metric=fmetric, above=above)

    boundary = None
    bisect = 0
    if top["boundary"] is not None:
        bt = BOUNDARY.read("boundary", top["boundary"])
        along, by_given = bt["along"], bt["by"]
        by = [by_given] if isinstance(by_given, str) else by_given
        bisect = bt["bisect"]
        if along not in names:
            raise SpecError("boundary.along", f"must name a dimension ({', '.join(names)}), got {along!r}")
        if not isinstance(by, list) or any(b not in names for b in by):
            raise SpecError("boundary.by", f"must name dimensions ({', '.join(names)}), got {by_given!r}")
        if not next(d for d in dims if d.name == along).numeric:
            raise SpecError("boundary.along", f"{along} is not numeric")
        if along in by:
            raise SpecError("boundary.by", "must differ from boundary.along")
        boundary = (along, tuple(by))

    if not isinstance(top["figures"], list):
        raise SpecError("figures", _FIGURES_ARRAY)
    figures = []
    for i, given in enumerate(top["figures"]):
        key = f"figures[{i}]"
        f = FIGURE.read(key, given)
        for wk, wv in f["where"].items():
            if wk not in names:
                raise SpecError(f"{key}.where", f"must name dimensions ({', '.join(names)}), got {wk!r}")
            wd = next(d for d in dims if d.name == wk)
            if wd.values is None or wv not in wd.values:
                raise SpecError(f"{key}.where.{wk}", f"must be one of the dimension's explicit values, got {wv!r}")
        fk, need = f["kind"], FIGURE_NEEDS[f["kind"]]
        for k in need:
            if f[k] is None:
                raise SpecError(f"{key}.{k}", f"a {fk} figure needs {', '.join(need)}")
        for k in ("x", "y", "group"):
            if f[k] is not None and f[k] not in names:
                raise SpecError(f"{key}.{k}", f"must name a dimension ({', '.join(names)}), got {f[k]!r}")
        if f["metric"] is not None and f["metric"] not in (*metrics, "failure"):
            raise SpecError(f"{key}.metric", f"must be one of output.metrics or 'failure', got {f['metric']!r}")
        if f["metric"] is not None and f["metric"] != "failure" and f["metric"] not in numeric:
            raise SpecError(f"{key}.metric", f"a {fk} figure needs a numeric metric, {f['metric']!r} is not")
        figures.append(Figure(kind=fk, x=f["x"], y=f["y"], metric=f["metric"], group=f["group"], file=f["file"],
                              where=tuple(f["where"].items())))

    sobol_metrics: tuple[str, ...] = ()
    if top["sobol"] is not None:
        sm = SOBOL.read("sobol", top["sobol"])["metrics"]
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
        raise SpecError(path.name, f"malformed TOML: {' '.join(str(err).split())[:200]}") from None
    except RecursionError:   # tomllib reads nested arrays and tables recursively
        raise SpecError(path.name, f"nested more than {MAX_SPEC_DEPTH} levels deep (arrays and tables): "
                        "so deep that the TOML reader cannot read it") from None
    except ValueError as err:   # an integer past Python's 4 300-digit conversion limit
        what = "an integer of more than 4 300 digits" if "integer string conversion" in str(err) else str(err)[:200]
        raise SpecError(path.name, f"not a spec: {what}") from None
    try:
        check_limits(doc)
    except SpecError as err:
        raise SpecError(f"{path.name}: {err.name}", err.detail) from None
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
