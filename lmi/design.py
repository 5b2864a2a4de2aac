"""Design plus certification in one call, the committed default design, and its files.

:func:`design_and_certify` linearises eq (12) (:mod:`lmi.linearize`), solves the LMIs
(:mod:`lmi.synthesis`), rounds K and P to what is saved, and checks the rounded pair exactly
(:mod:`lmi.certify`). :data:`DEFAULT` is the one place where the committed design is chosen.

Why the default (varpi_min = 0.4, alpha = 10 1/s, decentralized):

* decentralized is eq (27)'s structure (each magnet its own [k_p, k_d], the same for both);
* the paper's fault is varpi_1 = 0.5; a robust design should cover it with margin. 0.4 covers
  a fault 20 % deeper than the paper's, on either actuator or both at once;
* alpha = 10 1/s: errors decay at least like e^(-10 t) (time constant 0.1 s, well inside the
  paper's 0.5-s lift-off) for every varpi in the box;
* both lie inside the current budget (|Delta i_j| <= i_0 = 22.2 A on the invariant ellipsoid
  that contains every error up to 1 mm and 0.1 m/s): the smallest certified varpi_min at
  alpha = 10 is about 0.32 and the largest certified alpha at varpi_min = 0.4 about 25.7 1/s
  (results/lmi/report.json), so the choice is not at the edge of feasibility.
"""

from __future__ import annotations

import datetime as _dt
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from maglev import Scenario, output

from .certify import DEFAULT_MARGIN, Certificate, certify, vertex_eigenvalues
from .linearize import LinearModel, linearize, rational_model
from .synthesis import DesignSpec, Synthesis, synthesize

__all__ = ["DEFAULT", "DesignResult", "design_and_certify", "round_sig", "K_DIGITS", "P_DIGITS",
           "gains_document", "write_default", "GAINS_PATH", "DATA_PATH", "passive_gains_document",
           "passive_gains_text"]

#: The committed design (see the module docstring for why).
DEFAULT = DesignSpec(varpi_min=0.4, alpha=10.0, structure="decentralized")

#: Significant digits K and P are saved with; the certificate checks these rounded values.
K_DIGITS = 6
P_DIGITS = 12

GAINS_PATH = Path("results/lmi/gains.json")
#: The core's copy of the certified gains (read by maglev.paper.passive_gains(); the passive
#: law's defaults), relative to the repository root.
DATA_PATH = Path("maglev/data/passive_gains.json")


def round_sig(a, digits: int) -> np.ndarray:
    """Each entry rounded to ``digits`` significant decimal digits (exact zeros stay zero)."""
    a = np.asarray(a, dtype=float)
    return np.vectorize(lambda v: float(f"{v:.{digits}g}"))(a) if a.size else a


@dataclass(frozen=True)
class DesignResult:
    """status: certified | uncertified (solved, but the rounded gains fail the check) | infeasible."""

    status: str
    spec: DesignSpec
    synthesis: Synthesis
    K: np.ndarray | None
    P: np.ndarray | None
    certificate: Certificate | None
    vertices: list = field(default_factory=list)
    model: LinearModel | None = None

    @property
    def certified(self) -> bool:
        return self.status == "certified"

    def gains(self) -> dict:
        """K as the core's passive parameters (mirror-symmetric K only)."""
        if self.K is None:
            return {}
        K = self.K
        return {"kp": float(K[0, 0]), "kd": float(K[0, 1]), "kp_cross": float(K[0, 2]), "kd_cross": float(K[0, 3])}


def design_and_certify(varpi_min: float = DEFAULT.varpi_min, alpha: float = DEFAULT.alpha,
                       structure: str = DEFAULT.structure, spec: DesignSpec | None = None,
                       scenario: Scenario | None = None, margin=DEFAULT_MARGIN) -> DesignResult:
    """Linearise, solve the LMIs, round, certify exactly. ``spec`` overrides the three scalars."""
    spec = spec or DEFAULT.with_(varpi_min=varpi_min, alpha=alpha, structure=structure)
    model = linearize(scenario)
    syn = synthesize(model, spec)
    if not syn.feasible:
        return DesignResult("infeasible", spec, syn, None, None, None, [], model)
    K = round_sig(syn.K, K_DIGITS)
    P = round_sig(syn.P, P_DIGITS)
    P = 0.5 * (P + P.T)  # already symmetric after rounding; keep it exactly so
    cert = certify(K, P, rational_model(scenario), spec.varpi_min, spec.alpha, margin)
    status = "certified" if cert.passed else "uncertified"
    return DesignResult(status, spec, syn, K, P, cert, vertex_eigenvalues(model, K, spec.varpi_min), model)


