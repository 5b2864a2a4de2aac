"""``maglev-ftc bench``: speed, memory and accuracy, side by side with the peers, in one run.

The command's parser (:func:`register`, loaded by the ``maglev-ftc`` host through the
``maglev_ftc.commands`` entry point ``verify.bench:register``) and its driver. The sections
themselves (:mod:`verify.bench.sections`) are imported when the command runs, not when the
host builds its parser: they load the peers, the oracle, hypothesis and the LMI design, which
every ``maglev-ftc --help`` would otherwise pay for (measured in tests/function_level_imports.txt).
"""

from __future__ import annotations

import json
import sys

from maglev import output, progress
from maglev.errors import UsageError

from .goals import SECTIONS
from .report import format_figure, markdown

__all__ = ["register"]


def _cmd_bench(args) -> int:
    only = args.only
    if only:
        bad = [s for s in only if s not in SECTIONS]
        if bad:
            raise UsageError(f"--only: unknown section {bad[0]!r} (allowed: {', '.join(SECTIONS)})")
    selected = [s for s in SECTIONS if not only or s in only]
    partial = {k: v for k, v in (("quick", args.quick), ("only", selected if only and len(selected) < len(SECTIONS)
                                                         else None)) if v} or None
    default = output.default_out_dir("bench")
    out_dir = output.check_out_dir(args.out if args.out is not None else
                                   (output.partial_dir(default, partial) if partial else default), "--out")
    output.refuse_partial_over_complete(out_dir, "bench.json", partial is not None)
    from . import (
        sections,  # start-up: what only a run needs, loaded once the arguments are checked
    )

    with output.locked(out_dir, "bench"), progress.bar(len(selected), "bench", unit="section", heartbeat=True) as bar:
        started = []

        def log(message: str) -> None:  # run_all calls it before each section
            if started:
                bar.update(1)
            started.append(message)
            bar.set_description_str(message.rstrip(" ."))
            progress.say(message)

        doc = sections.run_all(quick=args.quick, only=only, log=log)
        bar.update(len(selected) - bar.n)
        bar.set_description_str("bench", refresh=False)
        doc["partial"] = partial is not None
        doc["selection"] = partial
        output.write_json(out_dir / "bench.json", doc)
        output.atomic_write_text(out_dir / "bench.md", markdown(doc))
    if args.json:
        print(json.dumps(doc, indent=2))
    else:
        for r in doc["headline"]:
            met = "" if r["met"] is None else ("  ok" if r["met"] else "  NOT MET")
            print(f"{r['what'][:70]:70s} {format_figure(r['measured'], r['unit']):>16s}  {r['goal'] or '':>8s}{met}")
        print(f"wrote {out_dir}/bench.md and bench.json" + (" (a partial run)" if partial else ""))
    failed = [name for name in selected if isinstance(doc.get(name), dict) and "failed" in doc[name]]
    if failed:  # the others are measured and written; the run is still not a clean one
        print(f"maglev-ftc: bench: section(s) failed: {', '.join(failed)} (see bench.md)", file=sys.stderr)
        return 1
    return 0


def register(sub) -> None:
    p = sub.add_parser("bench", help="speed, memory and accuracy against the peers, measured in one run",
                       description=__doc__.split("\n\n")[0].replace("``maglev-ftc bench``: ", "")
                       + "\nWithout --out: ./results/bench of the current directory; a partial run (--quick, "
                         "--only) goes to partial-<selection>/ there\nand says so in bench.json (\"partial\": true).",
                       epilog="exit codes: 0 every section measured; 1 a section failed (the others are measured "
                              "and written,\nbench.md names it); 2 bad input; 130 interrupted.\n\n"
                              "examples:\n  maglev-ftc bench\n  maglev-ftc bench --quick --only single batch\n"
                              "  maglev-ftc bench --only lmi --json --out /tmp/bench")
    p.add_argument("--quick", action="store_true",
                   help="smaller samples and fewer repeats, minutes not tens of minutes; a partial run (default: off)")
    p.add_argument("--only", nargs="+", metavar="SECTION",
                   help=f"run only these sections, a partial run ({', '.join(SECTIONS)}) (default: all)")
    p.add_argument("--json", action="store_true", help="print the whole document as JSON, no progress bar (default: a table)")
    p.add_argument("--out", metavar="DIR",
                   help="where bench.md and bench.json go (default: ./results/bench of the current directory)")
    progress.add_arguments(p)
    p.set_defaults(func=_cmd_bench)


