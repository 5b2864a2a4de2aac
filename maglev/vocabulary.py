"""One vocabulary of names and units for every metric and signal a run produces.

Each name the kernel writes (a recorded signal of :attr:`maglev.simulate.SimulationResult.signals`,
a key of its ``flat`` metric dict or of ``metrics``) has here a short label, its unit and a
sentence of meaning. ``maglev-ftc simulate``'s metrics table, the units sidecar of
``trajectory.csv`` (``trajectory.units.csv``), the columns of
:meth:`SimulationResult.to_dataframe <maglev.simulate.SimulationResult.to_dataframe>`, the
trajectory figure and the study figures' colour bars all read them from here, so a quantity is
called the same, in the same unit, wherever it appears.

Conventions (the paper's, docs/core.md): SI units, positive z downward, the gap delta_j measured
from the track's lower surface, the error e_j = x_j - x_d (eq 16): positive e means the magnet
hangs too far from the track. Per-magnet names end in ``1`` (left) or ``2`` (right) for signals,
``_1``/``_2`` for metrics; a law's own states and diagnostics are named by the law (the paper's:
``zeta_hat`` [kg], ``sqrt_arg`` [A^2]).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from .params import settable_parameters

__all__ = ["Quantity", "SIGNALS", "METRICS", "LAW_QUANTITIES", "PARAMETER_WORDS", "signal", "metric", "describe", "label",
           "parameter_label"]


@dataclass(frozen=True)
class Quantity:
    """A named quantity: ``label`` (words, for a table or an axis), ``unit`` (SI, '' when
    dimensionless, '-' for a word such as a status) and ``meaning`` (one sentence)."""

    label: str
    unit: str
    meaning: str

    def axis(self, scale_unit: str | None = None) -> str:
        """``label [unit]`` for an axis or a colour bar (``scale_unit`` when shown rescaled, e.g. mm)."""
        u = scale_unit if scale_unit is not None else self.unit
        return f"{self.label} [{u}]" if u and u != "-" else self.label


#: The recorded signals of every law, per magnet j = 1 (left), 2 (right).
SIGNALS: dict[str, Quantity] = {
    "t": Quantity("time", "s", "Simulated time."),
    "z": Quantity("position", "m", "Magnet position x_j = z_j below the reference (eq 1; positive downward)."),
    "gap": Quantity("air gap", "m", "Air gap delta_j = z_j - z_gj between magnet and track (eq 1)."),
    "v": Quantity("velocity", "m/s", "dz_j/dt (positive: away from the track)."),
    "x_d": Quantity("target x_d", "m", "The reference x_d(t) both magnets track (eq 16)."),
    "i_cmd": Quantity("commanded current", "A", "The law's current command i_j (eq 20 for the paper's law), before limits."),
    "i_act": Quantity("coil current", "A", "The current in the coil (the command through limits and, on the full model, the current loop)."),
    "force": Quantity("magnet force", "N", "Attraction kappa_j (i_j/delta_j)^2 times the actuator's effectiveness varpi_j."),
    "V": Quantity("Lyapunov V", "m^2/s^2", "V of eq (23): sum_j s_j^2/2 + |phi_j| zeta_tilde_j^2/(2 lambda) with the true zeta_j."),
    "varpi": Quantity("effectiveness varpi", "", "Actuator effectiveness varpi_j(t) in (0, 1] (eq 18; 1: healthy)."),
    "z_g": Quantity("track position", "m", "Position z_gj of the track's lower surface above magnet j (0: flat track)."),
    "e": Quantity("tracking error e", "m", "e_j = x_j - x_d (eq 16): positive, the magnet hangs too far from the track."),
}

#: A law's own states and diagnostics, by the name the law gives them.
LAW_QUANTITIES: dict[str, Quantity] = {
    "zeta_hat": Quantity("estimate zeta_hat", "kg", "The adaptive law's estimate of zeta_j = M_j/varpi_j (eq 21)."),
    "sqrt_arg": Quantity("sqrt argument", "A^2", "delta_j^2 zeta_hat_j gamma_j / kappa_j under eq (20)'s root: < 0, the law has no real value."),
    "command": Quantity("unclipped command", "A", "The passive law's command before clipping to [0, i_max] (< 0: it asks the magnet to push)."),
}

#: The metrics of one run: per magnet (``NAME_1``, ``NAME_2``; in ``metrics["magnets"]`` without
#: the suffix) and of the run.
METRICS: dict[str, Quantity] = {
    "status": Quantity("status", "-", "How the run ended: ok, contact, drop, no-liftoff, diverged, step-limit, wall-limit, ..."),
    "t_end_s": Quantity("end time", "s", "Time the run ended (the horizon, or the event that stopped it)."),
    "t_event": Quantity("end time", "s", "Time the run ended (the horizon, or the event that stopped it)."),
    "peak_error_pct_after_fault": Quantity("peak error after fault", "% of target", "max |e_j| after the first fault onset, in % of the target gap (the paper's Figs 5-7 measure)."),
    "peak_error_m_after_fault": Quantity("peak error after fault", "m", "max |e_j| after the first fault onset."),
    "final_error_m": Quantity("final error", "m", "|e_j| at the end of the run."),
    "tail_error_m": Quantity("tail error", "m", "max |e_j| over the last solver.tail_window seconds: the suite's 'e -> 0' test."),
    "min_gap_m": Quantity("min gap", "m", "Smallest air gap after lift-off."),
    "max_gap_m": Quantity("max gap", "m", "Largest air gap after lift-off."),
    "reach_time_s": Quantity("reach time", "s", "Time after the command until |e_j| first enters the 2 % band of the target."),
    "settling_time_s": Quantity("settling time", "s", "Time after the command from which |e_j| stays in the 2 % band."),
    "settling_time_after_fault_s": Quantity("settling after fault", "s", "Time after the fault from which |e_j| stays in the 2 % band."),
    "overshoot_pct": Quantity("overshoot", "% of travel", "Largest excursion past the target, in % of the lift-off travel."),
    "max_current_a": Quantity("max current", "A", "Largest coil current."),
    "infeasible_time_s": Quantity("infeasible time", "s", "Time the law had no real value (its feasibility diagnostic < 0)."),
    "zeta_hat_final": Quantity("final zeta_hat", "kg", "zeta_hat_j at the end of the run (the fault-free value is M_j; with a fault, M_j/varpi_j)."),
    "min_sqrt_arg": Quantity("min sqrt argument", "A^2", "Smallest argument of eq (20)'s square root (< 0: infeasible for a while)."),
    "min_command": Quantity("min unclipped command", "A", "Smallest unclipped command of the passive law."),
    "min_feasibility_margin": Quantity("min feasibility margin", "law's unit", "The law's feasibility diagnostic's minimum, whatever the law calls it."),
    "assumption1_held": Quantity("Assumption 1 held", "-", "Whether |x_d''| <= g throughout (the paper's Assumption 1)."),
    "max_abs_xdd_d": Quantity("max |x_d''|", "m/s^2", "Largest |d^2 x_d/dt^2| of the reference: Assumption 1 asks it to be <= g (9.8 m/s^2); inf for a step command."),
    "max_abs_xdd": Quantity("max |x_d''|", "m/s^2", "Largest |d^2 x_d/dt^2| of the reference: Assumption 1 asks it to be <= g (9.8 m/s^2); inf for a step command."),
    "v_initial": Quantity("V initial", "m^2/s^2", "V of eq (23) at t = 0."),
    "v_final": Quantity("V final", "m^2/s^2", "V of eq (23) at the end."),
    "v_max_increase": Quantity("largest V rise", "m^2/s^2", "Largest rise of V inside a constant-fault segment (eq 25 says it never rises)."),
    "v_rise_resolution": Quantity("V rise resolution", "m^2/s^2", "What the integrator can resolve of a rise of V there."),
    "v_rise_time_s": Quantity("V rise time", "s", "When the largest rise of V happened."),
    "lifted_off": Quantity("lifted off", "-", "Whether each magnet left its skids."),
    "lifted": Quantity("lifted off", "-", "Whether the magnet left its skids."),
    # the integrator's account of the run (metrics["solver"])
    "steps": Quantity("accepted steps", "1", "Integration steps accepted."),
    "rejected_steps": Quantity("rejected steps", "1", "Integration steps rejected by the error test."),
    "rhs_evaluations": Quantity("rhs evaluations", "1", "Evaluations of the closed loop's vector field."),
    "jacobian_evaluations": Quantity("Jacobian evaluations", "1", "Jacobians computed for the stiff method (Rodas4)."),
    "stiff_steps": Quantity("stiff steps", "1", "Steps taken by the stiff method."),
    "method_switches": Quantity("method switches", "1", "Switches between the explicit and the stiff method."),
    "min_step_s": Quantity("smallest step", "s", "The smallest step accepted."),
    "error_controlled": Quantity("error-controlled", "-", "Whether every step passed the error test (False: fixed-step rk4)."),
    "recorded_rows": Quantity("recorded rows", "1", "Rows of signals recorded."),
}


def _split(name: str) -> tuple[str, str]:
    """('gap', '1') for 'gap1', ('tail_error_m', '_1') for 'tail_error_m_1', (name, '') otherwise."""
    m = re.fullmatch(r"(.+?)(_?[12])", name)
    if m and (m.group(1) in SIGNALS or m.group(1) in METRICS or m.group(1) in LAW_QUANTITIES):
        return m.group(1), m.group(2)
    return name, ""


_SIDE = {"1": "left", "2": "right", "_1": "left", "_2": "right"}


def signal(name: str) -> Quantity:
    """The quantity of a recorded signal (``gap1``, ``zeta_hat2``, ``t``); a law's name this
    vocabulary does not know gets its name as label and unit '?'."""
    base, side = _split(name)
    q = SIGNALS.get(base) or LAW_QUANTITIES.get(base)
    if q is None:
        return Quantity(name, "?", "A law's own state or diagnostic (see the law's documentation).")
    return Quantity(f"{_SIDE[side]} {q.label}" if side else q.label, q.unit, q.meaning)


def metric(name: str) -> Quantity:
    """The quantity of a metric, flat (``tail_error_m_1``) or per-magnet (``tail_error_m``);
    a law's metric this vocabulary does not know gets its name as label and unit '?'."""
    base, side = _split(name)
    q = METRICS.get(base)
    if q is None and base.endswith("_final") and base[:-6] in LAW_QUANTITIES:
        lq = LAW_QUANTITIES[base[:-6]]
        q = Quantity(f"final {lq.label}", lq.unit, f"{lq.meaning} At the end of the run.")
    if q is None and base.startswith("min_") and base[4:] in LAW_QUANTITIES:
        lq = LAW_QUANTITIES[base[4:]]
        q = Quantity(f"min {lq.label}", lq.unit, f"{lq.meaning} Its minimum over the run.")
    if q is None:
        return Quantity(name, "?", "A metric of a law's own (see the law's documentation).")
    return Quantity(f"{q.label} ({_SIDE[side]})" if side else q.label, q.unit, q.meaning)


