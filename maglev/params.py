"""Parameters of a simulated scenario: frozen, validated sections in SI units.

Every number the suite simulates with lives under a dotted name (``plant.m1``,
``fault_left.degree``, ``solver.atol.position`` ...) that the CLI's ``--set``, the study specs
and the claim checks all use. The core's sections are defined here; each control law brings its
own section (``gains.*`` for the paper's adaptive law, ``passive.*`` for eq 27, a user's law its
own), registered in :mod:`maglev.registry`. Defaults are the paper's Section 5 values
(:mod:`maglev.paper`); where the paper is silent the default and its reason are stated in the
field's doc (``maglev-ftc params`` prints them).

Validation happens once, here, at the boundary: a bad value raises :class:`ParameterError`
naming the parameter, what is allowed (with its unit) and what was given. Every value that
passes is physically meaningful and runs: nothing downstream re-checks user input.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

from . import paper, registry
from .errors import ParameterError
from .interface import CORE_SECTIONS
from .sections import Section, check_value, describe_check, kind_of, parse_number
from .sections import param as _p

__all__ = [
    "ParameterError", "Plant", "Nominal", "Initial", "Reference", "FaultProfile", "Model",
    "FullModel", "Limits", "Control", "Sensor", "Track", "Solver", "Atol", "Scenario",
    "settable_parameters", "parse_value", "SOLVER_METHODS",
]

_INF = math.inf
SOLVER_METHODS = ("auto", "tsit5", "rodas4", "rk4", "bdf")
#: The most observation points a run may ask for (solver.t_end / solver.observe_dt); at ~2.5 us
#: each (measured, Experiment 1) about 25 s.
MAX_OBSERVATIONS = 1e7


# ---------------------------------------------------------------------------------------------
# Plant
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Plant(Section):
    """The join-structure as simulated (eqs 1, 2, 6, 7, 9, 12)."""

    SECTION = "plant"
    m1: float = _p(paper.PLANT["m1"], "kg", "Mass of the left electromagnet M1 (paper, Section 5).", ("range", 1.0, 1e5))
    m2: float = _p(paper.PLANT["m2"], "kg", "Mass of the right electromagnet M2 (paper, Section 5).", ("range", 1.0, 1e5))
    load_mass: float = _p(paper.PLANT["load_mass"], "kg", "Hover frame plus carriage M_h + M_c (paper, Section 5).", ("range", 1.0, 1e6))
    ks: float = _p(paper.PLANT["ks"], "N/m", "Belleville spring stiffness K_s = K1 = K2 (paper, Section 5).", ("range", 1e2, 1e10))
    kappa1: float = _p(paper.PLANT["kappa"], "N m^2/A^2", "Force constant mu0 N^2 A / 4 of the left magnet (paper).", ("range", 1e-6, 1.0))
    kappa2: float = _p(paper.PLANT["kappa"], "N m^2/A^2", "Force constant of the right magnet (paper).", ("range", 1e-6, 1.0))
    g: float = _p(paper.PLANT["g"], "m/s^2", "Gravitational acceleration (paper).", ("range", 0.1, 100.0))
    rest_gap: float = _p(paper.INITIAL_GAP_M, "m", "Gap at which the magnet rests on its landing skids; the paper's initial gap "
                         "(values far beyond a few cm are not a rig: verify uses 1 m to take the skids out of reach).", ("range", 1e-3, 1.0))
    load_step: float = _p(
        0.0, "kg", "A load step: payload added to the carriage at load_step_time (passengers boarding; negative: "
        "unloading; 0: none), carried by both magnets as load_mass is. The law is not told: its model keeps "
        "nominal.load_mass (a disturbance Theorem 1 does not cover; the paper has none).", ("range", -1e6, 1e6))
    load_step_time: float = _p(
        8.0, "s", "Time of the load step (assumed: after the paper's lift-off at 2 s and its fault at 5 s, inside "
        "its 10-s horizon).", ("range", 0.0, 1e5))


@dataclass(frozen=True)
class Nominal(Section):
    """The controller's own copy of the plant parameters. Unset means: equal to the plant's.

    The theorem assumes the law knows the plant exactly; setting any of these creates a
    plant/controller mismatch. The default is right for the theorem and a trap for robustness
    questions: ``--set plant.m1=420`` alone changes the controller's M1 too (no mismatch);
    ``--set plant.m1=420 --set nominal.m1=350`` is "the magnet is 20 % heavier than the law
    thinks".
    """

    SECTION = "nominal"
    m1: float | None = _p(None, "kg", "Controller's M1 (unset: follows the plant's, also when you change it: set this too for a model mismatch).", ("range", 1.0, 1e5, "optional"))
    m2: float | None = _p(None, "kg", "Controller's M2 (unset: follows the plant's, also when you change it: set this too for a model mismatch).", ("range", 1.0, 1e5, "optional"))
    load_mass: float | None = _p(None, "kg", "Controller's M_h + M_c (unset: follows the plant's, also when you change it: set this too for a model mismatch).", ("range", 1.0, 1e6, "optional"))
    ks: float | None = _p(None, "N/m", "Controller's K_s (unset: follows the plant's, also when you change it: set this too for a model mismatch).", ("range", 1e2, 1e10, "optional"))
    kappa1: float | None = _p(None, "N m^2/A^2", "Controller's kappa1 (unset: follows the plant's, also when you change it: set this too for a model mismatch).", ("range", 1e-6, 1.0, "optional"))
    kappa2: float | None = _p(None, "N m^2/A^2", "Controller's kappa2 (unset: follows the plant's, also when you change it: set this too for a model mismatch).", ("range", 1e-6, 1.0, "optional"))
    g: float | None = _p(None, "m/s^2", "Controller's g (unset: follows the plant's, also when you change it: set this too for a model mismatch).", ("range", 0.1, 100.0, "optional"))


# ---------------------------------------------------------------------------------------------
# Scenario: initial state, reference, faults
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Initial(Section):
    """Initial state. Gaps unset: the rest gap (the paper starts both magnets at 20 mm, at rest)."""

    SECTION = "initial"
    gap1: float | None = _p(None, "m", "Initial gap of the left magnet (unset: plant.rest_gap).", ("range", 0.0, 1.0, "open_lo", "optional"))
    gap2: float | None = _p(None, "m", "Initial gap of the right magnet (unset: plant.rest_gap).", ("range", 0.0, 1.0, "open_lo", "optional"))
    velocity1: float = _p(0.0, "m/s", "Initial velocity of the left magnet (positive: away from the track).", ("range", -10.0, 10.0))
    velocity2: float = _p(0.0, "m/s", "Initial velocity of the right magnet.", ("range", -10.0, 10.0))


@dataclass(frozen=True)
class Reference(Section):
    """Desired air gap x_d(t) on the paper's time axis: rest until t_command, then the command."""

    SECTION = "reference"
    kind: str = _p(
        "liftoff", "",
        "liftoff: C2 quintic from the initial gap to the target over liftoff_duration; step: the "
        "target at once at t_command (a jump violates Assumption 1; a step at t_command = 0 is a "
        "constant target, which satisfies it); sine: offset + amplitude sin(omega t) blended in by "
        "the same quintic (Experiment 2).",
        ("choice", ("liftoff", "step", "sine")))
    target: float = _p(paper.TARGET_GAP_M, "m", "Target gap (Experiment 1: 12 mm); the sine's offset.", ("range", 0.0, 0.1, "open_lo"))
    t_command: float = _p(paper.T_COMMAND_S, "s", "Time of the suspension command (paper: 2 s).", ("range", 0.0, 1e5))
    liftoff_duration: float = _p(
        0.4, "s",
        "Duration of the quintic lift-off (assumed: the paper reaches the target within 0.5 s; a "
        "0.4-s quintic peaks at 0.29 m/s^2, far inside Assumption 1's |x_d''| <= g).",
        ("range", 1e-3, 1e3))
    amplitude: float = _p(paper.SINE["amplitude"], "m", "Sine amplitude (Experiment 2: 2 mm).", ("range", 0.0, 0.05))
    omega: float = _p(paper.SINE["omega"], "rad/s", "Sine angular frequency (Experiment 2: 2 rad/s).", ("range", 0.0, 1e4))


