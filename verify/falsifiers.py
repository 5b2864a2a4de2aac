"""The built-in falsifier and PSY-TaLiRo's optimisers compared, as ARCH-COMP's falsification track
reports: ``maglev-ftc verify --compare-falsifiers`` writes ``results/verify/falsifiers.md`` and
``falsifiers.json``.

For every claim whose requirement has a space (:data:`verify.claims.REQUIREMENTS`), for its
formula as stated and, where it has one, for its premised formula, each falsifier runs once per
seed (``seeds`` seeds spawned from one root, the same for every falsifier) with the same budget
of simulations, minimising the formula's robustness (the kernel's monitors) and stopping at the
first negative one. Reported per (formula, falsifier): the falsification rate (runs that found a
negative robustness), the median number of simulations to falsify, and the rate of runs whose
falsifying input the oracle confirms (:func:`verify.confirm.confirm` with kind ``stl``: the scipy
oracle's trajectory, sampled where the kernel sampled it, violates the formula too, and agrees
with the kernel's, at the kernel's default tolerances or, where they disagree, at tightened ones:
the record's command then carries them). A formula no falsifier falsifies is reported the same way, with its runs' best
robustness: there a falsifier should come back empty.

Each run is a row of ARCH-COMP's result columns (instance, property, falsified, simulations,
time, input); each confirmed falsifying input is also written as a replayable record
(:func:`counterexample_record`: the parameter point, the scenario's full ``--set`` list, the
formula and its robustness, the oracle's comparison) that ``maglev-ftc simulate --from FILE``
replays.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from maglev import output
from maglev.params import Scenario

from .commands import _fmt, command
from .confirm import confirm as confirm_by_oracle  # (``confirm`` is compare()'s flag)
from .confirm import public
from .falsify import falsify
from .requirements import REQUIREMENTS, formula_reading, requirement_formulas
from .search import FormulaMargin, SearchReport
from .space import SPACES, Dim, Space
from .stl import Monitors

__all__ = ["COMPARED", "LABELS", "Target", "targets", "restricted", "compare", "markdown", "write",
           "counterexample_record", "set_list", "DEFAULT_SEEDS", "DEFAULT_BUDGET"]

#: The falsifiers compared: the built-in search and PSY-TaLiRo's uniform sampling and annealing.
COMPARED = ("de", "psytaliro:uniform", "psytaliro:annealing")
LABELS = {"de": "built-in: scipy differential evolution", "psytaliro:uniform": "PSY-TaLiRo UniformRandom",
          "psytaliro:annealing": "PSY-TaLiRo DualAnnealing"}
#: ARCH-COMP reports 10 runs per instance; the budget is the simulations a run may spend.
DEFAULT_SEEDS = 10
DEFAULT_BUDGET = 300
ROOT_SEED = 20240614


@dataclass(frozen=True)
class Target:
    """One falsification problem: a claim's formula over a (possibly pinned) space."""

    claim: str
    name: str          # the formula's name: the claim id, or 'id/premised'
    formula: str
    space: Space
    instance: str      # ARCH-COMP's instance: the space (and its pinned coordinates)


def restricted(space: Space, fixed: dict | None) -> Space:
    """``space`` with the coordinates in ``fixed`` pinned to the given values."""
    if not fixed:
        return space
    dims = []
    for d in space.dims:
        if d.name in fixed:
            v = fixed[d.name]
            d = Dim(d.name, scale="choice", choices=(v,), nominal=v)
        dims.append(d)
    return dataclasses.replace(space, dims=tuple(dims), name=f"{space.name}[{','.join(f'{k}={v}' for k, v in fixed.items())}]")


def targets(only: Sequence[str] | None = None) -> list[Target]:
    """Every claim formula that has a space, in registry order (``only``: those claim ids)."""
    out = []
    for cid, req in REQUIREMENTS.items():
        if req.space is None or (only is not None and cid not in only):
            continue
        space = restricted(SPACES[req.space], req.fixed)
        for name, text in requirement_formulas(cid).items():
            out.append(Target(cid, name, text, space, space.name))
    return out


def set_list(sc: Scenario) -> list[str]:
    """The scenario as the full list of ``--set KEY=VALUE`` items (every settable parameter, so
    that a replay does not depend on this version's defaults)."""
    return [f"{k}={'none' if v is None else _fmt(v)}" for k, v in sc.to_dict().items()]


def counterexample_record(target: Target, falsifier: str, run, conf: dict | None) -> dict[str, Any]:
    """A run's falsifying input as a record another tool can replay: ARCH-COMP's falsification
    result columns, the scenario (parameters and the full --set list), the formula and the
    robustness the kernel's monitors and the oracle give it."""
    u = run.best_u
    # the scenario the oracle's comparison confirmed (at tightened kernel tolerances, if it took them)
    sc = conf["_scenario"] if conf is not None else target.space.scenario(u)
    rec = {"instance": target.instance, "property": target.name, "falsified": bool(run.falsified),
           "simulations": run.sims_to_falsify, "time": round(run.seconds, 3),
           "input": target.space.point(u), "falsifier": LABELS.get(falsifier, falsifier),
           "seed_entropy": run.seed_entropy, "formula": target.formula,
           "formula_semantics": "RTAMT discrete-time robustness at time 0 on the kernel's monitor trace "
                                "(docs/verify-stl.md)",
           "robustness": run.best_margin, "unit_cube_point": list(u), "command": command(sc),
           "set": set_list(sc), "params": sc.to_dict()}
    if conf is not None:
        rec["oracle"] = {k: v for k, v in public(conf).items() if k not in ("formula",)}
        rec["confirmed"] = conf["confirmed"]
    return rec


