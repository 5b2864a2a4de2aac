"""``maglev-ftc``: a thin shell over the packages' functions.

Every number printed here comes from a function a test can call. Bad input ends with a
one-line message naming the parameter and what is allowed, exit code 2, no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import sys
from typing import Any, Sequence

from .params import ParameterError, Scenario, parse_value, settable_parameters

# Subcommands that live in the other top-level packages: each module has register(subparsers).
_PLUGIN_MODULES = ("maglev.bench", "lmi.cli", "verify.cli", "verify.reproduce", "studies.cli")


class UsageError(Exception):
    """A command-line mistake: printed as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line instead of usage + message
        raise UsageError(f"{self.prog}: {message}")


def _fault_updates(spec: str) -> dict[str, Any]:
    """``SIDE:DEGREE@TIME[,ramp=S][,period=S,duty=F][,stuck=A]`` to parameter updates."""
    head, *opts = spec.split(",")
    try:
        side, rest = head.split(":", 1)
        degree_s, time_s = rest.split("@", 1)
        degree, time = float(degree_s), float(time_s)
    except ValueError:
        raise UsageError(f"--fault: expected SIDE:DEGREE@TIME (e.g. left:0.5@5), got {spec!r}") from None
    if side not in ("left", "right"):
        raise UsageError(f"--fault: side must be left|right, got {side!r}")
    sec = f"fault_{side}"
    upd: dict[str, Any] = {f"{sec}.kind": "abrupt", f"{sec}.degree": degree, f"{sec}.time": time}
    for opt in opts:
        key, _, val = opt.partition("=")
        try:
            num = float(val)
        except ValueError:
            raise UsageError(f"--fault: option {opt!r} needs a number (ramp=S, period=S, duty=F, stuck=A)") from None
        if key == "ramp":
            upd[f"{sec}.kind"], upd[f"{sec}.duration"] = "ramp", num
        elif key in ("period", "duty"):
            upd[f"{sec}.kind"], upd[f"{sec}.{key}"] = "intermittent", num
        elif key == "stuck":
            upd[f"{sec}.stuck"] = num
        else:
            raise UsageError(f"--fault: unknown option {key!r} (allowed: ramp, period, duty, stuck)")
    return upd