def label(name: str) -> str:
    """``label [unit]`` of a signal or metric name (a study's metric, a figure's axis)."""
    base, _ = _split(name)
    q = signal(name) if (base in SIGNALS or base in LAW_QUANTITIES) and base not in METRICS else metric(name)
    return q.axis() if q.unit != "?" else name


#: Settable parameters in words, for a figure's axis (the unit comes from the parameter itself,
#: :func:`maglev.params.settable_parameters`): the ones the built-in studies sweep, and a few more.
PARAMETER_WORDS = {
    "fault_left.degree": "left actuator effectiveness $\\varpi_1$", "fault_right.degree": "right actuator effectiveness $\\varpi_2$",
    "fault_left.time": "left fault time", "fault_right.time": "right fault time",
    "plant.m1": "left magnet mass $M_1$", "plant.m2": "right magnet mass $M_2$",
    "plant.load_mass": "hover frame and carriage $M_h + M_c$", "plant.load_step": "load step $\\Delta M_c$",
    "plant.load_step_time": "load-step time", "plant.ks": "spring stiffness $K_s$",
    "gains.k": "reaching gain k", "gains.c": "sliding slope c", "gains.lam": "adaptation gain $\\lambda$",
    "gains.adaptation": "update law", "limits.i_max": "current limit $i_{max}$",
    "initial.gap1": "initial left gap", "initial.gap2": "initial right gap",
    "reference.kind": "reference", "reference.liftoff_duration": "lift-off duration",
    "sensor.noise_std": "gap-sensor noise (std)", "sensor.velocity": "velocity from",
    "solver.t_end": "horizon", "track.roughness": "track irregularity $A_v$", "track.speed": "train speed",
    "control.rate_hz": "control sample rate", "control.delay_steps": "command delay", "model.target": "regulated quantity",
}


def parameter_label(name: str) -> str:
    """A settable parameter's axis label: words, unit, and the dotted name a spec or ``--set``
    uses, e.g. ``left magnet mass $M_1$ [kg] (plant.m1)``; the name with its unit when the
    vocabulary has no words for it."""
    unit = next((r["unit"] for r in settable_parameters() if r["name"] == name), "")
    tail = f" [{unit}]" if unit and unit not in ("1", "-") else ""
    words = PARAMETER_WORDS.get(name)
    return f"{words}{tail} ({name})" if words else f"{name}{tail}"


def describe(names) -> str:
    """A table, one line per name: ``name  [unit]  label: meaning`` (for help() and the docs)."""
    rows = []
    for n in names:
        base, _ = _split(n)
        q = signal(n) if (base in SIGNALS or base in LAW_QUANTITIES) else metric(n)
        rows.append(f"{n:30s} [{q.unit}] {q.label}: {q.meaning}")
    return "\n".join(rows)
