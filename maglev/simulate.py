"""From a :class:`~maglev.params.Scenario` to the compiled kernel and back.

:func:`pack` turns a scenario into the kernel's two parameter records (the closed loop's and the
law's); :func:`simulate` runs one trajectory with its signals; :func:`simulate_batch` runs many,
metrics only, in parallel threads, and returns one flat metric dict per scenario (a scenario the
core refuses is recorded as ``{"status": "error", "error": message}``, the others run on).
"""

from __future__ import annotations

import functools
import math
import operator
import os
import re
import threading
from dataclasses import dataclass
from typing import Any, Iterable, Sequence

import numpy as np

from . import integrate as I
from . import lawfiles
from . import layout as L
from . import registry
from .errors import ParameterError
from .kernelgen import kernel_for
from .laws.passive import holding_current_a
from .monitor import MonitorSet, no_monitor_fields, pack_fields
from .params import Scenario
from .vocabulary import signal

__all__ = ["SimulationResult", "Packed", "pack", "simulate", "simulate_batch", "fastest_rate",
           "holding_current_a", "RK4_STABLE", "metric_names", "signal_names", "nested_metrics",
           "STATUS_NAMES", "ERROR_STATUS", "kernel", "MAX_RECORD_BYTES", "flat_metrics", "error_metrics",
           "result_fields", "EXTRA_FIELDS"]

STATUS_NAMES = L.STATUS_NAMES
ERROR_STATUS = "error"

# RK4's stability interval on the negative real axis is about 2.785; refuse steps beyond
# 2.5 / (fastest rate), keeping a margin for complex eigenvalues.
RK4_STABLE = 2.5

#: The largest recording :func:`simulate` allocates (solver.record_dt decimates).
MAX_RECORD_BYTES = 1 << 30

_FAULT_KINDS = {"none": 0, "abrupt": 1, "ramp": 2, "intermittent": 3}
_REF_KINDS = {"liftoff": 0, "step": 1, "sine": 2}
_METHODS = {name: i for i, name in enumerate(I.METHODS)}


def metric_names(law: registry.Law) -> list[str]:
    """The kernel's metric vector, in order: the run's, each magnet's, the law's."""
    return list(_layout(law).metrics)


#: Keys of the flat metric dict beyond the kernel's metric vector (see :func:`flat_metrics`).
EXTRA_FIELDS = ("assumption1_held", "max_abs_xdd", "method", "rtol", "controller",
                "min_feasibility_margin_1", "min_feasibility_margin_2")


def result_fields(law: registry.Law) -> list[str]:
    """Every key of the flat metric dict of a run with ``law``, in order."""
    return metric_names(law) + list(EXTRA_FIELDS)


def signal_names(law: registry.Law) -> list[str]:
    return list(_layout(law).signals)


_KERNELS: dict[tuple, Any] = {}


def kernel(sc: Scenario):
    """The compiled kernel module of a scenario's (plant, law)."""
    key = (sc.model.plant, sc.controller)
    k = _KERNELS.get(key)
    if k is None:
        law = sc.law
        k = _KERNELS[key] = _compiled(law, lambda: kernel_for(registry.get_plant(sc.model.plant), law))
    return k


def _run(kern, law: registry.Law, *args) -> int:
    """``kern.run(*args)``."""
    return kern.run(*args)


def _compiled(law: registry.Law, make):
    """``make()``, numba's compilation errors (a law whose compiled functions do not fit the
    interface) as a one-line ParameterError naming the law."""
    try:
        return make()
    except Exception as err:  # noqa: BLE001 - only numba's own errors are translated
        from numba.core.errors import NumbaError

        if not isinstance(err, NumbaError):
            raise
        first = _numba_reason(str(err)) or type(err).__name__
        raise ParameterError(
            "controller", f"law {law.name!r} ({law.origin}): its compiled functions do not fit the kernel's interface "
            f"control(t, meas, ref, lp, xs, dxs, out) (see maglev.registry): {first[:240]}") from None


def _numba_reason(text: str) -> str:
    """numba's reason for refusing a law, on one line: its colours, its record and array types
    spelt out in full, and its 'During:' trail removed."""
    text = re.sub(r"\x1b\[[0-9;]*m", "", text)
    text = re.sub(r"Record\(\[.*?\], \d+, (?:True|False)\)", "<law record>", text, flags=re.S)
    text = re.sub(r"Array\((\w+), (\d), '[CAF]', (?:True|False), aligned=(?:True|False)\)", r"\1[\2d]", text)
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    return next((ln for ln in lines if not ln.startswith(("Failed in", "During:", "File", "<source"))), "")


