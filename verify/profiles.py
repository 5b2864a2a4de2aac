"""How hard each check looks: the profiles of ``maglev-ftc verify`` (quick, thorough, deep)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

from .space import Integration

#: The deep profile's integration of the theorem and paper-gains spaces: the kernel's BDF
#: (Jacobian reused across steps, maglev/integrate.py) at a tenth of every tolerance, where its
#: largest gap error against the oracle is no larger than the default method's (results/bench,
#: "levers", which measure this same setting). Measured on the deep profile's own first 2 048
#: Sobol points of each space (2 threads, one run each, docs/verify-bounds.md): the same outcome
#: for every point, 1.8x (theorem) and 2.0x (paper-gains) faster; 3x on the theorem space's slow
#: runs re-run over 4x and 16x the horizon (the 123 of its first 1 024 points). That was with
#: scipy's corrector tolerance; maglev.integrate.BDF_NEWTON_TOL, adopted since, took 14-19 % off
#: BDF's time again (docs/core.md). Not for the full model (about even with the default method
#: there, the bench's levers rows) nor the global space (its 1-s runs: 0.8x).
DEEP_BDF = Integration("bdf", tolerance_scale=0.1)


@dataclass(frozen=True)
class Profile:
    """How hard each check looks. ``quick`` is the README's main job (its committed run's time is in
    results/verify/claims.json, ``run.seconds``; results/bench/bench.md times it warm and cold)."""

    name: str
    mc: dict[str, int]
    de_runs: int
    de_budget: int
    hypothesis_examples: int
    derandomize: bool
    max_extended: int
    root_seed: int = 20240601
    #: how the Monte Carlo sample is drawn (verify.space.SAMPLERS): scrambled Sobol or uniform
    sampler: str = "sobol"
    #: space name -> how its Monte Carlo stages are integrated (the sample, its re-runs over
    #: longer horizons and their classification); a space not named here runs its scenarios'
    #: own solver settings, as the falsifiers and hypothesis always do
    integration: Mapping[str, Integration] = field(default_factory=dict)


PROFILES = {
    "quick": Profile("quick", {"theorem": 300, "paper-gains": 200, "full-model": 60, "global": 200},
                     de_runs=3, de_budget=160, hypothesis_examples=25, derandomize=True, max_extended=60),
    "thorough": Profile("thorough", {"theorem": 3000, "paper-gains": 2000, "full-model": 500, "global": 2000},
                        de_runs=10, de_budget=1000, hypothesis_examples=400, derandomize=False,
                        max_extended=600),
    # >= 10^5 samples per space through verify.deep's resumable engine; every slow run re-run
    # (no cap); the falsifiers at the thorough budget, hypothesis derandomised (reproducible).
    "deep": Profile("deep", {"theorem": 100_000, "paper-gains": 100_000, "full-model": 100_000, "global": 100_000},
                    de_runs=10, de_budget=1000, hypothesis_examples=400, derandomize=True,
                    max_extended=10**9, integration={"theorem": DEEP_BDF, "paper-gains": DEEP_BDF}),
}

