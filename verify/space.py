"""The parameter spaces the claims quantify over, shared by the three kinds of check.

A point of a space is a dict of named values; every space maps the unit cube [0, 1]^d onto its
points, so that Monte Carlo (scrambled Sobol points or uniform draws, :meth:`Space.sample`),
falsification (scipy differential evolution over the cube) and hypothesis (floats in [0, 1],
which shrink towards 0, i.e. towards each range's lower end) explore exactly the same set. Ranges, and why:

* fault degree varpi in [0.01, 1], log-uniform: eq (18) allows (0, 1]; the lower end is the
  explicit choice that ζ = M/varpi stays <= 100 M (a 1-% actuator). Sides: left, right or both
  (Theorem 1 covers either or both actuators).
* fault time in [2.5, 10] s: after the 2-s suspension command, >= 10 s before the 20-s horizon.
* masses M1, M2 and the load M_h + M_c: 0.5-2x the paper's (log-uniform); K_s: 0.1-10x.
* gains k, c, lambda: one decade either side of the paper's 200, 500, 4000 (log-uniform) — the
  theorem is stated for any positive gains.
* references satisfying Assumption 1: the lift-off quintic (duration 0.2-2 s, target 8-16 mm)
  or the blended sine of Experiment 2 with amplitude 0-3 mm and angular frequency 0.5-20 rad/s,
  the frequency capped so that amplitude * omega^2 <= g.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from maglev import paper
from maglev.params import Scenario

from . import tolerances as T

PAPER_GAINS = {f"gains.{k}": v for k, v in paper.GAINS.items()}
_G = paper.PLANT["g"]


@dataclass(frozen=True)
class Dim:
    """One coordinate: ``scale`` is 'linear', 'log' or 'choice' (then ``choices`` is used)."""

    name: str
    lo: float = 0.0
    hi: float = 1.0
    scale: str = "linear"
    choices: tuple = ()
    nominal: Any = None  # the paper's value: where hypothesis shrinks to

    def unit(self, value: Any) -> float:
        """The cube coordinate of ``value`` (inverse of :meth:`value`)."""
        if self.scale == "choice":
            return (self.choices.index(value) + 0.5) / len(self.choices)
        if self.scale == "log":
            return (math.log(value) - math.log(self.lo)) / (math.log(self.hi) - math.log(self.lo))
        return (value - self.lo) / (self.hi - self.lo)

    def nominal_unit(self) -> float:
        return 0.0 if self.nominal is None else self.unit(self.nominal)

    def value(self, u: float) -> Any:
        u = min(max(float(u), 0.0), 1.0)
        if self.nominal is not None and abs(u - self.nominal_unit()) < 1e-12:
            return self.nominal  # exactly the paper's value, not a log/exp round trip of it
        if self.scale == "choice":
            return self.choices[min(int(u * len(self.choices)), len(self.choices) - 1)]
        if self.scale == "log":
            return float(math.exp(math.log(self.lo) + u * (math.log(self.hi) - math.log(self.lo))))
        return float(self.lo + u * (self.hi - self.lo))


@dataclass(frozen=True)
class Integration:
    """How a space's runs are integrated when a profile chooses it instead of the scenarios'
    own solver settings: ``solver.method`` and a factor on every tolerance
    (:meth:`maglev.params.Scenario.with_tolerance_scale`, rtol and each atol together)."""

    method: str
    tolerance_scale: float = 1.0

    def apply(self, sc: Scenario) -> Scenario:
        if self.tolerance_scale != 1.0:
            sc = sc.with_tolerance_scale(self.tolerance_scale)
        return sc.with_updates({"solver.method": self.method})

    def describe(self) -> str:
        scale = "" if self.tolerance_scale == 1.0 else f" at {self.tolerance_scale:g} x the tolerances"
        return f"solver.method = {self.method}{scale}"


@dataclass(frozen=True)
class Space:
    """A named parameter space: coordinates and the map from a point to a Scenario.

    ``laws`` says which control laws the space applies to: ``"paper-law"`` (it has coordinates
    only the paper's law has, its gains) or ``"any"`` (every coordinate is the plant's, the
    fault's, the reference's or the initial state's; the law is given, with its own defaults).
    ``controller`` is the law its scenarios use (:meth:`with_controller`); ``integration``, if
    set, how they are integrated (:meth:`with_integration`; None: the scenarios' own solver).
    """

    name: str
    dims: tuple[Dim, ...]
    build: Callable[[Mapping[str, Any]], Scenario]
    description: str = ""
    laws: str = "any"
    controller: str = "adaptive"
    integration: Integration | None = None

    def with_controller(self, controller: str) -> "Space":
        """The same space, its scenarios run with ``controller``."""
        from dataclasses import replace

        return replace(self, controller=controller)

    def with_integration(self, integration: Integration | None) -> "Space":
        """The same space, its scenarios integrated as ``integration`` says (None: as built)."""
        from dataclasses import replace

        return replace(self, integration=integration)

    @property
    def ndim(self) -> int:
        return len(self.dims)

    def point(self, u: Sequence[float]) -> dict[str, Any]:
        if len(u) != self.ndim:
            raise ValueError(f"space {self.name} has {self.ndim} coordinates, got {len(u)}")
        return {d.name: d.value(x) for d, x in zip(self.dims, u)}

    def scenario(self, u: Sequence[float]) -> Scenario:
        sc = self.build(self.point(u))
        if sc.controller != self.controller:
            sc = sc.with_updates({"controller": self.controller})
        return sc if self.integration is None else self.integration.apply(sc)

    def sample(self, n: int, seed: int | np.random.SeedSequence, sampler: str = "uniform") -> np.ndarray:
        """n points of the unit cube (rows), from a SeedSequence.

        ``sampler``: ``"uniform"``, independent uniform draws; ``"sobol"``, the first n points of
        a scrambled (Owen, linear matrix + digital shift) Sobol sequence whose scrambling is drawn
        from the same SeedSequence. Each Sobol point is uniform on the cube, as a uniform draw is,
        but the points are not independent: they fill the cube more evenly (see
        :func:`discrepancy`). The prefix of the sequence is used as it is when n is not a power of
        two (scipy warns that the balance of the net then holds only approximately).
        """
        ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        if sampler == "uniform":
            return np.random.default_rng(ss).random((n, self.ndim))
        if sampler == "sobol":
            import warnings

            from scipy.stats import qmc

            engine = qmc.Sobol(self.ndim, scramble=True, rng=np.random.default_rng(ss))
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", message=".*balance properties of Sobol.*")
                return engine.random(n)
        raise ValueError(f"sampler must be one of {SAMPLERS}, got {sampler!r}")

    def nominal_u(self) -> list[float]:
        """The cube point of the paper's own values (its Section 5 scenario, where defined)."""
        return [d.nominal_unit() for d in self.dims]

    def strategy(self):
        """A hypothesis strategy of cube points (lazy import: hypothesis is a test tool).

        Each coordinate is drawn as v in [-1, 1] and mapped so that v = 0 is the paper's value:
        hypothesis shrinks towards 0, so a failure shrinks to the fewest, smallest departures
        from the paper's scenario.
        """
        from hypothesis import strategies as st

        v = st.floats(-1.0, 1.0, allow_nan=False)
        nominal = self.nominal_u()

        def to_cube(vs):
            return [n + x * ((1.0 - n) if x > 0 else n) for n, x in zip(nominal, vs)]

        return st.tuples(*([v] * self.ndim)).map(to_cube)


# ---------------------------------------------------------------------------------------------
# Pieces shared by the spaces
# ---------------------------------------------------------------------------------------------

_FAULT = (
    Dim("sides", scale="choice", choices=("left", "right", "both"), nominal="left"),
    Dim("varpi_left", 0.01, 1.0, "log", nominal=0.5),
    Dim("varpi_right", 0.01, 1.0, "log", nominal=0.5),
    Dim("fault_time", 2.5, 10.0, nominal=5.0),
)
_PLANT = (
    Dim("m1_scale", 0.5, 2.0, "log", nominal=1.0),
    Dim("m2_scale", 0.5, 2.0, "log", nominal=1.0),
    Dim("load_scale", 0.5, 2.0, "log", nominal=1.0),
    Dim("ks_scale", 0.1, 10.0, "log", nominal=1.0),
)
_GAINS = tuple(  # a decade either side of the paper's gains
    Dim(name, 0.1 * paper.GAINS[name], 10.0 * paper.GAINS[name], "log", nominal=paper.GAINS[name])
    for name in ("k", "c", "lam"))
_REFERENCE = (
    Dim("reference", scale="choice", choices=("liftoff", "sine"), nominal="liftoff"),
    Dim("target", 0.008, 0.016, nominal=0.012),
    Dim("liftoff_duration", 0.2, 2.0, "log", nominal=0.4),
    Dim("amplitude", 0.0, 0.003, nominal=0.002),
    Dim("omega", 0.5, 20.0, "log", nominal=2.0),
)


def _fault_updates(pt: Mapping[str, Any]) -> dict[str, Any]:
    upd: dict[str, Any] = {}
    sides = ("left", "right") if pt["sides"] == "both" else (pt["sides"],)
    for side in sides:
        upd[f"fault_{side}.kind"] = "abrupt"
        upd[f"fault_{side}.degree"] = pt[f"varpi_{side}"]
        upd[f"fault_{side}.time"] = pt["fault_time"]
    return upd


def _reference_updates(pt: Mapping[str, Any]) -> dict[str, Any]:
    upd: dict[str, Any] = {"reference.kind": pt["reference"], "reference.target": pt["target"],
                           "reference.liftoff_duration": pt["liftoff_duration"]}
    if pt["reference"] == "sine":
        amp = pt["amplitude"]
        omega = pt["omega"]
        if amp > 0 and amp * omega ** 2 > _G:  # Assumption 1 with the paper's g
            omega = math.sqrt(_G / amp)
        upd["reference.amplitude"] = amp
        upd["reference.omega"] = omega
    return upd


@functools.cache
def _paper() -> Scenario:
    """The paper's scenario every point starts from (built once: a Scenario is immutable, and
    building it validates every section, ~40 % of the cost of a point)."""
    return Scenario()


def _horizon() -> dict[str, Any]:
    return {"solver.t_end": T.HORIZON_S, "solver.tail_window": T.TAIL_WINDOW_S}


def _build_theorem(pt: Mapping[str, Any], gains: Mapping[str, float] | None = None) -> Scenario:
    upd: dict[str, Any] = {**_horizon()}
    pl = paper.PLANT
    upd.update({"plant.m1": pl["m1"] * pt["m1_scale"], "plant.m2": pl["m2"] * pt["m2_scale"],
                "plant.load_mass": pl["load_mass"] * pt["load_scale"], "plant.ks": pl["ks"] * pt["ks_scale"]})
    if gains is None:
        upd.update({"gains.k": pt["k"], "gains.c": pt["c"], "gains.lam": pt["lam"]})
    elif gains:
        upd.update(gains)
    upd.update(_fault_updates(pt))
    upd.update(_reference_updates(pt))
    return _paper().with_updates(upd)


THEOREM = Space(
    "theorem", _FAULT + _PLANT + _GAINS + _REFERENCE, _build_theorem,
    "design model eq (12); constant varpi on one or both sides; masses, load, K_s, gains and "
    "an Assumption-1 reference drawn from the ranges of verify/space.py", laws="paper-law")

PAPER = Space(
    "paper-gains", _FAULT + _PLANT + _REFERENCE, lambda pt: _build_theorem(pt, {}),
    "as 'theorem' but with the law's own default gains (the paper's k = 200, c = 500, "
    "lambda = 4000 for the paper's law)")


def _build_full(pt: Mapping[str, Any]) -> Scenario:
    upd: dict[str, Any] = {"model.plant": "full", **_horizon()}
    upd.update(_fault_updates(pt))
    upd.update(_reference_updates(pt))
    return _paper().with_updates(upd)


FULL = Space(
    "full-model", _FAULT + _REFERENCE, _build_full,
    "full model eq (9) (coil with resistance, hover frame, PI chopper loop; full.* defaults), "
    "paper's plant and gains; faults and references as in 'theorem'")


_GLOBAL = (
    Dim("gap1", 0.001, 0.02, nominal=0.02),
    Dim("gap2", 0.001, 0.02, nominal=0.02),
    Dim("velocity1", -0.2, 0.2, nominal=0.0),
    Dim("velocity2", -0.2, 0.2, nominal=0.0),
    Dim("target", 0.008, 0.016, nominal=0.012),
)


def _build_global(pt: Mapping[str, Any]) -> Scenario:
    # A constant target from t = 0: a step at t = 0 has x_d' = x_d'' = 0, so Assumption 1 holds.
    return _paper().with_updates({
        **_horizon(), "solver.t_end": 10.0,
        "reference.kind": "step", "reference.t_command": 0.0, "reference.target": pt["target"],
        "initial.gap1": pt["gap1"], "initial.gap2": pt["gap2"],
        "initial.velocity1": pt["velocity1"], "initial.velocity2": pt["velocity2"]})


GLOBAL = Space(
    "global", _GLOBAL, _build_global,
    "constant target 8-16 mm from t = 0, initial gaps 1-20 mm, initial velocities -0.2..0.2 m/s, "
    "paper's plant and gains, no fault")

SPACES = {s.name: s for s in (THEOREM, PAPER, FULL, GLOBAL)}

#: The Monte Carlo samplers of :meth:`Space.sample`.
SAMPLERS = ("sobol", "uniform")

#: Above this many points the centred discrepancy (O(n^2 d)) is computed on the first this many.
DISCREPANCY_MAX_POINTS = 4096


def discrepancy(U: np.ndarray) -> dict[str, Any]:
    """Centred L2 discrepancy (scipy.stats.qmc.discrepancy, method "CD") of a sample of the
    unit cube: 0 for a perfectly even spread, smaller is more even. It costs O(n^2 d), so a
    sample of more than :data:`DISCREPANCY_MAX_POINTS` points is measured on its first that many
    (a prefix of a Sobol sequence is itself a low-discrepancy set)."""
    from scipy.stats import qmc

    U = np.asarray(U, dtype=float)
    m = min(len(U), DISCREPANCY_MAX_POINTS)
    return {"method": "CD", "points": m, "of": len(U),
            "value": float(qmc.discrepancy(U[:m], method="CD")) if m >= 2 else None}
