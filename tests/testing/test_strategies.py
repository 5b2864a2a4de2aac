"""The strategies draw the claim spaces and spaces of your own, and shrink towards the paper."""

import pytest
from hypothesis import Phase, find, given, settings

from maglev.errors import ParameterError
from maglev.experiments import experiment
from maglev.params import Scenario
from verify.space import SPACES
from verify.testing import SPACE_NAMES, departures_from_paper, scenarios, space


def test_every_claim_space_has_a_strategy():
    assert SPACE_NAMES == ("theorem", "paper-gains", "full-model", "global")


@pytest.mark.parametrize("name", SPACE_NAMES)
def test_the_simplest_example_is_the_papers_scenario(name):
    sp = SPACES[name]
    first = settings(database=None, phases=[Phase.generate])  # hypothesis's simplest draw, unshrunk
    assert find(scenarios(name), lambda sc: True, settings=first) == sp.scenario(sp.nominal_u())


def test_a_failure_shrinks_to_the_one_departure_it_needs():
    sp = space({"plant.m1": (300.0, 700.0), "plant.m2": (300.0, 700.0), "fault_left.degree": (0.2, 1.0),
                "fault_left.time": (3.0, 10.0)})
    sc = find(scenarios(sp), lambda sc: sc.plant.m1 > 500.0 and sc.fault_left.degree < 0.5,
              settings=settings(database=None, max_examples=2000))
    assert departures_from_paper(sc)[1].keys() == {"plant.m1", "fault_left.degree"}


@settings(max_examples=20)
@given(sc=scenarios("global"))
def test_drawn_points_lie_in_the_space(sc):
    g1, g2 = sc.initial_gaps
    assert 0.001 <= g1 <= 0.02 and 0.001 <= g2 <= 0.02
    assert -0.2 <= sc.initial.velocity1 <= 0.2 and 0.008 <= sc.reference.target <= 0.016
    assert sc.reference.kind == "step" and sc.reference.t_command == 0.0


@settings(max_examples=5)
@given(sc=scenarios("paper-gains", controller="passive"))
def test_another_law_runs_the_same_space(sc):
    assert sc.controller == "passive"


def test_the_theorem_space_needs_the_papers_law():
    with pytest.raises(ParameterError, match="controller: space 'theorem' draws the gains of the paper's law"):
        scenarios("theorem", controller="passive")
    scenarios("theorem", controller="adaptive")


def test_unknown_spaces_and_laws_are_refused():
    with pytest.raises(ValueError, match="unknown space 'nope' \\(allowed: theorem\\|paper-gains"):
        scenarios("nope")
    with pytest.raises(ParameterError, match="controller: unknown law 'nope'"):
        scenarios("global", controller="nope")


# -- spaces of your own -------------------------------------------------------------------------

FLEET = {"plant.m1": (300.0, 400.0), "fault_left.degree": (0.2, 1.0)}


FIRST = settings(database=None, phases=[Phase.generate])


def test_a_space_of_your_own_shrinks_to_its_base():
    assert find(scenarios(space(FLEET)), lambda sc: True, settings=FIRST) == experiment(1, 2)
    base = experiment(2, 2).with_updates({"plant.m1": 320.0})
    assert find(scenarios(space(FLEET, base=base)), lambda sc: True, settings=FIRST) == base


def test_outside_its_range_the_base_value_gives_way_to_the_low_end():
    base = experiment(1, 2).with_updates({"plant.m1": 900.0})
    sc = find(scenarios(space(FLEET, base=base)), lambda sc: True, settings=FIRST)
    assert sc.plant.m1 == 300.0 and sc.fault_left.degree == 0.5


@settings(max_examples=30)
@given(sc=scenarios(space(FLEET, log=["fault_left.degree"], choices={"reference.kind": ("liftoff", "sine")})))
def test_a_space_of_your_own_draws_inside_its_ranges(sc):
    assert 300.0 <= sc.plant.m1 <= 400.0 and 0.2 <= sc.fault_left.degree <= 1.0
    assert sc.reference.kind in ("liftoff", "sine")
    assert sc.fault_left.kind == "abrupt" and sc.solver.t_end == 15.0  # the base's other values


@settings(max_examples=10)
@given(sc=scenarios(space({"track.harmonics": (8, 40)}, base=experiment(1, 1))))
def test_integer_parameters_are_rounded(sc):
    assert isinstance(sc.track.harmonics, int) and 8 <= sc.track.harmonics <= 40


def test_the_space_keeps_the_bases_law():
    base = experiment(1, 2, "passive", passive_gains="lmi")
    sc = find(scenarios(space(FLEET, base=base)), lambda sc: sc.plant.m1 > 350.0)
    assert sc.controller == "passive"


@pytest.mark.parametrize("ranges, kw, match", [
    ({"plant.mass": (1.0, 2.0)}, {}, "plant.mass: unknown parameter"),
    ({"plant.m1": (400.0, 300.0)}, {}, "plant.m1: range must be finite with low < high"),
    ({"plant.m1": (300.0,)}, {}, "plant.m1: range must be \\(low, high\\)"),
    ({"fault_left.degree": (0.5, 1.5)}, {}, "fault_left.degree: must be in \\[0, 1\\]"),
    ({"fault_left.degree": (0.0, 1.0)}, {"log": ["fault_left.degree"]}, "needs low > 0"),
    ({"plant.m1": (300.0, 400.0)}, {"log": ["plant.m2"]}, "plant.m2: is in log but has no range"),
    ({"reference.kind": (0.0, 1.0)}, {}, "reference.kind: is a choice parameter"),
    ({}, {"choices": {"reference.kind": ("liftoff", "jump")}}, "reference.kind: must be one of"),
    ({}, {"choices": {"reference.kind": ()}}, "reference.kind: choices must not be empty"),
    ({"plant.m1": (300.0, 400.0)}, {"choices": {"plant.m1": (300.0,)}}, "has both a range and choices"),
])
def test_a_bad_space_is_refused_naming_the_parameter(ranges, kw, match):
    with pytest.raises(ParameterError, match=match):
        space(ranges, **kw)


def test_an_empty_space_or_a_bad_base_is_refused():
    with pytest.raises(ValueError, match="needs at least one range or choice"):
        space({})
    with pytest.raises(TypeError, match="base must be a maglev Scenario"):
        space(FLEET, base={"plant.m1": 350.0})
    assert isinstance(space(FLEET).build({"plant.m1": 350.0, "fault_left.degree": 0.5}), Scenario)
