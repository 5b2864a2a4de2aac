"""``maglev-ftc lmi``: design, certify and report the passive fault-tolerant gains.

    maglev-ftc lmi [--varpi-min X] [--alpha A] [--structure decentralized|full] [--out FILE] [--json]
    maglev-ftc lmi --limits [--alpha A] [--varpi-min X] [--structure S] [--json]
                                      # smallest certified varpi_min at A, largest alpha at X
    maglev-ftc lmi --write-default    # developer action, from the root of a source checkout:
                                      # regenerate results/lmi/gains.json and maglev/data/passive_gains.json
    maglev-ftc lmi --report           # write ./results/lmi/report.json of the current directory
                                      # (limits, designed gains and the paper's K_f in simulation)

Exit codes: 0 certified; 1 infeasible or uncertified (the message names the limit found);
2 bad arguments (raised as :class:`maglev.errors.UsageError`, which the CLI host prints as one
line).
"""

from __future__ import annotations

import json
import math
import sys

from maglev.errors import UsageError

__all__ = ["register", "cli_document"]


def register(subparsers) -> None:
    from maglev import progress

    p = subparsers.add_parser(
        "lmi", help="LMI design + exact certificate of the passive fault-tolerant gains",
        description="Design the passive fault-tolerant gains by LMI and certify them exactly (rational arithmetic).\n"
                    "--limits, --report and --write-default are separate actions: give at most one.\n"
                    "Exit 0 certified, 1 infeasible or uncertified (the message names the limit), 2 bad arguments.",
        epilog="examples:\n  maglev-ftc lmi\n  maglev-ftc lmi --varpi-min 0.3 --alpha 5 --json\n"
               "  maglev-ftc lmi --limits --structure full")
    p.add_argument("--varpi-min", type=float, default=None, metavar="X",
                   help="lower end of the effectiveness box [X, 1] for both actuators, dimensionless "
                        "(default: 0.4, lmi.design.DEFAULT)")
    p.add_argument("--alpha", type=float, default=None, metavar="A",
                   help="decay rate [1/s] (default: 10, lmi.design.DEFAULT)")
    p.add_argument("--structure", default=None, metavar="decentralized|full",
                   help="decentralized (eq 27) or full (mirror-symmetric full state feedback) "
                        "(default: decentralized, lmi.design.DEFAULT)")
    p.add_argument("--out", metavar="FILE",
                   help="also write the full design document (gains.json shape) to FILE (default: write nothing)")
    p.add_argument("--json", action="store_true", help="print one JSON object (default: a readable summary)")
    p.add_argument("--limits", action="store_true",
                   help="bisect the smallest certified varpi_min at --alpha and the largest alpha at --varpi-min "
                        "(default: off)")
    p.add_argument("--write-default", action="store_true",
                   help="developer action, from a source checkout's root: regenerate results/lmi/gains.json and "
                        "maglev/data/passive_gains.json from the default design (default: off)")
    p.add_argument("--report", action="store_true",
                   help="write ./results/lmi/report.json of the current directory (limits, designed gains and "
                        "the paper's K_f in simulation) (default: off)")
    progress.add_arguments(p)
    p.set_defaults(func=_cmd_lmi)


def _refuse_conflicts(args) -> None:
    """At most one action; an action's output flags only where it has that output."""
    actions = [f for f, on in (("--limits", args.limits), ("--report", args.report),
                               ("--write-default", args.write_default)) if on]
    if len(actions) > 1:
        raise UsageError(f"{actions[0]} conflicts with {actions[1]}: give one action")
    if actions and args.out is not None:
        raise UsageError(f"--out conflicts with {actions[0]}: --out takes the design document of a plain "
                         "'maglev-ftc lmi' run")
    if args.json and actions and actions[0] != "--limits":
        raise UsageError(f"--json conflicts with {actions[0]}: it writes files and prints where")


def _validated(args):
    from .design import DEFAULT
    from .synthesis import STRUCTURES

    wm = DEFAULT.varpi_min if args.varpi_min is None else args.varpi_min
    al = DEFAULT.alpha if args.alpha is None else args.alpha
    st = DEFAULT.structure if args.structure is None else args.structure
    if not (math.isfinite(wm) and 0.0 < wm <= 1.0):
        raise UsageError(f"--varpi-min: must be in (0, 1] (effectiveness of a partly failed actuator), got {wm:g}")
    if not (math.isfinite(al) and al >= 0.0):
        raise UsageError(f"--alpha: must be a finite decay rate >= 0 [1/s], got {al:g}")
    if st not in STRUCTURES:
        raise UsageError(f"--structure: must be {'|'.join(STRUCTURES)}, got {st!r}")
    if (args.write_default or args.report) and (args.varpi_min is not None or args.alpha is not None
                                                or args.structure is not None):
        raise UsageError("--write-default/--report: use the default design (lmi/design.py DEFAULT); "
                         "drop --varpi-min/--alpha/--structure")
    return wm, al, st