@dataclass(frozen=True)
class FaultProfile(Section):
    """Actuator fault of one magnet, eqs (14) and (18): effectiveness varpi(t) in [0, 1], stuck offset.

    kind none: varpi = 1. abrupt: varpi = degree from ``time``. ramp: linear from 1 at ``time``
    to degree at ``time + duration`` (degradation). intermittent: from ``time`` on, varpi =
    degree during the first ``duty`` fraction of every ``period`` and 1 otherwise.
    Every jump and kink is an integration breakpoint at its nominal time.
    """

    SECTION = "fault"
    kind: str = _p("none", "", "Fault profile.", ("choice", ("none", "abrupt", "ramp", "intermittent")))
    degree: float = _p(paper.FAULT["degree"], "1", "Remaining effectiveness varpi during the fault (paper: 0.5).", ("range", 0.0, 1.0))
    time: float = _p(paper.FAULT["time"], "s", "Onset time (paper: 5 s).", ("range", 0.0, 1e5))
    duration: float = _p(1.0, "s", "Ramp duration (kind=ramp).", ("range", 1e-6, 1e5))
    period: float = _p(1.0, "s", "Period of the on/off windows (kind=intermittent).", ("range", 1e-4, 1e5))
    duty: float = _p(0.5, "1", "Fraction of each period spent faulty (kind=intermittent).", ("range", 0.0, 1.0, "open_lo"))
    stuck: float = _p(0.0, "A", "Stuck offset u_bar added to the current from ``time`` on (eq 14; paper: 0).", ("range", -1e3, 1e3))