def _two_magnets_states(value) -> list[float]:
    """A law's ``initial_states(sc)``: (states of magnet 1, states of magnet 2), as one list."""
    first, second = value
    return [float(x) for x in first] + [float(x) for x in second]


def fastest_rate(sc: Scenario) -> float:
    """The fastest rate [rad/s] of the closed loop, from which the RK4 step is chosen: the
    law's (c, k and the adaptation loop for the paper's law; the poles of its linearisation for
    the passive one) and the plant's (the spring and hover-frame modes, the current loop).
    Lightly damped modes count double."""
    law = sc.law
    plant = registry.get_plant(sc.model.plant)
    rates = list(plant.rate(sc)) if plant.rate else []
    if law.rate is not None:
        rates += lawfiles.call_hook(law, "rate", sc, use=lambda value: [float(r) for r in value])
    rates = [r for r in rates if math.isfinite(r)]
    return max(rates) if rates else 1.0


def _rk4_step(sc: Scenario) -> float:
    rate = fastest_rate(sc)
    so = sc.solver
    if so.dt is not None:
        if so.dt * rate > RK4_STABLE:
            raise ParameterError(
                "solver.dt", f"must be <= {RK4_STABLE / rate:.3g} s for the fastest closed-loop rate "
                f"{rate:.4g} rad/s (RK4 stability), got {so.dt:g}")
        return so.dt
    dt = so.courant / rate
    if so.t_end / dt > so.max_steps:
        raise ParameterError("solver.method", f"rk4 needs {so.t_end / dt:.3g} steps of {dt:.3g} s over "
                             f"the horizon, more than solver.max_steps = {so.max_steps}; use "
                             f"solver.method=auto")
    return dt


@dataclass(frozen=True)
class Packed:
    """The kernel's inputs for a group of scenarios that share a (plant, law)."""

    plant: registry.PlantModel
    law: registry.Law
    P: np.ndarray
    L: np.ndarray

    def __len__(self) -> int:
        return len(self.P)

    @functools.cached_property
    def L_bytes(self) -> np.ndarray:
        """The law's records as the kernel takes them (one row of bytes per trajectory)."""
        rec = np.ascontiguousarray(self.L)
        return rec.view(np.uint8).reshape(len(rec), rec.dtype.itemsize)


