"""Parameters: defaults are the paper's, every bad value is refused with its name."""

import math

import pytest

from maglev.params import ParameterError, Scenario, parse_value, settable_parameters


def test_defaults_are_the_papers_section_5_values():
    sc = Scenario()
    assert (sc.plant.m1, sc.plant.m2, sc.plant.load_mass) == (350.0, 350.0, 2100.0)
    assert sc.plant.ks == 1.236e7 and sc.plant.kappa1 == sc.plant.kappa2 == 0.004 and sc.plant.g == 9.8
    assert (sc.gains.k, sc.gains.c, sc.gains.lam) == (200.0, 500.0, 4000.0)
    assert sc.initial_gaps == (0.02, 0.02) and sc.reference.target == 0.012
    assert sc.first_fault_time is None


def test_nominal_follows_the_plant_until_set():
    sc = Scenario().with_updates({"plant.m1": 500.0})
    assert sc.nominal_value("m1") == 500.0
    sc = sc.with_updates({"nominal.m1": 300.0})
    assert sc.nominal_value("m1") == 300.0 and sc.plant.m1 == 500.0


@pytest.mark.parametrize("name, value, match", [
    ("plant.m1", -1.0, r"plant\.m1: must be in \[1, 100000\] kg, got -1"),
    ("plant.m1", 1e-30, r"plant\.m1: must be in \[1, 100000\] kg"),
    ("plant.m1", 1e308, r"plant\.m1"),
    ("plant.m1", math.inf, r"plant\.m1"),
    ("reference.omega", math.inf, r"reference\.omega"),
    ("sensor.noise_std", math.inf, r"sensor\.noise_std"),
    ("track.roughness", math.inf, r"track\.roughness"),
    ("solver.rtol", 0.0, r"solver\.rtol"),
    ("solver.atol.velocity", -1.0, r"solver\.atol\.velocity"),
    ("plant.m2", 0.0, r"plant\.m2"),
    ("plant.load_mass", math.nan, r"plant\.load_mass"),
    ("plant.ks", -5.0, r"plant\.ks"),
    ("gains.k", 0.0, r"gains\.k"),
    ("gains.c", -1.0, r"gains\.c"),
    ("gains.lam", math.inf, r"gains\.lam"),
    ("fault_left.degree", 1.5, r"fault_left\.degree: must be in \[0, 1\]"),
    ("fault_right.degree", -0.1, r"fault_right\.degree"),
    ("solver.t_end", 0.0, r"solver\.t_end"),
    ("solver.dt", -1e-4, r"solver\.dt"),
    ("solver.method", "euler", r"solver\.method: must be one of auto\|tsit5\|rodas4\|rk4\|bdf"),
    ("reference.kind", "ramp", r"reference\.kind: must be one of liftoff\|step\|sine"),
    ("control.delay_steps", -1, r"control\.delay_steps"),
    ("control.delay_steps", 1.5, r"control\.delay_steps"),
    ("controller", "pid", r"controller"),
])
def test_bad_values_name_the_parameter(name, value, match):
    with pytest.raises(ParameterError, match=match):
        Scenario().with_updates({name: value})


def test_unknown_names_are_refused():
    with pytest.raises(ParameterError, match=r"plant\.mass: unknown parameter"):
        Scenario().with_updates({"plant.mass": 1.0})
    with pytest.raises(ParameterError, match=r"nosuch\.k"):
        Scenario().get("nosuch.k")


def test_cross_field_rules():
    with pytest.raises(ParameterError, match=r"fault_left\.time: must be inside the horizon"):
        Scenario().with_updates({"fault_left.kind": "abrupt", "fault_left.time": 20.0})
    with pytest.raises(ParameterError, match=r"initial\.gap1"):
        Scenario().with_updates({"initial.gap1": 0.025})
    with pytest.raises(ParameterError, match=r"reference\.target"):
        Scenario().with_updates({"reference.target": 0.03})
    with pytest.raises(ParameterError, match=r"sensor"):
        Scenario().with_updates({"sensor.noise_std": 1e-6})  # needs a sampled controller
    with pytest.raises(ParameterError, match=r"control\.delay_steps"):
        Scenario().with_updates({"control.delay_steps": 2})


def test_a_contact_gap_above_the_rest_gap_names_solver_min_gap_not_an_empty_interval():
    with pytest.raises(ParameterError, match=r"^solver\.min_gap: must be below plant\.rest_gap = 0\.02 m.*got 0\.05$"):
        Scenario().with_updates({"solver.min_gap": 0.05})
    with pytest.raises(ParameterError, match=r"^solver\.min_gap"):   # before initial.gap's own (empty) interval
        Scenario().with_updates({"solver.min_gap": 0.05, "initial.gap1": 0.01})
    with pytest.raises(ParameterError, match=r"^solver\.min_gap"):
        Scenario().with_updates({"solver.min_gap": 0.02})        # equal: no gap lies between contact and rest


def test_the_reference_interval_names_where_its_bounds_come_from():
    with pytest.raises(ParameterError, match=r"^reference\.target: .*\(0\.0005, 0\.001\) m") as e:
        Scenario().with_updates({"plant.rest_gap": 0.001})
    assert "solver.min_gap" in str(e.value) and "plant.rest_gap" in str(e.value)
    with pytest.raises(ParameterError, match=r"^initial\.gap1: .*solver\.min_gap.*plant\.rest_gap"):
        Scenario().with_updates({"initial.gap1": 0.025})


