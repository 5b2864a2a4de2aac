"""Exact binomial (Clopper-Pearson) bounds on a probability from k events in n independent draws.

Used for the failure probability of a sampled verdict (:mod:`verify.bounds`) and for the
failure rate inside a region of a space (:mod:`verify.regions`).
"""

from __future__ import annotations

__all__ = ["CONFIDENCE", "METHOD", "upper_bound", "interval"]

#: The confidence level of every bound.
CONFIDENCE = 0.95

#: How the bounds are computed, as the report names it.
METHOD = ("exact one-sided Clopper-Pearson 95 % upper bound (scipy.stats.binomtest, method 'exact'); "
          "with no failure in N samples it is 1 - 0.05^(1/N), about 3/N (the rule of three)")


def upper_bound(failures: int, n: int, confidence: float = CONFIDENCE) -> float | None:
    """Exact one-sided Clopper-Pearson upper confidence bound on p from ``failures`` in ``n``
    Bernoulli(p) draws (scipy.stats.binomtest, method "exact"); None for n = 0.

    With no failure it is 1 - (1 - confidence)^(1/n), ~3/n at 95 % (the 'rule of three')."""
    if n <= 0:
        return None
    from scipy.stats import binomtest

    return float(binomtest(int(failures), int(n), alternative="less")
                 .proportion_ci(confidence_level=confidence, method="exact").high)


def interval(k: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float] | None:
    """Exact two-sided Clopper-Pearson interval for p from k successes in n draws."""
    if n <= 0:
        return None
    from scipy.stats import binomtest

    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=confidence, method="exact")
    return float(ci.low), float(ci.high)