def _core_values(sc: Scenario, law: registry.Law, plant: registry.PlantModel) -> dict[str, Any]:
    """The closed loop's parameter record of one scenario, field by field."""
    pl = sc.plant
    v: dict[str, Any] = {
        "m1": pl.m1, "m2": pl.m2, "load": pl.load_mass, "ks": pl.ks, "kap1": pl.kappa1,
        "kap2": pl.kappa2, "g": pl.g, "rest_gap": pl.rest_gap}
    for j, m in ((1, pl.m1), (2, pl.m2)):
        v[f"g_eq{j}"] = pl.g * (1.0 + pl.load_mass / (2.0 * m))
        v[f"ks_half{j}"] = pl.ks / (2.0 * m)
        v[f"inv_m{j}"] = 1.0 / m
        v[f"dg_eq{j}"] = pl.g * pl.load_step / (2.0 * m)
    v["dload"] = pl.load_step
    v["t_load"] = pl.load_step_time if pl.load_step != 0.0 else math.inf
    g1, g2 = sc.initial_gaps
    v["z01"], v["z02"] = g1, g2
    v["v01"], v["v02"] = sc.initial.velocity1, sc.initial.velocity2
    xs0 = np.zeros(2 * registry.NLAW_STATES_MAX)
    if law.states:
        vals = lawfiles.call_hook(law, "initial_states", sc, use=_two_magnets_states)
        xs0[: len(vals)] = vals
    v["xs0"] = xs0
    ref = sc.reference
    v["ref_kind"] = _REF_KINDS[ref.kind]
    # One reference serves both magnets (eq 16); it starts from their mean initial gap.
    v["x_start"] = 0.5 * (g1 + g2)
    v["target"], v["t_cmd"], v["t_lift"] = ref.target, ref.t_command, ref.liftoff_duration
    v["amp"], v["omega"] = ref.amplitude, ref.omega
    for j, f in ((1, sc.fault_left), (2, sc.fault_right)):
        v[f"fk{j}"] = _FAULT_KINDS[f.kind]
        v[f"fd{j}"], v[f"ft{j}"], v[f"fdur{j}"] = f.degree, f.time, f.duration
        v[f"fper{j}"], v[f"fduty{j}"], v[f"fstuck{j}"] = f.period, f.duty, f.stuck
    t_fault = sc.first_fault_time
    v["t_fault"] = math.inf if t_fault is None else t_fault
    md = sc.model
    v["fault_current"] = 1 if md.fault_channel == "current" else 0
    v["target_gap"] = 1 if md.target == "gap" else 0
    fm = sc.full
    v["mh"], v["damp"], v["res"] = fm.hover_mass, fm.damping, fm.resistance
    v["ideal_loop"] = 1 if fm.current_loop == "ideal" else 0
    v["wbw"] = fm.loop_bandwidth
    v["i_max"], v["u_max"] = sc.limits.i_max, sc.limits.u_max
    ts = 1.0 / sc.control.rate_hz if sc.control.rate_hz > 0 else 0.0
    v["ts"], v["delay"] = ts, sc.control.delay_steps
    sn = sc.sensor
    v["noise"], v["quant"] = sn.noise_std, sn.quantization
    v["vel_deriv"] = 1 if sn.velocity == "derivative" else 0
    v["alpha_v"] = math.exp(-2.0 * math.pi * sn.derivative_cutoff_hz * ts) if ts else 0.0
    tr = sc.track
    v["track_on"] = 1 if (tr.roughness > 0 or tr.joint_height != 0) else 0
    v["t_track"], v["track_ramp"] = tr.t_start, tr.ramp
    v["speed"], v["rough"], v["nh"] = tr.speed, tr.roughness, tr.harmonics
    v["w_lo"], v["w_hi"] = 2 * math.pi / tr.wavelength_max, 2 * math.pi / tr.wavelength_min
    v["spacing"], v["jh"], v["js"], v["jl"] = tr.magnet_spacing, tr.joint_height, tr.joint_spacing, tr.joint_length
    v["seed"] = np.uint64(sc.seed)
    so = sc.solver
    v["method"] = _METHODS[so.method]
    v["rtol"] = so.rtol
    classes = list(plant.state_classes) + list(law.state_classes) * 2
    if len(classes) > I.NMAX:
        raise ParameterError("controller", f"law {law.name!r}: {len(classes)} states, at most {I.NMAX}")
    atol = np.zeros(I.NMAX)
    atol[: len(classes)] = [getattr(sc.atol, cl) for cl in classes]
    v["atol"] = atol
    v["max_steps"] = so.max_steps
    v["max_wall"] = so.max_wall_s
    v["dt"] = _rk4_step(sc) if so.method == "rk4" else 0.0
    v["t_end"] = so.t_end
    v["observe_dt"], v["record_dt"] = so.observe_dt, so.record_dt
    v["min_gap"], v["band"] = so.min_gap, so.band
    lowest_ref = ref.target - (ref.amplitude if ref.kind == "sine" else 0.0)
    v["lift_gap"] = pl.rest_gap - min(so.liftoff_margin, 0.5 * (pl.rest_gap - lowest_ref))
    v["tail_start"] = max(0.0, so.t_end - so.tail_window)
    v["wants_lift"] = 1
    v["rate_floor"] = L.RATE_FLOOR_FACTOR * sc.atol.velocity
    v["n_plant"], v["n_law"] = plant.n_states, law.n_states
    v["n_diag"] = len(law.diagnostics)
    v["feas"] = law.diagnostics.index(law.feasibility) if law.feasibility else -1
    v["has_v"] = 1 if law.lyapunov is not None else 0
    v["integration_only"] = 0
    v.update(no_monitor_fields())
    return v


#: The closed loop's record as a tuple in PARAM_DTYPE's field order, from _core_values' dict.
_RECORD_TUPLE = operator.itemgetter(*L.PARAM_DTYPE.names)


def _records(sc: Scenario, law: registry.Law, plant: registry.PlantModel, law_dtype: np.dtype,
             monitors: MonitorSet | None = None) -> tuple[tuple, tuple]:
    """One scenario's rows of the two records (and its monitors' program), as tuples; the law's
    Python functions it calls run under one guard (:func:`maglev.lawfiles.hooks_guarded`)."""
    with lawfiles.hooks_guarded(law):
        v = _core_values(sc, law, plant)
        if monitors is not None:
            v.update(pack_fields(monitors.program(sc), law))
        return _RECORD_TUPLE(v), registry.law_values(law, sc, law_dtype)


def _arrays(rows: list[tuple[tuple, tuple]], law_dtype: np.dtype) -> tuple[np.ndarray, np.ndarray]:
    """The two record arrays from the rows of :func:`_records`."""
    return (np.array([r[0] for r in rows], dtype=L.PARAM_DTYPE),
            np.array([r[1] for r in rows], dtype=law_dtype))


