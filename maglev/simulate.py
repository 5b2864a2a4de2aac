"""From a :class:`~maglev.params.Scenario` to the compiled kernel and back.

:func:`pack` turns scenarios into kernel parameter records (choosing the RK4 step from the
fastest closed-loop rate, and refusing a user step too large for it); :func:`simulate` runs one
trajectory with signals; :func:`simulate_batch` runs many, metrics only, in parallel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Sequence

import numpy as np

from . import kernel as K
from .params import ParameterError, Scenario

__all__ = ["SimulationResult", "pack", "simulate", "simulate_batch", "fastest_rate",
           "metrics_from_record", "holding_current_a", "RK4_STABLE"]

# RK4's stability interval on the negative real axis is about 2.785; refuse steps beyond
# 2.5 / (fastest rate), keeping a margin for complex eigenvalues.
RK4_STABLE = 2.5

_FAULT_KINDS = {"none": K.FAULT_NONE, "abrupt": K.FAULT_ABRUPT, "ramp": K.FAULT_RAMP,
                "intermittent": K.FAULT_INTERMITTENT}
_REF_KINDS = {"liftoff": K.REF_LIFTOFF, "step": K.REF_STEP, "sine": K.REF_SINE}


def holding_current_a(gap: float, mass: float, load_mass: float, kappa: float, g: float) -> float:
    """Current that holds a magnet at ``gap``: kappa (i/gap)^2 = (M_j + (M_h + M_c)/2) g."""
    return gap * math.sqrt((mass + 0.5 * load_mass) * g / kappa)


# Lightly damped modes accumulate RK4 phase error over many cycles, decaying ones do not:
# an oscillatory mode with damping ratio below this counts with OSCILLATORY_WEIGHT x its rate.
OSCILLATORY_DAMPING = 0.7
OSCILLATORY_WEIGHT = 2.0


def _mode_rate(eigs) -> float:
    worst = 0.0
    for lam in np.atleast_1d(eigs):
        mag = abs(lam)
        damping = -lam.real / mag if mag > 0 else 1.0
        worst = max(worst, mag * (OSCILLATORY_WEIGHT if damping < OSCILLATORY_DAMPING else 1.0))
    return worst


def fastest_rate(sc: Scenario) -> float:
    """The fastest rate [rad/s] of the closed loop, from which the RK4 step is chosen.

    Adaptive law: the sliding-surface and reaching rates c and k, and the adaptation loop's
    frequency sqrt(lambda phi) gamma_eq (linearising eqs 20-21 about equilibrium). Passive law:
    the poles of its linearisation at the target (symmetric and antisymmetric modes). Always:
    the spring mode sqrt(K_s / M), which the adaptive law cancels only with exact nominal values.
    Full model: the current loop and the hover-frame mode sqrt(2 K_s / M_h). Lightly damped
    modes count double (see OSCILLATORY_WEIGHT).
    """
    pl = sc.plant
    m_min = min(pl.m1, pl.m2)
    gamma_eq = pl.g * (1.0 + pl.load_mass / (2.0 * m_min))
    rates = [OSCILLATORY_WEIGHT * math.sqrt(pl.ks / m_min)]
    if sc.controller == "adaptive":
        zeta0 = sc.gains.zeta_hat0 or min(sc.nominal_value("m1"), sc.nominal_value("m2"))
        rates += [sc.gains.c, sc.gains.k,
                  math.sqrt(sc.gains.lam / m_min) * gamma_eq * max(1.0, math.sqrt(zeta0 / m_min))]
    else:
        rates.append(_passive_rate(sc))
    if sc.model.plant == "full":
        rates.append(OSCILLATORY_WEIGHT * math.sqrt(2.0 * pl.ks / sc.full.hover_mass))
        if sc.full.current_loop == "pi":
            rates.append(sc.full.loop_bandwidth)
    return max(rates)


def _passive_rate(sc: Scenario) -> float:
    """Poles of the passive loop linearised at the target, per magnet: the symmetric mode
    (e1 = e2) and the antisymmetric one (e1 = -e2, where the springs add K_s)."""
    pl, ps = sc.plant, sc.passive
    worst = 0.0
    d0 = sc.reference.target
    for m, kap in ((pl.m1, pl.kappa1), (pl.m2, pl.kappa2)):
        i0 = holding_current_a(d0, m, pl.load_mass, kap, pl.g)
        ki = 2.0 * kap * i0 / d0 ** 2          # dF/di [N/A]
        kz = 2.0 * kap * i0 ** 2 / d0 ** 3      # -dF/d(delta) [N/m]
        for kp, kd, spring in ((ps.kp + ps.kp_cross, ps.kd + ps.kd_cross, 0.0),
                               (ps.kp - ps.kp_cross, ps.kd - ps.kd_cross, pl.ks)):
            worst = max(worst, _mode_rate(np.roots([m, ki * kd, ki * kp - kz + spring])))
    return worst


def _step(sc: Scenario) -> tuple[float, int, int]:
    """(dt, n_steps, controller substeps): a step that divides the horizon and the sample period."""
    rate = fastest_rate(sc)
    t_end = sc.solver.t_end
    if sc.solver.dt is not None:
        if sc.solver.dt * rate > RK4_STABLE:
            raise ParameterError(
                "solver.dt", f"must be <= {RK4_STABLE / rate:.3g} s for the fastest closed-loop rate "
                f"{rate:.4g} rad/s (RK4 stability), got {sc.solver.dt:g}")
        dt_max = sc.solver.dt
    else:
        dt_max = sc.solver.courant / rate
    if sc.control.rate_hz > 0:
        ts = 1.0 / sc.control.rate_hz
        sub = max(1, math.ceil(ts / dt_max - 1e-9))
        dt = ts / sub
        n_steps = int(round(t_end / dt))
        if n_steps < 1:
            raise ParameterError("control.rate_hz", f"the sample period exceeds solver.t_end = {t_end:g} s")
        return dt, n_steps, sub
    n_steps = max(1, math.ceil(t_end / dt_max - 1e-9))
    return t_end / n_steps, n_steps, 0


def pack(scenarios: Sequence[Scenario] | Scenario) -> np.ndarray:
    """Kernel parameter records (:data:`kernel.PARAM_DTYPE`) for one or many scenarios."""
    if isinstance(scenarios, Scenario):
        scenarios = [scenarios]
    out = np.zeros(len(scenarios), dtype=K.PARAM_DTYPE)
    for i, sc in enumerate(scenarios):
        _pack_one(sc, out[i])
    return out


def _pack_one(sc: Scenario, r) -> None:
    pl, nv = sc.plant, sc.nominal_value
    r["m1"], r["m2"], r["load"], r["ks"] = pl.m1, pl.m2, pl.load_mass, pl.ks
    r["kap1"], r["kap2"], r["g"], r["rest_gap"] = pl.kappa1, pl.kappa2, pl.g, pl.rest_gap
    for name, key in (("m1", "nm1"), ("m2", "nm2"), ("load_mass", "nload"), ("ks", "nks"),
                      ("kappa1", "nkap1"), ("kappa2", "nkap2"), ("g", "ng")):
        r[key] = nv(name)
    gn = sc.gains
    r["controller"] = K.CTRL_ADAPTIVE if sc.controller == "adaptive" else K.CTRL_PASSIVE
    r["k"], r["c"], r["lam"] = gn.k, gn.c, gn.lam
    r["zh01"] = nv("m1") if gn.zeta_hat0 is None else gn.zeta_hat0
    r["zh02"] = nv("m2") if gn.zeta_hat0 is None else gn.zeta_hat0
    r["projection"] = 1 if gn.adaptation == "projection" else 0
    r["zeta_min"], r["zeta_max"] = gn.zeta_min, gn.zeta_max
    ps = sc.passive
    r["kp"], r["kd"], r["kpx"], r["kdx"] = ps.kp, ps.kd, ps.kp_cross, ps.kd_cross
    g1, g2 = sc.initial_gaps
    r["z01"], r["z02"] = g1, g2
    r["v01"], r["v02"] = sc.initial.velocity1, sc.initial.velocity2
    ref = sc.reference
    r["ref_kind"] = _REF_KINDS[ref.kind]
    # One reference serves both magnets (eq 16); it starts from their mean initial gap.
    r["x_start"] = 0.5 * (g1 + g2)
    r["target"], r["t_cmd"], r["t_lift"] = ref.target, ref.t_command, ref.liftoff_duration
    r["amp"], r["omega"] = ref.amplitude, ref.omega
    for j, f in ((1, sc.fault_left), (2, sc.fault_right)):
        r[f"fk{j}"] = _FAULT_KINDS[f.kind]
        r[f"fd{j}"], r[f"ft{j}"], r[f"fdur{j}"] = f.degree, f.time, f.duration
        r[f"fper{j}"], r[f"fduty{j}"], r[f"fstuck{j}"] = f.period, f.duty, f.stuck
    t_fault = sc.first_fault_time
    r["t_fault"] = math.inf if t_fault is None else t_fault
    md = sc.model
    r["full_model"] = 1 if md.plant == "full" else 0
    r["fault_current"] = 1 if md.fault_channel == "current" else 0
    r["target_gap"] = 1 if md.target == "gap" else 0
    fm = sc.full
    r["mh"], r["damp"], r["res"] = fm.hover_mass, fm.damping, fm.resistance
    r["ideal_loop"] = 1 if fm.current_loop == "ideal" else 0
    r["wbw"] = fm.loop_bandwidth
    r["i_max"], r["u_max"] = sc.limits.i_max, sc.limits.u_max
    dt, n_steps, sub = _step(sc)
    r["dt"], r["n_steps"], r["sub"] = dt, n_steps, sub
    r["delay"] = sc.control.delay_steps
    sn = sc.sensor
    r["noise"], r["quant"] = sn.noise_std, sn.quantization
    r["vel_deriv"] = 1 if sn.velocity == "derivative" else 0
    ts = sub * dt if sub else 0.0
    r["alpha_v"] = math.exp(-2.0 * math.pi * sn.derivative_cutoff_hz * ts) if sub else 0.0
    tr = sc.track
    r["track_on"] = 1 if (tr.roughness > 0 or tr.joint_height != 0) else 0
    r["t_track"], r["track_ramp"] = tr.t_start, tr.ramp
    r["speed"], r["rough"], r["nh"] = tr.speed, tr.roughness, tr.harmonics
    r["w_lo"], r["w_hi"] = 2 * math.pi / tr.wavelength_max, 2 * math.pi / tr.wavelength_min
    r["spacing"], r["jh"], r["js"], r["jl"] = tr.magnet_spacing, tr.joint_height, tr.joint_spacing, tr.joint_length
    so = sc.solver
    r["rec_every"] = max(1, int(round(so.record_dt / dt)))
    r["min_gap"], r["band"] = so.min_gap, so.band
    lowest_ref = ref.target - (ref.amplitude if ref.kind == "sine" else 0.0)
    r["lift_gap"] = pl.rest_gap - min(so.liftoff_margin, 0.5 * (pl.rest_gap - lowest_ref))
    r["tail_start"] = max(0.0, so.t_end - so.tail_window)
    r["seed"] = np.uint64(sc.seed)
    # Per-magnet constants, computed once here instead of at every stage.
    for j, m, kap in ((1, pl.m1, pl.kappa1), (2, pl.m2, pl.kappa2)):
        r[f"g_eq{j}"] = pl.g * (1.0 + pl.load_mass / (2.0 * m))
        r[f"ks_half{j}"] = pl.ks / (2.0 * m)
        r[f"inv_m{j}"] = 1.0 / m
    for j in (1, 2):
        m, kap, load, g = nv(f"m{j}"), nv(f"kappa{j}"), nv("load_mass"), nv("g")
        r[f"ng_eq{j}"] = g * (1.0 + load / (2.0 * m))
        r[f"nks_half{j}"] = nv("ks") / (2.0 * m)
        r[f"ninv_kap{j}"] = 1.0 / kap
        r[f"n_ihold{j}"] = holding_current_a(1.0, m, load, kap, g)


def metrics_from_record(m, sc: Scenario) -> dict[str, Any]:
    """The kernel's metric record as the JSON-shaped dict ``maglev-ftc simulate --json`` prints."""
    def val(x):
        x = float(x)
        return None if math.isnan(x) else x

    magnets = []
    for j, side in ((1, "left"), (2, "right")):
        magnets.append({
            "side": side,
            "peak_error_pct_after_fault": val(m[f"peak_error_pct_after_fault_{j}"]),
            "final_error_m": val(m[f"final_error_m_{j}"]),
            "tail_error_m": val(m[f"tail_error_m_{j}"]),
            "min_gap_m": val(m[f"min_gap_m_{j}"]),
            "max_gap_m": val(m[f"max_gap_m_{j}"]),
            "reach_time_s": val(m[f"reach_time_s_{j}"]),
            "settling_time_s": val(m[f"settling_time_s_{j}"]),
            "settling_time_after_fault_s": val(m[f"settling_time_after_fault_s_{j}"]),
            "overshoot_pct": val(m[f"overshoot_pct_{j}"]),
            "max_current_a": val(m[f"max_current_a_{j}"]),
            "zeta_hat_final": val(m[f"zeta_hat_final_{j}"]),
            "infeasible_steps": int(m[f"infeasible_steps_{j}"]),
            "min_sqrt_arg_a2": val(m[f"min_sqrt_arg_{j}"]),
        })
    status = K.STATUS_NAMES[int(m["status"])]
    g = sc.plant.g
    return {
        "status": status,
        "t_end_s": val(m["t_event"]),
        "lifted_off": [bool(m["lifted_1"]), bool(m["lifted_2"])],
        "magnets": magnets,
        "assumption1_held": bool(sc.reference.kind != "step" and float(m["max_abs_xdd"]) <= g),
        "max_abs_xdd_d": val(m["max_abs_xdd"]) if sc.reference.kind != "step" else None,
        "v_initial": val(m["v_initial"]),
        "v_final": val(m["v_final"]),
        "v_max_increase": val(m["v_max_increase"]),
        "steps": int(m["steps"]),
    }


