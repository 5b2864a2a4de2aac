"""The analytic linearisation (lmi.linearize) against the compiled kernel's own vector field."""

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, strategies as st

from maglev import Scenario
from maglev.pointwise import ClosedLoop
from lmi.linearize import kernel_jacobian, linearize, rational_model, reference_at


def _rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


def test_matches_kernel_jacobian_at_nominal_equilibrium():
    m = linearize()
    A, B = kernel_jacobian(Scenario(), m.holding_current_a)
    assert _rel(A, m.A) < 1e-6
    assert _rel(B, m.B) < 1e-6


def test_equilibrium_is_an_equilibrium_of_the_kernel():
    sc = Scenario()
    m = linearize(sc)
    cl = ClosedLoop(sc)
    assert reference_at(cl, 4.0) == pytest.approx(0.012, abs=1e-15)  # after the lift-off
    dy = cl.plant_rhs(4.0, [0.012, 0.0, 0.012, 0.0], m.holding_current_a)
    assert abs(dy[1]) < 1e-9 and abs(dy[3]) < 1e-9
    assert dy[0] == 0.0 and dy[2] == 0.0


def test_equilibrium_of_the_closed_loop_with_the_passive_law():
    """The whole loop (the passive law computes its own i_hold(x_d) from the nominal plant):
    at e = 0 after the lift-off the law commands the holding currents and nothing moves."""
    sc = Scenario().with_updates({"controller": "passive"})
    m = linearize(sc)
    cl = ClosedLoop(sc)
    y = np.zeros(len(cl.states))
    y[:4] = [0.012, 0.0, 0.012, 0.0]
    dy = cl.rhs(4.0, y)
    out = cl.outputs(4.0, y)
    assert (out["i_cmd1"], out["i_cmd2"]) == pytest.approx(m.holding_current_a, rel=1e-12)
    assert abs(dy[1]) < 1e-9 and abs(dy[3]) < 1e-9


@given(st.floats(0.1, 1.0))
def test_input_matrix_scales_with_varpi_at_the_nominal_point(w):
    """Eq (18) in the kernel: dF/di of the failed magnet is varpi times the nominal one."""
    m = linearize()
    sc = Scenario().with_updates({"fault_left.kind": "abrupt", "fault_left.degree": w, "fault_left.time": 3.0})
    _, B = kernel_jacobian(sc, m.holding_current_a)
    assert B[1, 0] == pytest.approx(w * m.B[1, 0], rel=1e-6)
    assert B[3, 1] == pytest.approx(m.B[3, 1], rel=1e-6)


@given(st.floats(0.1, 1.0))
def test_at_the_faulty_equilibrium_stiffness_is_unchanged_and_input_gain_is_sqrt_varpi(w):
    """The justification of the fault model: at the failed magnet's own equilibrium
    (i* = i_0 / sqrt(varpi) at the same gap) A is unchanged and B scales with sqrt(varpi),
    which lies in [varpi_min, 1] whenever varpi does."""
    m = linearize()
    sc = Scenario().with_updates({"fault_left.kind": "abrupt", "fault_left.degree": w, "fault_left.time": 3.0})
    i0 = m.holding_current_a
    A, B = kernel_jacobian(sc, (i0[0] / math.sqrt(w), i0[1]))
    assert _rel(A, m.A) < 1e-6
    assert B[1, 0] == pytest.approx(math.sqrt(w) * m.B[1, 0], rel=1e-6)


@given(st.floats(200.0, 500.0), st.floats(0.003, 0.006), st.floats(0.008, 0.016))
def test_matches_kernel_for_other_plants(m1, kap, gap):
    sc = Scenario().with_updates({"plant.m1": m1, "plant.kappa2": kap, "reference.target": gap})
    m = linearize(sc)
    A, B = kernel_jacobian(sc, m.holding_current_a)
    assert _rel(A, m.A) < 1e-5
    assert _rel(B, m.B) < 1e-5


def test_open_loop_modes():
    """Symmetric mode unstable at sqrt(k_z/M); antisymmetric mode oscillates at sqrt((K_s - k_z)/M)."""
    m = linearize()
    ev = np.sort_complex(m.open_loop_eigenvalues())
    kz, M, ks = m.negative_stiffness_n_per_m[0], m.masses_kg[0], m.ks_n_per_m
    assert max(ev.real) == pytest.approx(math.sqrt(kz / M), rel=1e-9)
    assert max(ev.imag) == pytest.approx(math.sqrt((ks - kz) / M), rel=1e-9)
    assert m.holding_current_a[0] == pytest.approx(22.2243, abs=1e-4)


def test_rational_model_is_exact_and_encloses_the_input_gain():
    m = linearize()
    r = rational_model()
    assert np.allclose(np.array(r.A, dtype=float), m.A, rtol=1e-14, atol=0)
    for j, row in ((0, 1), (1, 3)):
        assert r.b_lo[j] < r.b_hi[j]
        # exact: (b_lo M)^2 <= k_i^2 = 4 W kappa / delta_0^2 <= (b_hi M)^2, W = 1400 kg * 9.8 m/s^2
        ki2 = 4 * Fraction(13720) * Fraction("0.004") / Fraction("0.012") ** 2
        assert (r.b_lo[j] * 350) ** 2 <= ki2 <= (r.b_hi[j] * 350) ** 2
        assert float(r.b_lo[j]) == pytest.approx(-m.B[row, j], rel=1e-13)
        assert (r.b_hi[j] - r.b_lo[j]) / r.b_lo[j] < 1e-12


@given(st.floats(0.2, 1.0))
def test_current_channel_fault_at_its_equilibrium_scales_the_input_gain_by_varpi(w):
    """model.fault_channel = current (i = varpi i_c, eq 14): at the failed magnet's equilibrium
    (i_c* = i_0 / varpi) A is unchanged and dF/di_c is varpi k_i: the same box covers it."""
    m = linearize()
    sc = Scenario().with_updates({"fault_left.kind": "abrupt", "fault_left.degree": w, "fault_left.time": 3.0,
                                  "model.fault_channel": "current"})
    i0 = m.holding_current_a
    A, B = kernel_jacobian(sc, (i0[0] / w, i0[1]))
    assert _rel(A, m.A) < 1e-6
    assert B[1, 0] == pytest.approx(w * m.B[1, 0], rel=1e-6)
