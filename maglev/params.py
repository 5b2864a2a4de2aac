"""Parameters of a simulated scenario: frozen, validated dataclasses in SI units.

Every number the suite simulates with lives here, under a dotted name (``plant.m1``,
``gains.lam``, ``fault_left.degree`` ...) that the CLI's ``--set``, the study specs and the
claim checks all use. Defaults are the paper's Section 5 values; where the paper is silent the
default and its reason are stated in the field's ``doc`` (``maglev-ftc params`` prints them).

Validation happens once, here, at the boundary: a bad value raises :class:`ParameterError`
naming the parameter and what is allowed. Nothing downstream re-checks user input.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

from . import lmi_gains as _lmi

__all__ = [
    "ParameterError",
    "Plant",
    "Nominal",
    "Gains",
    "Passive",
    "Initial",
    "Reference",
    "FaultProfile",
    "Model",
    "FullModel",
    "Limits",
    "Control",
    "Sensor",
    "Track",
    "Solver",
    "Scenario",
    "settable_parameters",
]


class ParameterError(ValueError):
    """A parameter value outside what is allowed; ``str(err)`` is a one-line message."""

    def __init__(self, name: str, message: str):
        self.name = name
        self.detail = message
        super().__init__(f"{name}: {message}")


def _p(default, unit: str, doc: str, check: tuple = (), **kw):
    """A dataclass field carrying its unit, documentation and constraint."""
    return field(default=default, metadata={"unit": unit, "doc": doc, "check": check, **kw})


def _check(section: str, name: str, value, check: tuple):
    full = f"{section}.{name}"
    if not check:
        return
    kind = check[0]
    if kind == "choice":
        if value not in check[1]:
            raise ParameterError(full, f"must be one of {'|'.join(check[1])}, got {value!r}")
        return
    if kind == "bool":
        if not isinstance(value, bool):
            raise ParameterError(full, f"must be true or false, got {value!r}")
        return
    if kind == "int":
        lo, hi = check[1], check[2]
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            raise ParameterError(full, f"must be an integer in [{lo}, {hi}], got {value!r}")
        return
    optional = check[-1] == "optional"
    if value is None:
        if optional:
            return
        raise ParameterError(full, "must be a number, got nothing")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(full, f"must be a number, got {value!r}")
    v = float(value)
    if math.isnan(v):
        raise ParameterError(full, "must be a number, got NaN")
    if kind == "gt" and not v > check[1]:
        raise ParameterError(full, f"must be > {check[1]:g}, got {v:g}")
    if kind == "ge" and not v >= check[1]:
        raise ParameterError(full, f"must be >= {check[1]:g}, got {v:g}")
    if kind == "finite_gt" and not (math.isfinite(v) and v > check[1]):
        raise ParameterError(full, f"must be finite and > {check[1]:g}, got {v:g}")
    if kind == "finite" and not math.isfinite(v):
        raise ParameterError(full, f"must be finite, got {v:g}")
    if kind == "range":
        lo, hi = check[1], check[2]
        if not (lo <= v <= hi):
            raise ParameterError(full, f"must be in [{lo:g}, {hi:g}], got {v:g}")
    if kind == "open_range":  # (lo, hi]
        lo, hi = check[1], check[2]
        if not (lo < v <= hi):
            raise ParameterError(full, f"must be in ({lo:g}, {hi:g}], got {v:g}")


class _Section:
    """Mixin: validate every field against its metadata after construction."""

    SECTION = ""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            _check(self.SECTION, f.name, getattr(self, f.name), f.metadata.get("check", ()))
            # Store numbers as float so that 350 and 350.0 give identical parameter records.
            v = getattr(self, f.name)
            if f.metadata.get("check", ("",))[0] not in ("choice", "bool", "int") and v is not None:
                if isinstance(v, int) and not isinstance(v, bool):
                    object.__setattr__(self, f.name, float(v))


# ---------------------------------------------------------------------------------------------
# Plant and controller
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Plant(_Section):
    """The join-structure as simulated (eqs 1, 2, 6, 7, 9, 12)."""

    SECTION = "plant"
    m1: float = _p(350.0, "kg", "Mass of the left electromagnet M1 (paper, Section 5).", ("finite_gt", 0))
    m2: float = _p(350.0, "kg", "Mass of the right electromagnet M2 (paper, Section 5).", ("finite_gt", 0))
    load_mass: float = _p(2100.0, "kg", "Hover frame plus carriage M_h + M_c (paper, Section 5).", ("finite_gt", 0))
    ks: float = _p(1.236e7, "N/m", "Belleville spring stiffness K_s = K1 = K2 (paper, Section 5).", ("finite_gt", 0))
    kappa1: float = _p(0.004, "N m^2/A^2", "Force constant mu0 N^2 A / 4 of the left magnet (paper).", ("finite_gt", 0))
    kappa2: float = _p(0.004, "N m^2/A^2", "Force constant of the right magnet (paper).", ("finite_gt", 0))
    g: float = _p(9.8, "m/s^2", "Gravitational acceleration (paper).", ("finite_gt", 0))
    rest_gap: float = _p(0.02, "m", "Gap at which the magnet rests on its landing skids; the paper's initial gap.", ("finite_gt", 0))


@dataclass(frozen=True)
class Nominal(_Section):
    """The controller's own copy of the plant parameters. ``None`` means: equal to the plant's.

    The theorem assumes the law knows the plant exactly; setting any of these creates a
    plant/controller mismatch.
    """

    SECTION = "nominal"
    m1: float | None = _p(None, "kg", "Controller's M1 (unset: the plant's).", ("finite_gt", 0, "optional"))
    m2: float | None = _p(None, "kg", "Controller's M2 (unset: the plant's).", ("finite_gt", 0, "optional"))
    load_mass: float | None = _p(None, "kg", "Controller's M_h + M_c (unset: the plant's).", ("finite_gt", 0, "optional"))
    ks: float | None = _p(None, "N/m", "Controller's K_s (unset: the plant's).", ("finite_gt", 0, "optional"))
    kappa1: float | None = _p(None, "N m^2/A^2", "Controller's kappa1 (unset: the plant's).", ("finite_gt", 0, "optional"))
    kappa2: float | None = _p(None, "N m^2/A^2", "Controller's kappa2 (unset: the plant's).", ("finite_gt", 0, "optional"))
    g: float | None = _p(None, "m/s^2", "Controller's g (unset: the plant's).", ("finite_gt", 0, "optional"))


@dataclass(frozen=True)
class Gains(_Section):
    """The adaptive fault-tolerant law, eqs (19)-(21); the same gains for both magnets."""

    SECTION = "gains"
    k: float = _p(200.0, "1/s", "Reaching gain k_1 = k_2 of eq (20) (paper: 200).", ("finite_gt", 0))
    c: float = _p(500.0, "1/s", "Sliding-surface slope c_1 = c_2 of eq (19) (paper: 500).", ("finite_gt", 0))
    lam: float = _p(4000.0, "kg s^3/m^2", "Adaptation gain lambda_1 = lambda_2 of eq (21) (paper: 4000).", ("finite_gt", 0))
    zeta_hat0: float | None = _p(
        None, "kg",
        "Initial estimate zeta_hat(0) of zeta = M_j/varpi_j; unset: the fault-free value (nominal M_j). "
        "The paper does not give it.",
        ("finite_gt", 0, "optional"))
    adaptation: str = _p(
        "paper", "",
        "Update law: 'paper' is eq (21) as printed (no anti-windup); 'projection' keeps zeta_hat in "
        "[zeta_min, zeta_max] and freezes it while the current saturates.",
        ("choice", ("paper", "projection")))
    zeta_min: float = _p(1.0, "kg", "Lower bound of zeta_hat under adaptation=projection.", ("finite_gt", 0))
    zeta_max: float = _p(1.0e5, "kg", "Upper bound of zeta_hat under adaptation=projection.", ("finite_gt", 0))


@dataclass(frozen=True)
class Passive(_Section):
    """The passive fault-tolerant baseline, eq (27): i_j = i_hold(x_d) + kp e_j + kd de_j
    (+ kp_cross e_other + kd_cross de_other for a full-state design).

    Read as state feedback on [e, de/dt] in SI (A/m, A s/m) around the nominal holding current
    at the reference gap. Defaults: the certified LMI design of ``lmi/`` (``maglev/lmi_gains.py``,
    from ``results/lmi/gains.json``). The paper's K_f = [1233.1 897] is one setting away
    (``passive.kp=1233.1 passive.kd=897``); ``lmi/`` evaluates it under several unit readings.
    """

    SECTION = "passive"
    kp: float = _p(_lmi.KP, "A/m", "Gain on e_j (default: the certified LMI design; the paper's K_f[0] is 1233.1).", ("finite",))
    kd: float = _p(_lmi.KD, "A s/m", "Gain on de_j/dt (default: the certified LMI design; the paper's K_f[1] is 897).", ("finite",))
    kp_cross: float = _p(_lmi.KP_CROSS, "A/m", "Gain on the other magnet's error (full-state LMI designs; 0 in eq 27).", ("finite",))
    kd_cross: float = _p(_lmi.KD_CROSS, "A s/m", "Gain on the other magnet's error rate (full-state LMI designs).", ("finite",))


# ---------------------------------------------------------------------------------------------
# Scenario: initial state, reference, faults
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Initial(_Section):
    """Initial state. Gaps unset: the rest gap (the paper starts both magnets at 20 mm, at rest)."""

    SECTION = "initial"
    gap1: float | None = _p(None, "m", "Initial gap of the left magnet (unset: plant.rest_gap).", ("finite_gt", 0, "optional"))
    gap2: float | None = _p(None, "m", "Initial gap of the right magnet (unset: plant.rest_gap).", ("finite_gt", 0, "optional"))
    velocity1: float = _p(0.0, "m/s", "Initial velocity of the left magnet (positive: away from the track).", ("finite",))
    velocity2: float = _p(0.0, "m/s", "Initial velocity of the right magnet.", ("finite",))


@dataclass(frozen=True)
class Reference(_Section):
    """Desired air gap x_d(t) on the paper's time axis: rest until t_command, then the command."""

    SECTION = "reference"
    kind: str = _p(
        "liftoff", "",
        "liftoff: C2 quintic from the initial gap to the target over liftoff_duration; step: the "
        "target at once (violates Assumption 1); sine: offset + amplitude sin(omega t) blended in "
        "by the same quintic (Experiment 2).",
        ("choice", ("liftoff", "step", "sine")))
    target: float = _p(0.012, "m", "Target gap (Experiment 1: 12 mm); the sine's offset.", ("finite_gt", 0))
    t_command: float = _p(2.0, "s", "Time of the suspension command (paper: 2 s).", ("ge", 0))
    liftoff_duration: float = _p(
        0.4, "s",
        "Duration of the quintic lift-off (assumed: the paper reaches the target within 0.5 s; a "
        "0.4-s quintic peaks at 0.29 m/s^2, far inside Assumption 1's |x_d''| <= g).",
        ("finite_gt", 0))
    amplitude: float = _p(0.002, "m", "Sine amplitude (Experiment 2: 2 mm).", ("ge", 0))
    omega: float = _p(2.0, "rad/s", "Sine angular frequency (Experiment 2: 2 rad/s).", ("ge", 0))


