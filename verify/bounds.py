"""How strong is a sampled verdict: exact binomial bounds on the failure probability.

A check that decides a claim on a Monte Carlo sample records, per sample, whether the claim
failed there and which implicit premises (if any) the trajectory violated, in a :class:`Tally`.
From it :meth:`Tally.summary` reports, for the random part of the sample:

* ``stated``: N, the samples that met the claim's stated premises (every decided sample of the
  space: the space is built to meet them), and how many of them violate the claim;
* ``implicit``: the samples that also met the implicit premises, and how many of them fail;
* for each, the exact (Clopper-Pearson) one-sided 95 % upper bound on the failure probability
  (:func:`upper_bound`, from :mod:`verify.binomial`), i.e. the largest p for which seeing so
  few failures in N draws still has probability >= 5 %.

The probability is the space's *sampling measure* (:data:`MEASURE`), not a physical failure
rate: nobody claims that faults, masses and gains occur log-uniformly in the field.

The corpus points of :mod:`verify.corpus` (hard cases appended to the sample) and any
scenario not drawn from the space (the paper's own, a falsifier's best point) are no random
draws: they are kept out of the binomial counts and reported separately. Samples the
integrator could not decide (its step budget, a refused scenario) are neither successes nor
failures; they are counted, and N excludes them.

The binomial model is exact for the ``uniform`` sampler (independent draws). A scrambled Sobol
sample (the default, :meth:`verify.space.Space.sample`) has uniform points too, but they are not
independent: the count of failures is then an unbiased estimate whose spread is usually smaller
than the binomial one, and the bound is reported as the binomial bound of the same counts.
``tests/verify/test_bounds.py`` checks that the two samplers agree within their spread.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import regions
from .binomial import CONFIDENCE, METHOD, interval, upper_bound
from .falsify import departures

__all__ = ["MEASURE", "CONFIDENCE", "METHOD", "CORPUS_CANDIDATES", "upper_bound", "interval", "Tally",
           "search_effort", "claim_bounds", "corpus_candidates"]

#: What the probabilities here are probabilities of.
MEASURE = ("uniform on the unit cube of verify/space.py, i.e. uniform in the linear coordinates and "
           "log-uniform in the log ones (ranges in verify/space.py), each choice equally likely; a bound "
           "on the share of that parameter box where the claim fails, not a physical failure rate")

#: How many failing samples per claim and space the report lists as corpus candidates.
CORPUS_CANDIDATES = 5


@dataclass
class Tally:
    """Per-sample outcomes of one claim over one Monte Carlo sample.

    ``n_random``: the sample's first ``n_random`` indices are random draws from the space, the
    rest are corpus points (the order :meth:`verify.claims.Context.monte_carlo` builds).
    ``population`` says which samples the claim speaks of (e.g. 'both sides faulty')."""

    space: str
    n_random: int
    sampler: str
    population: str = "every sample of the space"
    failed: dict[int, bool] = field(default_factory=dict)
    violated: dict[int, tuple[str, ...]] = field(default_factory=dict)
    undecided: set[int] = field(default_factory=set)
    discrepancy: dict[str, Any] | None = None
    #: the Monte Carlo record the indices refer to (verify.claims.Context.monte_carlo)
    record: dict[str, Any] | None = field(default=None, repr=False)

    def add(self, i: int, failed: bool, violated: tuple[str, ...] | list[str] = ()) -> None:
        """Sample ``i``: did the claim fail there, and which implicit premises did it violate."""
        self.failed[int(i)] = bool(failed)
        self.violated[int(i)] = tuple(violated)

    def skip(self, i: int) -> None:
        """Sample ``i`` could not be decided (neither a success nor a failure)."""
        self.undecided.add(int(i))

    def random_indices(self) -> list[int]:
        return sorted(i for i in self.failed if i < self.n_random)

    def corpus_indices(self) -> list[int]:
        return sorted(i for i in self.failed if i >= self.n_random)

    def failures(self, random_only: bool = True) -> list[int]:
        idx = self.random_indices() if random_only else sorted(self.failed)
        return [i for i in idx if self.failed[i]]

    def summary(self) -> dict[str, Any]:
        rnd = self.random_indices()
        n = len(rnd)
        k = sum(self.failed[i] for i in rnd)
        imp = [i for i in rnd if not self.violated[i]]
        k_imp = sum(self.failed[i] for i in imp)
        by_premise: dict[str, int] = {}
        for i in rnd:
            if self.failed[i]:
                for p in self.violated[i] or ("none (meets every implicit premise)",):
                    by_premise[p] = by_premise.get(p, 0) + 1
        corpus = self.corpus_indices()
        return {
            "space": self.space, "population": self.population, "sampler": self.sampler, "measure": MEASURE,
            "confidence": CONFIDENCE, "method": METHOD, "random_samples": n + sum(1 for i in self.undecided if i < self.n_random),
            "undecided": sum(1 for i in self.undecided if i < self.n_random),
            "stated": {"n": n, "failed": k, "fraction": k / n if n else None, "upper_bound": upper_bound(k, n)},
            "implicit": {"n": len(imp), "failed": k_imp, "fraction": k_imp / len(imp) if imp else None,
                         "upper_bound": upper_bound(k_imp, len(imp))},
            "failures_by_violated_premise": by_premise,
            "corpus": {"points": len(corpus) + sum(1 for i in self.undecided if i >= self.n_random),
                       "failed": sum(self.failed[i] for i in corpus),
                       "failed_meeting_implicit_premises": sum(self.failed[i] and not self.violated[i] for i in corpus)},
            "discrepancy": self.discrepancy,
        }


def search_effort(details: dict[str, Any]) -> list[dict[str, Any]]:
    """The falsifiers' effort recorded in a check's details: per search, the searcher, its space,
    runs, budget, simulations spent, seeds and what it found."""
    out = []
    for name, d in details.items():
        if not (isinstance(d, dict) and "searcher" in d):
            continue
        out.append({"search": name, "searcher": d["searcher"], "space": d.get("space"),
                    "runs": d.get("runs"), "budget_per_run": d.get("budget_per_run"),
                    "simulations": d.get("simulations_total", d.get("examples")),
                    "root_seed": d.get("root_seed", d.get("seed")), "seeds": d.get("seeds"),
                    "falsification_rate": d.get("falsification_rate"),
                    "falsified": d.get("falsified", (d.get("falsification_rate") or 0) > 0)})
    return out


def claim_bounds(ctx, claim_id: str, details: dict[str, Any]) -> dict[str, Any] | None:
    """The ``bounds`` entry of a claim's row: per sampled space the counts and bounds
    (:meth:`Tally.summary`), where failures were found their region (:mod:`verify.regions`,
    with a figure when the run writes figures), and the falsifiers' effort; None for a claim
    decided without sampling."""
    tallies = ctx.tallies.get(claim_id, [])
    effort = search_effort(details)
    if not tallies and not effort:
        return None
    spaces = []
    for t in tallies:
        summ = t.summary()
        rnd = t.random_indices()
        if summ["stated"]["failed"] and t.record is not None:
            space = t.record["space"]
            U = np.asarray(t.record["U"])[rnd]
            failed = np.array([t.failed[i] for i in rnd])
            reg = regions.describe(space, U, failed, [t.violated[i] for i in rnd], t.population)
            if ctx.figures:
                path = ctx.figure_path(claim_id).with_name(f"failures-{claim_id}-{space.name}.png")
                ctx.drawer.draw(regions.plot, space, U, failed, dict(reg), path,
                                f"{claim_id} on {space.name}: {int(failed.sum())} failures in {len(rnd)} samples "
                                f"({t.sampler})\ndashed: failure leaves of the depth-3 tree, projected")
                reg["figure"] = path.name
            reg.pop("_plot")
            summ["failure_region"] = reg
            summ["corpus_candidates"] = corpus_candidates(t)
        spaces.append(summ)
    return {"measure": MEASURE, "confidence": CONFIDENCE, "method": METHOD, "spaces": spaces,
            "search_effort": effort}


def corpus_candidates(t: Tally, limit: int = CORPUS_CANDIDATES) -> list[dict[str, Any]]:
    """Up to ``limit`` failing random samples of ``t`` as departures from the paper's values
    (the form of :data:`verify.corpus.CORPUS`), those meeting every implicit premise first:
    the points a deeper profile found that a regression corpus entry would keep."""
    space = t.record["space"]
    fails = t.failures()
    fails.sort(key=lambda i: (bool(t.violated[i]), i))
    return [{"sample": i, "violated_premises": list(t.violated[i]),
             "point": departures(space, t.record["U"][i])} for i in fails[:limit]]
