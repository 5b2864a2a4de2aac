"""Fuzz targets for the second hostile pass: records (``simulate --from``), STL formula text and
study-spec TOML. Each draws inputs around valid ones (so that many are accepted) and hostile
ones (deep, long, code-naming, contradictory), and asserts: a one-line refusal (exit 2) or an
acceptance, never an exception, never code run from data; and that at least a floor of the
drawn inputs was accepted (a validator that refused everything fails). The example counts follow
the hypothesis profile (``ci``: a few seconds each; ``HYPOTHESIS_PROFILE=thorough``: more).
"""

from __future__ import annotations

import json
import sys
import tomllib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from maglev.cli import main
from maglev.errors import ParameterError, UsageError

EXAMPLES = 3 * settings.default.max_examples
FUZZ = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck))


class Accepted(Exception):
    """The tripwire: the input passed every check and the simulation would start."""


class Tally:
    def __init__(self):
        self.accepted = self.refused = 0

    def floor(self, fraction: float) -> None:
        total = self.accepted + self.refused
        assert total and self.accepted >= fraction * total, (self.accepted, self.refused)


# ---- records ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def law_files(tmp_path_factory):
    """Law files that leave a mark if imported: a record naming them must never run them."""
    d = tmp_path_factory.mktemp("record-laws")
    marks = []
    for stem in ("evil", "json", "os"):
        mark = d / f"{stem}.imported"
        (d / f"{stem}.py").write_text(f"import pathlib\npathlib.Path({str(mark)!r}).write_text('ran')\n")
        marks.append(mark)
    return d, marks


GOOD_SET = ["solver.t_end=3", "fault_left.kind=abrupt", "fault_left.degree=0.5", "fault_left.time=1",
            "gains.k=150", "seed=7", "controller=passive", "controller=adaptive"]
GOOD_PARAMS = {"solver.t_end": 3.0, "fault_left.kind": "abrupt", "fault_left.degree": 0.5, "fault_left.time": 1.0,
               "gains.k": 150.0, "seed": 7, "controller": "passive"}


def _law_names(folder):
    return st.sampled_from([f"{folder}/evil.py:LAW", "evil.py:LAW", "./json.py:LAW", "../x/os.py:LAW",
                            "os:system", "antigravity:LAW", "json:loads", "adaptive", "passive", "nope", "",
                            f"{folder}/json.py:LAW"])


def _records(folder):
    value = (st.integers(-10**6, 10**6) | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=8)
             | st.booleans() | st.none() | st.just("inf") | st.lists(st.integers(), max_size=3))
    sets = st.lists(st.sampled_from(GOOD_SET) | st.builds(lambda n: f"controller={n}", _law_names(folder))
                    | st.text(max_size=10), max_size=6)
    params = st.dictionaries(st.sampled_from(sorted(GOOD_PARAMS)), value, max_size=4).map(
        lambda d: {**GOOD_PARAMS, **d})
    params = params | st.builds(lambda p, n: {**p, "controller": n}, params, _law_names(folder))
    record = st.fixed_dictionaries({}, optional={"params": params, "set": sets | st.just(GOOD_SET[:6]),
                                                 "property": st.text(max_size=4), "robustness": value})
    return record | params | st.lists(record, min_size=1, max_size=3)


@pytest.fixture
def tripwire(monkeypatch):
    def accept(*a, **k):
        raise Accepted()

    monkeypatch.setattr(sys.modules["maglev.simulate"], "simulate", accept)


def test_fuzz_records(law_files, tripwire, tmp_path_factory, capsys):
    folder, marks = law_files
    tally = Tally()
    where = tmp_path_factory.mktemp("records")

    @FUZZ
    @given(doc=_records(folder), lines=st.booleans(), big=st.booleans())
    def run(doc, lines, big):
        path = where / "rec.json"
        text = (("\n".join(json.dumps(d) for d in doc) if lines and isinstance(doc, list) else json.dumps(doc)))
        if big:
            text = text.replace("7", "7" * 5000, 1)
        path.write_text(text)
        argv = ["simulate", "--from", str(path)] + (["--record", "1"] if isinstance(doc, list) else [])
        try:
            rc = main(argv)
        except Accepted:
            tally.accepted += 1
            capsys.readouterr()
            return
        err = capsys.readouterr().err
        assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err and len(err) < 1500, (doc, rc, err)
        tally.refused += 1

    run()
    assert not [m for m in marks if m.exists()], "a record ran a law file"
    assert "antigravity" not in sys.modules
    tally.floor(0.1)


# ---- STL text -------------------------------------------------------------------------------------------

SIGNALS = st.sampled_from(["z1", "z2", "x_d", "gap1", "V", "i_cmd1", "T", "w", "TOL_ERROR_M", "min_gap"])
NUMBERS = st.sampled_from(["0", "1", "0.5", "1e-3", "1e999", "2", ".5", "5."])


