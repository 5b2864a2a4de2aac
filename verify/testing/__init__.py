"""maglev-ftc's public testing API: the suite's claims as pytest and hypothesis building blocks.

A downstream project (a team maintaining a suspension controller, say) writes property tests
with the suite's own spaces, tolerances, premises and oracle, and gets failures that say what
the suite would say: which property failed and by how much, whether the scipy oracle confirms
it, the departures from the paper's scenario, and the ``maglev-ftc simulate`` command that
reproduces it. ``docs/testing.md`` is the guide; the names below are the whole API::

    from hypothesis import given
    from maglev import simulate
    from verify.testing import scenarios, assert_converges, assert_no_contact

    @given(sc=scenarios("paper-gains"))
    def test_suspension(sc):
        res = simulate(sc, record=False)
        assert_no_contact(res)
        assert_converges(res, premises=True)

The pytest plugin (entry point ``pytest11``: ``maglev_ftc``, module ``verify._pytest_plugin``)
adds the ``--maglev-profile ci|thorough`` option, the ``maglev_kernel`` and
``maglev_claim_outcome`` fixtures and the ``maglev_claim`` marker.

**Where this lives, and why not in ``maglev``.** Everything this API stands on is the claims'
layer: the spaces (``verify/space.py``), the tolerances and why they are what they are
(``verify/tolerances.py``), the premises and decision rules (``verify/claims.py``,
``verify/checks.py``), the oracle comparison (``verify/confirm.py``) and the reproducing
command (``verify/commands.py``). The core (``maglev``) imports nothing from ``verify``, and a
``maglev.testing`` would have to, or would have to pull those pieces down into the physics core,
where a tolerance chosen for a claim does not belong. So the API is ``verify.testing``: it
imports ``maglev`` and ``verify``, nothing imports it but tests and the plugin, and every arrow
still points down (``tests/testing/test_layering.py`` checks it).

**Stability promise** (semantic versioning of the distribution ``maglev-ftc`` from 0.2.0 on): the
names in ``__all__``, their documented parameters and the plugin's option, fixtures and marker
are public. They are removed or changed incompatibly only with a new major version (while the
major version is 0: a new minor version, announced in CHANGELOG.md). Everything else, including
the underscored modules of this package and every other module of ``verify``, is private and may
change in any release. ``tests/testing/public_api.txt`` is the committed list a test checks.
"""

from __future__ import annotations

from types import MappingProxyType

from maglev import __version__

from .. import tolerances as _tolerances
from ._assertions import (FEASIBLE, IN_GAP, Counterexample, UnconfirmedFailure, assert_converges, assert_current_bounded,
                          assert_estimate_converges, assert_lyapunov_nonincreasing, assert_no_contact,
                          assume_premises, confirm_failure, default_tolerance, departures_from_paper,
                          reproduce_command, violated_premises)
from ._claims import ACCEPTED, ClaimOutcome, assert_claim, check_claim, claim_applies, claim_ids
from ._profiles import PROFILE_NAMES, hypothesis_settings, load_profile
from ._simulator import Simulator
from ._strategies import SPACE_NAMES, scenarios, space

#: Every tolerance a verdict depends on, by name (verify/tolerances.py gives the reasons).
TOLERANCES = MappingProxyType(_tolerances.as_dict())

__all__ = [
    "__version__",
    # strategies
    "SPACE_NAMES", "scenarios", "space",
    # running
    "Simulator",
    # assertions and what their failures carry
    "Counterexample", "UnconfirmedFailure", "assert_converges", "assert_no_contact", "assert_lyapunov_nonincreasing",
    "assert_estimate_converges", "assert_current_bounded", "assume_premises", "violated_premises",
    "FEASIBLE", "IN_GAP", "TOLERANCES", "default_tolerance",
    "confirm_failure", "reproduce_command", "departures_from_paper",
    # claims of the registry
    "ACCEPTED", "ClaimOutcome", "claim_ids", "claim_applies", "check_claim", "assert_claim",
    # hypothesis profiles
    "PROFILE_NAMES", "hypothesis_settings", "load_profile",
]