def _row(target: Target, falsifier: str, rep: SearchReport, confirmed: list[bool]) -> dict[str, Any]:
    s = rep.summary()
    n = len(rep.runs)
    sims = [r.sims_to_falsify for r in rep.runs if r.falsified]
    reads_as, why = formula_reading(target.name)
    return {"claim": target.claim, "property": target.name, "formula": target.formula, "instance": target.instance,
            "reads_as": reads_as, "reads_as_why": why,
            "falsifier": falsifier,
            "searcher": s["searcher"], "runs": n, "budget": rep.budget,
            "falsification_rate": s["falsification_rate"],
            "median_simulations_to_falsify": float(np.median(sims)) if sims else None,
            "simulations_to_falsify": sims,
            "confirmed_rate": sum(confirmed) / n if n else 0.0,
            "best_robustness": s["best_margin"], "simulations_total": s["simulations_total"],
            "refused": s["refused_samples"], "undecided": s["undecided_samples"],
            "seconds": round(sum(r.seconds for r in rep.runs), 2)}


def compare(seeds: int = DEFAULT_SEEDS, budget: int = DEFAULT_BUDGET, root_seed: int = ROOT_SEED,
            falsifiers: Sequence[str] = COMPARED, only: Sequence[str] | None = None, confirm: bool = True,
            log=None, targets_: Sequence[Target] | None = None) -> dict[str, Any]:
    """Run every falsifier on every target (default: :func:`targets`); the JSON document of the
    report."""
    t_start = time.time()
    rows, runs = [], []
    confirmations: dict[tuple, dict] = {}
    for target in (targets_ if targets_ is not None else targets(only)):
        margin = FormulaMargin(target.name, Monitors({target.name: target.formula}))
        for fz in falsifiers:
            rep = falsify(target.space, margin, seeds, budget, root_seed, falsifier=fz)
            confirmed = []
            for k, run in enumerate(rep.runs):
                conf = None
                if run.falsified and confirm:
                    key = (target.name, tuple(run.best_u))
                    if key not in confirmations:
                        confirmations[key] = confirm_by_oracle(target.space.scenario(run.best_u), "stl", target.formula)
                    conf = confirmations[key]
                confirmed.append(bool(conf and conf["confirmed"]))
                rec = counterexample_record(target, fz, run, conf) if run.best_u is not None else None
                runs.append({"instance": target.instance, "property": target.name, "falsifier": fz,
                             "seed": k, "falsified": run.falsified, "simulations": run.sims_to_falsify
                             if run.falsified else run.simulations, "time": round(run.seconds, 3),
                             "input": target.space.point(run.best_u) if run.best_u is not None else None,
                             "robustness": run.best_margin if run.best_u is not None else None,
                             "confirmed": confirmed[-1], "record": rec if confirmed[-1] else None})
            row = _row(target, fz, rep, confirmed)
            rows.append(row)
            if log is not None:
                log(f"{target.name:32s} {fz:20s} falsified {row['falsification_rate']:.1f} confirmed "
                    f"{row['confirmed_rate']:.1f} median sims {row['median_simulations_to_falsify']} "
                    f"best {row['best_robustness']:.3g} ({row['seconds']:.1f} s)")
    return {"seeds": seeds, "budget": budget, "root_seed": root_seed, "falsifiers": list(falsifiers),
            "labels": {f: LABELS.get(f, f) for f in falsifiers}, "confirm": confirm,
            "rows": rows, "runs": runs, "seconds": round(time.time() - t_start, 1),
            "versions": {**output.versions(), **_tool_versions()}}