#: Packed records of the scenarios run one at a time lately (a scenario is frozen, so its records
#: never change: a scenario simulated again, as a bench or a study of one case does, is packed
#: once). Keyed by identity, holding the scenario so that the identity stays its own.
_PACKED: dict[int, tuple[Scenario, Packed]] = {}
_PACKED_MAX = 256
_PACKED_LOCK = threading.Lock()


def _pack_one(sc: Scenario, monitors: MonitorSet | None) -> Packed:
    if monitors is not None:
        return pack(sc, monitors)
    hit = _PACKED.get(id(sc))
    if hit is not None and hit[0] is sc:
        return hit[1]
    pk = pack(sc)
    with _PACKED_LOCK:
        if len(_PACKED) >= _PACKED_MAX:
            _PACKED.pop(next(iter(_PACKED)))
        _PACKED[id(sc)] = (sc, pk)
    return pk


def pack(scenarios: Sequence[Scenario] | Scenario, monitors: MonitorSet | None = None) -> Packed:
    """The kernel's parameter records for scenarios that share a (plant, law) (with
    ``monitors``, each record carries their program)."""
    if isinstance(scenarios, Scenario):
        scenarios = [scenarios]
    if not scenarios:
        raise ValueError("pack needs at least one scenario")
    law = scenarios[0].law
    plant = registry.get_plant(scenarios[0].model.plant)
    law_dtype = registry.law_record_dtype(law)
    rows = []
    for sc in scenarios:
        if sc.law is not law or sc.model.plant != plant.name:
            raise ValueError("pack: every scenario of one call must share the plant and the law")
        rows.append(_records(sc, law, plant, law_dtype, monitors))
    return Packed(plant, law, *_arrays(rows, law_dtype))


# ---------------------------------------------------------------------------------------------
# Metrics as dicts
# ---------------------------------------------------------------------------------------------

_INT_METRICS = {"steps", "rejected_steps", "rhs_evaluations", "jacobian_evaluations", "stiff_steps",
                "method_switches", "recorded_rows"}
_BOOL_METRICS = {"lifted_1", "lifted_2", "error_controlled"}


@dataclass(frozen=True)
class _Layout:
    """What a law's kernel returns, worked out once per law: the metric vector's names, the
    conversion :func:`flat_metrics` applies to each, and the signal names."""

    metrics: tuple[str, ...]
    kinds: tuple[int, ...]  # _AS_FLOAT, _AS_INT, _AS_BOOL or _AS_STATUS, per metric
    signals: tuple[str, ...]


_AS_FLOAT, _AS_INT, _AS_BOOL, _AS_STATUS = range(4)
_LAYOUTS: dict[int, tuple[registry.Law, _Layout]] = {}


def _kind(name: str) -> int:
    if name == "status":
        return _AS_STATUS
    return _AS_INT if name in _INT_METRICS else _AS_BOOL if name in _BOOL_METRICS else _AS_FLOAT


def _layout(law: registry.Law) -> _Layout:
    hit = _LAYOUTS.get(id(law))
    if hit is not None and hit[0] is law:
        return hit[1]
    names = tuple(list(L.CORE_METRICS) + [f"{m}_{j}" for j in (1, 2) for m in L.MAGNET_METRICS]
                  + law.metric_names())
    lay = _Layout(names, tuple(_kind(n) for n in names), tuple(L.CORE_SIGNALS) + tuple(law.signal_names()))
    _LAYOUTS[id(law)] = (law, lay)
    return lay


def _assumption1(sc: Scenario) -> tuple[bool, float]:
    """Does the reference actually applied satisfy Assumption 1 (|x_d''| <= g), and its peak."""
    return _assumption1_of(sc.reference, 0.5 * sum(sc.initial_gaps), sc.plant.g)


@functools.lru_cache(maxsize=4096)  # a batch's scenarios mostly share their reference
def _assumption1_of(ref, x0: float, g: float) -> tuple[bool, float]:
    if ref.kind == "step":
        if ref.t_command == 0.0:
            return True, 0.0  # a constant target from t = 0: x_d' = x_d'' = 0 throughout
        return False, math.inf  # a jump in x_d
    T = ref.liftoff_duration
    if ref.kind == "liftoff":
        peak = 10.0 / math.sqrt(3.0) * abs(ref.target - x0) / T ** 2  # the quintic's peak |b''|
        return peak <= g, peak
    # the blended sine: sample the blend densely, then the sine's own peak
    tau = np.linspace(0.0, 1.0, 4001)
    t = ref.t_command + tau * T
    b = tau ** 3 * (10 - 15 * tau + 6 * tau ** 2)
    bd = 30 * tau ** 2 * (1 - tau) ** 2 / T
    bdd = 60 * tau * (1 - tau) * (1 - 2 * tau) / T ** 2
    r = ref.target + ref.amplitude * np.sin(ref.omega * t)
    rd = ref.amplitude * ref.omega * np.cos(ref.omega * t)
    rdd = -ref.amplitude * ref.omega ** 2 * np.sin(ref.omega * t)
    xdd = bdd * (r - x0) + 2 * bd * rd + b * rdd
    peak = max(float(np.max(np.abs(xdd))), ref.amplitude * ref.omega ** 2)
    return peak <= g, peak


