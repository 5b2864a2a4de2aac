"""The claims' requirements evaluated: the kernel monitors of a space's formulas, the
falsifiers' margins, and what claims.md shows of each requirement (:func:`requirement_row`)."""

from __future__ import annotations

import math
from typing import Any

from maglev.params import Scenario

from .commands import command
from .evaluate import evaluate_or_raise
from .requirements import REQUIREMENTS, formula_reading, requirement_formulas, space_formulas
from .search import FormulaMargin
from .stl import Monitors, ROBUSTNESS_PREFIX, parse, robustness_key, signals_of


_MONITORS: dict[tuple, Monitors | None] = {}


def space_monitors(space_name: str, law=None) -> Monitors | None:
    """The kernel monitors of a space's formulas (None if no claim has one there). With ``law``
    (a :class:`maglev.registry.Law`; default the paper's), only the formulas over signals that
    law records: another law has its own states, and perhaps no feasibility margin."""
    if law is None:
        law = Scenario().law
    key = (space_name, law.name, law.origin)
    if key not in _MONITORS:
        known = set(signals_of(law))
        f = {name: text for name, text in space_formulas(space_name).items() if parse(text).signals <= known}
        _MONITORS[key] = Monitors(f) if f else None
    return _MONITORS[key]


def formula_margin(claim_id: str, premised: bool = False) -> FormulaMargin:
    """The falsifiers' margin of a claim: its formula's robustness (the premised one if asked)."""
    name = f"{claim_id}/premised" if premised else claim_id
    return FormulaMargin(name, Monitors({name: requirement_formulas(claim_id)[name]}))


def requirement_row(claim_id: str, ctx: "Context | None" = None) -> dict[str, Any]:
    """What claims.md and claims.json show of a claim's requirement: the formulas, the space,
    the note, and the robustness over the Monte Carlo sample of its space when it was run."""
    req = REQUIREMENTS.get(claim_id)
    if req is None:
        return {"formulas": {}, "note": "no requirement registered"}
    row: dict[str, Any] = {"formulas": requirement_formulas(claim_id), "space": req.space, "fixed": req.fixed,
                           "note": req.note}
    row["readings"] = {name: dict(zip(("reads_as", "why"), formula_reading(name))) for name in row["formulas"]}
    key = (req.space, getattr(ctx, "controller", "adaptive"))
    if ctx is not None and key in ctx._mc:
        mc = ctx._mc[key]
        ms = mc["metrics"]
        if req.fixed:  # the samples where the claim's pinned coordinates have its values
            ms = [m for m, u in zip(ms, mc["U"]) if all(mc["space"].point(u)[k] == v for k, v in req.fixed.items())]
        stats = {}
        for name in row["formulas"]:
            if not any(ROBUSTNESS_PREFIX + name in m for m in ms):
                continue  # not monitored: the law does not record a signal it names
            vals = [m.get(ROBUSTNESS_PREFIX + name, math.nan) for m in ms]
            fin = [v for v in vals if v == v]
            stats[name] = {"samples": len(vals), "negative": sum(v < 0 for v in fin), "undefined": len(vals) - len(fin),
                           "min": min(fin) if fin else None}
        row["monte_carlo_robustness"] = stats
    if ctx is not None and req.on and getattr(ctx, "paper_law", True):
        row["experiment_robustness"] = experiment_robustness(claim_id)
    return row


def experiment_robustness(claim_id: str) -> dict[str, list[dict[str, Any]]]:
    """Each formula of a claim checked on the paper's experiments, evaluated by the kernel's
    monitors on the trajectories its check simulates (Requirement.on): formula name -> one
    {"on", "robustness", "status", "command"} per trajectory."""
    req = REQUIREMENTS[claim_id]
    texts = requirement_formulas(claim_id)
    out: dict[str, list[dict[str, Any]]] = {}
    for name, runs in (req.on or {}).items():
        mons = Monitors({name: texts[name]})
        out[name] = []
        scs = [build() for _, build in runs]
        ms = evaluate_or_raise(scs, monitors=mons)  # one batch, on every core
        for (label, _), sc, m in zip(runs, scs, ms):
            out[name].append({"on": label, "robustness": m[robustness_key(name)], "status": m["status"],
                              "command": command(sc)})
    return out
