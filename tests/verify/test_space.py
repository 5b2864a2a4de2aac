"""The parameter spaces: every cube point is a valid scenario inside the stated ranges."""

import math

from hypothesis import given

from verify.space import GLOBAL, PAPER, SPACES, THEOREM


def test_nominal_point_is_the_papers_scenario():
    pt = THEOREM.point(THEOREM.nominal_u())
    assert (pt["k"], pt["c"], pt["lam"], pt["varpi_left"], pt["fault_time"]) == (200.0, 500.0, 4000.0, 0.5, 5.0)
    sc = THEOREM.scenario(THEOREM.nominal_u())
    assert sc.fault_left.degree == 0.5 and sc.fault_right.kind == "none" and sc.plant.m1 == 350.0
    g = GLOBAL.scenario(GLOBAL.nominal_u())
    assert g.initial_gaps == (0.02, 0.02) and g.reference.kind == "step" and g.reference.t_command == 0.0


@given(THEOREM.strategy())
def test_theorem_points_meet_the_stated_premises(u):
    assert all(0.0 <= x <= 1.0 for x in u)
    sc = THEOREM.scenario(u)
    for f in (sc.fault_left, sc.fault_right):
        assert f.kind == "none" or (0.01 - 1e-12 <= f.degree <= 1.0 and 2.5 <= f.time <= 10.0)
    assert sc.gains.k > 0 and sc.gains.c > 0 and sc.gains.lam > 0
    ref = sc.reference
    if ref.kind == "sine":  # Assumption 1: |x_d''| <= g
        assert ref.amplitude * ref.omega ** 2 <= 9.8 * (1 + 1e-12)


@given(PAPER.strategy())
def test_paper_space_keeps_the_papers_gains(u):
    sc = PAPER.scenario(u)
    assert (sc.gains.k, sc.gains.c, sc.gains.lam) == (200.0, 500.0, 4000.0)


def test_unit_is_the_inverse_of_value():
    for space in SPACES.values():
        for d in space.dims:
            for u in (0.1, 0.5, 0.9):
                v = d.value(u)
                assert math.isclose(d.value(d.unit(v)), v, rel_tol=1e-9) if d.scale != "choice" else d.value(d.unit(v)) == v


def test_wrong_dimension_is_refused():
    import pytest

    with pytest.raises(ValueError, match="coordinates"):
        THEOREM.point([0.5])