@dataclass(frozen=True)
class FaultProfile(_Section):
    """Actuator fault of one magnet, eqs (14) and (18): effectiveness varpi(t) in [0, 1], stuck offset.

    kind none: varpi = 1. abrupt: varpi = degree from ``time``. ramp: linear from 1 at ``time``
    to degree at ``time + duration`` (degradation). intermittent: from ``time`` on, varpi =
    degree during the first ``duty`` fraction of every ``period`` and 1 otherwise.
    Discontinuities take effect at the integration step nearest to the stated time.
    """

    SECTION = "fault"
    kind: str = _p("none", "", "Fault profile.", ("choice", ("none", "abrupt", "ramp", "intermittent")))
    degree: float = _p(0.5, "1", "Remaining effectiveness varpi during the fault (paper: 0.5).", ("range", 0.0, 1.0))
    time: float = _p(5.0, "s", "Onset time (paper: 5 s).", ("ge", 0))
    duration: float = _p(1.0, "s", "Ramp duration (kind=ramp).", ("finite_gt", 0))
    period: float = _p(1.0, "s", "Period of the on/off windows (kind=intermittent).", ("finite_gt", 0))
    duty: float = _p(0.5, "1", "Fraction of each period spent faulty (kind=intermittent).", ("open_range", 0.0, 1.0))
    stuck: float = _p(0.0, "A", "Stuck offset u_bar added to the current from ``time`` on (eq 14; paper: 0).", ("finite",))