def _tool_versions() -> dict[str, str]:
    from importlib import metadata

    out = {}
    for pkg in ("psy-taliro", "rtamt"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def _num(v, spec=".3g") -> str:
    if v is None or (isinstance(v, float) and v != v):
        return "-"
    return format(v, spec)


def markdown(doc: dict[str, Any]) -> str:
    """The report: falsified formulas first, then those no falsifier falsified."""
    falsifiers = doc["falsifiers"]
    by_prop: dict[str, list[dict]] = {}
    for r in doc["rows"]:
        by_prop.setdefault(r["property"], []).append(r)
    confirmed_any = {p for p, rs in by_prop.items() if any(r["confirmed_rate"] > 0 for r in rs)}
    lines = ["# Falsifiers compared on the claims' STL requirements", "",
             f"Generated by `maglev-ftc verify --compare-falsifiers --seeds {doc['seeds']} --budget {doc['budget']}` "
             f"({doc['seconds']:g} s; PSY-TaLiRo {doc['versions'].get('psy-taliro')}, RTAMT "
             f"{doc['versions'].get('rtamt')}). ARCH-COMP style: each falsifier runs once per seed ({doc['seeds']} "
             f"seeds spawned from root {doc['root_seed']}, the same for all), at most {doc['budget']} simulations a run, "
             "minimising the formula's robustness (computed by the kernel's monitors on the integrator's accepted "
             "points; docs/verify-stl.md) and stopping at the first negative one.", "",
             "Columns per falsifier: **FR** the falsification rate (runs with a negative robustness), **conf** the "
             "rate of runs whose falsifying input the scipy oracle confirms (its trajectory violates the formula "
             "too and agrees with the kernel's, at the kernel's default tolerances or, where they disagree, at "
             "tighter ones: `verify.tolerances.CONFIRM_TOLERANCE_SCALES`, the record's `oracle.kernel_tolerance_scale`), "
             "**sims** the median number of simulations to falsify (over the "
             "falsified runs), **best** the least robustness any run found.", "",
             "How to read it beside `claims.md`: each row says what its formula is to its claim (**reads as**). "
             "*the claim*: a property of every instant of the horizon, or a time the paper itself gives; one "
             "violating trace refutes the claim. *bounded proxy*: the claim is about a limit (lim e = 0) and the "
             "formula asks |e| <= TOL_ERROR_M over the last window of the space's horizon; a run that converges "
             "slowly violates the proxy and not the claim, and a stop violates the premise 'in the gap', which no "
             "formula here states. `claims.md` judges a limit by each run's asymptotic class (docs/verify.md, "
             "\"Verdicts on limits\"): a proxy falsified here beside a claim that holds there is no contradiction, "
             "and the row says why. The verdicts are in `claims.md`.", ""]
    head = ("| property | instance | reads as | " + " | ".join(f"{doc['labels'][f]}: FR / conf / sims / best" for f in falsifiers)
            + " |")
    sep = "|---|---|---|" + "---|" * len(falsifiers)

    def table(props):
        out = [head, sep]
        for p in props:
            rs = {r["falsifier"]: r for r in by_prop[p]}
            cells = []
            for f in falsifiers:
                r = rs.get(f)
                cells.append("-" if r is None else f"{r['falsification_rate']:.1f} / {r['confirmed_rate']:.1f} / "
                             f"{_num(r['median_simulations_to_falsify'], 'g')} / {_num(r['best_robustness'])}")
            kind, why = formula_reading(p)
            why = why.replace("|", "\\|")  # |e| inside a table cell
            out.append(f"| `{p}` | {by_prop[p][0]['instance']} | {kind}: {why} | " + " | ".join(cells) + " |")
        return out

    order = list(by_prop)
    fals = [p for p in order if p in confirmed_any]
    held = [p for p in order if p not in confirmed_any]
    lines += ["## Falsified (a counterexample the oracle confirms)", ""] + (table(fals) if fals else ["none"]) + [""]
    lines += ["## Not falsified (every falsifier came back without a confirmed counterexample)", "",
              "A falsification rate above 0 here is a kernel-only violation the oracle did not confirm.", ""]
    lines += (table(held) if held else ["none"]) + [""]
    lines += ["## The formulas", "", "| property | formula |", "|---|---|"]
    for p in order:
        lines.append(f"| `{p}` | `{by_prop[p][0]['formula']}` |")
    lines += ["", "## Replay", "",
              "Every confirmed falsifying input is a record in `falsifiers.json` (`runs[*].record`: ARCH-COMP's "
              "columns instance, property, falsified, simulations, time, input; the full `--set` list; the formula "
              "and its robustness; the oracle's comparison). One per (property, falsifier) is written to "
              "`counterexamples/`; replay one with `maglev-ftc simulate --from results/verify/counterexamples/FILE`.",
              ""]
    return "\n".join(lines)


def _slug(text: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in text)


def write(doc: dict[str, Any], out_dir) -> list[Path]:
    """falsifiers.json, falsifiers.md, and counterexamples/<property>--<falsifier>.json (the first
    confirmed falsifying input of each pair)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "falsifiers.json", out / "falsifiers.md"]
    output.write_json(paths[0], {**doc, "provenance": output.provenance(seeds=doc["seeds"], budget=doc["budget"])})
    output.atomic_write_text(paths[1], markdown(doc))
    cdir = out / "counterexamples"
    seen = set()
    for r in doc["runs"]:
        key = (r["property"], r["falsifier"])
        if r["record"] and key not in seen:
            seen.add(key)
            cdir.mkdir(exist_ok=True)
            p = cdir / f"{_slug(r['property'])}--{_slug(r['falsifier'])}.json"
            output.write_json(p, {**r["record"], "provenance": output.provenance()})
            paths.append(p)
    return paths


def log_to_stderr(line: str) -> None:
    import os

    if not os.environ.get("MAGLEV_FTC_QUIET"):
        print(line, file=sys.stderr, flush=True)
