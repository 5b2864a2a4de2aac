"""The hypothesis profiles of the testing API, taken from the claim-check profiles.

A downstream test run with ``--maglev-profile ci`` draws as many hypothesis examples, and as
deterministically, as ``maglev-ftc verify`` (quick profile) does in its own hypothesis search;
``--maglev-profile thorough`` as many as ``maglev-ftc verify --profile thorough``. The numbers
live in one place, :data:`verify.claims.PROFILES`; this module only maps the names.
"""

from __future__ import annotations

from typing import Any

from verify.claims import PROFILES

#: Testing profile name -> the claim-check profile of verify/claims.py it follows.
CLAIM_PROFILE = {"ci": "quick", "thorough": "thorough"}
PROFILE_NAMES = tuple(CLAIM_PROFILE)


def check_profile(name: str) -> str:
    if name not in CLAIM_PROFILE:
        raise ValueError(f"profile must be one of {'|'.join(PROFILE_NAMES)}, got {name!r}")
    return name


def hypothesis_settings(name: str) -> dict[str, Any]:
    """The keyword arguments of :class:`hypothesis.settings` for the testing profile ``name``.

    ``ci``: derandomized (a CI run gives the same examples every time) and without an example
    database (nothing is written into the project being tested). ``thorough``: random, with
    hypothesis's default database so that a failure found once is replayed first next time.
    No deadline in either: a trajectory's cost depends on the scenario drawn (a sine reference
    needs ~15x the steps of a lift-off), which says nothing about the code under test. ``ci``
    also skips hypothesis's explain phase, which re-runs a failing test some hundreds of times to
    mark the arguments that did not matter (8.1 of the 8.2 s a global-space contact test took here); the
    failure report of :class:`verify.testing.Counterexample` names the departures from the
    paper's scenario instead.
    """
    from hypothesis import HealthCheck, Phase

    prof = PROFILES[CLAIM_PROFILE[check_profile(name)]]
    out: dict[str, Any] = {"max_examples": prof.hypothesis_examples, "derandomize": prof.derandomize,
                           "deadline": None, "print_blob": True,
                           "suppress_health_check": [HealthCheck.too_slow]}
    if name == "ci":
        out["database"] = None
        out["phases"] = tuple(p for p in Phase if p != Phase.explain)
    return out


def load_profile(name: str) -> str:
    """Register the hypothesis profile ``maglev-<name>`` (``ci`` or ``thorough``) and load it;
    return its hypothesis name. What ``pytest --maglev-profile NAME`` does."""
    from hypothesis import settings

    hyp_name = f"maglev-{check_profile(name)}"
    settings.register_profile(hyp_name, **hypothesis_settings(name))
    settings.load_profile(hyp_name)
    return hyp_name