# ---------------------------------------------------------------------------------------------
# Models and non-idealities (all off by default)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Model(Section):
    SECTION = "model"
    plant: str = _p(
        "simplified", "",
        "simplified: design model eq (12), current as the input; full: eq (9) with coil dynamics "
        "(resistance restored), hover-frame states and a chopper current loop.",
        ("choice", ("simplified", "full")))
    fault_channel: str = _p(
        "force", "",
        "Where varpi acts: force (eq 18, F = varpi F_c, what the proof uses) or current (eq 14 on "
        "the current, i = varpi i_c + u_bar, so F scales with varpi^2).",
        ("choice", ("force", "current")))
    target: str = _p(
        "position", "",
        "What the law regulates: position (x_j of eq 16, as the paper writes it) or gap "
        "(delta_j = x_j - z_gj). They differ only with track irregularity.",
        ("choice", ("position", "gap")))


@dataclass(frozen=True)
class FullModel(Section):
    """Parameters only the full model (eq 9) uses. The paper gives none of them: all assumed."""

    SECTION = "full"
    hover_mass: float = _p(
        200.0, "kg", "Hover-frame mass M_h alone (assumed; the carriage M_c = load_mass - M_h acts "
        "as a constant force through the air springs, eq 7).", ("range", 1e-2, 1e6))
    damping: float = _p(0.0, "N s/m", "Belleville damping zeta_1 = zeta_2 (eq 5; the paper assumes 0).", ("range", 0.0, 1e8))
    resistance: float = _p(
        1.0, "Ohm", "Coil resistance R (assumed; eq 9 as printed reads as R = 1 Ohm).", ("range", 1e-4, 1e4))
    current_loop: str = _p(
        "pi", "", "pi: chopper PI loop on the current error with voltage limit; ideal: the coil "
        "current equals the command (the design model's assumption).", ("choice", ("pi", "ideal")))
    loop_bandwidth: float = _p(
        1000.0, "rad/s", "Current-loop crossover: kp = L(delta) w, ki = R w (assumed 1000 rad/s, "
        "about 160 Hz, typical of a suspension chopper).", ("range", 1.0, 1e7))


@dataclass(frozen=True)
class Limits(Section):
    SECTION = "limits"
    i_max: float = _p(_INF, "A", "Current saturation (i is always >= 0). Default: none (inf).", ("range", 0.0, _INF, "open_lo"))
    u_max: float = _p(_INF, "V", "Chopper voltage limit +-u_max (full model). Default: none (inf).", ("range", 0.0, _INF, "open_lo"))


@dataclass(frozen=True)
class Control(Section):
    SECTION = "control"
    rate_hz: float = _p(
        0.0, "Hz", "Controller sample rate with zero-order hold; 0: continuous-time law.", ("range", 0.0, 1e6))
    delay_steps: int = _p(0, "samples", "Extra delay of the command, in samples (needs rate_hz > 0).", ("int", 0, 255))


@dataclass(frozen=True)
class Sensor(Section):
    """Measurement non-idealities; they act at the controller's samples (need control.rate_hz > 0)."""

    SECTION = "sensor"
    noise_std: float = _p(0.0, "m", "Standard deviation of white gap-sensor noise per sample.", ("range", 0.0, 1e-2))
    quantization: float = _p(0.0, "m", "Gap-sensor quantization step (0: none).", ("range", 0.0, 1e-2))
    velocity: str = _p(
        "exact", "", "exact: the true velocity; derivative: a first-order filtered backward "
        "difference of the measured gap, as a digital rig computes it.",
        ("choice", ("exact", "derivative")))
    derivative_cutoff_hz: float = _p(
        300.0, "Hz", "Cutoff of the velocity filter (velocity=derivative; assumed).", ("range", 1e-3, 1e6))


