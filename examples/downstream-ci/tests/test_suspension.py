"""CI property tests of the suspension, written against maglev-ftc's public testing API only."""

import pytest
from hypothesis import given

from maglev import Scenario, simulate
from suspension_ci import COIL_RATING_A, vehicle_space
from verify.testing import (Counterexample, assert_converges, assert_current_bounded, assert_estimate_converges,
                            assert_no_contact, scenarios)


@given(sc=scenarios(vehicle_space()))
def test_the_fleet_converges_within_the_coil_rating(sc):
    res = simulate(sc, record=False)
    assert_no_contact(res)
    assert_converges(res)
    assert_estimate_converges(res)
    assert_current_bounded(res, COIL_RATING_A)


@given(sc=scenarios("paper-gains"))
def test_theorem_1_under_its_premises_at_the_papers_gains(sc):
    # A run that violates an implicit premise of the theorem (the law's square root, the gap
    # between track and skids) is rejected, not failed: the suite's "holds-under-premises".
    assert_converges(simulate(sc, record=False), premises=True)


@given(sc=scenarios("global"))
def global_stability(sc):
    """The paper's conclusion: the closed loop is globally asymptotically stable."""
    assert_no_contact(simulate(sc, record=False))


def test_global_stability_counterexample_is_found_and_reported():
    # The suite falsifies this claim: from the paper's own start (20 mm, at rest, a constant
    # 12-mm target) the magnets hit the track. The test passes when the helper reports it,
    # confirmed by the oracle, with the command that reproduces it.
    with pytest.raises(Counterexample) as failure:
        global_stability()
    cex = failure.value
    assert cex.confirmed
    assert cex.command.startswith("maglev-ftc simulate ")
    assert cex.departures["reference.kind"] == "step"


@pytest.mark.maglev_claim("no-fault-information")
def test_the_law_needs_no_fault_information():
    pass  # the plugin runs the claim's check before this body and fails the test unless it holds


@pytest.mark.maglev_claim("exp1-liftoff")
def test_liftoff_holds_for_a_smooth_command(maglev_claim_outcome):
    assert "lift-off" in maglev_claim_outcome.premise


def test_the_papers_liftoff_on_the_warm_kernel(maglev_kernel):
    # maglev_kernel compiled (or loaded) the kernel once for the session, before this test.
    assert_converges(maglev_kernel.simulate(Scenario()))
