"""diffrax on a JAX transcription of the closed loop, as a peer (peer 3 of
:mod:`verify.bench.peers`): Tsit5 with a PID controller and the kernel's breakpoints as jump
times, jit-compiled before timing, and a ``jax.vmap`` batch.

The transcription (:func:`jax_model`) re-writes what the kernel integrates for the design
model: eq (12) with the landing skids, the actuator and its faults, the adaptive law eqs
(19)-(21). tests/verify/bench/test_diffrax_jax.py holds it to the kernel's compiled vector field
at random states and parameters, and a short diffrax run to the kernel's trajectory. jax and
diffrax are optional (``pip install -e '.[peers]'``): imported only where they are used.
"""

from __future__ import annotations

import time
from typing import Any, Iterable

import numpy as np

from maglev.params import Scenario
from maglev.simulate import pack

from ..harness import median_time
from .common import (
    RTOL_LADDER,
    atol_vector,
    breakpoints,
    failed_result,
    peer_result,
    reference,
    timed_peer,
    unavailable,
)

__all__ = ["peer_diffrax", "diffrax_batch", "diffrax_error", "jax_model", "jax_params", "structure_of",
           "jax_with_float64", "diffrax_solve"]


_P_FIELDS = ("kap1", "kap2", "g_eq1", "g_eq2", "ks_half1", "ks_half2", "inv_m1", "inv_m2", "rest_gap",
             "x_start", "target", "t_cmd", "t_lift", "fd1", "ft1", "fstuck1", "fd2", "ft2", "fstuck2",
             "i_max", "z01", "v01", "z02", "v02")
_L_FIELDS = ("c", "k", "lam", "ng_eq1", "ng_eq2", "nks_half1", "nks_half2", "ninv_kap1", "ninv_kap2",
             "zeta_min", "zeta_max", "i_max")


def jax_with_float64():
    """jax with float64 on the CPU (ImportError if jax is missing)."""
    import jax

    jax.config.update("jax_enable_x64", True)
    try:
        jax.config.update("jax_platforms", "cpu")
    except Exception:  # noqa: BLE001 - already initialised: the platform stays as it is
        pass
    return jax


def structure_of(sc: Scenario) -> tuple:
    """The scenario's discrete choices the transcription is specialised for (static under jit);
    ValueError for what it does not transcribe."""
    pk = pack(sc)
    p = pk.P[0]
    why = []
    if pk.plant.name != "simplified":
        why.append(f"plant {pk.plant.name!r} (only the design model eq 12)")
    if pk.law.name != "adaptive":
        why.append(f"law {pk.law.name!r} (only the adaptive law eqs 19-21)")
    if int(p["ref_kind"]) not in (0, 1):
        why.append("reference kind sine (only lift-off and step)")
    for j in (1, 2):
        if int(p[f"fk{j}"]) not in (0, 1):
            why.append(f"fault {j} not abrupt")
    if float(p["ts"]) > 0.0:
        why.append("sampled-data control")
    if int(p["track_on"]) != 0:
        why.append("track irregularities")
    if why:
        raise ValueError("the JAX transcription does not cover: " + "; ".join(why))
    return (int(p["ref_kind"]), int(p["fk1"]), int(p["fk2"]), int(p["fault_current"]),
            int(pk.L[0]["adaptation"]))


def jax_params(sc: Scenario) -> dict[str, float]:
    pk = pack(sc)
    p, lp = pk.P[0], pk.L[0]
    out = {f"p_{f}": float(p[f]) for f in _P_FIELDS}
    out.update({f"l_{f}": float(lp[f]) for f in _L_FIELDS})
    out["xs01"], out["xs02"] = float(p["xs0"][0]), float(p["xs0"][1])
    return out


