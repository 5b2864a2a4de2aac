"""``maglev-ftc bench``: speed, memory and accuracy, side by side with the peers, in one run.

The command's parser (:func:`register`, loaded by the ``maglev-ftc`` host through the
``maglev_ftc.commands`` entry point ``verify.bench:register``) and its driver. The sections
themselves (:mod:`verify.bench.sections`) are imported when the command runs, not when the
host builds its parser: they load the peers, the oracle, hypothesis and the LMI design, which
every ``maglev-ftc --help`` would otherwise pay for (measured in tests/function_level_imports.txt).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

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

    order = list(only) if only else list(SECTIONS)  # the order run_all measures them in
    last = _last_sections(out_dir, order, args.quick)
    clock = _SectionClock(order, last) if last is not None else None
    with (output.locked(out_dir, "bench"),
          progress.bar(len(selected), "bench", unit="section", heartbeat=True, estimate=clock) as bar):
        started = []

        def log(message: str) -> None:  # run_all calls it before each section
            if clock is not None:
                clock.start()
            bar.set_description_str(message.rstrip(" ."))
            if started:  # the line it prints names the section that starts, and its estimate
                bar.update(1)
            started.append(message)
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


def _last_sections(out_dir, order: list[str], quick: bool) -> dict[str, float] | None:
    """Each section's wall time in the bench.json of ``out_dir`` that this run replaces, if that
    run was as quick as this one and timed every section of ``order``; else None. Read as data,
    and only as the time-left estimate's prior: an unreadable, oversized or odd file is no
    estimate, never an error."""
    doc = output.read_earlier_json(Path(out_dir) / "bench.json")
    try:
        if doc["quick"] is not bool(quick):
            return None
        times = {name: doc["sections"][name]["wall_s"] for name in order}
    except (KeyError, TypeError, AttributeError):
        return None
    if not all(type(t) in (int, float) and math.isfinite(t) and t >= 0 for t in times.values()):
        return None
    return {name: float(t) for name, t in times.items()} if sum(times.values()) > 0 else None


class _SectionClock:
    """The time left of a bench run, for its progress line off a terminal. The sections differ
    in cost by more than 100x (the first, the cold compiles, is a third of a full run), so the
    count cannot tell: the time left is the last run's times of the sections after the current one
    (``last``, :func:`_last_sections`) plus what is left of the current one's, all at this run's
    pace over the sections done (before the first is done: the last run's pace). A section that
    overruns its time counts as ending now. The bar calls it with its elapsed time; the section
    starts are read from the same clock (:data:`maglev.progress._clock`)."""

    def __init__(self, order: list[str], last: dict[str, float]):
        self._order, self._last = order, last
        self._t0 = progress._clock()
        self._k = -1          # the section under way (its index in order)
        self._started = 0.0   # when it started, in the bar's elapsed time

    def start(self) -> None:
        """The next section starts now."""
        self._k += 1
        self._started = progress._clock() - self._t0

    def __call__(self, elapsed: float) -> float | None:
        if self._k < 0:
            return sum(self._last[name] for name in self._order)
        if self._k >= len(self._order):
            return None
        done = sum(self._last[name] for name in self._order[:self._k])
        pace = self._started / done if done > 0 else 1.0
        after = sum(self._last[name] for name in self._order[self._k + 1:])
        current = self._last[self._order[self._k]]
        return pace * after + max(pace * current - (elapsed - self._started), 0.0)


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