# ---------------------------------------------------------------------------------------------
# Models and non-idealities (all off by default)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Model(_Section):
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
class FullModel(_Section):
    """Parameters only the full model (eq 9) uses. The paper gives none of them: all assumed."""

    SECTION = "full"
    hover_mass: float = _p(
        200.0, "kg", "Hover-frame mass M_h alone (assumed; the carriage M_c = load_mass - M_h acts "
        "as a constant force through the air springs, eq 7).", ("finite_gt", 0))
    damping: float = _p(0.0, "N s/m", "Belleville damping zeta_1 = zeta_2 (eq 5; the paper assumes 0).", ("ge", 0))
    resistance: float = _p(
        1.0, "Ohm", "Coil resistance R (assumed; eq 9 as printed reads as R = 1 Ohm).", ("finite_gt", 0))
    current_loop: str = _p(
        "pi", "", "pi: chopper PI loop on the current error with voltage limit; ideal: the coil "
        "current equals the command (the design model's assumption).", ("choice", ("pi", "ideal")))
    loop_bandwidth: float = _p(
        1000.0, "rad/s", "Current-loop crossover: kp = L(delta) w, ki = R w (assumed 1000 rad/s, "
        "about 160 Hz, typical of a suspension chopper).", ("finite_gt", 0))


