"""The exact certificate (lmi.certify) and the synthesis it checks (lmi.synthesis)."""

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import assume, given, strategies as st

from lmi.certify import DEFAULT_MARGIN, certify, is_positive_definite, ldl_pivots, vertex_eigenvalues
from lmi.design import DEFAULT, design_and_certify
from lmi.linearize import linearize, rational_model
from lmi.synthesis import DesignSpec, synthesize


def _F(a):
    return [[Fraction(float(v)) for v in row] for row in np.asarray(a, dtype=float)]


@given(st.lists(st.floats(-3, 3), min_size=16, max_size=16), st.floats(-2.0, 2.0))
def test_exact_definiteness_agrees_with_eigenvalues_away_from_the_boundary(entries, shift):
    m = np.array(entries).reshape(4, 4)
    x = m @ m.T + shift * np.eye(4)
    lam = np.linalg.eigvalsh(x).min()
    assume(abs(lam) >= 1e-9)   # at the boundary float eigenvalues cannot decide (tested exactly below)
    assert is_positive_definite(_F(x)) == (lam > 0)


def test_definiteness_is_exact_at_the_boundary():
    # [[1, 1], [1, 1]] is singular: PSD but not PD, and 1 + 2^-60 on the diagonal makes it PD.
    assert not is_positive_definite([[Fraction(1), Fraction(1)], [Fraction(1), Fraction(1)]])
    tiny = Fraction(1, 2 ** 60)
    assert is_positive_definite([[1 + tiny, Fraction(1)], [Fraction(1), Fraction(1)]])
    assert not is_positive_definite([[Fraction(1), Fraction(2)], [Fraction(0), Fraction(1)]])  # not symmetric
    assert ldl_pivots([[Fraction(2), Fraction(1)], [Fraction(1), Fraction(1)]]) == [2, Fraction(1, 2)]


def test_default_design_certifies_with_stable_vertices():
    res = design_and_certify()
    assert res.status == "certified"
    assert res.synthesis.status == "optimal"
    assert res.certificate.passed and res.certificate.margin == float(DEFAULT_MARGIN)
    assert res.certificate.achieved_margin > float(DEFAULT_MARGIN)
    assert len(res.vertices) == 4
    # the certificate implies decay faster than alpha at every vertex
    assert all(v["max_real_eig"] < -DEFAULT.alpha for v in res.vertices)
    K = res.K
    assert K[0, 2] == K[0, 3] == K[1, 0] == K[1, 1] == 0.0      # decentralized, eq (27)
    assert (K[0, 0], K[0, 1]) == (K[1, 2], K[1, 3])               # same [kp, kd] on both magnets
    assert res.synthesis.current_bound_a <= res.synthesis.current_cap_a


def test_full_structure_is_mirror_symmetric_and_certifies():
    res = design_and_certify(structure="full")
    assert res.status == "certified"
    K = res.K
    assert np.array_equal(K[0], K[1, [2, 3, 0, 1]])


def test_certificate_fails_when_the_gain_is_too_weak_or_alpha_too_large():
    res = design_and_certify()
    r = rational_model()
    weak = res.K * 0.3  # loses the unstable mode at varpi = 0.4: k_i varpi kp < k_z
    assert not certify(weak, res.P, r, DEFAULT.varpi_min, DEFAULT.alpha).passed
    worst = max(v["max_real_eig"] for v in res.vertices)
    assert not certify(res.K, res.P, r, DEFAULT.varpi_min, -worst + 1.0).passed
    # the same K and P do not certify a wider box than designed for
    assert not certify(res.K, res.P, r, 0.05, DEFAULT.alpha).passed
    # and a non-positive P never certifies
    assert not certify(res.K, -res.P, r, DEFAULT.varpi_min, 0.0).passed


def test_unrounded_and_rounded_designs_agree():
    res = design_and_certify()
    assert np.allclose(res.K, res.synthesis.K, rtol=1e-5, atol=0)


@pytest.mark.parametrize("structure", ["decentralized", "full"])
def test_design_is_independent_of_the_numerical_current_scale(structure):
    """u_s is only a solver scaling (objective and regulariser are weighed in units of i_0):
    the SI gains must not depend on it beyond solver tolerance."""
    m = linearize()
    a = synthesize(m, DEFAULT.with_(structure=structure))
    b = synthesize(m, DEFAULT.with_(structure=structure, current_scale_a=3.0))
    assert np.max(np.abs(a.K - b.K)) < 1e-3 * np.max(np.abs(a.K))


def test_infeasible_below_the_current_budget_and_feasible_without_it():
    m = linearize()
    spec = DEFAULT.with_(varpi_min=0.2)
    assert not synthesize(m, spec).feasible
    assert synthesize(m, spec.with_(current_cap_a=float("inf"))).feasible


@pytest.mark.parametrize("kw, match", [({"varpi_min": 0.0}, "varpi_min"), ({"varpi_min": 1.5}, "varpi_min"),
                                       ({"alpha": -1.0}, "alpha"), ({"structure": "dense"}, "structure"),
                                       ({"current_cap_a": -2.0}, "current_cap_a")])
def test_spec_validation(kw, match):
    with pytest.raises(ValueError, match=match):
        DesignSpec(**kw)


def test_vertex_eigenvalues_of_the_paper_si_gains_are_unstable():
    m = linearize()
    K = np.array([[1233.1, 897.0, 0, 0], [0, 0, 1233.1, 897.0]])
    assert all(v["max_real_eig"] > 0 for v in vertex_eigenvalues(m, K, 0.5))


def test_a_margin_the_design_cannot_meet_reports_uncertified():
    res = design_and_certify(margin=Fraction(1, 2))
    assert res.status == "uncertified" and res.K is not None and not res.certificate.passed
