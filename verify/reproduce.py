"""``maglev-ftc reproduce``: the paper's Experiments 1 and 2 (Section 5, Figs 4-17) side by side
with the design model (eq 12) and the realistic model (eq 9 + current loop + sampled control +
sensor, :data:`maglev.presets.REALISTIC`).

This module is the command and the orchestration of one reproduction: the runs
(:mod:`verify.reproduction.runs`), the table of the paper's seven reported figures judged under
:data:`TOLERANCE` (:mod:`~verify.reproduction.judging`, :mod:`~verify.reproduction.markdown`),
the figures (:mod:`verify.figures`), the calibration of the non-idealities that would explain the
rest (:mod:`verify.calibrate`), and the generated block of docs/reproduce.md
(:mod:`~verify.reproduction.docpage`).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

from maglev import output, progress
from maglev.errors import UsageError
from maglev.paper import REPORTED as PAPER_NUMBERS

from .calibrate import calibrate as run_calibration
from .calibrate import load_calibration, write_calibration
from .figures import PAPER_FIGURES, draw_all, figure_file
from .reproduction.docpage import DOC_BEGIN, DOC_END, DOC_FIGURES, DOC_PAGE, docs_block, output_root, update_doc
from .reproduction.judging import ROWS, claim_rows, design_column, judge
from .reproduction.markdown import render_table_md
from .reproduction.runs import (CASES, CONTROLLERS, EXPERIMENTS, MODELS, SEED_ROOT, TOLERANCE, CaseRun, Tolerance,
                                case_scenario, controller_updates, error_at_fault_pct, lmi_gains, run_key,
                                run_matrix, runs_document, spawn_seeds, summarize)

# The rooms' names are re-exported: this module is the reproduction's public face (the tests and
# scripts reach them as ``verify.reproduce.X``).
__all__ = ["reproduce", "register", "TOLERANCE", "Tolerance", "CONTROLLERS", "MODELS", "EXPERIMENTS", "CASES",
           "SEED_ROOT", "CaseRun", "case_scenario", "controller_updates", "error_at_fault_pct", "lmi_gains",
           "run_key", "run_matrix", "runs_document", "spawn_seeds", "summarize", "ROWS", "claim_rows",
           "design_column", "judge", "render_table_md", "DOC_BEGIN", "DOC_END", "DOC_FIGURES", "DOC_PAGE",
           "docs_block", "output_root", "update_doc"]


def reproduce(out_dir: Path, quick: bool = False, figures: bool = True, calibrate: bool = True,
              n_threads: int | None = None, log=print, partial: dict | None = None) -> dict[str, Any]:
    """Run everything, write table.md/table.json (+ figures, calibration) to ``out_dir``.
    ``log(message)`` after each stage (runs, figures, calibration). ``partial``: the flags that
    made this a partial run (None: complete), recorded in table.json and table.md."""
    t0 = time.perf_counter()
    runs = run_matrix(n_threads=n_threads)
    rows = claim_rows(runs)
    t_runs = time.perf_counter() - t0
    log(f"simulated {len(runs)} runs in {t_runs:.1f} s")
    doc: dict[str, Any] = {
        "tolerance": {**asdict(TOLERANCE), "text": TOLERANCE.describe()},
        "paper_numbers": dict(PAPER_NUMBERS),
        "controllers": CONTROLLERS,
        "lmi_gains": lmi_gains(),
        "models": {"design": "eq (12), current as input (maglev defaults)",
                   "realistic": "maglev.presets.REALISTIC applied with apply_preset(sc, 'realistic')"},
        "rows": rows,
        "runs": runs_document(runs),
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    if figures:
        t1 = time.perf_counter()
        doc["figures"] = draw_all(runs, out_dir)
        log(f"drew {len(doc['figures'])} figures in {time.perf_counter() - t1:.1f} s")
    if not calibrate and (out_dir / "calibration.json").exists():
        # Keep pointing at the calibration already there (its own provenance says what made it).
        doc["calibration"] = {"file": "calibration.json",
                              "best": load_calibration(out_dir / "calibration.json").get("best"), "rerun": False}
    if calibrate:
        t1 = time.perf_counter()
        cal = run_calibration(quick=quick, n_threads=n_threads)
        write_calibration(cal, out_dir)
        doc["calibration"] = {"file": "calibration.json", "best": cal.get("best")}
        log(f"calibration ({'quick' if quick else 'full'} grid) in {time.perf_counter() - t1:.1f} s")
    flags = [f for f, on in ((" --quick", quick), (" --no-figures", not figures),
                             (" --no-calibrate", not calibrate)) if on]
    doc["provenance"] = output.provenance(command="maglev-ftc reproduce" + "".join(flags),
                                          elapsed_s=time.perf_counter() - t0)
    doc["partial"] = partial is not None
    doc["selection"] = partial
    output.write_json(out_dir / "table.json", doc)
    note = ("**Partial run** (" + ", ".join("--" + k for k in partial) + "): not the complete reproduction "
            "(`maglev-ftc reproduce`).\n\n") if partial else ""
    output.atomic_write_text(out_dir / "table.md", "# Paper reproduction: the paper's figures against simulation\n\n"
                             + note + render_table_md(rows))
    return doc


def _cmd_reproduce(args) -> int:
    if args.threads is not None and args.threads < 1:
        raise UsageError("--threads: must be a positive integer")
    if args.docs_only:
        given = [f for f, on in (("--quick", args.quick), ("--no-figures", args.no_figures),
                                 ("--no-calibrate", args.no_calibrate), ("--threads", args.threads is not None),
                                 ("--json", args.json)) if on]
        if given:
            raise UsageError(f"--docs-only conflicts with {given[0]}: it runs nothing, it rebuilds {DOC_PAGE}'s block")
    if args.quick and args.no_calibrate:
        raise UsageError("--quick conflicts with --no-calibrate: --quick only coarsens the calibration grid")
    if args.docs_only:
        root = output.require_source_checkout("reproduce --docs-only")
        out = Path(args.out) if args.out else root / "results" / "paper"
        interp = out / "interpretation.md"
        if not (out / "table.md").exists() or not interp.exists():
            raise UsageError(f"--docs-only: needs {out}/table.md (run 'maglev-ftc reproduce') and a "
                             f"hand-written {interp}")
        update_doc(docs_block(out.resolve(), interp.read_text()), root / DOC_PAGE)
        print(f"updated the reproduce block of {DOC_PAGE}")
        return 0
    partial = {k: True for k, on in (("quick", args.quick), ("no-figures", args.no_figures),
                                     ("no-calibrate", args.no_calibrate)) if on} or None
    default = output.default_out_dir("paper")
    out = output.check_out_dir(args.out if args.out is not None else
                               (output.partial_dir(default, partial) if partial else default), "--out")
    output.refuse_partial_over_complete(out, "table.json", partial is not None)
    stages = 1 + (not args.no_figures) + (not args.no_calibrate)
    with output.locked(out, "reproduce"), progress.bar(stages, "reproduce", unit="stage", heartbeat=True) as bar:
        def log(message: str) -> None:
            bar.update(1)
            progress.say(f"reproduce: {message}")

        doc = reproduce(out, quick=args.quick, figures=not args.no_figures, calibrate=not args.no_calibrate,
                        n_threads=args.threads, log=log, partial=partial)
        drawn = {Path(f["file"]).name for f in doc.get("figures", []) if isinstance(f, dict) and f.get("file")}
        for path in output.remove_stale(out, {figure_file(n) for n in PAPER_FIGURES}, drawn):
            progress.say(f"reproduce: removed {path} (a figure this run did not draw)")
    if args.json:
        print(json.dumps(output.to_jsonable({k: doc[k] for k in ("tolerance", "rows", "calibration", "partial",
                                                                 "selection") if k in doc}), indent=2))
    else:
        print(render_table_md(doc["rows"]))
        print(f"wrote {out}/table.md, table.json" + (", fig*.png" if not args.no_figures else "")
              + (", calibration.json/.md" if not args.no_calibrate else "")
              + (" (a partial run: " + ", ".join("--" + k for k in partial) + ")" if partial else ""))
    return 0


def _first_line() -> str:
    line = __doc__.splitlines()[0].replace("``maglev-ftc reproduce``: ", "")
    return line[:1].upper() + line[1:]


def register(sub) -> None:
    p = sub.add_parser("reproduce", help="the paper's Experiments 1-2 against the design and realistic models",
                       description=_first_line() + ".\nWithout --out: ./results/paper of the current "
                       "directory; a partial run (--quick, --no-figures, --no-calibrate)\ngoes to "
                       "partial-<flags>/ there and says so in table.json (\"partial\": true) and table.md.",
                       epilog="examples:\n  maglev-ftc reproduce\n  maglev-ftc reproduce --quick --out /tmp/paper\n"
                              "  maglev-ftc reproduce --no-calibrate --json")
    p.add_argument("--out", metavar="DIR",
                   help="output directory (default: ./results/paper of the current directory)")
    p.add_argument("--json", action="store_true", help="print the table (and calibration) as JSON, no progress bar "
                                                       "(default: a markdown table)")
    p.add_argument("--quick", action="store_true",
                   help="a coarse calibration grid (most of a full run's time is the grid); a partial run (default: off, the full grid)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures; a partial run (default: off)")
    p.add_argument("--no-calibrate", action="store_true", help="skip the calibration search; a partial run (default: off)")
    p.add_argument("--threads", type=int, default=None, metavar="N",
                   help="threads for batch runs (default: numba's, all cores)")
    p.add_argument("--docs-only", action="store_true",
                   help="developer action, from the source checkout's root: only rebuild docs/reproduce.md's "
                        "generated block from the results in --out and their interpretation.md (default: off)")
    progress.add_arguments(p)
    p.set_defaults(func=_cmd_reproduce)
