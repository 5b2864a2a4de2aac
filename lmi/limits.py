"""Limits of the passive LMI design, by bisection on certified feasibility.

"Feasible" here means: the SDP of :mod:`lmi.synthesis` is solved (vertex decay LMIs, the
normalisation and the current budget |Delta i_j| <= i_cap on the invariant ellipsoid) AND the
rounded gains pass the exact certificate of :mod:`lmi.certify`. Both searches rely on
monotonicity, which holds for the LMIs: a smaller box [varpi_min, 1] is a convex subset of a
larger one (so feasibility at varpi_min implies it at every larger varpi_min), and a decay
LMI at alpha implies it at every smaller alpha.

Without the current budget neither limit exists: for every varpi_min > 0 and alpha >= 0 some
(large) gain satisfies the decay LMIs, so the "limit" would only be where the solver gives up.
The budget is what makes the limits physical.
"""

from __future__ import annotations

from dataclasses import dataclass

from maglev import Scenario

from .design import DEFAULT, design_and_certify
from .synthesis import DesignSpec

__all__ = ["Limit", "smallest_varpi_min", "largest_alpha"]


@dataclass(frozen=True)
class Limit:
    """Bisection bracket: ``feasible`` passes, ``infeasible`` fails (None: no such point found)."""

    quantity: str
    feasible: float | None
    infeasible: float | None
    at: dict
    evaluations: int

    def to_dict(self) -> dict:
        return {"quantity": self.quantity, "feasible": self.feasible, "infeasible": self.infeasible,
                "at": self.at, "evaluations": self.evaluations}


def _ok(spec: DesignSpec, scenario) -> bool:
    return design_and_certify(spec=spec, scenario=scenario).certified


def smallest_varpi_min(alpha: float, structure: str = DEFAULT.structure, base: DesignSpec = DEFAULT,
                       tol: float = 1e-3, scenario: Scenario | None = None) -> Limit:
    """Smallest certified varpi_min at decay rate ``alpha``, to within ``tol``."""
    spec = base.with_(alpha=alpha, structure=structure)
    n = 1
    if not _ok(spec.with_(varpi_min=1.0), scenario):
        return Limit("varpi_min", None, 1.0, {"alpha": alpha, "structure": structure}, n)
    lo, hi = 0.0, 1.0  # lo: infeasible (varpi = 0 leaves the open-loop unstable mode), hi: feasible
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        n += 1
        if _ok(spec.with_(varpi_min=mid), scenario):
            hi = mid
        else:
            lo = mid
    return Limit("varpi_min", hi, lo if lo > 0 else 0.0, {"alpha": alpha, "structure": structure}, n)


def largest_alpha(varpi_min: float, structure: str = DEFAULT.structure, base: DesignSpec = DEFAULT,
                  tol: float = 0.05, alpha_max: float = 1e4, scenario: Scenario | None = None) -> Limit:
    """Largest certified decay rate alpha [1/s] at ``varpi_min``, to within ``tol``."""
    spec = base.with_(varpi_min=varpi_min, structure=structure)
    n = 1
    if not _ok(spec.with_(alpha=0.0), scenario):
        return Limit("alpha", None, 0.0, {"varpi_min": varpi_min, "structure": structure}, n)
    lo, hi = 0.0, 10.0
    while True:  # bracket
        n += 1
        if not _ok(spec.with_(alpha=hi), scenario):
            break
        lo, hi = hi, 2.0 * hi
        if hi > alpha_max:
            return Limit("alpha", lo, None, {"varpi_min": varpi_min, "structure": structure}, n)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        n += 1
        if _ok(spec.with_(alpha=mid), scenario):
            lo = mid
        else:
            hi = mid
    return Limit("alpha", lo, hi, {"varpi_min": varpi_min, "structure": structure}, n)
