"""The pytest plugin, driven by pytester: marker, fixtures, profile option, and its import cost."""

import subprocess
import sys

# pytester's in-process runs drop the modules first imported inside them; C extensions (numpy's,
# scipy's) cannot be loaded twice in one process, so everything the inner runs use is imported here.
import scipy.integrate  # noqa: F401
import verify.claims  # noqa: F401
import verify.testing  # noqa: F401
from maglev import __version__
from maglev import oracle  # noqa: F401


def _run(pytester, source, *args):
    pytester.makepyfile(test_downstream=source)
    return pytester.runpytest("-p", "no:cacheprovider", "-p", "no:randomly", *args)


def test_the_marker_runs_a_claim_and_decides_on_its_verdict(pytester):
    res = _run(pytester, '''
import pytest

@pytest.mark.maglev_claim("exp1-liftoff")
def test_holds_under_premises(maglev_claim_outcome):
    assert maglev_claim_outcome.verdict == "holds-under-premises"

@pytest.mark.maglev_claim("passive-kf-baseline")
def test_falsified():
    raise RuntimeError("the body must not run when the claim fails")

@pytest.mark.maglev_claim("passive-kf-baseline", expect="falsified")
def test_expected_falsified():
    pass

@pytest.mark.maglev_claim("exp1-liftoff", controller="passive")
def test_not_checked_for_that_law():
    raise RuntimeError("a skipped claim's body must not run")
''', "-rs")
    res.assert_outcomes(passed=2, failed=1, skipped=1)
    out = res.stdout.str()
    assert "expected holds or holds-under-premises, the registry says falsified" in out
    assert "counterexample (oracle-confirmed): maglev-ftc simulate --controller passive" in out
    assert "the body must not run" not in out and "Traceback" not in out
    assert "claim 'exp1-liftoff' does not apply" in out


def test_a_wrong_marker_fails_in_one_line(pytester):
    res = _run(pytester, '''
import pytest

@pytest.mark.maglev_claim("no-such-claim")
def test_unknown():
    pass

@pytest.mark.maglev_claim("exp1-liftoff", controler="passive")
def test_misspelt_keyword():
    pass

@pytest.mark.maglev_claim("exp1-liftoff", expect="refuted")
def test_bad_expect():
    pass

def test_outcome_without_marker(maglev_claim_outcome):
    pass
''')
    res.assert_outcomes(errors=3, failed=1)  # a wrong marker or fixture use fails at set-up
    out = res.stdout.str()
    assert "maglev_claim: unknown claim id 'no-such-claim'" in out
    assert "maglev_claim: use @pytest.mark.maglev_claim(CLAIM_ID, controller=None, expect=...)" in out
    assert "maglev_claim: expect must name verdicts among" in out
    assert "maglev_claim_outcome: the test needs @pytest.mark.maglev_claim(CLAIM_ID)" in out


def test_the_kernel_fixture_is_warmed_once_per_session(pytester):
    res = _run(pytester, '''
seen = []

def test_first(maglev_kernel):
    seen.append(maglev_kernel)
    assert ("simplified", "adaptive") in maglev_kernel.warmed

def test_second(maglev_kernel):
    from maglev import Scenario
    assert maglev_kernel is seen[0]
    assert maglev_kernel(Scenario()).status == "ok"
    maglev_kernel.warm("passive")
    assert ("simplified", "passive") in maglev_kernel.warmed
''')
    res.assert_outcomes(passed=2)


def test_without_the_option_hypothesis_settings_are_left_alone(pytester):
    from hypothesis import settings

    outer = settings.get_current_profile_name()
    res = _run(pytester, f'''
from hypothesis import settings

def test_profile():
    assert settings.get_current_profile_name() == {outer!r}
''')
    res.assert_outcomes(passed=1)
    assert "maglev-ftc 0" not in res.stdout.str()  # no report header line


def test_the_profile_option_loads_the_hypothesis_profile(pytester):
    """A separate process: loading a hypothesis profile is global to the process."""
    pytester.makepyfile(test_profile='''
from hypothesis import Phase, settings

def test_thorough():
    s = settings.default
    assert settings.get_current_profile_name() == "maglev-thorough"
    assert s.max_examples == 400 and not s.derandomize and s.deadline is None
    assert Phase.explain in s.phases
''')
    res = pytester.runpytest_subprocess("-p", "no:cacheprovider", "--maglev-profile", "thorough")
    res.assert_outcomes(passed=1)
    assert f"maglev-ftc {__version__}: profile thorough (hypothesis maglev-thorough)" in res.stdout.str()


def test_loading_the_plugin_imports_nothing_heavy():
    code = ("import sys, verify._pytest_plugin; "
            "print(sorted(m for m in ('numba', 'numpy', 'hypothesis', 'maglev', 'verify.testing') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
