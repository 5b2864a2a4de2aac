"""Any value for any settable parameter is either refused with a ParameterError naming it, or
gives a scenario that runs and ends with a status: no other exception, no hang.

Values are drawn from the whole float range (subnormals, +-inf, NaN, +-1e308), from inside each
parameter's own range and near its bounds (so that combinations of valid values are reached),
and of the wrong type (strings, None, booleans, huge integers). Every accepted scenario is run
with a wall-clock budget of a few seconds (``solver.max_wall_s``), so a long horizon or a
heavy combination ends as ``wall-limit`` instead of slowing the suite down.
"""

import dataclasses
import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from maglev.errors import ParameterError
from maglev.params import Scenario, section_classes, settable_parameters
from maglev.simulate import STATUS_NAMES, simulate
from tests._tally import Tally

#: The wall-clock budget of each accepted run in these tests [s].
BUDGET_S = 2.0

EXTREMES = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1e-300, -1e-300, 1e-30, -1e-30,
            1.0, -1.0, 1e30, -1e30, 1e308, -1e308, 1.7976931348623157e308, math.inf, -math.inf, math.nan]


def _fields() -> dict[str, dataclasses.Field]:
    out = {}
    for prefix, cls in section_classes().items():
        for f in dataclasses.fields(cls):
            out[f"{prefix}.{f.name}"] = f
    return out


FIELDS = _fields()
NAMES = sorted(r["name"] for r in settable_parameters() if r["name"] not in ("controller", "seed"))


def test_every_settable_name_is_covered():
    assert set(NAMES) == set(FIELDS)


def _valid_values(name: str):
    """Values the field's own constraint accepts, bounds and their neighbourhood included."""
    check = FIELDS[name].metadata.get("check", ())
    if not check:
        return st.floats()
    kind = check[0]
    if kind == "choice":
        return st.sampled_from(check[1])
    if kind == "bool":
        return st.booleans()
    if kind == "int":
        return st.integers(check[1], check[2]) | st.sampled_from([check[1], check[2]])
    lo, hi = check[1], check[2]
    inner = st.floats(lo, hi, allow_nan=False, allow_infinity=math.isinf(hi),
                      exclude_min="open_lo" in check or "open" in check,
                      exclude_max="open_hi" in check or "open" in check)
    ends = [v for v in (lo, hi) if math.isfinite(v)] + ([math.inf] if math.isinf(hi) else [])
    near = [math.nextafter(v, math.inf) for v in ends] + [math.nextafter(v, -math.inf) for v in ends]
    extra = [None] if "optional" in check else []
    log = st.floats(max(lo, 1e-300), hi, allow_nan=False, allow_infinity=False) if hi > 0 and lo >= 0 else inner
    return inner | log | st.sampled_from(ends + near + extra)


ANY_VALUE = (st.sampled_from(EXTREMES) | st.floats(allow_subnormal=True) | st.integers(-2**70, 2**70)
             | st.booleans() | st.none() | st.text(max_size=6) | st.sampled_from(["inf", "nan", "", "1e3"]))


@st.composite
def updates(draw):
    n = draw(st.integers(1, 4))
    names = draw(st.lists(st.sampled_from(NAMES), min_size=n, max_size=n, unique=True))
    return {name: draw(_valid_values(name) | ANY_VALUE) for name in names}


BASES = {
    "adaptive": {"controller": "adaptive"},
    "passive": {"controller": "passive"},
    "full": {"model.plant": "full"},
    "sampled": {"control.rate_hz": 2000.0, "sensor.noise_std": 1e-6},
}


def _short(base: str) -> Scenario:
    upd = {"solver.t_end": 3.0, "reference.t_command": 0.5, "fault_left.time": 1.5, **BASES[base]}
    return Scenario().with_updates(upd)


def test_any_value_for_any_parameter_is_refused_by_name_or_runs_to_a_status():
    # measured at the ci profile: 64 of 200 drawn updates accepted and run
    tally = Tally()

    @settings(max_examples=8 * settings.default.max_examples, suppress_health_check=[HealthCheck.too_slow])
    @given(base=st.sampled_from(sorted(BASES)), upd=updates())
    def one(base, upd):
        sc0 = _short(base)
        try:
            sc = sc0.with_updates(upd)
        except ParameterError as err:
            # one line, naming a parameter (the one set, or the one a cross-field rule says to change)
            assert "\n" not in str(err) and err.name and str(err).startswith(err.name)
            tally.refuse()
            return
        # the budget is not what is under test here: keep every accepted run short
        sc = sc.with_updates({"solver.max_wall_s": BUDGET_S})
        try:
            res = simulate(sc, record=False)
        except ParameterError as err:  # refused at packing (e.g. an RK4 step beyond stability)
            assert "\n" not in str(err) and str(err).startswith(err.name)
            tally.refuse()
            return
        tally.accept()
        assert res.status in STATUS_NAMES
        assert 0.0 <= res.metrics["t_end_s"] <= sc.solver.t_end

    one()
    tally.assert_accepted_at_least(0.15)


def test_a_recording_run_is_refused_or_runs_too():
    # measured at the ci profile: 12 of 50 drawn updates accepted and recorded
    tally = Tally()

    @settings(max_examples=2 * settings.default.max_examples, suppress_health_check=[HealthCheck.too_slow])
    @given(upd=updates())
    def one(upd):
        try:
            sc = _short("adaptive").with_updates(upd).with_updates({"solver.max_wall_s": BUDGET_S})
            res = simulate(sc, record=True)
        except ParameterError:
            tally.refuse()
            return
        tally.accept()
        assert res.status in STATUS_NAMES
        assert all(len(v) == len(res.signals["t"]) for v in res.signals.values())

    one()
    tally.assert_accepted_at_least(0.12)