@dataclass(frozen=True)
class Limits(_Section):
    SECTION = "limits"
    i_max: float = _p(math.inf, "A", "Current saturation (i is always >= 0). Default: none.", ("gt", 0))
    u_max: float = _p(math.inf, "V", "Chopper voltage limit +-u_max (full model). Default: none.", ("gt", 0))


@dataclass(frozen=True)
class Control(_Section):
    SECTION = "control"
    rate_hz: float = _p(
        0.0, "Hz", "Controller sample rate with zero-order hold; 0: continuous-time law.", ("ge", 0))
    delay_steps: int = _p(0, "samples", "Extra delay of the command, in samples (needs rate_hz > 0).", ("int", 0, 255))


@dataclass(frozen=True)
class Sensor(_Section):
    """Measurement non-idealities; they act at the controller's samples (need control.rate_hz > 0)."""

    SECTION = "sensor"
    noise_std: float = _p(0.0, "m", "Standard deviation of white gap-sensor noise per sample.", ("ge", 0))
    quantization: float = _p(0.0, "m", "Gap-sensor quantization step (0: none).", ("ge", 0))
    velocity: str = _p(
        "exact", "", "exact: the true velocity; derivative: a first-order filtered backward "
        "difference of the measured gap, as a digital rig computes it.",
        ("choice", ("exact", "derivative")))
    derivative_cutoff_hz: float = _p(
        300.0, "Hz", "Cutoff of the velocity filter (velocity=derivative; assumed).", ("finite_gt", 0))


@dataclass(frozen=True)
class Track(_Section):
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
    speed: float = _p(100.0, "m/s", "Train speed V.", ("finite_gt", 0))
    t_start: float = _p(
        3.0, "s", "Time the train starts along the track (assumed: 1 s after the paper's lift-off "
        "command, once levitated); the profile is blended in over the first ramp seconds.", ("ge", 0))
    ramp: float = _p(0.5, "s", "Duration over which the irregularity is blended in (C2 quintic).", ("finite_gt", 0))
    roughness: float = _p(
        0.0, "m rad", "Irregularity amplitude A_v of the FRA PSD (0: flat; FRA class 6, a good "
        "railway, is 3.39e-6).", ("ge", 0))
    harmonics: int = _p(64, "", "Number of harmonics in the superposition.", ("int", 1, 256))
    wavelength_min: float = _p(1.0, "m", "Shortest wavelength included.", ("finite_gt", 0))
    wavelength_max: float = _p(100.0, "m", "Longest wavelength included.", ("finite_gt", 0))
    magnet_spacing: float = _p(1.5, "m", "Distance between the two magnets along the track (assumed).", ("ge", 0))
    joint_height: float = _p(0.0, "m", "Height of the step at each guideway joint (0: none).", ("finite",))
    joint_spacing: float = _p(24.8, "m", "Distance between joints (assumed: one girder).", ("finite_gt", 0))
    joint_length: float = _p(0.1, "m", "Length over which a joint step is smoothed.", ("finite_gt", 0))