def cli_document(res) -> dict:
    """The JSON shape of ``maglev-ftc lmi --json`` (issue 4)."""
    from .paper_kf import evaluate_linear

    s = res.synthesis
    return {
        "status": res.status,
        "K": None if res.K is None else res.K.tolist(),
        "varpi_min": res.spec.varpi_min,
        "alpha": res.spec.alpha,
        "structure": res.spec.structure,
        "vertices": [{"varpi": v["varpi"], "max_real_eig": v["max_real_eig"]} for v in res.vertices],
        "paper_kf": [{"interpretation": r["interpretation"], "max_real_eig_nominal": r["max_real_eig_nominal"],
                      "stabilizes": r["stabilizes"]} for r in evaluate_linear(res.model)],
        "solver": dict(s.solver),
    }


def _limit_message(res) -> str:
    from .limits import largest_alpha, smallest_varpi_min

    sp = res.spec
    lim = smallest_varpi_min(sp.alpha, sp.structure, base=sp)
    if lim.feasible is not None:
        return (f"{res.status}: no certified {sp.structure} gain at alpha = {sp.alpha:g} 1/s for varpi in "
                f"[{sp.varpi_min:g}, 1]; smallest certified varpi_min at this alpha: {lim.feasible:.4g} "
                f"(bisection, infeasible at {lim.infeasible:.4g})")
    la = largest_alpha(1.0, sp.structure, base=sp)
    tail = (f"largest certified alpha at varpi_min = 1: {la.feasible:.4g} 1/s" if la.feasible is not None
            else "not even alpha = 0 at varpi_min = 1 is certified")
    return (f"{res.status}: no certified {sp.structure} gain at alpha = {sp.alpha:g} 1/s for any varpi_min "
            f"in (0, 1]; {tail}")


def _print_human(res, doc) -> None:
    sp = res.spec
    print(f"LMI design: {sp.structure}, varpi in [{sp.varpi_min:g}, 1]^2, alpha = {sp.alpha:g} 1/s -> {res.status}")
    s = res.synthesis
    print(f"solver: {s.solver.get('name')} {s.solver.get('version')} status {s.status} "
          f"({s.solve_time_s * 1e3:.0f} ms)")
    if res.K is not None:
        g = res.gains()
        print(f"K (Delta i = K x, SI): kp = {g['kp']:g} A/m, kd = {g['kd']:g} A s/m, "
              f"kp_cross = {g['kp_cross']:g} A/m, kd_cross = {g['kd_cross']:g} A s/m")
        print(f"peak |Delta i| on the invariant ellipsoid: {s.current_bound_a:.3g} A (budget {s.current_cap_a:.3g} A)")
        c = res.certificate
        print(f"certificate (exact, rational): passed = {c.passed}, relative margin {c.margin:g} "
              f"(achieved {c.achieved_margin:.3g})")
        for v in res.vertices:
            print(f"  vertex varpi = ({v['varpi'][0]:g}, {v['varpi'][1]:g}): max Re(eig) = {v['max_real_eig']:.4g} 1/s")
    print("paper's K_f = [1233.1 897] (linearisation at varpi = 1):")
    for r in doc["paper_kf"]:
        print(f"  {r['interpretation']:34s} max Re(eig) = {r['max_real_eig_nominal']:11.4g} 1/s  "
              f"{'stable' if r['stabilizes'] else 'UNSTABLE'}")


def _cmd_lmi(args) -> int:
    _refuse_conflicts(args)
    wm, al, st = _validated(args)
    from maglev import output

    out = None
    if args.out is not None:
        if args.limits or args.report or args.write_default:
            raise UsageError("--out: only the design itself is written there; drop it with "
                             "--limits/--report/--write-default")
        out = output.check_out_file(args.out, "--out")   # before the (seconds-long) design

    from .design import DATA_PATH, GAINS_PATH, design_and_certify, gains_document, write_default

    if args.limits:
        from .limits import largest_alpha, smallest_varpi_min

        a = smallest_varpi_min(al, st)
        b = largest_alpha(wm, st)
        if args.json:
            print(json.dumps(output.to_jsonable({"smallest_varpi_min": a.to_dict(), "largest_alpha": b.to_dict()}),
                             indent=2))
        else:
            fa = "none in (0, 1]" if a.feasible is None else f"{a.feasible:.4g} (infeasible at {a.infeasible:.4g})"
            fb = "not even 0" if b.feasible is None else (
                f"{b.feasible:.4g} 1/s (infeasible at {b.infeasible:.4g})" if b.infeasible is not None
                else f">= {b.feasible:.4g} 1/s")
            print(f"{st}: smallest certified varpi_min at alpha = {al:g} 1/s: {fa}")
            print(f"{st}: largest certified alpha at varpi_min = {wm:g}: {fb}")
        return 0
    if args.report:
        from .report import write_report

        from pathlib import Path

        path = write_report(Path.cwd())
        print(f"wrote {path}")
        return 0
    if args.write_default:
        res = write_default(output.require_source_checkout("lmi --write-default"))
        print(f"wrote {GAINS_PATH} and {DATA_PATH} ({res.status}; kp = {res.gains()['kp']:g} A/m, "
              f"kd = {res.gains()['kd']:g} A s/m)")
        return 0
    res = design_and_certify(wm, al, st)
    doc = cli_document(res)
    if out is not None:
        output.write_json(out, gains_document(res))
    if args.json:
        print(json.dumps(output.to_jsonable(doc), indent=2))
    else:
        _print_human(res, doc)
    if not res.certified:
        print(f"maglev-ftc lmi: {_limit_message(res)}", file=sys.stderr)
        return 1
    return 0
