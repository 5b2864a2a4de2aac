"""The test modules in docs/testing.md run as they stand."""

import re
from pathlib import Path

# pytester's in-process session drops the modules first imported inside it, and C extensions
# cannot be loaded twice: import what the examples use first.
import scipy.integrate  # noqa: F401
import verify.claims  # noqa: F401
import verify.testing  # noqa: F401
from maglev import oracle  # noqa: F401

DOCS = Path(__file__).resolve().parents[2] / "docs" / "testing.md"


def _modules() -> dict[str, str]:
    out = {}
    for block in re.findall(r"```python\n(.*?)```", DOCS.read_text(), re.S):
        m = re.match(r"# (test_\w+)\.py\n", block)
        if m:
            out[m.group(1)] = block
    return out


def test_the_docs_examples_pass(pytester):
    """As the docs run them: with --maglev-profile ci (in this process, so the hypothesis profile
    this run had is loaded again afterwards)."""
    from hypothesis import settings

    modules = _modules()
    assert set(modules) >= {"test_quickstart", "test_own_space", "test_global_stability", "test_claims",
                            "test_kernel_fixture"}
    pytester.makepyfile(**modules)
    outer = settings.get_current_profile_name()
    try:
        res = pytester.runpytest("-p", "no:cacheprovider", "-rs", "--maglev-profile", "ci")
    finally:
        settings.load_profile(outer)
    res.assert_outcomes(passed=7, skipped=1)
    assert "does not apply" in res.stdout.str()