def _arith():
    leaf = SIGNALS | NUMBERS
    return st.recursive(leaf, lambda a: st.builds(lambda x, op, y: f"{x} {op} {y}", a, st.sampled_from("+-*/"), a)
                        | a.map(lambda x: f"abs({x})") | a.map(lambda x: f"-{x}") | a.map(lambda x: f"({x})"),
                        max_leaves=6)


def _predicates():
    return st.builds(lambda a, op, b: f"{a} {op} {b}", _arith(), st.sampled_from(["<=", ">=", "<", ">"]), _arith())


def _formulas():
    pred = _predicates()
    body = st.recursive(pred, lambda f: st.builds(lambda a, op, b: f"({a}) {op} ({b})", f,
                                                  st.sampled_from(["and", "or", "implies"]), f)
                        | f.map(lambda x: f"not ({x})"), max_leaves=4)
    window = st.one_of(st.just(""), st.builds(lambda a, b: f"[{a} : {b}]", NUMBERS | st.just("T - w"),
                                               NUMBERS | st.just("T")))
    temporal = st.builds(lambda op, win, b: f"{op}{win}({b})", st.sampled_from(["always", "eventually"]), window, body)
    return st.recursive(temporal | pred, lambda f: st.builds(lambda a, op, b: f"({a}) {op} ({b})", f,
                                                             st.sampled_from(["and", "or", "implies"]), f),
                        max_leaves=3)


def _hostile(text_strategy):
    """Valid text made deep, long, cut or salted."""
    return st.one_of(
        text_strategy,
        st.builds(lambda t, n: "(" * n + t + ")" * n, text_strategy, st.integers(0, 400)),
        st.builds(lambda t, n: "not " * n + f"({t})", text_strategy, st.integers(0, 3000)),
        st.builds(lambda n: "-" * n + "z1 <= 1", st.integers(0, 20_000)),
        st.builds(lambda n, op: f" {op} ".join(["z1 <= 1"] * n), st.integers(1, 8000),
                  st.sampled_from(["and", "or", "implies"])),
        st.builds(lambda n: " + ".join(["z1"] * n) + " <= 1", st.integers(1, 60_000)),
        st.builds(lambda t, i: t[:i], text_strategy, st.integers(0, 60)),
        st.builds(lambda t, s: t + s, text_strategy, st.text(max_size=5)),
    )


def test_fuzz_stl_text():
    from verify import stl

    tally = Tally()

    @FUZZ
    @given(text=_hostile(_formulas()))
    def run(text):
        try:
            f = stl.parse(text)
        except UsageError as err:
            msg = str(err)
            assert "\n" not in msg and len(msg) < 600, msg[:300]
            tally.refused += 1
            return
        assert isinstance(f, stl.Formula)
        tally.accepted += 1

    run()
    tally.floor(0.2)


# ---- spec TOML --------------------------------------------------------------------------------------------

SPEC = """question = "fuzz"
[base]
"solver.t_end" = 3.0
[sampler]
kind = "grid"
[dimensions."fault_left.degree"]
low = 0.2
high = 0.9
points = 3
[output]
metrics = ["tail_error_m_1", "min_gap_m_1"]
"""


def _specs():
    extra = st.one_of(
        st.just(""),
        st.builds(lambda n: "x = " + "[" * n + "]" * n + "\n", st.integers(0, 3000)),
        st.builds(lambda n: "x = " + "{a = " * n + "1" + "}" * n + "\n", st.integers(0, 1500)),
        st.builds(lambda n: '[dimensions."gains.k"]\nvalues = [' + ",".join(["150.0"] * n) + "]\n",
                  st.integers(1, 15_000)),
        st.builds(lambda n: "[sobol]\nmetrics = [" + ",".join(['"tail_error_m_1"'] * n) + "]\n", st.integers(1, 12_000)),
        st.builds(lambda d: f'[dimensions."gains.c"]\nlow = 100\nhigh = 900\npoints = {"9" * d}\n',
                  st.integers(1, 6000)),
        st.integers(0, 12_000).map(lambda n: f'description = "{"a" * n}"\n'),
        st.builds(lambda t: t, st.text(max_size=30)),
    )
    return st.builds(lambda body, e, cut: (body + e)[:cut] if cut else body + e, st.just(SPEC), extra,
                     st.integers(0, 400) | st.just(0) | st.just(0))


def test_fuzz_spec_toml(tmp_path_factory):
    from studies.spec import SpecError, load_spec

    tally = Tally()
    where = tmp_path_factory.mktemp("specs")

    @FUZZ
    @given(text=_specs())
    def run(text):
        path = where / "fuzz.toml"
        path.write_text(text)
        try:
            load_spec(path)
        except SpecError as err:
            msg = str(err)
            assert "\n" not in msg and len(msg) < 800, msg[:300]
            tally.refused += 1
            return
        tally.accepted += 1

    run()
    tally.floor(0.15)


def test_the_fuzz_floors_can_fail():
    """A validator that refused everything: the tally's floor fails."""
    t = Tally()
    t.refused = 10
    with pytest.raises(AssertionError):
        t.floor(0.1)
    assert tomllib.loads(SPEC)   # the seed document is itself valid TOML
    assert ParameterError
