"""maglev-ftc's pytest plugin (entry point ``pytest11``: ``maglev_ftc``; disable with
``-p no:maglev_ftc``).

* ``--maglev-profile ci|thorough`` loads the hypothesis profile of that name
  (:func:`verify.testing.load_profile`: ``ci`` is derandomized, 25 examples, no example
  database; ``thorough`` random, 400 examples) and picks the claim profile the
  ``maglev_claim`` marker runs with (quick or thorough). Without it the plugin leaves hypothesis's
  settings alone, and the marker runs the quick profile.
* ``maglev_kernel`` (session fixture): a :class:`verify.testing.Simulator` whose kernel of the
  paper's plant (eq 12) and law is compiled or loaded once, before the first test uses it.
* ``@pytest.mark.maglev_claim(ID, controller=None, expect=("holds", "holds-under-premises"))``
  runs claim ID of the registry (``maglev-ftc verify --list``) before the test's body and fails
  the test, with the verdict, evidence and counterexample command, unless the verdict is one of
  ``expect``; a claim the registry cannot check for ``controller`` is skipped with the reason.
  The ``maglev_claim_outcome`` fixture gives the body the :class:`verify.testing.ClaimOutcome`.

The plugin is loaded by every pytest run in an environment where maglev-ftc is installed, this
project's own included, so it imports nothing but pytest until one of its features is used.
"""

from __future__ import annotations

import pytest

def pytest_addoption(parser) -> None:
    group = parser.getgroup("maglev-ftc")
    group.addoption("--maglev-profile", choices=("ci", "thorough"), default=None, dest="maglev_profile",
                    help="hypothesis profile maglev-ci (derandomized, 25 examples) or maglev-thorough "
                         "(400 examples), and the claim profile of @pytest.mark.maglev_claim "
                         "(quick or thorough). Default: hypothesis settings untouched, claims quick.")


def pytest_configure(config) -> None:
    config.addinivalue_line(
        "markers", "maglev_claim(claim_id, controller=None, expect=('holds', 'holds-under-premises')): "
                   "run a claim of maglev-ftc's registry (maglev-ftc verify --list) as this test")
    profile = config.getoption("maglev_profile", None)
    if profile:
        from verify.testing import load_profile

        load_profile(profile)


def pytest_report_header(config):
    profile = config.getoption("maglev_profile", None)
    if profile:
        from importlib.metadata import version

        return [f"maglev-ftc {version('maglev-ftc')}: profile {profile} (hypothesis maglev-{profile})"]
    return None


def _marker_args(item) -> tuple[str, str | None, object] | None:
    """(claim id, controller, expect) of the test's ``maglev_claim`` marker, or None."""
    marker = item.get_closest_marker("maglev_claim")
    if marker is None:
        return None
    if len(marker.args) != 1 or set(marker.kwargs) - {"controller", "expect"}:
        pytest.fail(f"maglev_claim: use @pytest.mark.maglev_claim(CLAIM_ID, controller=None, expect=...), got "
                    f"args {marker.args!r} and keywords {marker.kwargs!r}", pytrace=False)
    from verify.testing import ACCEPTED

    return marker.args[0], marker.kwargs.get("controller"), marker.kwargs.get("expect", ACCEPTED)


def _profile(item) -> str:
    return item.config.getoption("maglev_profile", None) or "ci"


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item) -> None:
    """Skip a claim the registry cannot check for the marker's controller (with the reason)."""
    args = _marker_args(item)
    if args is None:
        return
    from verify.testing import claim_applies

    claim_id, controller, _ = args
    try:
        reason = claim_applies(claim_id, controller)
    except ValueError as err:  # an unknown claim id or law: the test is wrong; say so in one line
        reason, wrong = None, f"maglev_claim: {err}"
    else:
        wrong = None
    if wrong:
        pytest.fail(wrong, pytrace=False)
    if reason:
        pytest.skip(reason)


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_call(item) -> None:
    """Decide the claim before the body runs: a verdict outside ``expect`` fails the test."""
    args = _marker_args(item)
    if args is None:
        return
    from verify.testing import assert_claim

    claim_id, controller, expect = args
    failure = None
    try:
        assert_claim(claim_id, controller=controller, profile=_profile(item), expect=expect)
    except ValueError as err:
        failure = f"maglev_claim: {err}"
    except AssertionError as err:
        failure = str(err)
    if failure:  # outside the except clause: one message, no chained traceback
        pytest.fail(failure, pytrace=False)


@pytest.fixture(scope="session")
def maglev_kernel():
    """A :class:`verify.testing.Simulator` with the kernel of the paper's plant and law warmed."""
    from verify.testing import Simulator

    return Simulator().warm()


@pytest.fixture
def maglev_claim_outcome(request):
    """The :class:`verify.testing.ClaimOutcome` of the test's ``maglev_claim`` marker (the claim
    is run once per process; the marker's verdict check uses the same outcome)."""
    args = _marker_args(request.node)
    if args is None:
        pytest.fail("maglev_claim_outcome: the test needs @pytest.mark.maglev_claim(CLAIM_ID)", pytrace=False)
    from verify.testing import check_claim

    claim_id, controller, _ = args
    return check_claim(claim_id, controller=controller, profile=_profile(request.node))