def jax_model(structure: tuple):
    """The closed loop as JAX functions, for one ``structure`` (see :func:`structure_of`):
    ``(vector_field(t, y, params), initial_state(params))``.

    A transcription of what the kernel integrates for the design model: eq (12) with the landing
    skids (maglev/plants.py ``design_deriv``), the actuator (commands clipped to [0, i_max], the
    fault on the force or on the current, the stuck offset), the adaptive law eqs (19)-(21)
    with the zero command where the square root's argument is not positive
    (maglev/laws/adaptive.py), the quintic lift-off or step reference and abrupt faults
    (maglev/signals.py), a flat track. Decisions the kernel takes on the segment's side (fault
    onset, step) are taken on t: diffrax steps to just before and just after every jump time,
    so no evaluation lies on one.
    """
    jax_with_float64()
    import jax.numpy as jnp

    ref_kind, fk1, fk2, fault_current, projection = structure

    def quintic(tau):
        tc = jnp.clip(tau, 0.0, 1.0)
        t2 = tc * tc
        return (t2 * tc * (10.0 + tc * (-15.0 + 6.0 * tc)), 30.0 * t2 * (1.0 - tc) * (1.0 - tc),
                60.0 * tc * (1.0 - tc) * (1.0 - 2.0 * tc))

    def desired(p, t):
        x0 = p["p_x_start"]
        if ref_kind == 1:  # step
            return jnp.where(t >= p["p_t_cmd"], p["p_target"], x0), 0.0 * t, 0.0 * t
        T = p["p_t_lift"]
        b, bd, bdd = quintic((t - p["p_t_cmd"]) / T)
        bd = bd / T
        bdd = bdd / (T * T)
        d = p["p_target"] - x0
        return x0 + b * d, bd * d, bdd * d

    def fault(kind, j, p, t):
        if kind == 0:
            return 1.0 + 0.0 * t, 0.0 * t
        on = t >= p[f"p_ft{j}"]
        return jnp.where(on, p[f"p_fd{j}"], 1.0), jnp.where(on, p[f"p_fstuck{j}"], 0.0)

    def law_one(lp, g_eq, ks_half, inv_kap, x, v, x_other, gap, zh, xd, xd1, xd2):
        c, k, lam = lp["l_c"], lp["l_k"], lp["l_lam"]
        e = x - xd
        ed = v - xd1
        s = c * e + ed
        gamma = k * s + c * ed + g_eq + ks_half * (x_other - x) - xd2
        arg = gap * gap * zh * gamma * inv_kap
        pos = arg > 0.0
        i = jnp.where(pos, jnp.sqrt(jnp.where(pos, arg, 1.0)), 0.0)
        rate = lam * s * gamma
        if projection == 1:
            frozen = ((arg < 0.0) | (i >= lp["l_i_max"]) | ((zh <= lp["l_zeta_min"]) & (rate < 0.0))
                      | ((zh >= lp["l_zeta_max"]) & (rate > 0.0)))
            rate = jnp.where(frozen, 0.0, rate)
        return i, rate

    def skid(p, gap, v, a):
        rest = (gap >= p["p_rest_gap"]) & (v >= 0.0)
        return jnp.where(rest, 0.0, v), jnp.where(rest, jnp.minimum(a, 0.0), a)

    def vector_field(t, y, p):
        z1, v1, z2, v2, zh1, zh2 = y[0], y[1], y[2], y[3], y[4], y[5]
        xd, xd1, xd2 = desired(p, t)
        w1, s1 = fault(fk1, 1, p, t)
        w2, s2 = fault(fk2, 2, p, t)
        gap1, gap2 = z1, z2  # flat track: z_g = 0, and the gap is the controlled variable
        i1, r1 = law_one(p, p["l_ng_eq1"], p["l_nks_half1"], p["l_ninv_kap1"], z1, v1, z2, gap1, zh1, xd, xd1, xd2)
        i2, r2 = law_one(p, p["l_ng_eq2"], p["l_nks_half2"], p["l_ninv_kap2"], z2, v2, z1, gap2, zh2, xd, xd1, xd2)
        i_max = p["p_i_max"]
        i1 = jnp.minimum(jnp.maximum(i1, 0.0), i_max)
        i2 = jnp.minimum(jnp.maximum(i2, 0.0), i_max)
        if fault_current == 1:
            ia1, ia2 = jnp.maximum(w1 * i1 + s1, 0.0), jnp.maximum(w2 * i2 + s2, 0.0)
            e1, e2 = 1.0, 1.0
        else:
            ia1, ia2 = jnp.maximum(i1 + s1, 0.0), jnp.maximum(i2 + s2, 0.0)
            e1, e2 = w1, w2
        q1 = ia1 / gap1
        q2 = ia2 / gap2
        F1 = e1 * p["p_kap1"] * q1 * q1
        F2 = e2 * p["p_kap2"] * q2 * q2
        a1 = p["p_g_eq1"] - F1 * p["p_inv_m1"] + p["p_ks_half1"] * (z2 - z1)
        a2 = p["p_g_eq2"] - F2 * p["p_inv_m2"] + p["p_ks_half2"] * (z1 - z2)
        dz1, dv1 = skid(p, gap1, v1, a1)
        dz2, dv2 = skid(p, gap2, v2, a2)
        return jnp.stack([dz1, dv1, dz2, dv2, r1, r2])

    def initial_state(p):
        return jnp.stack([p["p_z01"], p["p_v01"], p["p_z02"], p["p_v02"], p["xs01"], p["xs02"]])

    return vector_field, initial_state


