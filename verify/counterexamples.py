"""Counterexample search for the checks: the failing candidates closest to the paper's values,
reduced to the departures the failure needs, confirmed by the scipy oracle
(:func:`verify.confirm.confirm`) before one is reported."""

from __future__ import annotations

from typing import Any

import numpy as np

from maglev.params import Scenario

from . import checks as C
from .commands import command
from .confirm import confirm, evidence_numbers, plot, public
from .context import Context
from .decision import _longer
from .evaluate import evaluate_or_raise
from .falsify import departures, minimize_departure
from .space import Space


def _distance_to_paper(space: Space, u) -> float:
    return float(np.linalg.norm(np.asarray(u) - np.asarray(space.nominal_u())))


def unconstrained(sc: Scenario) -> Scenario:
    """``sc`` without the physical stops eq (12) does not model: skids 1 m away, contact at 1 nm."""
    g1, g2 = sc.initial_gaps
    return sc.with_updates({"plant.rest_gap": 1.0, "initial.gap1": g1, "initial.gap2": g2, "solver.min_gap": 1e-9})


def figure_title(claim_id: str, kind: str, note: str) -> str:
    """The title of a counterexample's figure (:func:`verify.confirm.plot` wraps it)."""
    return f"{claim_id}: counterexample ({kind}) — {note}"


def _counterexample(ctx: Context, claim_id: str, space: Space | None, candidates: list, kind: str,
                    note: str = "", deps: list | None = None) -> dict | None:
    """Confirm candidates (scenarios, closest to the paper's first) with the oracle; the first
    confirmed one is the counterexample (command, parameters, oracle comparison, figure)."""
    tried = []
    for j, sc in enumerate(candidates[:3]):
        conf = confirm(sc, kind)
        ctx.simulations += 2 * max(1, len(conf.get("attempts", ())))  # kernel and oracle, per attempt
        sc = conf["_scenario"]  # at the kernel tolerances of the comparison returned
        tried.append({**public(conf), "command": command(sc), "reported_numbers": evidence_numbers(conf)})
        if conf["confirmed"]:
            fig = None
            if ctx.figures:
                path = ctx.figure_path(claim_id)
                ctx.drawer.draw(plot, conf, path, figure_title(claim_id, kind, note), kind)
                fig = path.name
            return {"command": command(sc), "params": sc.to_dict(), "kind": kind,
                    "oracle": public(conf), "figure": fig, "note": note,
                    "departures_from_paper": deps[j] if deps else None,
                    "longer_look": _longer_look(ctx, sc) if kind == "not-converged" else None}
    return {"command": None, "params": None, "kind": kind, "unconfirmed": tried,
            "note": "no candidate confirmed by the oracle: not reported as a counterexample"} if tried else None


#: A not-converging counterexample (classified persistent or diverging) is also run by the
#: kernel over these multiples of its own horizon: a check of its class, reported beside it.
LONGER_LOOK = (4.0, 16.0)


def _longer_look(ctx: Context, sc: Scenario) -> list[dict[str, Any]]:
    """The counterexample ``sc`` over LONGER_LOOK times its horizon, by the kernel alone (the
    oracle was compared over ``sc``'s own horizon): tail errors and statuses."""
    rows = []
    ms = evaluate_or_raise([_longer(sc, f) for f in LONGER_LOOK])  # one batch: the runs side by side
    for f, m in zip(LONGER_LOOK, ms):
        ctx.simulations += 1
        rows.append({"factor": f, "t_end_s": f * sc.solver.t_end, "status": m["status"],
                     "tail_error_m": C.tail_error(m), "converged": bool(C.converged(m)),
                     "error_controlled": bool(m.get("error_controlled", True))})
    return rows


def longer_look_sentence(cex: dict | None) -> str:
    """The evidence's sentences on a not-converging counterexample: its asymptotic class, and
    the longer look that checks it ("" without one)."""
    if not cex or not cex.get("command"):
        return ""
    cls = ((cex.get("limit") or {}).get("classification") or {})
    out = f" The counterexample is classified {cls['kind']}: {cls['reason']}." if cls else ""
    look = cex.get("longer_look")
    if not look:
        return out
    parts = ", ".join(f"{r['tail_error_m']:.2g} m at {r['t_end_s']:g} s" if r["status"] == "ok"
                      else f"{r['status']} at {r['t_end_s']:g} s" for r in look)
    first = next((r for r in look if r["converged"]), None)
    tail = (f": it converges by {first['t_end_s']:g} s, against its class (reported as found)" if first else
            ": it has not converged there either")
    factors = " and ".join(f"{r['factor']:g}x" for r in look)
    how = "error-controlled" if all(r["error_controlled"] for r in look) else "NOT error-controlled"
    return out + (f" Over {factors} its own horizon (kernel only, {how}): tail error {parts}{tail}.")


def _reduced_candidates(ctx: Context, space: Space, U, idx, fails, k: int = 3) -> tuple[list[Scenario], list[dict]]:
    """The ``k`` failing points closest to the paper's, each reduced by :func:`minimize_departure`
    to the departures from the paper's values that the failure needs."""
    order = sorted(idx, key=lambda i: _distance_to_paper(space, U[i]))[:k]
    scen, deps = [], []
    for i in order:
        u, sims = minimize_departure(space, U[i], fails)
        ctx.simulations += sims
        scen.append(space.scenario(u))
        deps.append(departures(space, u))
    return scen, deps


def _sorted_candidates(space: Space, U, scs, idx) -> list[Scenario]:
    order = sorted(idx, key=lambda i: _distance_to_paper(space, U[i]))
    return [scs[i] for i in order]