@dataclass
class SimulationResult:
    """One simulated trajectory: status, metrics, decimated signals and the parameters used."""

    scenario: Scenario
    status: str
    metrics: dict[str, Any]
    signals: dict[str, np.ndarray] = field(repr=False)
    dt: float = 0.0

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def params(self) -> dict[str, Any]:
        d = self.scenario.to_dict()
        d["solver.dt_used"] = self.dt
        return d


def simulate(sc: Scenario, record: bool = True) -> SimulationResult:
    """Simulate one scenario; with ``record`` also return the decimated signals."""
    p = pack(sc)
    n_rec = int(p["n_steps"][0] // p["rec_every"][0]) + 1 if record else 0
    rec = np.full((n_rec, K.NSIG), np.nan)
    out = np.zeros(1, dtype=K.METRIC_DTYPE)
    rows = K.run_single(p, rec, out)
    signals = {name: rec[:rows, i].copy() for i, name in enumerate(K.SIGNALS)}
    metrics = metrics_from_record(out[0], sc)
    return SimulationResult(sc, metrics["status"], metrics, signals, float(p["dt"][0]))


def simulate_batch(scenarios: Iterable[Scenario] | np.ndarray, n_threads: int | None = None) -> np.ndarray:
    """Metrics of many trajectories (a :data:`kernel.METRIC_DTYPE` array), in parallel threads.

    ``scenarios`` may be Scenario objects or an already packed parameter array.
    """
    import numba

    params = scenarios if isinstance(scenarios, np.ndarray) else pack(list(scenarios))
    out = np.zeros(len(params), dtype=K.METRIC_DTYPE)
    if len(params) == 0:
        return out
    previous = numba.get_num_threads()
    if n_threads is not None:
        numba.set_num_threads(max(1, min(n_threads, numba.config.NUMBA_NUM_THREADS)))
    try:
        K.run_batch(params, out)
    finally:
        numba.set_num_threads(previous)
    return out
