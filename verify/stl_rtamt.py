"""The reference semantics: a run's discrete-time trace, RTAMT's offline interpreter on it, and
its numpy twin.

:func:`record` simulates a scenario and records the monitors' own samples; :func:`trace` turns
that run into the :class:`Trace` RTAMT is given; :func:`rtamt_robustness` evaluates a formula
with RTAMT (the optional ``[stl]`` extra), :func:`robustness` with numpy (the oracle
confirmation's evaluator, no RTAMT needed), :func:`oracle_trace` the trace of the scipy oracle's
trajectory. ``tests/verify/test_stl.py`` checks the compiled monitors against both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from maglev import monitor as MON
from maglev.errors import UsageError
from maglev.params import Scenario
from maglev.pointwise import ClosedLoop

from .stl_compiler import Monitors, _const, _nan_max, _nan_min, _window, check_signals
from .stl_parser import ALIASES, SYMBOLS, Bin, Bool, Formula, Name, Num, Pred, Temporal, Un, parse

__all__ = ["Trace", "trace", "record", "rtamt_text", "rtamt_robustness", "robustness", "oracle_trace",
           "RTAMT_INSTALL"]

#: How to install the optional STL tools.
RTAMT_INSTALL = "pip install -e '.[stl]'"

# ---------------------------------------------------------------------------------------------
# RTAMT: the reference semantics, offline on recorded signals
# ---------------------------------------------------------------------------------------------


@dataclass
class Trace:
    """A run's discrete-time trace as RTAMT is given it: ``data`` (every signal, ``v_rise``,
    the aliases; sample k at index k) and :meth:`window`, the sample indices of a window."""

    data: dict[str, np.ndarray]
    times: np.ndarray            # each sample's time [s] (a held sample: the final state's)
    on_grid: bool
    t_final: float               # where the run ended [s]
    horizon: float               # solver.t_end [s]
    held_from: int               # the first held sample (len(times) when none)

    def __len__(self) -> int:
        return len(self.times)

    def window(self, lo: float, hi: float) -> tuple[int, int]:
        """Indices a..b of the samples in the window (as the kernel's atoms see it); b < a: none."""
        if self.on_grid:
            return int(lo), int(hi)
        real = self.times[:self.held_from]
        a = int(np.searchsorted(real, lo, side="left"))
        b = int(np.searchsorted(real, hi, side="right")) - 1
        if self.held_from < len(self.times) and lo <= self.horizon and hi >= self.t_final:
            b = len(self.times) - 1
            a = min(a, b)
        return a, b


def _v_rise(out: dict, step_reference: bool) -> np.ndarray:
    """V minus its running minimum since the segment started (NaN propagates)."""
    V = out["V"]
    w1, w2 = out["varpi1"], out["varpi2"]
    kx = out["x_d"] if step_reference else np.zeros(len(V))
    rise = np.empty(len(V))
    vmin = math.nan
    for i in range(len(V)):
        if i == 0 or w1[i] != w1[i - 1] or w2[i] != w2[i - 1] or kx[i] != kx[i - 1]:
            vmin = V[i]
        else:
            vmin = _nan_min(vmin, V[i])
        rise[i] = V[i] - vmin
    return rise


def trace(result) -> Trace:
    """The discrete-time trace of a run recorded by :func:`record` (the monitors' samples)."""
    sc = result.scenario
    dt, kend = MON.grid(sc)
    sig = {k: np.asarray(v) for k, v in result.signals.items()}
    t = sig["t"]
    t_final, horizon = float(result.flat["t_event"]), sc.solver.t_end
    if dt > 0:
        if abs(sc.solver.record_dt - dt) > 1e-15 * dt:
            raise ValueError(f"the run was recorded every {sc.solver.record_dt:g} s, not on the monitor grid "
                             f"({dt:g} s): record it with verify.stl.record")
        # rows 0..n-1 are the grid's samples, except that the last may be the final state off the
        # grid (a stop, or a horizon a rounding away from kend dt): either way it is the sample
        # after the grid rows and is held to the horizon; rows beyond sample kend drop out
        n = min(len(t), kend + 1)
        idx = np.minimum(np.arange(kend + 1), n - 1)
        held_from = kend + 1  # on the grid the windows are sample indices: held samples are ordinary ones
    else:
        n = len(t)
        held = t_final < horizon
        idx = np.concatenate([np.arange(n), [n - 1]]) if held else np.arange(n)
        held_from = n
    out = {name: v[idx] for name, v in sig.items()}
    out["v_rise"] = _v_rise(out, sc.reference.kind == "step")
    law = sc.law
    if law.feasibility:
        for a, (_, j) in ALIASES.items():
            out[a] = out[f"{law.feasibility}{j}"]
    return Trace(out, out["t"], dt > 0, t_final, horizon, held_from)


def record(sc: Scenario, monitors: Monitors):
    """Simulate ``sc`` with ``monitors`` and record the monitors' own samples (the trace RTAMT
    is then given): on a grid, the recorder at ``record_dt`` = the grid's dt; at the accepted
    points, the kernel's monitors write each sample as a recorded row."""
    import importlib

    SIM = importlib.import_module("maglev.simulate")  # the module (maglev.simulate is also a function)
    dt, _ = MON.grid(sc)
    if dt > 0:
        return SIM.simulate(sc.with_updates({"solver.record_dt": dt}), record=True, monitors=monitors)
    first = SIM.simulate(sc, record=False, monitors=monitors)
    pk = SIM.pack(sc, monitors)
    law = pk.law
    pk.P[0]["mon_rec"] = 1  # the monitors record their own samples
    names = SIM.metric_names(law)
    sig = SIM.signal_names(law)
    rec = np.full((first.flat["stl_samples"] + 4, len(sig)), np.nan)
    M = np.zeros((1, len(names) + len(MON.L.MONITOR_METRICS)))
    n = SIM.kernel(sc).run(pk.P, pk.L, rec, M, 0, 1)
    flat = SIM.flat_metrics(M[0, :len(names)], names, sc)
    flat.update(monitors.outputs(M[0, len(names):], sc))
    signals = dict(zip(sig, rec[:n].T.copy()))
    return SIM.SimulationResult(sc, flat["status"], None, signals, flat)


def _rtamt_arith(node, sc) -> str:
    if isinstance(node, Num):
        return repr(float(node.value))
    if isinstance(node, Name):
        return repr(_const(node, sc)) if node.name in SYMBOLS else node.name
    if isinstance(node, Un):
        return f"abs({_rtamt_arith(node.a, sc)})" if node.op == "abs" else f"(0.0 - {_rtamt_arith(node.a, sc)})"
    return f"({_rtamt_arith(node.a, sc)} {node.op} {_rtamt_arith(node.b, sc)})"


def _rtamt(node, sc, tr: Trace) -> str:
    if isinstance(node, Pred):
        op = {"<": "<=", ">": ">="}.get(node.op, node.op)
        return f"({_rtamt_arith(node.a, sc)} {op} {_rtamt_arith(node.b, sc)})"
    if isinstance(node, Bool):
        if node.op == "not":
            return f"(not {_rtamt(node.parts[0], sc, tr)})"
        return "(" + f" {node.op} ".join(_rtamt(p, sc, tr) for p in node.parts) + ")"
    if isinstance(node, Temporal):
        if node.lo is None:
            return f"({node.op}({_rtamt(node.child, sc, tr)}))"
        dt, kend = MON.grid(sc)
        a, b = tr.window(*_window(node, sc, dt, kend))
        if b < a:  # no sample in the window: RTAMT's value over none (+inf, -inf), as a constant
            return "(1e308 * 10.0 >= 0.0)" if node.op == "always" else "(0.0 >= 1e308 * 10.0)"
        return f"({node.op}[{a}:{b}]({_rtamt(node.child, sc, tr)}))"
    raise TypeError(node)


def rtamt_text(formula: Formula | str, sc: Scenario, tr: Trace) -> str:
    """The formula for RTAMT's discrete-time interpreter on the trace ``tr`` of ``sc``:
    constants as numbers, every interval as the sample indices it holds (the time stamps given
    to RTAMT are the sample numbers, period 1)."""
    f = formula if isinstance(formula, Formula) else parse(formula)
    return _rtamt(_subst_alias(f.tree, sc.law), sc, tr)


def _subst_alias(node, law):
    if isinstance(node, Name) and node.name in ALIASES:
        if not law.feasibility:
            raise UsageError(f"formula names {node.name}, the feasibility margin, but law {law.name!r} has none")
        return Name(f"{law.feasibility}{ALIASES[node.name][1]}")
    if isinstance(node, Bin):
        return Bin(node.op, _subst_alias(node.a, law), _subst_alias(node.b, law))
    if isinstance(node, Pred):
        return Pred(node.op, _subst_alias(node.a, law), _subst_alias(node.b, law))
    if isinstance(node, Un):
        return Un(node.op, _subst_alias(node.a, law))
    if isinstance(node, Bool):
        return Bool(node.op, tuple(_subst_alias(p, law) for p in node.parts))
    if isinstance(node, Temporal):
        return Temporal(node.op, _subst_alias(node.child, law), node.lo, node.hi)
    return node


def _values(node, sc, tr: Trace) -> np.ndarray:
    """A temporal-free subformula's robustness (or an expression's value) at every sample."""
    n = len(tr)
    if isinstance(node, Num):
        return np.full(n, node.value)
    if isinstance(node, Name):
        return np.full(n, _const(node, sc)) if node.name in SYMBOLS else np.asarray(tr.data[node.name], dtype=float)
    if isinstance(node, Un):
        a = _values(node.a, sc, tr)
        return np.abs(a) if node.op == "abs" else -a
    if isinstance(node, Bin):
        a, b = _values(node.a, sc, tr), _values(node.b, sc, tr)
        with np.errstate(all="ignore"):
            return {"+": a + b, "-": a - b, "*": a * b, "/": a / b}[node.op]
    if isinstance(node, Pred):
        a, b = _values(node.a, sc, tr), _values(node.b, sc, tr)
        return b - a if node.op in ("<=", "<") else a - b
    if isinstance(node, Bool):
        vals = [_values(p, sc, tr) for p in node.parts]
        if node.op == "not":
            return -vals[0]
        if node.op == "implies":
            return np.maximum(-vals[0], vals[1])
        out = vals[0]
        for v in vals[1:]:
            out = np.minimum(out, v) if node.op == "and" else np.maximum(out, v)
        return out
    raise TypeError(node)


def _at0(node, sc, tr: Trace) -> float:
    if isinstance(node, Bool):
        vals = [_at0(p, sc, tr) for p in node.parts]
        if node.op == "not":
            return -vals[0]
        if node.op == "implies":
            return _nan_max(-vals[0], vals[1])
        out = vals[0]
        for v in vals[1:]:
            out = _nan_min(out, v) if node.op == "and" else _nan_max(out, v)
        return out
    if isinstance(node, Temporal):
        dt, kend = MON.grid(sc)
        a, b = (0, len(tr) - 1) if node.lo is None else tr.window(*_window(node, sc, dt, kend))
        b = min(b, len(tr) - 1)
        if b < a:
            return math.inf if node.op == "always" else -math.inf
        v = _values(node.child, sc, tr)[a:b + 1]
        if np.isnan(v).any():
            return math.nan
        return float(v.min() if node.op == "always" else v.max())
    return float(_values(node, sc, tr)[0])


def robustness(formula: Formula | str, tr: Trace, sc: Scenario) -> float:
    """The robustness at time 0 of ``formula`` on a trace, computed with numpy (the third
    implementation of the same semantics: the oracle's confirmation uses it, RTAMT need not be
    installed)."""
    f = formula if isinstance(formula, Formula) else parse(formula)
    check_signals(f, sc.law)
    return _at0(_subst_alias(f.tree, sc.law), sc, tr)


def oracle_trace(result, oracle_result) -> Trace:
    """The trace the oracle's trajectory gives at the kernel's samples (``result`` recorded by
    :func:`record`): every signal from the kernel's pointwise maps at the oracle's states, each
    sample on its own segment's side of any jump (the left limit at a breakpoint, as the kernel
    records it), held after the oracle's own end."""
    sc = result.scenario
    o = oracle_result
    cl = ClosedLoop(sc)
    law = cl.law
    bps = [0.0]
    while bps[-1] < sc.solver.t_end:
        bps.append(cl.next_breakpoint(bps[-1]))
    bps = np.asarray(bps)
    names = list(result.signals)
    n = len(o.t)
    sig = {k: np.full(n, np.nan) for k in names}
    for i in range(n):
        t = float(o.t[i])
        k = int(np.searchsorted(bps, t, side="right")) - 1
        k = min(max(k, 0), len(bps) - 2)
        if t == bps[k] and k > 0:
            k -= 1
        y = o.y[:, i]
        out = cl.outputs(t, y, 0.5 * (bps[k] + bps[k + 1]))
        row = {"t": t, "z1": y[0], "v1": y[1], "z2": y[2], "v2": y[3], **out}
        row["gap1"], row["gap2"] = y[0] - out["z_g1"], y[2] - out["z_g2"]
        for j, name in enumerate(law.state_names()):
            row[name] = y[cl.plant.n_states + j]
        for key in names:
            sig[key][i] = row[key]
    flat = {"t_event": o.t_end, "status": o.status}

    class _R:
        pass

    r = _R()
    r.scenario, r.signals, r.flat = sc, sig, flat
    return trace(r)


def _import_rtamt():
    try:
        import rtamt  # noqa: F401
    except ImportError:
        raise UsageError(f"RTAMT is not installed; install the STL extra: {RTAMT_INSTALL}") from None
    return rtamt


def rtamt_robustness(formula: Formula | str, result, tr: Trace | None = None) -> float:
    """RTAMT's offline discrete-time robustness at time 0 of ``formula`` on a run recorded by
    :func:`record` (its :class:`Trace` may be given, to build it once for many formulas)."""
    rtamt = _import_rtamt()
    sc = result.scenario
    f = formula if isinstance(formula, Formula) else parse(formula)
    check_signals(f, sc.law)
    tr = tr or trace(result)
    spec = rtamt.StlDiscreteTimeSpecification()
    names = sorted({n.name for n in _leaves(_subst_alias(f.tree, sc.law)) if n.name not in SYMBOLS})
    for name in names:
        spec.declare_var(name, "float")
    spec.spec = rtamt_text(f, sc, tr)
    spec.set_sampling_period(1, "s", 0.1)
    spec.parse()
    data = {"time": list(range(len(tr)))}
    data.update({name: [float(x) for x in tr.data[name]] for name in names})
    return float(spec.evaluate(data)[0][1])


def _leaves(node) -> list:
    if isinstance(node, Name):
        return [node]
    if isinstance(node, (Bin, Pred)):
        return _leaves(node.a) + _leaves(node.b)
    if isinstance(node, Un):
        return _leaves(node.a)
    if isinstance(node, Bool):
        return [x for p in node.parts for x in _leaves(p)]
    if isinstance(node, Temporal):
        return _leaves(node.child)
    return []

