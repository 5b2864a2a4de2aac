"""Re-run a counterexample with an independent integrator before it is reported.

The kernel's fixed-step RK4 trajectory is compared with :func:`maglev.oracle.oracle_trajectory`
(scipy ``solve_ivp``, LSODA, rtol 1e-10, atol 1e-13, piecewise between the discontinuities). From
the oracle's states this module recomputes, with the kernel's own pointwise functions but none
of its integration, what each kind of counterexample rests on: the stop status, the tail error
(eq 22), the square-root argument of eq (20) and the Lyapunov function V of eq (23). A
counterexample is reported only if the oracle shows the same failure.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from maglev import kernel as K
from maglev.oracle import oracle_trajectory
from maglev.params import Scenario
from maglev.simulate import pack, simulate

from . import tolerances as T

KINDS = ("stop", "not-converged", "infeasible", "v-increase", "metric")


def _pointwise(sc: Scenario, o: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """x_d, sqrt arguments, V and varpi at the oracle's samples (the kernel's pointwise maps)."""
    p = pack(sc)[0]
    n = len(o["t"])
    y = np.zeros(K.NX)
    ex = np.zeros(K.NEX)
    aux = np.zeros(K.NAUX)
    dy = np.zeros(K.NX)
    held = np.full(2, -1.0)
    out = {k: np.zeros(n) for k in ("x_d", "arg1", "arg2", "V", "w1", "w2", "done")}
    for i in range(n):
        t = float(o["t"][i])
        y[K.Z1], y[K.V1], y[K.Z2], y[K.V2] = o["z1"][i], o["v1"][i], o["z2"][i], o["v2"][i]
        y[K.ZH1], y[K.ZH2] = o["zeta_hat1"][i], o["zeta_hat2"][i]
        K.exogenous(p, t, t, ex)
        K.deriv(p, ex, y, held, dy, aux)
        out["x_d"][i] = ex[K.E_XD]
        out["arg1"][i], out["arg2"][i] = aux[K.A_ARG1], aux[K.A_ARG2]
        out["w1"][i], out["w2"][i] = ex[K.E_W1], ex[K.E_W2]
        out["done"][i] = ex[K.E_DONE]
        out["V"][i] = K.lyapunov(p, y, ex[K.E_XD], ex[K.E_XDD], ex[K.E_W1], ex[K.E_W2],
                                 ex[K.E_ZG1], ex[K.E_ZG2], ex[K.E_ZGD1], ex[K.E_ZGD2])
    return out


def _v_max_increase(V, w1, w2, done, step_ref: bool) -> float:
    """Largest rise of V inside a constant-fault segment (as the kernel's metric defines it)."""
    inc, run_min = 0.0, math.inf
    for i in range(len(V)):
        new_seg = i == 0 or w1[i] != w1[i - 1] or w2[i] != w2[i - 1] or (step_ref and done[i] != done[i - 1])
        if new_seg:
            run_min = V[i]
        else:
            inc = max(inc, V[i] - run_min)
            run_min = min(run_min, V[i])
    return inc


def confirm(sc: Scenario, kind: str) -> dict[str, Any]:
    """Kernel and oracle side by side for scenario ``sc``; ``confirmed`` says whether the oracle
    shows the failure ``kind`` (one of :data:`KINDS`)."""
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    res = simulate(sc, record=True)
    s = res.signals
    o = oracle_trajectory(sc, s["t"])
    n = len(o["t"])
    pw = _pointwise(sc, o)
    diff = max(float(np.max(np.abs(o["z1"] - s["z1"][:n]), initial=0.0)),
               float(np.max(np.abs(o["z2"] - s["z2"][:n]), initial=0.0)))
    tail_from = sc.solver.t_end - sc.solver.tail_window
    sel = o["t"] >= tail_from - 1e-12
    e1 = np.abs(o["z1"] - pw["x_d"])
    e2 = np.abs(o["z2"] - pw["x_d"])
    oracle_tail = float(max(np.max(e1[sel], initial=0.0), np.max(e2[sel], initial=0.0))) if o["status"] == "ok" else math.nan
    min_arg = float(min(np.min(pw["arg1"], initial=math.inf), np.min(pw["arg2"], initial=math.inf)))
    finite_v = np.isfinite(pw["V"])
    v_inc = _v_max_increase(pw["V"][finite_v], pw["w1"][finite_v], pw["w2"][finite_v],
                            pw["done"][finite_v], sc.reference.kind == "step")
    m = res.metrics
    kernel_tail = max(mg["tail_error_m"] or 0.0 for mg in m["magnets"]) if res.status == "ok" else math.nan
    kernel_arg = min(mg["min_sqrt_arg_a2"] for mg in m["magnets"])
    half = None
    if kind == "v-increase":
        # A real rise of V persists when the step is halved; an integration artefact shrinks ~dt^4.
        half = simulate(sc.with_updates({"solver.dt": 0.5 * res.dt}), record=False).metrics["v_max_increase"]
    confirmed = {
        "stop": res.status != "ok" and o["status"] == res.status,
        "not-converged": o["status"] != "ok" or oracle_tail > T.TOL_ERROR_M,
        "infeasible": min_arg < 0.0,
        "v-increase": v_inc > T.TOL_V_INCREASE and half is not None and half > T.TOL_V_INCREASE,
        "metric": diff <= T.ORACLE_AGREE_M and o["status"] == res.status,
    }[kind]
    return {
        "kind": kind, "confirmed": bool(confirmed),
        "kernel": {"status": res.status, "t_end_s": m["t_end_s"], "tail_error_m": kernel_tail,
                   "min_sqrt_arg_a2": kernel_arg, "v_max_increase": m["v_max_increase"], "dt_s": res.dt},
        "oracle": {"status": o["status"], "t_end_s": float(o["t"][-1]) if n else 0.0,
                   "tail_error_m": oracle_tail, "min_sqrt_arg_a2": min_arg, "v_max_increase": v_inc,
                   "method": "scipy solve_ivp LSODA rtol=1e-10 atol=1e-13"},
        "max_gap_difference_m": diff,
        "kernel_half_step_v_max_increase": half,
        "_result": res, "_oracle": o,
    }


def public(conf: dict[str, Any]) -> dict[str, Any]:
    """The JSON-ready part of a :func:`confirm` answer."""
    return {k: v for k, v in conf.items() if not k.startswith("_")}


def plot(conf: dict[str, Any], path, title: str) -> None:
    """Gap (kernel and oracle), coil current, zeta_hat and V of a counterexample."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    res, o = conf["_result"], conf["_oracle"]
    s = res.signals
    fig, ax = plt.subplots(4, 1, figsize=(7.5, 9.0), sharex=True)
    ax[0].plot(s["t"], 1e3 * s["gap1"], label="left gap (RK4 kernel)")
    ax[0].plot(s["t"], 1e3 * s["gap2"], label="right gap (RK4 kernel)", alpha=0.7)
    ax[0].plot(o["t"], 1e3 * o["z1"], "k:", lw=1.2, label="left (solve_ivp oracle)")
    ax[0].plot(o["t"], 1e3 * o["z2"], ":", color="0.4", lw=1.2, label="right (solve_ivp oracle)")
    ax[0].plot(s["t"], 1e3 * s["x_d"], "k--", lw=0.8, label="x_d")
    ax[0].axhline(1e3 * res.scenario.solver.min_gap, color="r", lw=0.8)
    ax[0].set_ylabel("air gap [mm]")
    ax[0].invert_yaxis()
    ax[1].plot(s["t"], s["i_act1"], label="left")
    ax[1].plot(s["t"], s["i_act2"], label="right", alpha=0.7)
    ax[1].set_ylabel("current [A]")
    ax[2].plot(s["t"], s["zeta_hat1"], label="left")
    ax[2].plot(s["t"], s["zeta_hat2"], label="right", alpha=0.7)
    ax[2].set_ylabel("zeta_hat [kg]")
    v = np.where(np.isfinite(s["V"]), s["V"], np.nan)
    ax[3].semilogy(s["t"], np.maximum(v, 1e-30), label="V (eq 23)")
    ax[3].set_ylabel("V")
    ax[3].set_xlabel("time [s]")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=7, loc="best")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    from pathlib import Path

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