_DIFFRAX_FNS: dict[tuple, Any] = {}


def _diffrax_fn(structure: tuple, t_end: float, jump_ts: tuple, grid: bool, batched: bool,
                max_steps: int = 2_000_000):
    """A jit-compiled diffrax solve ``fn(params, rtol, atol[, ts])`` -> (states at ts or the
    final state, accepted steps, rejected steps, success); under ``jax.vmap`` over the
    parameters when ``batched``. The tolerances are traced: one compilation serves the ladder."""
    key = (structure, t_end, jump_ts, grid, batched, max_steps)
    fn = _DIFFRAX_FNS.get(key)
    if fn is not None:
        return fn
    jax = jax_with_float64()
    import diffrax
    import jax.numpy as jnp

    vf, y0_of = jax_model(structure)
    term = diffrax.ODETerm(vf)
    jumps = jnp.asarray(jump_ts, dtype=jnp.float64) if jump_ts else None

    def controller(rtol, atol):
        pid = diffrax.PIDController(rtol=rtol, atol=atol)
        if jumps is None:
            return pid
        if hasattr(diffrax, "ClipStepSizeController"):
            return diffrax.ClipStepSizeController(pid, jump_ts=jumps)
        return diffrax.PIDController(rtol=rtol, atol=atol, jump_ts=jumps)  # diffrax < 0.7

    def solve(params, rtol, atol, saveat):
        sol = diffrax.diffeqsolve(term, diffrax.Tsit5(), t0=0.0, t1=t_end, dt0=None, y0=y0_of(params),
                                  args=params, stepsize_controller=controller(rtol, atol), saveat=saveat,
                                  max_steps=max_steps, throw=False)
        return (sol.ys, sol.stats["num_accepted_steps"], sol.stats["num_rejected_steps"],
                sol.result == diffrax.RESULTS.successful)

    if grid:
        def one(params, rtol, atol, ts):
            return solve(params, rtol, atol, diffrax.SaveAt(ts=ts))
        fn = jax.jit(jax.vmap(one, in_axes=(0, None, None, None)) if batched else one)
    else:
        def one(params, rtol, atol):
            return solve(params, rtol, atol, diffrax.SaveAt(t1=True))
        fn = jax.jit(jax.vmap(one, in_axes=(0, None, None)) if batched else one)
    _DIFFRAX_FNS[key] = fn
    return fn


def _diffrax_setup(sc: Scenario) -> tuple:
    return structure_of(sc), float(sc.solver.t_end), tuple(breakpoints(sc))


def _tols(sc: Scenario, rtol: float):
    import jax.numpy as jnp

    return jnp.asarray(rtol, dtype=jnp.float64), jnp.asarray(atol_vector(sc, rtol))


def _jnp_params(scs: list[Scenario]) -> dict:
    """The transcription's parameters: scalars for one scenario, stacked for several."""
    import jax.numpy as jnp

    rows = [jax_params(s) for s in scs]
    if len(rows) == 1:
        return {k: jnp.asarray(v) for k, v in rows[0].items()}
    return {k: jnp.asarray([r[k] for r in rows]) for k in rows[0]}


def _diffrax_runner(sc: Scenario, rtol: float, grid: np.ndarray | None = None):
    """A function running the jitted diffrax solve over the horizon and returning the states
    (rows: at the grid times, or the final state), accepted and rejected steps; the arguments
    are built here, once."""
    jax_with_float64()
    import jax.numpy as jnp

    fn = _diffrax_fn(*_diffrax_setup(sc), grid is not None, False)
    args = (_jnp_params([sc]), *_tols(sc, rtol)) + ((jnp.asarray(grid),) if grid is not None else ())

    def run():
        ys, acc, rej, ok = fn(*args)
        ys = np.asarray(ys.block_until_ready())
        if not bool(ok):
            raise RuntimeError("diffrax did not finish (max_steps reached or a step failed)")
        return ys, int(acc), int(rej)

    return run


