"""Any study spec is refused with one line naming the key (a SpecError), or it runs: TOML or not,
binary, wrong types, any value at any key.

Documents are drawn around a valid spec (values replaced by anything TOML can hold, keys added
and removed), and as arbitrary text and bytes. An accepted spec's first samples are run through
the worker's own path (``_run_chunk``), with a wall-clock budget, and must come back as CSV rows
whose errors, if any, are the core's one-line refusals, not Python exceptions.
"""

import copy
import csv
import datetime as dt
import io
import math
import re
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import studies
from maglev.errors import ParameterError
from studies.spec import design, load_spec, parse_spec, sample_seeds, updates_for
from studies.study import _run_chunk, columns_of
from tests._tally import Tally

VALID = {
    "question": "fuzz",
    "base": {"solver.t_end": 1.0, "reference.t_command": 0.2, "fault_left.kind": "abrupt",
             "fault_left.time": 0.5},
    "sampler": {"kind": "lhs", "samples": 4, "seed": 3},
    "dimensions": {
        "fault_left.degree": {"low": 0.1, "high": 1.0},
        "gains.lam": {"low": 10.0, "high": 1e5, "distribution": "log-uniform", "points": 2},
        "reference.kind": {"values": ["liftoff", "step"]},
    },
    "output": {"metrics": ["tail_error_m_1", "min_gap_m_1", "zeta_hat_final_1"], "primary": "tail_error_m_1"},
    "failure": {"metric": "tail_error_m_1", "above": 2.4e-4},
    "boundary": {"along": "fault_left.degree", "by": ["reference.kind"]},
    "figures": [{"kind": "heatmap", "x": "fault_left.degree", "y": "gains.lam", "metric": "tail_error_m_1"}],
}

SCALARS = (st.integers(-2**70, 2**70) | st.floats(allow_nan=True, allow_infinity=True) | st.booleans()
           | st.text(max_size=12) | st.sampled_from(["grid", "random", "sobol", "lhs", "plant.m1", "gains.k",
                                                    "seed", "controller", "ok", "failure", "passive", ""])
           | st.sampled_from([0, -1, 1, 2, 10**9, 10**18, 1e-300, 1e308, math.inf, -math.inf, math.nan])
           | st.datetimes(min_value=dt.datetime(1970, 1, 1)) | st.dates() | st.times())
TOML_VALUES = st.recursive(SCALARS, lambda kids: st.lists(kids, max_size=4)
                           | st.dictionaries(st.text(max_size=10) | st.sampled_from(["low", "high", "values", "kind"]),
                                             kids, max_size=4), max_leaves=8)


def _paths(doc, prefix=()):
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, prefix + (i,))


