"""The registry's claims as test steps: run as maglev-ftc verify runs them, decided on the verdict."""

import pytest

from maglev.errors import ParameterError
from verify import claims
from verify.testing import ACCEPTED, ClaimOutcome, assert_claim, check_claim, claim_applies, claim_ids


def test_the_ids_are_the_registrys():
    assert claim_ids() == tuple(c.id for c in claims.CLAIMS)
    assert ACCEPTED == ("holds", "holds-under-premises")


def test_which_laws_each_claim_applies_to():
    assert claim_applies("global-stability") is None
    assert claim_applies("global-stability", "adaptive") is None
    assert claim_applies("global-stability", "passive") is None  # any law
    reason = claim_applies("exp1-liftoff", "passive")
    assert reason.startswith("claim 'exp1-liftoff' does not apply") and "paper-law" in reason
    assert "estimate" in claim_applies("adaptation-estimate", "passive")
    assert claim_applies("passive-kf-baseline", "adaptive") is None  # about the paper's comparison


def test_unknown_claims_and_laws_are_refused():
    with pytest.raises(ValueError, match="unknown claim id 'nope' \\(allowed: theorem1-convergence, "):
        claim_applies("nope")
    with pytest.raises(ParameterError, match="controller: unknown law 'nope'"):
        claim_applies("global-stability", "nope")
    with pytest.raises(ValueError, match="does not apply"):
        check_claim("exp1-liftoff", controller="passive")
    with pytest.raises(ValueError, match="profile must be one of ci\\|thorough"):
        check_claim("exp1-liftoff", profile="quick")


def test_a_claim_runs_as_the_registry_decides_it_and_once():
    out = check_claim("exp1-liftoff")
    assert isinstance(out, ClaimOutcome) and out.verdict == "holds-under-premises"
    assert out.command == "maglev-ftc simulate --controller adaptive --reference step"
    assert "smooth lift-off" in out.premise and out.profile == "ci"
    assert check_claim("exp1-liftoff") is out
    row, = claims.run_claims(["exp1-liftoff"], claims.PROFILES["quick"], figures=False)[0]
    assert (row["verdict"], row["counterexample"]["command"]) == (out.verdict, out.command)


def test_assert_claim_fails_with_the_evidence_and_the_counterexample():
    with pytest.raises(AssertionError) as err:
        assert_claim("passive-kf-baseline")
    text = str(err.value)
    assert text.startswith("expected holds or holds-under-premises, the registry says falsified")
    assert "counterexample (oracle-confirmed): maglev-ftc simulate --controller passive" in text
    assert assert_claim("passive-kf-baseline", expect="falsified").verdict == "falsified"
    with pytest.raises(ValueError, match="expect must name verdicts among holds\\|"):
        assert_claim("passive-kf-baseline", expect="refuted")
