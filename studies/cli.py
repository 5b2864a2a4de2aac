"""``maglev-ftc study NAME|FILE``: run a parameter study; ``maglev-ftc study --list``."""

from __future__ import annotations

import json
import sys

from maglev import lawfiles
from maglev.cli import GAINS_LAW, read_gains
from maglev.params import Scenario

__all__ = ["register"]


def register(subparsers) -> None:
    from maglev import progress
    from .runner import DASK_CONNECT_TIMEOUT_S

    p = subparsers.add_parser(
        "study", help="run a parameter study (a built-in name or a TOML spec file)",
        description="Run a study spec through the compiled simulation core in parallel (joblib loky, or Dask), "
                    "checkpointing every chunk;\nwrite samples.csv, summary.json, figures and README.md into "
                    "./results/studies/NAME of the current directory\n(a run with --samples/--seed changed is "
                    "partial: it goes to partial-<selection>/ there and says so).",
        epilog="examples:\n  maglev-ftc study --list\n"
               "  maglev-ftc study my-study.toml --samples 64 --n-jobs 2 --out my-results\n"
               "  maglev-ftc study mass-load --gains g.json --samples 32   # g.json: maglev-ftc lmi --out g.json")
    p.add_argument("study", nargs="?", metavar="NAME|FILE", help="built-in study name or path to a .toml spec (default: none)")
    p.add_argument("--list", action="store_true", help="list the built-in studies and their questions (default: off)")
    p.add_argument("--samples", type=int, default=None, metavar="N",
                   help="number of samples (grid: total, points per dimension rescaled; Sobol indices: base N) "
                        "(default: the spec's)")
    p.add_argument("--seed", type=int, default=None, metavar="S", help="root seed (default: the spec's sampler.seed)")
    p.add_argument("--n-jobs", type=int, default=None, metavar="J",
                   help="worker processes (default: all cores; capped at the usable cores, which is said)")
    p.add_argument("--chunk-size", type=int, default=None, metavar="K", help="samples per task (default: automatic)")
    p.add_argument("--resume", action="store_true",
                   help="continue from the checkpoints in the output directory; a checkpoint that fails its "
                        "checksum or its input columns is recomputed and named on stderr, and all are recomputed "
                        "if they are of other code or 16 rows simulated again differ (default: off, start afresh)")
    p.add_argument("--strict", action="store_true",
                   help="with --resume: refuse damaged or other code's checkpoints (exit 2) instead of recomputing "
                        "them (default: off)")
    p.add_argument("--backend", choices=("loky", "dask"), default="loky",
                   help="loky worker processes here, or a Dask cluster (default: loky)")
    p.add_argument("--scheduler", default=None, metavar="ADDR",
                   help=f"Dask scheduler address, with --backend dask; refused if none answers within "
                        f"{DASK_CONNECT_TIMEOUT_S:g} s (default: none)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="output directory (default: ./results/studies/NAME of the current directory)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON, no progress bar (default: a line)")
    p.add_argument("--gains", metavar="FILE", default=None,
                   help="run the study with the passive law (eq 27) at the gains of a design document written by "
                        "'maglev-ftc lmi --out FILE' (added to the spec's base; a partial run) (default: none)")
    p.add_argument("--trust-law", action="append", default=[], metavar="LAW",
                   help="allow the spec to name this file law (file.py:NAME) or module law (package.module:NAME): "
                        "importing it runs its code, so a spec may name only built-in laws and installed entry "
                        "points unless you vouch for one here; repeatable (default: none)")
    progress.add_arguments(p)
    p.set_defaults(func=_cmd_study)


def _cmd_study(args) -> int:
    from maglev.errors import UsageError

    from .spec import builtin_names, builtin_path, load_spec, resolve_spec

    if args.list and (args.study or args.samples is not None or args.seed is not None or args.resume
                      or args.out is not None):
        raise UsageError("--list conflicts with a study name, --samples, --seed, --resume and --out: it only lists")
    if args.list:
        rows = []
        for name in builtin_names():
            sp = load_spec(builtin_path(name))
            rows.append({"name": name, "samples": sp.n_samples(), "question": sp.question})
        if args.json:
            print(json.dumps(rows, indent=2))
        else:
            for r in rows:
                print(f"{r['name']:20s} {r['samples']:6d}  {r['question']}")
        return 0
    if not args.study:
        raise UsageError("study: give a built-in study name or a spec file (or --list)")
    if args.n_jobs is not None and args.n_jobs < 1:
        raise UsageError(f"--n-jobs: must be a positive number of workers, got {args.n_jobs}")
    if args.chunk_size is not None and args.chunk_size < 1:
        raise UsageError(f"--chunk-size: must be a positive integer, got {args.chunk_size}")
    if args.scheduler and args.backend != "dask":
        raise UsageError("--scheduler: only with --backend dask")
    if args.backend == "dask" and not args.scheduler:
        raise UsageError("--scheduler: the dask backend needs a scheduler address (e.g. tcp://host:8786)")

    for law in args.trust_law:
        if not lawfiles.is_spec(law):
            raise UsageError(f"--trust-law: expected file.py:NAME or package.module:NAME, got {law!r} "
                             "(built-in laws and entry points need no trust)")
        lawfiles.trust(law)
    own = resolve_spec(args.study, samples=args.samples)   # --samples supplies a count the spec leaves out
    spec = own.with_overrides(samples=args.samples, seed=args.seed)
    if args.gains is not None:
        spec = _with_gains(spec, args.gains)
    changed = {k: v for k, v in (("samples", args.samples), ("seed", args.seed), ("gains", args.gains))
               if v is not None}
    partial = changed if spec.hash() != own.hash() else None

    from .study import run_study

    if args.strict and not args.resume:
        raise UsageError("--strict: only with --resume")

    def note(text: str) -> None:
        print(f"maglev-ftc study: {text}", file=sys.stderr, flush=True)

    run = run_study(spec, out_dir=args.out, n_jobs=args.n_jobs, resume=args.resume, backend=args.backend,
                    scheduler=args.scheduler, chunk_size=args.chunk_size, progress=True, partial=partial,
                    strict=args.strict, log=note)
    summary = json.loads((run.out_dir / "summary.json").read_text())
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    counts = ", ".join(f"{v} {k}" for k, v in summary["counts"].items() if v)
    if run.computed:
        how = (f"{run.computed} simulated now in {run.wall_s:.1f} s, {run.computed / run.wall_s:.0f}/s on "
               f"{run.n_jobs} {run.backend} jobs")
    else:
        how = "all from checkpoints"
    print(f"{spec.name}: {run.n_samples} samples ({how}): {counts}; {summary['n_failures']} failures")
    print(f"wrote {run.out_dir}/samples.csv, summary.json, README.md"
          + (f" and {len(summary['figures'])} figures" if summary["figures"] else "")
          + (" (a partial run: " + ", ".join(f"--{k} {v}" for k, v in partial.items()) + ")" if partial else ""))
    return 0


def _with_gains(spec, path: str):
    """``spec`` with its base scenario run by the passive law at the gains of the design document
    at ``path`` (maglev.cli.read_gains); a base that names another law is a conflict."""
    from dataclasses import replace

    from maglev.errors import ParameterError, UsageError

    law = spec.base.get("controller", GAINS_LAW)
    if law != GAINS_LAW:
        raise UsageError(f"--gains conflicts with the spec's base.controller = {law!r}: a gains document holds "
                         f"the gains of the {GAINS_LAW} law")
    clash = sorted(k for k in spec.base if k.startswith(f"{GAINS_LAW}."))
    if clash:
        raise UsageError(f"--gains conflicts with the spec's base.{clash[0]}: give the gains one way")
    base = {**spec.base, "controller": GAINS_LAW, **read_gains(path)}
    try:
        Scenario().with_updates(base)
    except ParameterError as err:
        raise UsageError(f"--gains: {err}") from None
    return replace(spec, base=base)