@dataclass(frozen=True)
class Track(Section):
    """Guideway irregularity z_g(t) under both magnets (eq 1). Off by default (roughness = 0).

    Random part: harmonic superposition of the one-sided FRA vertical-profile PSD
    S(W) = k A_v W_c^2 / (W^2 (W^2 + W_c^2)) [m^2/(rad/m)], k = 0.25, W_c = 0.8245 rad/m
    (US FRA track classes as used in vehicle-guideway studies; class 6: A_v = 0.0339 cm^2 rad/m),
    over log-spaced bins between 2 pi / wavelength_max and 2 pi / wavelength_min, amplitude
    sqrt(2 S(W_k) dW_k) and phases drawn from the seed. The right magnet sees the profile
    magnet_spacing / speed later.
    Deterministic part: a joint step of joint_height every joint_spacing, smoothed over joint_length.
    """

    SECTION = "track"
    speed: float = _p(100.0, "m/s", "Train speed V.", ("range", 1e-3, 1e3))
    t_start: float = _p(
        3.0, "s", "Time the train starts along the track (assumed: 1 s after the paper's lift-off "
        "command, once levitated); the profile is blended in over the first ramp seconds.", ("range", 0.0, 1e5))
    ramp: float = _p(0.5, "s", "Duration over which the irregularity is blended in (C2 quintic).", ("range", 1e-4, 1e4))
    roughness: float = _p(
        0.0, "m rad", "Irregularity amplitude A_v of the FRA PSD (0: flat; FRA class 6, a good "
        "railway, is 3.39e-6).", ("range", 0.0, 1e-3))
    harmonics: int = _p(64, "", "Number of harmonics in the superposition.", ("int", 1, 256))
    wavelength_min: float = _p(1.0, "m", "Shortest wavelength included.", ("range", 1e-2, 1e5))
    wavelength_max: float = _p(100.0, "m", "Longest wavelength included.", ("range", 1e-2, 1e5))
    magnet_spacing: float = _p(1.5, "m", "Distance between the two magnets along the track (assumed).", ("range", 0.0, 100.0))
    joint_height: float = _p(0.0, "m", "Height of the step at each guideway joint (0: none).", ("range", -0.01, 0.01))
    joint_spacing: float = _p(24.8, "m", "Distance between joints (assumed: one girder).", ("range", 0.1, 1e5))
    joint_length: float = _p(0.1, "m", "Length over which a joint step is smoothed.", ("range", 1e-3, 1e3))


# ---------------------------------------------------------------------------------------------
# Solver
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Solver(Section):
    """How the closed loop is integrated and what a run measures.

    The default ``auto`` integrates with Tsitouras' 5(4) pair and switches to the L-stable
    Rosenbrock method Rodas4 where the explicit method's stability, not its accuracy, would cap
    the step (the loop at rest: its fast modes c and k decay in milliseconds but an explicit
    method must keep resolving them), and back where the Rosenbrock step is small enough for the
    explicit pair to be stable. Both are error-controlled: every accepted step meets
    ``rtol`` and ``solver.atol.*``. ``rk4`` is the classic fixed-step method, kept for comparison;
    its runs say ``error_controlled = false``.
    """

    SECTION = "solver"
    t_end: float = _p(15.0, "s", "Simulated horizon.", ("range", 0.0, 1e5, "open_lo"))
    method: str = _p(
        "auto", "", "auto (Tsit5 with switching to Rodas4 where the loop is stiff), tsit5, rodas4, "
        "rk4 (fixed step, not error-controlled; for comparison), or bdf (variable-order BDF/NDF with the "
        "Jacobian reused across steps: for long, mildly stiff runs with few breakpoints).", ("choice", SOLVER_METHODS))
    rtol: float = _p(
        1e-8, "1", "Relative tolerance of every accepted step (error-controlled methods).",
        ("range", 1e-14, 1e-2, "open_hi"))
    max_steps: int = _p(
        20_000_000, "steps", "Budget of steps (accepted + rejected); a run that needs more ends "
        "with status step-limit and the metrics so far.", ("int", 1, 2_000_000_000))
    max_wall_s: float = _p(
        300.0, "s", "Budget of wall-clock time per run; a run that takes longer ends with status "
        "wall-limit and the metrics so far: the one status that depends on the machine, not on "
        "the scenario alone (the default is far above the ~70 s the slowest run found needs for "
        "the default step budget). inf: no limit.",
        ("range", 0.0, _INF, "open_lo"))
    dt: float | None = _p(
        None, "s", "RK4 step (solver.method=rk4 only); unset: courant / (fastest closed-loop rate). "
        "Refused if larger than RK4 can integrate stably.", ("range", 1e-9, 1.0, "optional"))
    courant: float = _p(0.5, "1", "rk4 only: step-size factor, dt = courant / fastest rate.", ("range", 0.0, 1.0, "open_lo"))
    observe_dt: float = _p(
        0.2, "s", "Longest interval between two metric observations: a step longer than this "
        "is also observed at interior points of its dense output. Extrema are located between "
        "observations whatever the step; one approached at a rate below the observer's floor "
        "(10 x atol.velocity) may be missed by at most floor x observe_dt (2e-8 m).", ("range", 1e-6, 10.0))
    record_dt: float = _p(1e-3, "s", "Interval of the recorded signals.", ("range", 1e-6, 1e3))
    monitor_dt: float | None = _p(
        None, "s", "The STL monitors' trace (verify/stl.py: the samples their robustness is computed on): "
        "unset, the integrator's accepted points; a number, a uniform grid of this step (the horizon must be a "
        "whole number of samples; checked whether or not monitors run).",
        ("range", 1e-6, 1e3, "optional"))
    min_gap: float = _p(5e-4, "m", "Contact: the run ends when a gap falls to this value (located to 1e-9 s).", ("range", 0.0, 0.05, "open_lo"))
    liftoff_margin: float = _p(
        1e-3, "m", "A magnet has lifted off once its gap is this far below rest_gap (at most half "
        "the way to the lowest reference); drop: a lifted magnet back on its skids ends the run.",
        ("range", 0.0, 0.05, "open_lo"))
    band: float = _p(0.02, "1", "Settling band, as a fraction of the target gap.", ("range", 0.0, 1.0, "open_lo"))
    tail_window: float = _p(1.0, "s", "Window at the end of the run over which the tail error is taken (at most solver.t_end; the default covers the whole of a shorter run).", ("range", 0.0, 1e5, "open_lo"))