def test_the_monitor_grid_must_divide_the_horizon_even_without_monitors():
    with pytest.raises(ParameterError, match=r"^solver\.monitor_dt: must divide the horizon solver\.t_end = 5 s"):
        Scenario().with_updates({"solver.t_end": 5.0, "reference.t_command": 1.0, "solver.monitor_dt": 0.3})
    for dt in (0.001, 0.01, 0.5, 5.0):   # 5 / 0.001 is 5000 to rounding, not exactly
        Scenario().with_updates({"solver.t_end": 5.0, "reference.t_command": 1.0, "solver.monitor_dt": dt})
    Scenario().with_updates({"solver.monitor_dt": 1e-3})   # the default horizon, as verify's STL bench uses it


def test_the_tail_window_must_fit_the_horizon():
    short = {"solver.t_end": 5.0, "reference.t_command": 1.0}
    with pytest.raises(ParameterError, match=r"^solver\.tail_window: must fit the horizon.*got 100$"):
        Scenario().with_updates({**short, "solver.tail_window": 100.0})
    assert Scenario().with_updates({**short, "solver.tail_window": 5.0}).solver.tail_window == 5.0
    # the default 1-s window still covers the whole of a shorter run (benchmarks, tests use t_end < 1 s)
    tiny = {"solver.t_end": 0.3, "reference.t_command": 0.05}
    assert Scenario().with_updates(tiny).solver.tail_window == 1.0
    with pytest.raises(ParameterError, match=r"^solver\.tail_window"):
        Scenario().with_updates({**tiny, "solver.tail_window": 2.0})


def test_round_trip_through_a_dict():
    sc = Scenario().with_updates({"plant.m1": 400.0, "fault_left.kind": "ramp", "limits.i_max": 80.0})
    assert Scenario.from_dict(sc.to_dict()) == sc
    assert Scenario.from_dict(Scenario().to_dict()) == Scenario()  # inf survives as "inf"


def test_every_listed_name_is_settable_and_documented():
    rows = settable_parameters()
    names = [r["name"] for r in rows]
    assert len(names) == len(set(names))
    for r in rows:
        assert r["doc"], r["name"]
        Scenario().get(r["name"])
    for must in ("plant.m1", "plant.m2", "plant.load_mass", "plant.ks", "gains.k", "gains.c", "gains.lam",
                 "limits.i_max", "limits.u_max", "control.rate_hz", "control.delay_steps",
                 "sensor.noise_std", "track.speed", "track.roughness"):
        assert must in names


def test_parse_value_is_kind_aware():
    assert parse_value("plant.m1", "400") == 400.0
    assert parse_value("control.delay_steps", "3") == 3
    assert parse_value("reference.kind", "sine") == "sine"
    assert parse_value("gains.zeta_hat0", "none") is None
    with pytest.raises(ParameterError, match=r"plant\.m1: must be a number"):
        parse_value("plant.m1", "heavy")


@pytest.mark.parametrize("name, text", [
    ("plant.m1", "\u0663\u0665\u0660"),   # Arabic-Indic 350: float() reads it as 350.0
    ("plant.m1", "\uff13\uff15\uff10"),   # full-width 350
    ("plant.m1", "1_000"), ("plant.m1", "3_5_0.0"),
    ("control.delay_steps", "\u0663"), ("control.delay_steps", "1_0"), ("seed", "\u0663"), ("seed", "1_000"),
    ("plant.m1", "0x10"), ("plant.m1", "0x1.5p8"), ("plant.m1", "2**10"), ("plant.m1", "\u00bd"),  # refused before too
])
def test_set_values_must_be_plain_ascii_decimal_numbers(name, text):
    with pytest.raises(ParameterError, match=rf"^{name.replace('.', r'[.]')}: must be an? (number|integer)"):
        parse_value(name, text)


@pytest.mark.parametrize("text, value", [("1e-3", 1e-3), ("-0.5", -0.5), ("12", 12.0), (".5", 0.5), ("5.", 5.0),
                                         ("+2E3", 2000.0), ("inf", math.inf)])
def test_ordinary_number_forms_still_parse(text, value):
    assert parse_value("plant.m1", text) == value


def test_the_tolerance_scale_tightens_every_tolerance_together():
    """with_tolerance_scale multiplies rtol and every atol (rtol alone leaves the small states at
    their atol); x 1 is the scenario itself; the run equals the one with each set by hand."""
    import dataclasses

    from maglev import simulate
    from maglev.params import Atol

    sc = Scenario().with_updates({"solver.t_end": 3.0, "reference.t_command": 0.5})
    assert sc.with_tolerance_scale(1.0) == sc
    tight = sc.with_tolerance_scale(0.01)
    by_hand = {"solver.rtol": sc.solver.rtol * 0.01}
    by_hand.update({f"solver.atol.{f.name}": getattr(sc.atol, f.name) * 0.01 for f in dataclasses.fields(Atol)})
    assert tight == sc.with_updates(by_hand)
    a, b = simulate(tight, record=False).flat, simulate(sc, record=False).flat
    assert a["rtol"] == sc.solver.rtol * 0.01 and a["steps"] > b["steps"]
    for bad in (0.0, -1.0, float("inf"), float("nan"), True):
        with pytest.raises(ParameterError, match="tolerance_scale"):   # the argument's name (the CLI names its flag)
            sc.with_tolerance_scale(bad)
