"""The claims of the registry (verify/claims.py) as test steps: run one, decide on its verdict.

A claim is run exactly as ``maglev-ftc verify --only ID`` runs it (its Monte Carlo sample,
falsifiers, hypothesis search and oracle confirmation, at the claim profile the testing profile
names: ``ci`` -> quick, ``thorough`` -> thorough), without figures. One check context per
profile is shared by the process, so claims over the same space reuse one Monte Carlo sample,
as in one ``maglev-ftc verify`` run; a claim's outcome is computed once per process.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable

from maglev.registry import get_law

from ..claims import BY_ID, CLAIMS, Context, PROFILES, VERDICTS, not_applicable
from ._profiles import CLAIM_PROFILE, check_profile

#: The verdicts a claim test accepts by default: the claim holds, possibly only under the
#: implicit premises its check names.
ACCEPTED = ("holds", "holds-under-premises")

@dataclass(frozen=True)
class ClaimOutcome:
    """A claim's verdict as the registry decided it, with the evidence and, where there is one,
    the oracle-confirmed counterexample (``command`` re-runs it)."""

    id: str
    source: str
    statement: str
    verdict: str
    evidence: str
    premise: str | None
    command: str | None
    counterexample: dict[str, Any] | None = field(repr=False)
    details: dict[str, Any] = field(repr=False)
    profile: str
    seconds: float

    def report(self) -> str:
        """A few lines for a test failure: id, verdict, evidence, counterexample."""
        lines = [f"claim {self.id} ({self.source}): {self.verdict}", f"  the paper: {self.statement}",
                 f"  evidence: {self.evidence}"]
        if self.premise:
            lines.append(f"  holds only under: {self.premise}")
        if self.command:
            lines.append(f"  counterexample (oracle-confirmed): {self.command}")
        return "\n".join(lines)


_CONTEXTS: dict[str, Any] = {}
_OUTCOMES: dict[tuple[str, str], ClaimOutcome] = {}


def claim_ids() -> tuple[str, ...]:
    """The ids of the registry's claims, in its order (``maglev-ftc verify --list``)."""
    return tuple(c.id for c in CLAIMS)


def _claim(claim_id: str):
    if claim_id not in BY_ID:
        raise ValueError(f"unknown claim id {claim_id!r} (allowed: {', '.join(BY_ID)})")
    return BY_ID[claim_id]


def claim_applies(claim_id: str, controller: str | None = None) -> str | None:
    """None if the registry checks ``claim_id`` for ``controller`` (None: the paper's law),
    else the reason it does not, in one line (``verify.claims.APPLIES_TO``: the paper's law
    only, any law, or laws with an adaptive estimate)."""
    _claim(claim_id)
    if controller is None:
        return None
    get_law(controller)  # an unknown or broken law raises, naming it
    why = not_applicable(claim_id, controller)
    return None if why is None else f"claim {claim_id!r} does not apply: {why}"


def check_claim(claim_id: str, *, controller: str | None = None, profile: str = "ci") -> ClaimOutcome:
    """Run the registry's check of ``claim_id`` (see the module docstring) and return its
    outcome; ``controller`` must be one it applies to (:func:`claim_applies`)."""
    claim = _claim(claim_id)
    reason = claim_applies(claim_id, controller)
    if reason:
        raise ValueError(reason)
    law = controller or "adaptive"
    key = (claim_id, check_profile(profile), law)
    if key not in _OUTCOMES:
        import time

        ctx = _CONTEXTS.get((profile, law))
        if ctx is None:
            ctx = _CONTEXTS[(profile, law)] = Context(PROFILES[CLAIM_PROFILE[profile]], out_dir=None, figures=False,
                                                      controller=law)
        t0 = time.perf_counter()
        out = claim.check(ctx)
        cex = out.counterexample if (out.counterexample and out.counterexample.get("command")) else None
        _OUTCOMES[key] = ClaimOutcome(
            claim.id, claim.source, claim.statement, out.verdict, out.evidence, out.premise,
            cex["command"] if cex else None, cex, out.details, profile, time.perf_counter() - t0)
    return _OUTCOMES[key]


def _expected(expect: str | Iterable[str]) -> tuple[str, ...]:
    verdicts = (expect,) if isinstance(expect, str) else tuple(expect)
    bad = [v for v in verdicts if v not in VERDICTS]
    if bad or not verdicts:
        raise ValueError(f"expect must name verdicts among {'|'.join(VERDICTS)}, got {expect!r}")
    return verdicts


def assert_claim(claim_id: str, *, controller: str | None = None, profile: str = "ci",
                 expect: str | Iterable[str] = ACCEPTED) -> ClaimOutcome:
    """:func:`check_claim`, and an ``AssertionError`` (with :meth:`ClaimOutcome.report`) unless
    its verdict is one of ``expect`` (default: holds or holds-under-premises). Returns the outcome."""
    verdicts = _expected(expect)
    out = check_claim(claim_id, controller=controller, profile=profile)
    if out.verdict not in verdicts:
        raise AssertionError(f"expected {' or '.join(verdicts)}, the registry says {out.verdict}\n{out.report()}")
    return out
