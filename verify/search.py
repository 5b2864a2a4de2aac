"""What a falsification search minimises and what it reports, whichever searcher ran it.

A **margin** is a function of a run's flat metrics and its scenario, >= 0 where the claim holds:
the robustness of the claim's STL formula (:class:`FormulaMargin`, computed by the kernel's
monitors) or a plain function of the metrics. A **run** is one seed's search with its budget of
simulations (:class:`SearchRun`); a **report** is the runs over the seeds spawned from one root,
with ARCH-COMP's figures: the falsification rate and the simulations each success needed
(:class:`SearchReport`). The built-in differential evolution (:mod:`verify.falsify`) and
PSY-TaLiRo (:mod:`verify.psytaliro`) both return it, so the claims and the comparison of
falsifiers (:mod:`verify.falsifiers`) read either the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from maglev.params import Scenario

from .stl_compiler import robustness_key

__all__ = ["Margin", "FormulaMargin", "monitors_of", "SearchRun", "SearchReport"]

#: A margin: ``margin(flat metrics, scenario) -> float`` (>= 0: the claim holds there). One that
#: simulates more than the run it is given may also have ``prepare(metrics, scenarios)``, which
#: the searches call with a whole generation first, so that those runs go as one batch.
Margin = Callable[[dict, Scenario], float]


class FormulaMargin:
    """The margin that is a formula's robustness: ``rho:<name>`` of the flat metrics of a run
    simulated with ``monitors`` (NaN when the run has none: a refused scenario)."""

    def __init__(self, name: str, monitors):
        self.name = name
        self.key = robustness_key(name)
        self.monitors = monitors

    def __call__(self, m: dict, sc: Scenario) -> float:
        return float(m.get(self.key, math.nan))

    def __repr__(self) -> str:
        return f"FormulaMargin({self.name!r})"


def monitors_of(margin) -> Any:
    """The monitors a margin's simulations must run with (None: a function of the metrics alone)."""
    return getattr(margin, "monitors", None)


@dataclass
class SearchRun:
    seed_entropy: int
    simulations: int = 0
    sims_to_falsify: int | None = None
    best_margin: float = math.inf
    best_u: list[float] | None = None
    #: samples the core refused (status error) and samples whose margin is undefined (a run
    #: that hit its step budget): neither counts as satisfying nor as falsifying the claim.
    errors: int = 0
    undecided: int = 0
    #: wall-clock time of the run [s]
    seconds: float = 0.0

    @property
    def falsified(self) -> bool:
        return self.sims_to_falsify is not None


@dataclass
class SearchReport:
    space: str
    runs: list[SearchRun] = field(default_factory=list)
    budget: int = 0
    root_seed: int | None = None
    searcher: str = "scipy differential_evolution"

    @property
    def rate(self) -> float:
        return sum(r.falsified for r in self.runs) / max(1, len(self.runs))

    def best(self) -> SearchRun | None:
        runs = [r for r in self.runs if r.best_u is not None]
        return min(runs, key=lambda r: r.best_margin) if runs else None

    def summary(self) -> dict[str, Any]:
        sims = [r.sims_to_falsify for r in self.runs if r.falsified]
        b = self.best()
        total = sum(r.simulations for r in self.runs)
        errors = sum(r.errors for r in self.runs)
        return {"searcher": self.searcher, "space": self.space,
                "runs": len(self.runs), "budget_per_run": self.budget,
                "falsification_rate": self.rate, "simulations_to_falsify": sims,
                "median_simulations_to_falsify": float(np.median(sims)) if sims else None,
                "best_margin": None if b is None else b.best_margin,
                "simulations_total": total, "refused_samples": errors,
                "refused_rate": errors / total if total else 0.0,
                "undecided_samples": sum(r.undecided for r in self.runs),
                "root_seed": self.root_seed, "seeds": [r.seed_entropy for r in self.runs]}
