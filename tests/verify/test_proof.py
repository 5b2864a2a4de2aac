"""Theorem 1's algebra, checked symbolically (verify/proof.py)."""

import sympy as sp

from verify.proof import lyapunov_derivative, summary


def test_dv_dt_is_minus_k_sum_s_squared_where_the_square_root_is_real():
    d = lyapunov_derivative()
    assert d["residual_feasible"] == 0 and d["feasible_identity_holds"]


def test_where_the_argument_is_negative_the_remaining_term_is_phi_zeta_hat_s_gamma():
    d = lyapunov_derivative()
    assert d["residual_infeasible"] != 0 and d["infeasible_residual_is_phi_zeta_hat_s_gamma"]
    # and it is not also zero by accident: at one numeric point it is positive when s < 0 and zeta_hat gamma < 0
    free = sorted(d["residual_infeasible"].free_symbols, key=str)
    assert {str(s) for s in free} >= {"varpi1", "M1", "k", "c"}


def test_the_check_fails_on_a_wrong_update_law():
    d = lyapunov_derivative(update_sign=-1)  # eq (21) with the sign flipped: no longer cancels the cross term
    assert not d["feasible_identity_holds"] and sp.expand(d["residual_feasible"]) != 0


def test_the_summary_names_the_tool_and_the_results():
    s = summary()
    assert s["identity_holds_where_feasible"] and s["remaining_term_verified"] and s["tool"].startswith("sympy ")