def parse_set(items: Sequence[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep:
            raise UsageError(f"--set: expected KEY=VALUE, got {item!r}")
        out[name.strip()] = parse_value(name.strip(), text.strip())
    return out


def add_scenario_arguments(p: argparse.ArgumentParser) -> None:
    """The options that build a Scenario, shared by every subcommand that simulates."""
    p.add_argument("--controller", choices=("adaptive", "passive"), default=None)
    p.add_argument("--reference", choices=("liftoff", "step", "sine"), default=None)
    p.add_argument("--model", choices=("simplified", "full"), default=None)
    p.add_argument("--fault", action="append", default=[], metavar="SIDE:DEGREE@TIME",
                   help="e.g. left:0.5@5; options ,ramp=S ,period=S,duty=F ,stuck=A; one per side")
    p.add_argument("--t-end", type=float, default=None, metavar="SECONDS")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="any parameter by dotted name (see 'maglev-ftc params')")


def scenario_from_args(args, base: Scenario | None = None) -> Scenario:
    upd: dict[str, Any] = {}
    if args.controller:
        upd["controller"] = args.controller
    if args.reference:
        upd["reference.kind"] = args.reference
    if args.model:
        upd["model.plant"] = args.model
    if args.t_end is not None:
        upd["solver.t_end"] = args.t_end
    if args.seed is not None:
        upd["seed"] = args.seed
    sides = set()
    for spec in args.fault:
        f = _fault_updates(spec)
        side = next(iter(f)).split(".")[0]
        if side in sides:
            raise UsageError(f"--fault: one fault per side ({side} given twice)")
        sides.add(side)
        upd.update(f)
    upd.update(parse_set(args.set))
    return (base or Scenario()).with_updates(upd)


# ---------------------------------------------------------------------------------------------
# simulate, params
# ---------------------------------------------------------------------------------------------


def _cmd_simulate(args) -> int:
    from . import output
    from .simulate import simulate

    sc = scenario_from_args(args)
    res = simulate(sc, record=True)
    doc = dict(res.metrics)
    doc["params"] = res.params()
    doc["versions"] = output.versions()
    if args.out:
        from pathlib import Path

        out = Path(args.out)
        output.write_csv(out / "trajectory.csv", res.signals)
        output.write_json(out / "metrics.json", {**doc, "provenance": output.provenance()})
        output.plot_trajectory(res, out / "trajectory.png")
    if args.json:
        print(json.dumps(output.to_jsonable(doc), indent=2))
    else:
        _print_metrics(res)
        if args.out:
            print(f"wrote {args.out}/trajectory.csv, metrics.json, trajectory.png")
    return 0


def _fmt(v, unit="", scale=1.0, digits=4):
    if v is None:
        return "-"
    return f"{v * scale:.{digits}g}{unit}"


def _print_metrics(res) -> None:
    m = res.metrics
    print(f"status: {m['status']} (t = {m['t_end_s']:.4g} s, RK4 dt = {res.dt:.3g} s); "
          f"Assumption 1 held: {m['assumption1_held']}")
    rows = [("peak error after fault", "peak_error_pct_after_fault", " %", 1.0),
            ("final error", "final_error_m", " mm", 1e3), ("tail error", "tail_error_m", " mm", 1e3),
            ("min gap", "min_gap_m", " mm", 1e3), ("max gap", "max_gap_m", " mm", 1e3),
            ("reach time", "reach_time_s", " s", 1.0), ("settling time", "settling_time_s", " s", 1.0),
            ("settling after fault", "settling_time_after_fault_s", " s", 1.0),
            ("overshoot", "overshoot_pct", " %", 1.0), ("max current", "max_current_a", " A", 1.0),
            ("final zeta_hat", "zeta_hat_final", " kg", 1.0), ("infeasible steps", "infeasible_steps", "", 1.0)]
    left, right = m["magnets"]
    print(f"{'':24s}{'left':>14s}{'right':>14s}")
    for label, key, unit, scale in rows:
        print(f"{label:24s}{_fmt(left[key], unit, scale):>14s}{_fmt(right[key], unit, scale):>14s}")
    print(f"Lyapunov V: initial {_fmt(m['v_initial'])}, final {_fmt(m['v_final'])}, "
          f"largest increase inside a constant-fault segment {_fmt(m['v_max_increase'])}")


def _cmd_params(args) -> int:
    rows = settable_parameters()
    if args.json:
        print(json.dumps([{k: (("inf" if isinstance(v, float) and math.isinf(v) else v))
                           for k, v in r.items()} for r in rows], indent=2))
        return 0
    for r in rows:
        d = r["default"]
        d = "unset" if d is None else d
        print(f"{r['name']:30s} {str(d):>12s} {r['unit']:12s} {r['doc']}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="maglev-ftc", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    p = sub.add_parser("simulate", help="simulate one scenario and print its metrics")
    add_scenario_arguments(p)
    p.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    p.add_argument("--out", metavar="DIR", help="write trajectory.csv, metrics.json and trajectory.png")
    p.set_defaults(func=_cmd_simulate)
    p = sub.add_parser("params", help="list every settable parameter with unit and default")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_cmd_params)
    for name in _PLUGIN_MODULES:
        try:
            mod = importlib.import_module(name)
        except ModuleNotFoundError as err:
            if err.name != name:  # a real missing dependency, not an absent plugin
                raise
            continue
        mod.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args) or 0)
    except (UsageError, ParameterError) as err:
        print(f"maglev-ftc: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("maglev-ftc: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