@dataclass(frozen=True)
class Solver(_Section):
    SECTION = "solver"
    t_end: float = _p(15.0, "s", "Simulated horizon.", ("finite_gt", 0))
    dt: float | None = _p(
        None, "s", "RK4 step; unset: courant / (fastest closed-loop rate). Refused if larger than "
        "RK4 can integrate stably.", ("finite_gt", 0, "optional"))
    courant: float = _p(0.5, "1", "Step-size factor: dt = courant / fastest rate.", ("open_range", 0.0, 1.0))
    record_dt: float = _p(1e-3, "s", "Interval of the recorded signals.", ("finite_gt", 0))
    min_gap: float = _p(5e-4, "m", "Contact: the run ends when a gap falls to this value.", ("finite_gt", 0))
    liftoff_margin: float = _p(
        1e-3, "m", "A magnet has lifted off once its gap is this far below rest_gap (at most half "
        "the way to the lowest reference); drop: a lifted magnet back on its skids ends the run.",
        ("finite_gt", 0))
    band: float = _p(0.02, "1", "Settling band, as a fraction of the target gap.", ("finite_gt", 0))
    tail_window: float = _p(1.0, "s", "Window at the end of the run over which the tail error is taken.", ("finite_gt", 0))


# ---------------------------------------------------------------------------------------------
# Scenario
# ---------------------------------------------------------------------------------------------

_SECTIONS: dict[str, type] = {
    "plant": Plant,
    "nominal": Nominal,
    "gains": Gains,
    "passive": Passive,
    "initial": Initial,
    "reference": Reference,
    "fault_left": FaultProfile,
    "fault_right": FaultProfile,
    "model": Model,
    "full": FullModel,
    "limits": Limits,
    "control": Control,
    "sensor": Sensor,
    "track": Track,
    "solver": Solver,
}