@dataclass(frozen=True)
class Atol(Section):
    """Absolute tolerances of the error-controlled methods, per class of state, in its own unit.

    The weight of state i in the error norm is atol_i + rtol |y_i|. The hover frame's H and dH/dt
    (full model) are a position and a velocity. Defaults: chosen so that, at the default rtol, the
    paper's scenarios agree with a tight oracle to well inside 1e-9 m (measured by
    ``maglev-ftc bench`` and ``tests/maglev/test_accuracy.py``).
    """

    SECTION = "solver.atol"
    position: float = _p(1e-10, "m", "Magnet and hover-frame positions.", ("range", 0.0, 1e-3, "open_lo"))
    velocity: float = _p(1e-8, "m/s", "Magnet and hover-frame velocities.", ("range", 0.0, 1.0, "open_lo"))
    zeta: float = _p(1e-6, "kg", "The adaptive law's estimates zeta_hat_j.", ("range", 0.0, 1e3, "open_lo"))
    current: float = _p(1e-8, "A", "Coil currents (full model).", ("range", 0.0, 100.0, "open_lo"))
    filter: float = _p(1e-11, "A s", "Integrator states of the chopper PI loop (full model).", ("range", 0.0, 1.0, "open_lo"))
    law: float = _p(1e-8, "(state unit)", "Any other law state, in that state's own unit.", ("range", 0.0, 1e6, "open_lo"))


# ---------------------------------------------------------------------------------------------
# Scenario
# ---------------------------------------------------------------------------------------------

#: The core's sections by dotted prefix, and the Scenario attribute holding each.
_CORE: dict[str, tuple[str, type]] = {
    "plant": ("plant", Plant),
    "nominal": ("nominal", Nominal),
    "initial": ("initial", Initial),
    "reference": ("reference", Reference),
    "fault_left": ("fault_left", FaultProfile),
    "fault_right": ("fault_right", FaultProfile),
    "model": ("model", Model),
    "full": ("full", FullModel),
    "limits": ("limits", Limits),
    "control": ("control", Control),
    "sensor": ("sensor", Sensor),
    "track": ("track", Track),
    "solver": ("solver", Solver),
    "solver.atol": ("atol", Atol),
}
if tuple(_CORE) != CORE_SECTIONS:  # the law interface's list of the core's prefixes is this one
    raise ImportError("maglev.params: the core's sections are not maglev.interface.CORE_SECTIONS")


def _law_sections() -> dict[str, type]:
    return registry.law_sections()


_DEFAULTS: dict[type, Any] = {}


def _default(cls):
    """The default instance of a section class (sections are immutable: one per class)."""
    inst = _DEFAULTS.get(cls)
    if inst is None:
        inst = _DEFAULTS[cls] = cls()
    return inst


def _split(name: str) -> tuple[str, str]:
    """A dotted parameter name as (section prefix, field)."""
    if name.startswith("solver.atol."):
        return "solver.atol", name[len("solver.atol."):]
    section, _, key = name.partition(".")
    return section, key