def flat_metrics(row: np.ndarray, names: list[str], sc: Scenario) -> dict[str, Any]:
    """One kernel metric vector as a flat dict: status by name, counts as int, flags as bool,
    undefined values as NaN; plus Assumption 1 (a property of the reference alone)."""
    lay = _layout(sc.law)
    kinds = lay.kinds if tuple(names) == lay.metrics else [_kind(n) for n in names]
    out: dict[str, Any] = {}
    for name, kind, v in zip(names, kinds, np.asarray(row, dtype=np.float64).tolist()):
        if kind == _AS_FLOAT:
            out[name] = v
        elif kind == _AS_INT:
            out[name] = int(v)
        elif kind == _AS_BOOL:
            out[name] = bool(v)
        else:
            out[name] = STATUS_NAMES[int(v)]
    held, peak = _assumption1(sc)
    out["assumption1_held"] = held
    out["max_abs_xdd"] = peak
    out["method"] = sc.solver.method
    out["rtol"] = sc.solver.rtol if sc.solver.method != "rk4" else math.nan
    out["controller"] = sc.controller
    # The law's feasibility margin under one name whatever the law calls it (NaN: it has none).
    feas = sc.law.feasibility
    for j in (1, 2):
        out[f"min_feasibility_margin_{j}"] = out[f"min_{feas}_{j}"] if feas else math.nan
    return out


#: Times in the JSON output are rounded to 1 ns, the width to which the observer locates events
#: and crossings (``maglev.layout.LOCATE_TOL_S``): "15.000000000000002" says nothing "15.0" does not.
TIME_DECIMALS = 9
_TIME_METRICS = frozenset(("reach_time_s", "settling_time_s", "settling_time_after_fault_s", "infeasible_time_s"))


def nested_metrics(flat: dict[str, Any], sc: Scenario) -> dict[str, Any]:
    """The flat dict as ``maglev-ftc simulate --json`` prints it: per magnet, NaN as None."""
    def val(x):
        if isinstance(x, float) and math.isnan(x):
            return None
        return x

    def time(x):  # located to L.LOCATE_TOL_S: more digits than that are integration noise
        return None if math.isnan(x) else round(x, TIME_DECIMALS)

    def mag(m, j):
        x = flat[f"{m}_{j}"]
        return time(x) if m in _TIME_METRICS else val(x)

    law = sc.law
    magnets = []
    per_magnet = list(L.MAGNET_METRICS) + [n[:-2] for n in law.metric_names() if n.endswith("_1")]
    for j, side in ((1, "left"), (2, "right")):
        magnets.append({"side": side, **{m: mag(m, j) for m in per_magnet}})
    return {
        "status": flat["status"],
        "t_end_s": time(flat["t_event"]),
        "lifted_off": [flat["lifted_1"], flat["lifted_2"]],
        "magnets": magnets,
        "assumption1_held": flat["assumption1_held"],
        "max_abs_xdd_d": val(flat["max_abs_xdd"]) if math.isfinite(flat["max_abs_xdd"]) else None,
        "v_initial": val(flat["v_initial"]),
        "v_final": val(flat["v_final"]),
        "v_max_increase": val(flat["v_max_increase"]),
        "v_rise_resolution": val(flat["v_rise_resolution"]),
        "v_rise_time_s": time(flat["v_rise_time_s"]),
        "solver": {"method": flat["method"], "error_controlled": flat["error_controlled"],
                   "rtol": val(flat["rtol"]), "steps": flat["steps"],
                   "rejected_steps": flat["rejected_steps"], "rhs_evaluations": flat["rhs_evaluations"],
                   "jacobian_evaluations": flat["jacobian_evaluations"], "stiff_steps": flat["stiff_steps"],
                   "method_switches": flat["method_switches"], "min_step_s": val(flat["min_step_s"])},
    }