def _nudged(value):
    """A strategy for a value like ``value``: a number scaled or shifted, a list cut or reordered,
    a string, table or boolean left as it is (its neighbours are the other actions' job)."""
    if isinstance(value, bool):
        return st.booleans()
    if isinstance(value, int):
        return st.sampled_from([value, value + 1, max(value - 1, 0), 2 * value, value // 2])
    if isinstance(value, float):
        return st.sampled_from([0.5, 0.9, 1.1, 2.0, 10.0]).map(lambda f: value * f)
    if isinstance(value, list) and value:
        return st.permutations(value) | st.integers(1, len(value)).map(lambda k: value[:k])
    return st.just(value)


@st.composite
def documents(draw):
    doc = copy.deepcopy(VALID)
    for _ in range(draw(st.integers(1, 4))):
        paths = [p for p in _paths(doc) if p]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = doc
        for k in path[:-1]:
            parent = parent[k]
        action = draw(st.sampled_from(["replace", "replace", "nudge", "nudge", "delete", "add"]))
        if action == "replace":
            parent[path[-1]] = draw(TOML_VALUES)
        elif action == "nudge":   # a value of the same kind, often still valid: reaches the run path
            parent[path[-1]] = draw(_nudged(parent[path[-1]]))
        elif action == "delete":
            del parent[path[-1]]
        elif isinstance(parent, dict):
            parent[draw(st.text(max_size=10) | st.sampled_from(["plant.m1", "sobol", "preset"]))] = draw(TOML_VALUES)
    return doc


def _refusal_is_one_line(err: ParameterError) -> None:
    assert "\n" not in str(err) and str(err).startswith(err.name)


_PY_EXCEPTION = re.compile(r"^[A-Z][A-Za-z]*(Error|Exception|Warning)\b")


def _accepted_spec_runs(doc) -> None:
    """An accepted spec's first samples run through the worker's own path and end with statuses."""
    spec = parse_spec(doc)
    n = spec.n_samples()
    assert n >= 1
    if n > 5000:   # valid, just too big to build here
        return
    rows, blocks = design(spec)
    assert len(rows) == n
    seeds = sample_seeds(spec.sampler.seed, n)
    base = spec.base_scenario().with_updates({"solver.max_wall_s": 2.0})
    items = [(i, blocks[i], updates_for(spec, rows[i], seeds[i]), seeds[i]) for i in range(min(n, 3))]
    text = _run_chunk(base, (spec.dimension_names, spec.metrics, bool(spec.sobol_metrics)), items)
    lines = text.splitlines()
    assert len(lines) == len(items)
    status_col = columns_of(spec).index("status")
    for row in csv.reader(io.StringIO(text)):
        assert row[status_col] in ("ok", "contact", "drop", "diverged", "step-limit", "no-liftoff", "law-nonfinite",
                                   "wall-limit", "error")
        assert not _PY_EXCEPTION.match(row[status_col + 1]), row[status_col + 1]


def test_any_spec_document_is_refused_by_key_or_runs():
    # measured at the ci profile: 20 of 200 drawn documents accepted (3 of 200 before the
    # "nudge" action: the test then hardly reached the run path)
    tally = Tally()

    @settings(max_examples=8 * settings.default.max_examples, suppress_health_check=[HealthCheck.too_slow])
    @given(doc=documents())
    def one(doc):
        try:
            parse_spec(doc)
        except ParameterError as err:   # SpecError is one
            _refusal_is_one_line(err)
            tally.refuse()
            return
        tally.accept()
        _accepted_spec_runs(doc)

    one()
    tally.assert_accepted_at_least(0.05)


SHIPPED_SPEC = (Path(studies.__file__).parent / "specs" / "liftoff.toml").read_bytes()


@st.composite
def spec_files(draw):
    """Bytes of any kind, and a shipped spec's file cut short or with one byte changed."""
    kind = draw(st.sampled_from(["bytes", "text", "shipped", "cut", "byte"]))
    if kind == "bytes":
        return draw(st.binary(max_size=400))
    if kind == "text":
        return draw(st.text(max_size=400)).encode()
    data = bytearray(SHIPPED_SPEC)
    if kind == "cut":
        return bytes(data[: draw(st.integers(0, len(data)))])
    if kind == "byte":
        data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
    return bytes(data)


def test_any_file_as_a_spec_is_refused_in_one_line(tmp_path_factory):
    # measured at the ci profile: 9 of 100 drawn files accepted (none of the bytes and texts)
    tally = Tally()

    @settings(max_examples=4 * settings.default.max_examples)
    @given(data=spec_files())
    def one(data):
        p = tmp_path_factory.mktemp("spec") / "x.toml"
        p.write_bytes(data)
        try:
            load_spec(p)
        except ParameterError as err:
            _refusal_is_one_line(err)
            tally.refuse()
        else:
            tally.accept()

    one()
    tally.assert_accepted_at_least(0.04)


def test_a_figure_file_cannot_leave_the_output_directory():
    for bad in ("../escape.png", "/tmp/x.png", "sub/x.png", "x.svg", 3):
        doc = copy.deepcopy(VALID)
        doc["figures"][0]["file"] = bad
        try:
            parse_spec(doc)
        except ParameterError as err:
            assert err.name == "figures[0].file", err
        else:
            raise AssertionError(f"figure file {bad!r} accepted")


def test_a_study_too_big_to_design_is_refused_before_it_is_built():
    doc = copy.deepcopy(VALID)
    doc["sampler"] = {"kind": "grid"}
    doc["dimensions"] = {f"plant.{k}": {"low": 100.0, "high": 200.0, "points": 1000} for k in ("m1", "m2", "ks")}
    del doc["boundary"], doc["figures"]
    try:
        parse_spec(doc)   # 1e9 rows: counting them must not build them
    except ParameterError as err:
        assert err.name == "dimensions" and "1e+09 samples" in str(err), err
    else:
        raise AssertionError("a 1e9-sample grid was accepted")