@dataclass(frozen=True)
class Scenario:
    """Everything one simulation needs. Build variants with :meth:`with_updates`.

    ``controller`` names a registered control law (``adaptive``, ``passive``, an entry point of
    the group ``maglev_ftc.controllers``, or ``package.module:Name``); each law's parameter
    section is reached by its prefix (``sc.gains``, ``sc.section("passive")``).
    """

    controller: str = "adaptive"
    seed: int = 0
    plant: Plant = field(default_factory=Plant)
    nominal: Nominal = field(default_factory=Nominal)
    initial: Initial = field(default_factory=Initial)
    reference: Reference = field(default_factory=Reference)
    fault_left: FaultProfile = field(default_factory=FaultProfile)
    fault_right: FaultProfile = field(default_factory=FaultProfile)
    model: Model = field(default_factory=Model)
    full: FullModel = field(default_factory=FullModel)
    limits: Limits = field(default_factory=Limits)
    control: Control = field(default_factory=Control)
    sensor: Sensor = field(default_factory=Sensor)
    track: Track = field(default_factory=Track)
    solver: Solver = field(default_factory=Solver)
    atol: Atol = field(default_factory=Atol)
    #: Law sections that differ from their defaults, as ((prefix, section), ...) sorted by prefix.
    law_params: tuple = ()

    def __post_init__(self):
        if not isinstance(self.controller, str):
            raise ParameterError("controller", f"must be the name of a control law, got {self.controller!r}")
        registry.get_law(self.controller)  # raises ParameterError naming the law if unknown
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not 0 <= self.seed < 2**63:
            raise ParameterError("seed", f"must be an integer in [0, 2^63), got {self.seed!r}")
        self._check_consistency()

    def __repr__(self) -> str:
        """``Scenario(plant.m1=420.0, fault_left.degree=0.5, ...)``: only the departures from the
        paper's Section 5 scenario (``Scenario()``), so that a failing example reads as what it
        changes; ``Scenario.from_dict(sc.to_dict())`` rebuilds it whole."""
        return f"Scenario({', '.join(f'{k}={v!r}' for k, v in self.departures().items())})"

    def departures(self) -> dict[str, Any]:
        """{dotted name: value} of every parameter that differs from ``Scenario()`` (the paper's
        Section 5 values and the suite's documented defaults), the controller first."""
        paper = _paper_dict()
        return {k: v for k, v in self.to_dict().items() if k not in paper or paper[k] != v}

    def __getattr__(self, name: str):
        # Law sections by attribute (sc.gains, sc.passive); only reached when normal lookup fails.
        if name.startswith("_"):
            raise AttributeError(name)
        sections = _law_sections()
        if name in sections:
            return self.section(name)
        raise AttributeError(f"Scenario has no section {name!r}")

    def section(self, prefix: str):
        """The section instance for a dotted prefix (core or law)."""
        if prefix in _CORE:
            return getattr(self, _CORE[prefix][0])
        for key, sec in self.law_params:
            if key == prefix:
                return sec
        sections = _law_sections()
        if prefix in sections:
            return _default(sections[prefix])
        raise ParameterError(prefix, "unknown parameter section (see 'maglev-ftc params')")

    @property
    def law(self):
        """The registered :class:`maglev.registry.Law` this scenario's controller names."""
        return registry.get_law(self.controller)

    # -- cross-field rules: each names the parameter to change ---------------------------------
    def _check_consistency(self):
        rest = self.plant.rest_gap
        so = self.solver
        if not so.min_gap < rest:  # else every gap interval below is empty, and names the wrong parameter
            raise ParameterError("solver.min_gap", f"must be below plant.rest_gap = {rest:g} m (contact lies "
                                 f"beneath the skids), got {so.min_gap:g}")
        for name, gap in (("initial.gap1", self.initial.gap1), ("initial.gap2", self.initial.gap2)):
            if gap is not None and not (so.min_gap < gap <= rest):
                raise ParameterError(
                    name, f"must be in ({so.min_gap:g}, {rest:g}] m (above contact at solver.min_gap, not "
                    f"below the skids at plant.rest_gap), got {gap:g}")
        ref = self.reference
        lo = ref.target - (ref.amplitude if ref.kind == "sine" else 0.0)
        hi = ref.target + (ref.amplitude if ref.kind == "sine" else 0.0)
        if not (so.min_gap < lo and hi < rest):
            raise ParameterError(
                "reference.target", f"the reference must stay in ({so.min_gap:g}, {rest:g}) m "
                f"(above contact at solver.min_gap, below the skids at plant.rest_gap), got [{lo:g}, {hi:g}]")
        if ref.t_command >= so.t_end:
            raise ParameterError("reference.t_command", f"must be < solver.t_end = {so.t_end:g} s, got {ref.t_command:g}")
        for side in ("fault_left", "fault_right"):
            f = getattr(self, side)
            if f.kind != "none" and f.time >= so.t_end:
                raise ParameterError(f"{side}.time", f"must be inside the horizon [0, {so.t_end:g}) s, got {f.time:g}")
        if self.control.rate_hz == 0:
            if self.control.delay_steps:
                raise ParameterError("control.delay_steps", "needs a sampled controller (control.rate_hz > 0)")
            s = self.sensor
            if s.noise_std or s.quantization or s.velocity != "exact":
                raise ParameterError("sensor", "noise, quantization and the derivative velocity act at the "
                                     "controller's samples: set control.rate_hz > 0")
        elif 1.0 / self.control.rate_hz >= so.t_end:
            raise ParameterError("control.rate_hz", f"the sample period 1/rate_hz must be shorter than "
                                 f"solver.t_end = {so.t_end:g} s, got {self.control.rate_hz:g} Hz")
        if self.track.wavelength_min >= self.track.wavelength_max:
            raise ParameterError("track.wavelength_min", f"must be < track.wavelength_max = {self.track.wavelength_max:g} m")
        if self.full.hover_mass >= self.plant.load_mass:
            raise ParameterError("full.hover_mass", f"must be < plant.load_mass = {self.plant.load_mass:g} kg")
        pl = self.plant
        if pl.load_step != 0.0:
            if not pl.load_mass + pl.load_step > self.full.hover_mass:
                raise ParameterError("plant.load_step", f"must leave a carriage: plant.load_mass + load_step > "
                                     f"full.hover_mass = {self.full.hover_mass:g} kg, so load_step > "
                                     f"{self.full.hover_mass - pl.load_mass:g} kg, got {pl.load_step:g}")
            if pl.load_step_time >= so.t_end:
                raise ParameterError("plant.load_step_time", f"must be inside the horizon [0, {so.t_end:g}) s, got "
                                     f"{pl.load_step_time:g}")
        if so.t_end / so.observe_dt > MAX_OBSERVATIONS:
            # the observer's points between two steps are not steps: the step budget does not
            # bound them, and one long step at rest may hold all of them
            raise ParameterError("solver.observe_dt", f"solver.t_end / observe_dt = {so.t_end / so.observe_dt:.3g} "
                                 f"observations, at most {MAX_OBSERVATIONS:.0e} (about 25 s of observer work): "
                                 f"set observe_dt >= {so.t_end / MAX_OBSERVATIONS:.3g} s or shorten solver.t_end")
        if so.monitor_dt is not None:
            q = so.t_end / so.monitor_dt   # the monitors' grid t_k = k monitor_dt must end at t_end
            if abs(q - round(q)) > 1e-9 * max(1.0, q):
                raise ParameterError("solver.monitor_dt", f"must divide the horizon solver.t_end = {so.t_end:g} s "
                                     f"into a whole number of samples, got {so.monitor_dt:g} s")
        tail_max = max(so.t_end, _default(Solver).tail_window)
        if so.tail_window > tail_max:
            # the default window (1 s) covers the whole of a shorter run; a longer one must fit the horizon
            raise ParameterError("solver.tail_window", f"must fit the horizon: at most solver.t_end = {so.t_end:g} s "
                                 f"(or the default {_default(Solver).tail_window:g} s on a shorter run), "
                                 f"got {so.tail_window:g}")
        if so.dt is not None and so.method != "rk4":
            raise ParameterError("solver.dt", f"a fixed step needs solver.method=rk4 (solver.method is "
                                 f"{so.method!r}, which chooses its own steps to meet solver.rtol)")
        for prefix, sec in self._all_law_sections():
            rule = getattr(sec, "check_scenario", None)
            if rule is not None:
                rule(self)

    def _all_law_sections(self):
        for prefix in _law_sections():
            yield prefix, self.section(prefix)

    # -- derived values ------------------------------------------------------------------------
    def nominal_value(self, name: str) -> float:
        """The controller's value of a plant parameter (its own copy, or the plant's)."""
        v = getattr(self.nominal, name)
        return getattr(self.plant, name) if v is None else v

    @property
    def initial_gaps(self) -> tuple[float, float]:
        rest = self.plant.rest_gap
        return (rest if self.initial.gap1 is None else self.initial.gap1,
                rest if self.initial.gap2 is None else self.initial.gap2)

    @property
    def first_fault_time(self) -> float | None:
        """Onset of the earliest fault that changes anything, or None without fault."""
        times = [f.time for f in (self.fault_left, self.fault_right)
                 if f.kind != "none" and (f.degree < 1.0 or f.stuck != 0.0)]
        return min(times) if times else None

    # -- dotted names --------------------------------------------------------------------------
    def get(self, name: str):
        if name in ("controller", "seed"):
            return getattr(self, name)
        prefix, key = _split(name)
        cls = _CORE[prefix][1] if prefix in _CORE else _law_sections().get(prefix)
        if cls is None or key not in {f.name for f in dataclasses.fields(cls)}:
            raise ParameterError(name, "unknown parameter (see 'maglev-ftc params')")
        return getattr(self.section(prefix), key)

    def with_tolerance_scale(self, factor: float) -> "Scenario":
        """This scenario with ``solver.rtol`` and every ``solver.atol.*`` multiplied by ``factor``:
        the way to tighten (or loosen) a run's accuracy. Tightening rtol alone does little for
        the small states: state i's weight in the error norm is atol_i + rtol |y_i|, and at a
        20-mm gap atol.position = 1e-10 m is the larger term until rtol < 5e-9 (from rtol 1e-8
        to 1e-12 a wound-up global-space run took 248 -> 301 steps, and stayed 1e-4 of zeta_hat
        from the oracle; every tolerance x 0.001 took 830 and came to 6e-8)."""
        if isinstance(factor, bool) or not isinstance(factor, (int, float)) or not (math.isfinite(factor) and factor > 0):
            raise ParameterError("tolerance_scale", f"must be a finite number > 0, got {factor!r}")
        upd: dict[str, Any] = {"solver.rtol": self.solver.rtol * factor}
        for f in dataclasses.fields(Atol):
            upd[f"solver.atol.{f.name}"] = getattr(self.atol, f.name) * factor
        try:
            return self.with_updates(upd)
        except ParameterError as err:
            raise ParameterError("tolerance_scale", f"x {factor:g} puts {err.name} out of range ({err.detail})") from None

    def with_updates(self, updates: Mapping[str, Any]) -> "Scenario":
        """A copy with dotted-name values replaced, validated as a whole."""
        top: dict[str, Any] = {}
        per_section: dict[str, dict[str, Any]] = {}
        ctl = updates.get("controller")
        if isinstance(ctl, str):  # a user's law: registered before its section's names are looked up
            registry.get_law(ctl)
        for name, value in updates.items():
            if name in ("controller", "seed"):
                top[name] = value
                continue
            self.get(name)  # raises on an unknown name
            prefix, key = _split(name)
            per_section.setdefault(prefix, {})[key] = value
        laws = dict(self.law_params)
        for prefix, values in per_section.items():
            try:
                new = dataclasses.replace(self.section(prefix), **values)
            except ParameterError as err:  # name the section as the user wrote it (fault_left, ...)
                raise ParameterError(f"{prefix}.{err.name.rpartition('.')[2]}", err.detail) from None
            if prefix in _CORE:
                top[_CORE[prefix][0]] = new
            elif new == _default(type(new)):
                laws.pop(prefix, None)
            else:
                laws[prefix] = new
        top["law_params"] = tuple(sorted(laws.items()))
        return dataclasses.replace(self, **top)

    def to_dict(self) -> dict[str, Any]:
        """Every parameter under its dotted name (JSON-ready; inf becomes the string 'inf')."""
        out: dict[str, Any] = {"controller": self.controller, "seed": self.seed}
        for prefix in list(_CORE) + list(_law_sections()):
            sec = self.section(prefix)
            for f in dataclasses.fields(sec):
                v = getattr(sec, f.name)
                out[f"{prefix}.{f.name}"] = "inf" if isinstance(v, float) and math.isinf(v) else v
        return out

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "Scenario":
        vals = {k: (math.inf if v == "inf" else v) for k, v in values.items()}
        head = {k: vals.pop(k) for k in ("controller",) if k in vals}
        return cls(**head).with_updates(vals)