def gains_document(res: DesignResult) -> dict:
    """results/lmi/gains.json: everything needed to trust and to regenerate the gains."""
    syn = res.synthesis
    spec = res.spec
    v = output.versions()
    m = res.model
    return {
        "status": res.status,
        "structure": spec.structure,
        "varpi_min": spec.varpi_min,
        "alpha": spec.alpha,
        "K": None if res.K is None else res.K.tolist(),
        "gains": res.gains(),
        "P": None if res.P is None else res.P.tolist(),
        "state": ["e1 [m]", "de1/dt [m/s]", "e2 [m]", "de2/dt [m/s]"],
        "input": "Delta i = K x [A] around the holding current i_0(x_d)",
        "objective": syn.objective,
        "objective_meaning": ("t of the scaled SDP: (peak |Delta i_j| on the invariant ellipsoid / "
                              "current_scale_a)^2; the ellipsoid contains |e_j| <= error_scale_m, "
                              "|de_j/dt| <= error_scale_m * rate_scale_rad_s"),
        "current_bound_a": syn.current_bound_a,
        "current_cap_a": syn.current_cap_a,
        "solver": syn.solver,
        "solve_time_s": syn.solve_time_s,
        "certificate": None if res.certificate is None else res.certificate.to_dict(),
        "vertices": res.vertices,
        "design": {"alpha_design": spec.alpha_design, "error_scale_m": spec.error_scale_m,
                   "rate_scale_rad_s": spec.rate_scale_rad_s, "current_scale_a": spec.current_scale_a,
                   "eps": spec.eps, "regularization": spec.regularization,
                   "k_digits": K_DIGITS, "p_digits": P_DIGITS},
        "model": None if m is None else {
            "target_gap_m": m.target_gap_m, "holding_current_a": list(m.holding_current_a),
            "current_gain_n_per_a": list(m.current_gain_n_per_a),
            "negative_stiffness_n_per_m": list(m.negative_stiffness_n_per_m),
            "A": m.A.tolist(), "B": m.B.tolist()},
        "versions": {"cvxpy": v.get("cvxpy"), "clarabel": v.get("clarabel"), "numpy": v.get("numpy")},
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "provenance": output.provenance(command="maglev-ftc lmi --write-default",
                                        function="lmi.design.design_and_certify"),
    }


def passive_gains_document(doc: dict) -> dict:
    """maglev/data/passive_gains.json, derived from the gains document (the core reads only this,
    through :func:`maglev.paper.passive_gains`)."""
    g = doc["gains"]
    return {
        "source": f"{GAINS_PATH.as_posix()} (maglev-ftc lmi --write-default)",
        "status": doc["status"],
        "structure": doc["structure"],
        "varpi_min": doc["varpi_min"],
        "alpha": doc["alpha"],
        "gains": {k: g[k] for k in ("kp", "kd", "kp_cross", "kd_cross")},
        "units": {"kp": "A/m", "kd": "A s/m", "kp_cross": "A/m", "kd_cross": "A s/m"},
        "law": ("Delta i_j = kp e_j + kd de_j/dt + kp_cross e_other + kd_cross de_other/dt "
                "around i_hold(x_d)"),
    }


def passive_gains_text(doc: dict) -> str:
    """The data file's exact text (as :func:`maglev.output.write_json` writes it)."""
    return json.dumps(output.to_jsonable(passive_gains_document(doc)), indent=2) + "\n"


def write_default(root: Path | None = None) -> DesignResult:
    """Design the default, refuse anything but a certified result, write both files from the
    same document: results/lmi/gains.json and the core's maglev/data/passive_gains.json."""
    root = Path(root) if root is not None else output.repo_root()
    res = design_and_certify(spec=DEFAULT)
    if not res.certified:
        raise RuntimeError(f"the default design is {res.status}; nothing written")
    doc = gains_document(res)
    output.write_json(root / GAINS_PATH, doc)
    output.atomic_write_text(root / DATA_PATH, passive_gains_text(doc))
    return res
