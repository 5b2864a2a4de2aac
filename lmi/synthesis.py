"""LMI synthesis of the passive fault-tolerant state feedback Delta i = K x (baseline of eq 27).

Model (:mod:`lmi.linearize`): x' = A x + B Phi Delta i, Phi = diag(varpi_1, varpi_2), varpi_j in
[varpi_min, 1]. The closed loop A + B Phi K is affine in varpi, so one quadratic Lyapunov
function V = x' P x that decays at rate 2 alpha at the four vertices of the box decays so for
every varpi(t) inside it, time-varying included.

Scaled problem (what Clarabel sees). With the error scale l [m], the rate scale w0 [rad/s] and
the current scale u_s [A] of :class:`DesignSpec`:

    x = T xs, T = diag(l, l w0, l, l w0);  tau = w0 t;  Delta i = u_s us;
    As = T^-1 A T / w0,  Bs = T^-1 B u_s / w0,  alpha_s = alpha_d / w0,

so every entry is O(1). Variables Q = Qs (4x4, = P_s^-1), Y = Ys (2x4, = Ks Qs), t (scalar):

    minimise (u_s/i_0)^2 t + rho (||Q||_F^2 + (u_s/i_0)^2 ||Y||_F^2)  subject to
      Q >= I                                                                    (normalisation)
      As Q + Q As' + Bs Phi_v Y + Y' Phi_v Bs' + 2 alpha_s Q <= -eps I,  v = 1..4 (decay, vertices)
      [[t I, Y], [Y', Q]] >= 0                                                  (Ks Q Ks' <= t I)
      t <= (i_cap / u_s)^2                                                      (current budget)

Meaning of t: the ellipsoid E = {xs' Q^-1 xs <= 1} is invariant, contains the unit ball (errors
up to l and rates up to l w0), and on it |Delta i_j| <= u_s sqrt(t). The current budget
i_cap (default: the holding current i_0) keeps i = i_0 + Delta i >= 0 on E, where the linear
model (no clipping at zero current) is valid. Minimising t keeps the gains small; a pure
feasibility problem returns enormous gains. The small strictly convex term rho (...) only
makes the optimum unique (t alone is degenerate), so regenerated gains are reproducible; Y is
weighed in units of the holding current i_0 (u_s Y / i_0), so the design does not depend on the
purely numerical scale u_s (t too: (u_s/i_0)^2 t = (peak current / i_0)^2).

Structure is imposed linearly through Q and Y:

* ``decentralized`` (eq 27): Q = diag(Q1, Q1), Y = diag(y, y) with Q1 2x2, y 1x2, so
  K = diag(y Q1^-1, y Q1^-1): each magnet feeds back its own [e, e'] with the same [k_p, k_d].
  Restricting P to block-diagonal is conservative (the magnets are coupled by K_s).
* ``full``: mirror-symmetric full state feedback, Q = [[Q1, Q2], [Q2, Q1]], Y = [[y1, y2],
  [y2, y1]] (Q1, Q2 symmetric). Such matrices commute with the swap S of the two magnets and
  form an algebra, so K = Y Q^-1 has the form [[kp, kd, kp_x, kd_x], [kp_x, kd_x, kp, kd]] the
  core's passive law accepts. For the symmetric plant this costs nothing: the vertex set is
  swap-invariant, so if (Q, Y) is feasible so is (S Q S, S Y S), and their mean (convexity) is
  feasible, mirror-symmetric and has no larger objective.

Strict inequalities get explicit margins: the decay LMIs are solved at alpha_d = alpha +
max(alpha_slack_rel alpha, alpha_slack_abs) with -eps I on the right, so that the gains rounded
to what is saved still pass the exact certificate (:mod:`lmi.certify`) at alpha.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field, replace
from itertools import product

import numpy as np

from .linearize import LinearModel

__all__ = ["DesignSpec", "Synthesis", "synthesize", "STRUCTURES", "vertices"]

STRUCTURES = ("decentralized", "full")


@dataclass(frozen=True)
class DesignSpec:
    """What is designed, and the scaling/margins of the SDP.

    varpi_min : lower end of the effectiveness box [varpi_min, 1] for both actuators. [1]
    alpha : guaranteed decay rate of V = x' P x is 2 alpha (of ||x||: alpha). [1/s]
    structure : ``decentralized`` (eq 27) or ``full`` (mirror-symmetric full state feedback).
    error_scale_m, rate_scale_rad_s, current_scale_a : l, w0, u_s of the scaling (also the
        initial-error ball the invariant ellipsoid must contain: |e| <= l, |e'| <= l w0). [m, rad/s, A]
    current_cap_a : budget for |Delta i_j| on that ellipsoid; None: the holding current i_0. [A]
    eps : margin of the decay LMIs in the scaled problem. [1]
    alpha_slack_rel, alpha_slack_abs : the SDP is solved at alpha + max(rel alpha, abs). [1, 1/s]
    regularization : weight rho of rho (||Q||_F^2 + (u_s/i_0)^2 ||Y||_F^2) added to t (unique optimum). [1]
    """

    varpi_min: float = 0.25
    alpha: float = 10.0
    structure: str = "decentralized"
    error_scale_m: float = 1e-3
    rate_scale_rad_s: float = 100.0
    current_scale_a: float = 10.0
    current_cap_a: float | None = None
    eps: float = 1e-4
    alpha_slack_rel: float = 0.05
    alpha_slack_abs: float = 1.0
    regularization: float = 1e-4

    def __post_init__(self):
        import math

        if not (isinstance(self.varpi_min, (int, float)) and 0.0 < self.varpi_min <= 1.0):
            raise ValueError(f"varpi_min must be in (0, 1], got {self.varpi_min!r}")
        if not (math.isfinite(self.alpha) and self.alpha >= 0.0):
            raise ValueError(f"alpha must be a finite number >= 0 [1/s], got {self.alpha!r}")
        if self.structure not in STRUCTURES:
            raise ValueError(f"structure must be one of {'|'.join(STRUCTURES)}, got {self.structure!r}")
        for name in ("error_scale_m", "rate_scale_rad_s", "current_scale_a", "eps"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
        if self.current_cap_a is not None and not self.current_cap_a > 0:
            raise ValueError(f"current_cap_a must be > 0 A (None: the holding current; inf: no budget), "
                             f"got {self.current_cap_a!r}")

    @property
    def alpha_design(self) -> float:
        return self.alpha + max(self.alpha_slack_rel * self.alpha, self.alpha_slack_abs)

    def with_(self, **kw) -> "DesignSpec":
        return replace(self, **kw)


def vertices(varpi_min: float) -> list[tuple[float, float]]:
    """The four corners of [varpi_min, 1]^2."""
    return [tuple(v) for v in product((varpi_min, 1.0), repeat=2)]


@dataclass(frozen=True)
class Synthesis:
    """Outcome of one SDP; K and P in SI (Delta i = K x, V = x' P x), None unless solved."""

    spec: DesignSpec
    status: str                      # cvxpy status string
    feasible: bool                   # status optimal (or optimal_inaccurate) and a K came back
    K: np.ndarray | None
    P: np.ndarray | None
    objective: float | None          # t: (bound on |Delta i_j| on E / u_s)^2
    current_bound_a: float | None    # u_s sqrt(t)
    current_cap_a: float
    solver: dict = field(default_factory=dict)
    solve_time_s: float = 0.0


def _scaling(model: LinearModel, spec: DesignSpec):
    l, w0, us = spec.error_scale_m, spec.rate_scale_rad_s, spec.current_scale_a
    T = np.diag([l, l * w0, l, l * w0])
    Ti = np.diag(1.0 / np.diag(T))
    As = Ti @ model.A @ T / w0
    Bs = Ti @ model.B * us / w0
    return T, Ti, As, Bs


def synthesize(model: LinearModel, spec: DesignSpec) -> Synthesis:
    """Solve the SDP above with Clarabel; see the module docstring."""
    import clarabel
    import cvxpy as cp

    T, Ti, As, Bs = _scaling(model, spec)
    w0, us = spec.rate_scale_rad_s, spec.current_scale_a
    cap = spec.current_cap_a if spec.current_cap_a is not None else min(model.holding_current_a)
    alpha_s = spec.alpha_design / w0

    Q1 = cp.Variable((2, 2), symmetric=True, name="Q1")
    if spec.structure == "decentralized":
        y = cp.Variable((1, 2), name="y")
        Z2 = np.zeros((2, 2))
        Q = cp.bmat([[Q1, Z2], [Z2, Q1]])
        Y = cp.bmat([[y, np.zeros((1, 2))], [np.zeros((1, 2)), y]])
    else:
        Q2 = cp.Variable((2, 2), symmetric=True, name="Q2")
        y1 = cp.Variable((1, 2), name="y1")
        y2 = cp.Variable((1, 2), name="y2")
        Q = cp.bmat([[Q1, Q2], [Q2, Q1]])
        Y = cp.bmat([[y1, y2], [y2, y1]])
    t = cp.Variable(name="t")
    I4 = np.eye(4)
    cons = [Q - I4 >> 0]
    for v in vertices(spec.varpi_min):
        BPhi = Bs @ np.diag(v)
        M = As @ Q + Q @ As.T + BPhi @ Y + Y.T @ BPhi.T + 2.0 * alpha_s * Q + spec.eps * I4
        cons.append(0.5 * (M + M.T) << 0)
    G = cp.bmat([[t * np.eye(2), Y], [Y.T, Q]])
    cons.append(0.5 * (G + G.T) >> 0)
    if np.isfinite(cap):
        cons.append(t <= (cap / us) ** 2)
    # A small strictly convex term makes the optimum unique (t alone is degenerate: many K give
    # the same peak current, e.g. trading kp against kp_cross), so regeneration is reproducible.
    y_weight = us / min(model.holding_current_a)
    reg = spec.regularization * (cp.sum_squares(Q) + y_weight ** 2 * cp.sum_squares(Y))
    prob = cp.Problem(cp.Minimize(y_weight ** 2 * t + reg), cons)
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():  # "may be inaccurate": the status says so, and is recorded
            warnings.simplefilter("ignore", UserWarning)
            prob.solve(solver=cp.CLARABEL)
        status = prob.status
    except cp.error.SolverError as err:  # numerical breakdown counts as "not solved"
        status = f"solver_error: {err}"
    elapsed = time.perf_counter() - t0
    stats = getattr(prob, "solver_stats", None)
    solver = {"name": "Clarabel", "version": clarabel.__version__, "status": status,
              "iterations": getattr(stats, "num_iters", None) if stats else None,
              "interface": f"cvxpy {cp.__version__}"}
    ok = status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and Y.value is not None and Q.value is not None
    if not ok:
        return Synthesis(spec, status, False, None, None, None, None, cap, solver, elapsed)
    Qv = 0.5 * (Q.value + Q.value.T)
    Ks = Y.value @ np.linalg.inv(Qv)
    K = us * Ks @ Ti
    Ps = np.linalg.inv(Qv)
    P = Ti @ Ps @ Ti
    P = 0.5 * (P + P.T)
    tv = float(t.value)
    return Synthesis(spec, status, True, K, P, tv, us * float(np.sqrt(max(tv, 0.0))), cap, solver, elapsed)