def _paper_dict() -> dict[str, Any]:
    """``Scenario().to_dict()``, rebuilt when a law registers new sections."""
    key = tuple(_law_sections())
    if _PAPER_DICT.get("key") != key:
        _PAPER_DICT.update(key=key, value=Scenario().to_dict())
    return _PAPER_DICT["value"]


_PAPER_DICT: dict[str, Any] = {}


def section_classes() -> dict[str, type]:
    """Every section class by dotted prefix: the core's, then each registered law's."""
    out = {prefix: cls for prefix, (_, cls) in _CORE.items()}
    out.update(_law_sections())
    return out


def settable_parameters() -> list[dict[str, Any]]:
    """Every dotted name with its unit, default, allowed values and documentation."""
    rows = [
        {"name": "controller", "unit": "", "default": "adaptive", "kind": "choice",
         "allowed": "|".join(registry.law_names()) + " or package.module:Name",
         "doc": "The control law (maglev-ftc params --laws lists them)."},
        {"name": "seed", "unit": "", "default": 0, "kind": "int", "allowed": "an integer in [0, 2^63)",
         "doc": "Root seed of every random element (noise, track phases)."},
    ]
    for prefix, cls in section_classes().items():
        for f in dataclasses.fields(cls):
            rows.append({"name": f"{prefix}.{f.name}", "unit": f.metadata["unit"],
                         "default": f.default, "doc": f.metadata["doc"], "kind": kind_of(f),
                         "allowed": describe_check(f.metadata.get("check", ()), f.metadata["unit"])})
    return rows


def parse_value(name: str, text: str):
    """Parse a ``--set`` string for the parameter ``name`` (kind-aware), or raise ParameterError."""
    if name == "controller":
        return text
    if name == "seed":
        return parse_number("seed", text, integer=True)
    Scenario().get(name)  # unknown names raise here
    prefix, key = _split(name)
    f = next(f for f in dataclasses.fields(section_classes()[prefix]) if f.name == key)
    kind = kind_of(f)
    if kind == "choice":
        return text
    if kind == "bool":
        if text.lower() in ("true", "1", "yes"):
            return True
        if text.lower() in ("false", "0", "no"):
            return False
        raise ParameterError(name, f"must be true or false, got {text!r}")
    if kind == "int":
        return parse_number(name, text, integer=True)
    if text.lower() in ("none", "null", "") and f.default is None:
        return None
    return parse_number(name, text)


# check_value is re-exported for sections defined outside the core (laws).
_ = check_value