def diffrax_solve(sc: Scenario, rtol: float, grid: np.ndarray | None = None) -> tuple[np.ndarray, int, int]:
    return _diffrax_runner(sc, rtol, grid)()


def diffrax_error(sc: Scenario, rtol: float) -> float:
    """diffrax's max gap error against the oracle at ``rtol`` (atol scaled)."""
    ref = reference(sc)
    ys, _, _ = diffrax_solve(sc, rtol, ref.t)
    return ref.error(ref.t, ys[:, 0], ys[:, 2])


def peer_diffrax(sc: Scenario, name: str = "", repeats: int = 7, ladder: Iterable[float] = RTOL_LADDER) -> dict[str, Any]:
    """diffrax Tsit5 + PID controller, the breakpoints as jump times, on the JAX transcription
    (jit-compiled before timing)."""
    peer = "diffrax Tsit5 + PIDController (JAX transcription, jit)"
    try:
        jax_with_float64()
        import diffrax  # noqa: F401
    except ImportError as exc:
        return unavailable(peer, name, "diffrax" if "diffrax" in str(exc) else "jax")
    try:
        structure_of(sc)
    except ValueError as exc:
        return peer_result(peer, name, note=str(exc), supported=False)
    try:
        def accuracy(rtol):
            return diffrax_error(sc, rtol)

        def stats(rtol):
            _, acc, rej = diffrax_solve(sc, rtol)
            return {"steps": acc, "rejected_steps": rej}

        t0 = time.perf_counter()
        diffrax_solve(sc, RTOL_LADDER[0])
        compile_s = time.perf_counter() - t0
        import jax

        return timed_peer(peer, sc, name, accuracy, lambda r: _diffrax_runner(sc, r), repeats, ladder, stats=stats,
                           setting_extra={"jump_ts": list(breakpoints(sc))},
                           compile_s_first_rung=compile_s, jax_version=jax.__version__,
                           diffrax_version=diffrax.__version__, devices=[str(d) for d in jax.devices()],
                           timed="the jitted solve (compiled before timing), SaveAt(t1=True)")
    except Exception as exc:  # noqa: BLE001
        return failed_result(peer, name, exc)


def diffrax_batch(scenarios: list[Scenario], rtol: float, repeats: int = 3) -> dict[str, Any]:
    """Rate of a ``jax.vmap`` batch over the scenarios (they may differ in parameters only, not
    in structure or breakpoints), in trajectory-seconds per second."""
    peer = "diffrax Tsit5 vmap batch"
    try:
        jax_with_float64()
        import diffrax  # noqa: F401
    except ImportError as exc:
        return {**unavailable(peer, "", "diffrax" if "diffrax" in str(exc) else "jax"), "scenario": None}
    try:
        setups = {_diffrax_setup(s) for s in scenarios}
        if len(setups) != 1 or len({tuple(atol_vector(s, rtol)) for s in scenarios}) != 1:
            raise ValueError("the batch's scenarios differ in structure, tolerances, horizon or breakpoints")
        fn = _diffrax_fn(*setups.pop(), False, True)
        params = _jnp_params(scenarios)
        rt, at = _tols(scenarios[0], rtol)
        t0 = time.perf_counter()
        res = fn(params, rt, at)
        res[0].block_until_ready()
        compile_s = time.perf_counter() - t0
        ok = np.asarray(res[3])

        def run():
            fn(params, rt, at)[0].block_until_ready()

        t_med, times = median_time(run, repeats)
        traj_s = sum(s.solver.t_end for s in scenarios)
        return {"peer": peer, "available": True, "note": "" if ok.all() else f"{int((~ok).sum())} runs failed",
                "trajectories": len(scenarios), "simulated_seconds": traj_s,
                "setting": {"rtol": rtol}, "time_s": t_med, "times_s": times, "compile_s": compile_s,
                "traj_seconds_per_s": traj_s / t_med, "failed_runs": int((~ok).sum()),
                "steps_max": int(np.max(np.asarray(res[1]))), "steps_mean": float(np.mean(np.asarray(res[1])))}
    except Exception as exc:  # noqa: BLE001
        return {"peer": peer, "available": True, "note": f"failed: {exc}", "error": str(exc)}