@dataclass(frozen=True)
class Scenario:
    """Everything one simulation needs. Build variants with :meth:`with_updates`."""

    controller: str = "adaptive"
    seed: int = 0
    plant: Plant = field(default_factory=Plant)
    nominal: Nominal = field(default_factory=Nominal)
    gains: Gains = field(default_factory=Gains)
    passive: Passive = field(default_factory=Passive)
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

    def __post_init__(self):
        if self.controller not in ("adaptive", "passive"):
            raise ParameterError("controller", f"must be adaptive|passive, got {self.controller!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not 0 <= self.seed < 2**63:
            raise ParameterError("seed", f"must be an integer in [0, 2^63), got {self.seed!r}")
        self._check_consistency()

    # -- cross-field rules: each names the parameter to change ---------------------------------
    def _check_consistency(self):
        rest = self.plant.rest_gap
        for name, gap in (("initial.gap1", self.initial.gap1), ("initial.gap2", self.initial.gap2)):
            if gap is not None and not (self.solver.min_gap < gap <= rest):
                raise ParameterError(
                    name, f"must be in ({self.solver.min_gap:g}, {rest:g}] m (above contact, not "
                    f"below the skids at plant.rest_gap), got {gap:g}")
        ref = self.reference
        lo = ref.target - (ref.amplitude if ref.kind == "sine" else 0.0)
        hi = ref.target + (ref.amplitude if ref.kind == "sine" else 0.0)
        if not (self.solver.min_gap < lo and hi < rest):
            raise ParameterError(
                "reference.target", f"the reference must stay in ({self.solver.min_gap:g}, {rest:g}) m, "
                f"got [{lo:g}, {hi:g}]")
        if ref.t_command >= self.solver.t_end:
            raise ParameterError("reference.t_command", f"must be < solver.t_end = {self.solver.t_end:g} s, got {ref.t_command:g}")
        for side in ("fault_left", "fault_right"):
            f = getattr(self, side)
            if f.kind != "none" and f.time >= self.solver.t_end:
                raise ParameterError(f"{side}.time", f"must be inside the horizon [0, {self.solver.t_end:g}) s, got {f.time:g}")
        if self.control.rate_hz == 0:
            if self.control.delay_steps:
                raise ParameterError("control.delay_steps", "needs a sampled controller (control.rate_hz > 0)")
            s = self.sensor
            if s.noise_std or s.quantization or s.velocity != "exact":
                raise ParameterError("sensor", "noise, quantization and the derivative velocity act at the "
                                     "controller's samples: set control.rate_hz > 0")
        if self.track.wavelength_min >= self.track.wavelength_max:
            raise ParameterError("track.wavelength_min", f"must be < track.wavelength_max = {self.track.wavelength_max:g} m")
        if self.gains.zeta_min >= self.gains.zeta_max:
            raise ParameterError("gains.zeta_min", f"must be < gains.zeta_max = {self.gains.zeta_max:g} kg")
        if self.full.hover_mass >= self.plant.load_mass:
            raise ParameterError("full.hover_mass", f"must be < plant.load_mass = {self.plant.load_mass:g} kg")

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
        section, _, key = name.partition(".")
        cls = _SECTIONS.get(section)
        if cls is None or key not in {f.name for f in dataclasses.fields(cls)}:
            raise ParameterError(name, "unknown parameter (see 'maglev-ftc params')")
        return getattr(getattr(self, section), key)

    def with_updates(self, updates: Mapping[str, Any]) -> "Scenario":
        """A copy with dotted-name values replaced, validated as a whole."""
        top: dict[str, Any] = {}
        per_section: dict[str, dict[str, Any]] = {}
        for name, value in updates.items():
            if name in ("controller", "seed"):
                top[name] = value
                continue
            self.get(name)  # raises on an unknown name
            section, _, key = name.partition(".")
            per_section.setdefault(section, {})[key] = value
        for section, values in per_section.items():
            try:
                top[section] = dataclasses.replace(getattr(self, section), **values)
            except ParameterError as err:  # name the section as the user wrote it (fault_left, ...)
                raise ParameterError(f"{section}.{err.name.partition('.')[2]}", err.detail) from None
        return dataclasses.replace(self, **top)

    def to_dict(self) -> dict[str, Any]:
        """Every parameter under its dotted name (JSON-ready; inf becomes the string 'inf')."""
        out: dict[str, Any] = {"controller": self.controller, "seed": self.seed}
        for section in _SECTIONS:
            for f in dataclasses.fields(getattr(self, section)):
                v = getattr(getattr(self, section), f.name)
                out[f"{section}.{f.name}"] = "inf" if isinstance(v, float) and math.isinf(v) else v
        return out

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "Scenario":
        vals = {k: (math.inf if v == "inf" else v) for k, v in values.items()}
        return cls().with_updates(vals)


def settable_parameters() -> list[dict[str, Any]]:
    """Every dotted name with its unit, default and documentation (for ``maglev-ftc params``)."""
    rows = [
        {"name": "controller", "unit": "", "default": "adaptive", "doc": "adaptive (eqs 19-21) | passive (eq 27)"},
        {"name": "seed", "unit": "", "default": 0, "doc": "Root seed of every random element (noise, track phases)."},
    ]
    for section, cls in _SECTIONS.items():
        for f in dataclasses.fields(cls):
            rows.append({"name": f"{section}.{f.name}", "unit": f.metadata["unit"],
                         "default": f.default, "doc": f.metadata["doc"],
                         "kind": _kind_of(f)})
    return rows


def _kind_of(f) -> str:
    check = f.metadata.get("check", ())
    if check and check[0] == "choice":
        return "choice"
    if check and check[0] == "int":
        return "int"
    if check and check[0] == "bool":
        return "bool"
    return "float"


def parse_value(name: str, text: str):
    """Parse a ``--set`` string for the parameter ``name`` (kind-aware), or raise ParameterError."""
    if name == "controller":
        return text
    if name == "seed":
        try:
            return int(text)
        except ValueError:
            raise ParameterError("seed", f"must be an integer, got {text!r}") from None
    Scenario().get(name)  # unknown names raise here
    section, _, key = name.partition(".")
    f = next(f for f in dataclasses.fields(_SECTIONS[section]) if f.name == key)
    kind = _kind_of(f)
    if kind == "choice":
        return text
    if kind == "int":
        try:
            return int(text)
        except ValueError:
            raise ParameterError(name, f"must be an integer, got {text!r}") from None
    if text.lower() in ("none", "null", "") and f.default is None:
        return None
    try:
        return float(text)
    except ValueError:
        raise ParameterError(name, f"must be a number, got {text!r}") from None