class SimulationResult:
    """One simulated trajectory: status, metrics (nested, JSON-shaped), the flat metric dict,
    decimated signals and the scenario.

    ``metrics`` is built from ``flat`` when first read (``metrics=None``): a run whose caller
    reads the flat dict only (a property test, a falsifier's objective) does not pay for it.

    Attributes:

    * ``status`` -- how the run ended: ``ok``, ``contact`` (a magnet hit the track), ``drop``
      (back onto its skids), ``no-liftoff``, ``diverged``, ``step-limit`` / ``wall-limit`` (a
      budget: undecided), ``law-nonfinite``; :data:`maglev.loop.STATUS_NAMES` lists them all.
    * ``signals`` -- {name: 1-D array} at the recorded points (``simulate(sc, record=True)``),
      SI units: ``t`` [s]; per magnet j = 1 (left), 2 (right): ``zj`` position [m] (positive
      downward), ``gapj`` air gap [m], ``vj`` velocity [m/s], ``i_cmdj`` commanded and
      ``i_actj`` coil current [A], ``forcej`` [N], ``varpij`` actuator effectiveness [1],
      ``z_gj`` track position [m]; ``x_d`` target [m], ``V`` Lyapunov function of eq (23)
      [m^2/s^2]; then the law's states and diagnostics (the paper's law: ``zeta_hatj`` [kg],
      ``sqrt_argj`` [A^2]). :meth:`units` gives the unit of each, :meth:`to_dataframe` a pandas
      table with the error e = x - x_d added, and :mod:`maglev.vocabulary` the label and meaning
      of every signal and metric.
    * ``metrics`` -- what ``maglev-ftc simulate --json`` prints; ``flat`` -- the same as one
      flat dict (per-magnet names end in ``_1``/``_2``). ``max_abs_xdd_d`` is max |x_d''| of
      the reference [m/s^2], which Assumption 1 bounds by g.
    * ``scenario`` -- the :class:`~maglev.params.Scenario` that was run.
    """

    def __init__(self, scenario: Scenario, status: str, metrics: dict[str, Any] | None,
                 signals: dict[str, np.ndarray], flat: dict[str, Any] | None = None,
                 law_failure: str | None = None):
        self.scenario = scenario
        self.status = status
        self._metrics = metrics
        self.signals = signals
        self.flat = {} if flat is None else flat
        #: With the statuses law-error and law-nonfinite: what the law did, where and when.
        self.law_failure = law_failure

    @property
    def metrics(self) -> dict[str, Any]:
        if self._metrics is None:
            self._metrics = nested_metrics(self.flat, self.scenario)
        return self._metrics

    def __repr__(self) -> str:
        return f"SimulationResult(scenario={self.scenario!r}, status={self.status!r}, metrics={self.metrics!r})"

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def error_controlled(self) -> bool:
        return bool(self.flat.get("error_controlled"))

    def params(self) -> dict[str, Any]:
        return self.scenario.to_dict()

    def units(self) -> dict[str, str]:
        """{signal name: SI unit} of :attr:`signals` (maglev.vocabulary; '' dimensionless)."""
        return {name: signal(name).unit for name in self.signals}

    def columns(self) -> dict[str, np.ndarray]:
        """The recorded signals plus the errors ``e1``, ``e2`` = x_j - x_d [m] (eq 16; x_j the
        regulated variable of ``model.target``: the position z_j, or the gap): what
        :meth:`to_dataframe` and ``trajectory.csv`` hold. ValueError for a run simulated with
        ``record=False``."""
        if not self.signals or len(self.signals.get("t", ())) == 0:
            raise ValueError("this result holds no signals: simulate(sc, record=True) records them")
        cols = dict(self.signals)
        x = "z" if self.scenario.model.target == "position" else "gap"
        for j in (1, 2):
            cols[f"e{j}"] = cols[f"{x}{j}"] - cols["x_d"]
        return cols

    def to_dataframe(self):
        """:meth:`columns` as a :class:`pandas.DataFrame` indexed by time ``t`` [s], with the
        units in ``df.attrs["units"]`` ({column: unit}). pandas is not a dependency of maglev-ftc
        (``pip install pandas``); ``pd.DataFrame(res.signals)`` is the same table without the
        error columns."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("to_dataframe() needs pandas (pip install pandas); res.columns() is the same "
                              "table as a dict of numpy arrays, res.units() its units") from None
        cols = self.columns()
        df = pd.DataFrame(cols).set_index("t")
        df.attrs["units"] = {**self.units(), "e1": "m", "e2": "m"}
        return df


def _record_rows(sc: Scenario, nsig: int) -> int:
    rows = int(sc.solver.t_end / sc.solver.record_dt) + 3
    need = rows * nsig * 8
    if need > MAX_RECORD_BYTES:
        raise ParameterError(
            "solver.record_dt", f"recording {sc.solver.t_end:g} s every {sc.solver.record_dt:g} s needs "
            f"{need / 2**30:.1f} GiB (limit {MAX_RECORD_BYTES / 2**30:.0f} GiB): set solver.record_dt >= "
            f"{sc.solver.t_end * nsig * 8 / MAX_RECORD_BYTES:.3g} s, or shorten solver.t_end")
    return rows


_NO_SAMPLES = np.empty(0)
_NO_SAMPLES.flags.writeable = False

#: A recorded run's buffer is kept per thread and reused by that thread's next recorded run, up
#: to this size. A fresh buffer of a few MB each call is memory that glibc hands back to the
#: system at every free and maps again, page by page, at the next run: the bench's Experiment 1
#: case 2 at rtol 1e-7 (15 001 rows of 23 signals) took 1 316 minor page faults per call, none
#: with glibc's mmap and trim thresholds raised. What a run returns is a copy of the rows it
#: wrote, never the buffer.
RECORD_BUFFER_KEEP_BYTES = 64 << 20
_RECORD_BUFFER = threading.local()


def _record_buffer(rows: int, nsig: int) -> np.ndarray:
    """A (rows, nsig) array of NaN for the kernel to record into: this thread's kept buffer when
    it is large enough and the record is at most RECORD_BUFFER_KEEP_BYTES, else a new one."""
    size = rows * nsig
    if size == 0 or 8 * size > RECORD_BUFFER_KEEP_BYTES:
        return np.full((rows, nsig), np.nan)
    buf = getattr(_RECORD_BUFFER, "buf", None)
    if buf is None or buf.size < size:
        buf = _RECORD_BUFFER.buf = np.empty(size)
    rec = buf[:size].reshape(rows, nsig)
    rec.fill(np.nan)
    return rec


def simulate(sc: Scenario, record: bool = True, monitors: MonitorSet | None = None) -> SimulationResult:
    """Simulate one scenario; with ``record`` also return the decimated signals; with
    ``monitors`` (:class:`maglev.monitor.MonitorSet`) the flat metrics also hold what they
    compute while the kernel integrates."""
    pk = _pack_one(sc, monitors)
    law = pk.law
    lay = _layout(law)
    names, sig = lay.metrics, lay.signals
    k = kernel(sc)
    rows = _record_rows(sc, len(sig)) if record else 0
    rec = _record_buffer(rows, len(sig))
    M = np.zeros((1, len(names) + (L.N_MON_OUT if monitors is not None else 0)))
    F = np.zeros((1, L.N_FAIL))
    n = _run(k, law, pk.P, pk.L_bytes, rec, M, 0, 1, F)
    if n:
        signals = dict(zip(sig, rec[:n].T.copy()))  # one copy; each signal a contiguous row of it
    else:  # nothing recorded: every signal empty (one shared empty array, not one per signal)
        signals = dict.fromkeys(sig, _NO_SAMPLES)
    flat = flat_metrics(M[0, :len(names)], names, sc)
    if monitors is not None:
        flat.update(monitors.outputs(M[0, len(names):], sc))
    failure = None
    if flat["status"] in ("law-error", "law-nonfinite"):
        failure = law_failure(law, pk.L, F[0], flat["status"], flat["t_event"])
    return SimulationResult(sc, flat["status"], None, signals, flat, failure)


def law_failure(law: registry.Law, records: np.ndarray, inputs: np.ndarray, status: str, t: float) -> str:
    """What a failed law did, in one line: the kernel keeps the failing call's inputs (``inputs``:
    meas, ref, the law's states; maglev.layout.W_FAIL), and the law's own Python code is called
    again with them here to name the exception and its message (compiled code cannot carry
    them), or the non-finite outputs."""
    nl = law.n_states
    meas = inputs[:6].copy()
    ref = inputs[6:9].copy()
    xs = inputs[9:9 + nl].copy()
    dxs = np.zeros(nl)
    out = np.zeros(2 + 2 * registry.NDIAG_MAX)
    lp = records.view(np.recarray)[0]
    where = f"law {law.name!r} ({law.origin}) at t = {t:.9g} s"
    try:
        law.control.py_func(t, meas, ref, lp, xs, dxs, out)
    except Exception as err:  # noqa: BLE001 - the law's own failure, reported, not raised
        text = " ".join(str(err).split())[:300]
        return f"{where}: {type(err).__name__}: {text}" if text else f"{where}: {type(err).__name__}"
    if status == "law-error":
        return f"{where}: raised in compiled code (not reproduced by its Python code, e.g. an index out of bounds)"
    return (f"{where}: commands ({out[0]:.6g}, {out[1]:.6g}) A, state rates ("
            + ", ".join(f"{v:.6g}" for v in dxs) + ")")


def error_metrics(law: registry.Law, err: BaseException | str) -> dict[str, Any]:
    """The flat metric dict of a scenario the core refused: every metric NaN, the status
    ``error`` and the one-line message."""
    out: dict[str, Any] = {name: math.nan for name in metric_names(law)}
    out.update({"status": ERROR_STATUS, "error": " ".join(str(err).split()), "controller": law.name,
                "assumption1_held": False, "max_abs_xdd": math.nan, "min_feasibility_margin_1": math.nan,
                "min_feasibility_margin_2": math.nan})
    return out


def default_threads() -> int:
    """Threads a batch uses by default: the cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def _chunk_size(n: int, n_threads: int) -> int:
    return max(1, min(16, n // (4 * n_threads) or 1))


def simulate_batch(scenarios: Iterable[Scenario], n_threads: int | None = None,
                   monitors: MonitorSet | None = None) -> list[dict[str, Any]]:
    """Flat metric dicts of many trajectories, in input order, computed in parallel threads.

    A scenario the core refuses at packing is recorded as ``{"status": "error", "error": ...}``
    (so is one its ``monitors`` cannot monitor). Scenarios of different (plant, law) run through
    their own kernels. Each trajectory's result depends on its scenario alone: the same for any
    number of threads and any batch.

    The threads pull chunks of a group from a shared counter (trajectories differ in cost) and
    each packs its chunk, runs it through the kernel's GIL-free entry point and turns its rows
    into dicts: the Python work on one chunk (a third of a short run's cost) overlaps the
    compiled work on another, instead of running serially before and after it.
    """
    scenarios = list(scenarios)
    out: list[dict[str, Any] | None] = [None] * len(scenarios)
    groups: dict[tuple, list[int]] = {}
    for i, sc in enumerate(scenarios):
        groups.setdefault((sc.model.plant, sc.controller), []).append(i)
    threads = default_threads() if n_threads is None else max(1, int(n_threads))
    for idx in groups.values():
        _run_group(scenarios, idx, out, threads, monitors)
    return out  # type: ignore[return-value]


def _run_group(scenarios: list[Scenario], idx: list[int], out: list, n_threads: int,
               monitors: MonitorSet | None) -> None:
    """The scenarios ``idx`` (one plant, one law) into ``out``, on ``n_threads`` threads."""
    first = scenarios[idx[0]]
    law = first.law
    plant = registry.get_plant(first.model.plant)
    kern = kernel(first)
    lay = _layout(law)
    names = lay.metrics
    nm = len(names)
    width = nm + (L.N_MON_OUT if monitors is not None else 0)
    empty = np.zeros((0, len(lay.signals)))
    record_dtype = registry.law_record_dtype(law)

    def run_chunk(a: int, b: int) -> None:
        good, rows = [], []
        for i in idx[a:b]:
            try:
                rows.append(_records(scenarios[i], law, plant, record_dtype, monitors))
                good.append(i)
            except (ParameterError, ValueError, OverflowError, ZeroDivisionError) as err:
                out[i] = error_metrics(law, err)
        if not good:
            return
        P, Lr = _arrays(rows, record_dtype)
        M = np.zeros((len(good), width))
        _run(kern, law, P, Lr, empty, M, 0, len(good))
        for row, i in zip(M, good):
            out[i] = flat_metrics(row[:nm], names, scenarios[i])
            if monitors is not None:
                out[i].update(monitors.outputs(row[nm:], scenarios[i]))

    n = len(idx)
    chunk = _chunk_size(n, n_threads)
    # one trajectory first, here: the kernel is compiled (or loaded) and its errors raised in
    # this thread, and the serial prefix is one run, not a chunk
    run_chunk(0, 1)
    if n == 1:
        return
    if n_threads <= 1:
        run_chunk(1, n)
        return
    lock = threading.Lock()
    nxt = [1]
    errors: list[BaseException] = []

    def worker():
        while True:
            with lock:
                a = nxt[0]
                nxt[0] = min(n, a + chunk)
            if a >= n or errors:
                return
            try:
                run_chunk(a, min(n, a + chunk))
            except BaseException as err:  # noqa: BLE001 - re-raised in the caller
                errors.append(err)
                return

    workers = [threading.Thread(target=worker, daemon=True) for _ in range(min(n_threads, n))]
    for th in workers:
        th.start()
    for th in workers:
        th.join()
    if errors:
        raise errors[0]


