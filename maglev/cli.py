"""``maglev-ftc``: the command-line host.

It defines the two commands of the core (``simulate``, ``params``) and hosts the others, which
each package contributes through the entry-point group ``maglev_ftc.commands`` (``lmi``,
``verify``, ``reproduce``, ``study``, ``bench``): the core never imports those packages, it finds
them. Every number printed comes from a function a test can call. Bad input ends with one line
on stderr naming the parameter or flag and what is allowed, exit code 2, no traceback; an
interrupted command exits 130.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import re
import sys
from pathlib import Path
from typing import Any, Sequence

from . import _startup, lawfiles
from .errors import Interrupted, OutputError, ParameterError, UsageError
from .kernelgen import cache_root
from .output import unwritable
from .params import Plant, Scenario, parse_value, settable_parameters
from .sections import parse_number
from .vocabulary import metric

__all__ = ["main", "build_parser", "add_scenario_arguments", "scenario_from_args", "parse_set",
           "COMMAND_GROUP", "UsageError", "fault_updates", "gains_updates", "read_gains", "read_gains_file", "nominal_note",
           "parse_fail_on", "EXIT_FAIL_ON"]

#: Exit code of ``simulate --fail-on`` when the run ended with one of the listed statuses (and of
#: ``verify --fail-on``): 0 is a run that did not, 2 bad input, 130 an interrupt.
EXIT_FAIL_ON = 1

COMMAND_GROUP = "maglev_ftc.commands"


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2 through UsageError) and help that keeps the
    layout of the description and of the examples in the epilog (also for the parsers the
    packages add through the entry-point group)."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", argparse.RawDescriptionHelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):  # one line instead of usage + message
        raise UsageError(f"{self.prog}: {message}")

    def _print_message(self, message, file=None):
        # argparse's own swallows an OSError: --help > /dev/full exited 0 with the help lost
        if message:
            (file or sys.stderr).write(message)


_FORMATTER = argparse.RawDescriptionHelpFormatter


def _examples(*lines: str) -> str:
    return "examples:\n" + "\n".join(f"  {ln}" for ln in lines)


def fault_updates(spec: str) -> dict[str, Any]:
    """``SIDE:DEGREE@TIME[,ramp=S][,period=S,duty=F][,stuck=A]`` to parameter updates."""
    if not spec.isascii() or "_" in spec:  # float() would read other scripts' digits and 1_000
        raise UsageError(f"--fault: numbers must be plain decimal ASCII digits (no underscores), got {spec!r}")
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
    seen: set[str] = set()
    for opt in opts:
        key, sep, val = opt.partition("=")
        if not sep:
            raise UsageError(f"--fault: option {opt!r} needs a value (ramp=S, period=S, duty=F, stuck=A)")
        if key in seen:
            raise UsageError(f"--fault: option {key!r} given twice in {spec!r}")
        seen.add(key)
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
    if "ramp" in seen and seen & {"period", "duty"}:
        raise UsageError(f"--fault: ramp= and period=/duty= are different fault kinds; give one, got {spec!r}")
    return upd


def parse_set(items: Sequence[str]) -> dict[str, Any]:
    """``--set KEY=VALUE`` items to updates; the same key twice with different values is a
    conflict."""
    out: dict[str, Any] = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise UsageError(f"--set: expected KEY=VALUE, got {item!r}")
        value = parse_value(name, text.strip())
        if name in out and out[name] != value:
            raise UsageError(f"--set: {name} given twice ({out[name]!r} and {value!r})")
        out[name] = value
    return out


def number_arg(text: str) -> float:
    """argparse ``type=`` for a float flag: plain ASCII decimal only (float() also reads other
    scripts' digits and underscores)."""
    try:
        return parse_number("", text)
    except ParameterError as err:
        raise argparse.ArgumentTypeError(err.detail) from None


def integer_arg(text: str) -> int:
    """argparse ``type=`` for an integer flag, as :func:`number_arg`."""
    try:
        return parse_number("", text, integer=True)
    except ParameterError as err:
        raise argparse.ArgumentTypeError(err.detail) from None


def add_trust_argument(p: argparse.ArgumentParser) -> None:
    """``--trust-law LAW``: let a record, a spec or ``--set`` name this file or module law."""
    p.add_argument("--trust-law", action="append", default=[], metavar="LAW",
                   help="allow a record (--from), a study spec or --set to name this file law (file.py:NAME) or "
                        "module law (package.module:NAME): importing it runs its code, so data may name only "
                        "built-in laws and installed entry points unless you vouch for one here; repeatable "
                        "(default: none)")


def _is_file(path: str) -> bool:
    try:
        return Path(path).expanduser().is_file()
    except (OSError, ValueError):   # a NUL byte, a name too long
        return False


def trust_laws(args) -> None:
    """The laws the user named on the command line (``--controller``, ``--trust-law``) are trusted."""
    for spec in getattr(args, "trust_law", None) or []:
        if not lawfiles.is_spec(spec):
            raise UsageError(f"--trust-law: expected file.py:NAME or package.module:NAME, got {spec!r} "
                             "(built-in laws and entry points need no trust)")
        target = spec.rpartition(":")[0]
        if target.endswith(".py") and not _is_file(target):
            # a typo here would leave the record's law refused with a hint to trust what was trusted
            raise UsageError(f"--trust-law: no law file {lawfiles._short(target)!r} (a file law must exist to be "
                             "trusted)")
        lawfiles.trust(spec)
    ctl = getattr(args, "controller", None)
    if ctl and lawfiles.is_spec(ctl):
        lawfiles.trust(ctl)


def add_scenario_arguments(p: argparse.ArgumentParser) -> None:
    """The options that build a Scenario, shared by every subcommand that simulates."""
    p.add_argument("--controller", default=None, metavar="LAW",
                   help="control law: adaptive (eqs 19-21), passive (eq 27), a registered name, "
                        "or package.module:NAME / file.py:NAME (default: adaptive)")
    p.add_argument("--reference", choices=("liftoff", "step", "sine"), default=None,
                   help="reference x_d: liftoff quintic, step, or the Experiment-2 sine (default: liftoff)")
    p.add_argument("--model", choices=("simplified", "full"), default=None,
                   help="plant: simplified = design model eq (12), full = eq (9) (default: simplified)")
    p.add_argument("--fault", action="append", default=[], metavar="SIDE:DEGREE@TIME",
                   help="actuator fault, e.g. left:0.5@5 (degree in [0, 1], time in s); options "
                        ",ramp=S | ,period=S,duty=F ; ,stuck=A; one per side (default: none)")
    p.add_argument("--t-end", type=number_arg, default=None, metavar="S",
                   help="simulated horizon [s] (default: 15)")
    p.add_argument("--seed", type=integer_arg, default=None, metavar="N",
                   help="root seed of noise and track phases (default: 0)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="any parameter by dotted name, repeatable (see 'maglev-ftc params'; default: none)")
    add_trust_argument(p)
    p.add_argument("--tolerance-scale", type=number_arg, default=None, metavar="F",
                   help="multiply solver.rtol and every solver.atol.* by F (after --set): the way to "
                        "tighten a run, since rtol alone leaves the small states at their atol (default: 1)")
    p.add_argument("--gains", metavar="FILE", default=None,
                   help="run the passive law (eq 27) with the gains of a design document written by "
                        "'maglev-ftc lmi --out FILE' (its 'gains': passive.kp, kd, kp_cross, kd_cross); "
                        "implies --controller passive (default: none)")


GAINS_LAW = "passive"


def gains_updates(doc: Any, source: str = "--gains") -> dict[str, float]:
    """The ``passive.*`` updates of an LMI design document (``maglev-ftc lmi --out FILE``,
    results/lmi/gains.json): its ``gains`` mapping {kp, kd, kp_cross, kd_cross} in SI (A/m,
    A s/m). Only a design whose exact certificate passed (``"status": "certified"``) is used: an
    OPTIMAL solver status certifies nothing (docs/lmi.md). UsageError naming ``source`` otherwise."""
    if not isinstance(doc, dict) or not isinstance(doc.get("gains"), dict):
        raise UsageError(f"{source}: not a gains document (expected the JSON object 'maglev-ftc lmi --out FILE' "
                         "writes, with a 'gains' object)")
    status = doc.get("status")
    if status != "certified":
        raise UsageError(f"{source}: the design's status is {status!r}, not 'certified': its gains carry no "
                         "certificate (give them with --set passive.kp=... to run them anyway)")
    allowed = ("kp", "kd", "kp_cross", "kd_cross")
    unknown = sorted(set(doc["gains"]) - set(allowed))
    if unknown:
        raise UsageError(f"{source}: unknown gain {unknown[0]!r} (allowed: {', '.join(allowed)})")
    out = {}
    for name, value in doc["gains"].items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise UsageError(f"{source}: gain {name!r} must be a finite number, got {value!r}")
        out[f"{GAINS_LAW}.{name}"] = float(value)
    return out


def read_gains(path: str, flag: str = "--gains") -> dict[str, float]:
    """:func:`gains_updates` of the JSON file at ``path`` (a regular file of bounded size)."""
    return read_gains_file(path, flag)[0]


def read_gains_file(path: str, flag: str = "--gains") -> tuple[dict[str, float], str]:
    """:func:`gains_updates` of the JSON file at ``path`` and the SHA-256 of the bytes they were
    read from (one read: the hash a report records is that of the gains it ran)."""
    import hashlib

    from .output import read_input

    data = read_input(path, flag)
    try:
        doc = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as err:
        raise UsageError(f"{flag}: {path!r} is not a readable JSON file ({type(err).__name__})") from None
    return gains_updates(doc, f"{flag} {path}"), hashlib.sha256(data).hexdigest()


def nominal_note(sc: Scenario) -> str | None:
    """A sentence when the plant departs from the paper's and the controller's nominal copy
    follows it (``nominal.*`` unset): the law then knows the true values, so the run has no model
    mismatch. None when there is nothing to say."""

    paper = Plant()
    followed = []
    for name in ("m1", "m2", "load_mass", "ks", "kappa1", "kappa2", "g"):
        if getattr(sc.plant, name) != getattr(paper, name) and getattr(sc.nominal, name) is None:
            followed.append(f"plant.{name}")
    if not followed:
        return None
    return (f"note: nominal.* follows the plant: the controller knows the changed {', '.join(followed)} exactly "
            f"(no model mismatch); for a mismatch also set nominal.{followed[0].split('.')[1]} "
            f"(e.g. --set nominal.{followed[0].split('.')[1]}={getattr(paper, followed[0].split('.')[1]):g}, "
            "the paper's value)")


def parse_fail_on(text: str | None, allowed: Sequence[str], flag: str = "--fail-on") -> frozenset[str]:
    """``STATUS[,STATUS]`` to a set, each one of ``allowed``; empty for None."""
    if text is None:
        return frozenset()
    items = [x.strip() for x in text.split(",")]
    if not text.strip() or any(not x for x in items):
        raise UsageError(f"{flag}: expected STATUS[,STATUS] (allowed: {', '.join(allowed)}), got {text!r}")
    bad = [x for x in items if x not in allowed]
    if bad:
        raise UsageError(f"{flag}: unknown status {bad[0]!r} (allowed: {', '.join(allowed)})")
    return frozenset(items)


def scenario_from_args(args, base: Scenario | None = None) -> Scenario:
    """The scenario a command line describes. A flag and a --set that disagree are a conflict,
    and so is a --set inside the fault section of a side a --fault gives (the --fault defines
    all of it: kind, degree, time and the options)."""
    flags: dict[str, tuple[str, Any]] = {}

    def put(name: str, value: Any, flag: str) -> None:
        if name in flags and flags[name][1] != value:
            raise UsageError(f"{flag} conflicts with {flags[name][0]} ({name})")
        flags[name] = (flag, value)

    trust_laws(args)
    if args.controller:
        Scenario(controller=args.controller)  # registers a user's law first: its own --set names then parse
        put("controller", args.controller, "--controller")
    if args.reference:
        put("reference.kind", args.reference, "--reference")
    if args.model:
        put("model.plant", args.model, "--model")
    if args.t_end is not None:
        put("solver.t_end", args.t_end, "--t-end")
    if args.seed is not None:
        put("seed", args.seed, "--seed")
    sides = set()
    for spec in args.fault:
        f = fault_updates(spec)
        side = next(iter(f)).split(".")[0]
        if side in sides:
            raise UsageError(f"--fault: one fault per side ({side} given twice)")
        sides.add(side)
        for k, v in f.items():
            put(k, v, "--fault")
    if getattr(args, "gains", None) is not None:
        if args.controller and args.controller != GAINS_LAW:
            raise UsageError(f"--gains conflicts with --controller {args.controller}: a gains document holds "
                             f"the gains of the {GAINS_LAW} law (eq 27)")
        put("controller", GAINS_LAW, "--gains")
        for k, v in read_gains(args.gains).items():
            put(k, v, "--gains")
    with lawfiles.reading_data("--set"):  # a --set list is data: it may not name a law file
        items = parse_set(args.set)
        if isinstance(items.get("controller"), str):
            items["controller"] = lawfiles.admit(items["controller"])
            Scenario(controller=items["controller"])
    for k, v in items.items():
        section = k.split(".")[0]
        if section in sides:  # --fault defines the whole section: a --set inside it is a second definition
            raise UsageError(f"--set {k} conflicts with --fault {section[len('fault_'):]}:...: give the "
                             f"{section} fault either with --fault or with --set {section}.*, not both")
        put(k, v, f"--set {k}")
    upd = {k: v for k, (_, v) in flags.items()}
    base = base or Scenario()
    if "controller" in upd:  # a user's law first, so that its own --set names resolve
        base = base.with_updates({"controller": upd.pop("controller")})
    return base.with_updates(upd)


# ---------------------------------------------------------------------------------------------
# simulate, params
# ---------------------------------------------------------------------------------------------


def _cmd_simulate(args) -> int:
    from . import output
    from .simulate import simulate

    fail_on = parse_fail_on(args.fail_on, _fail_on_statuses())
    if args.record is not None and not args.from_file:
        raise UsageError("--record: only with --from")
    record = None
    if args.from_file:
        sc, record = _scenario_from_file(args.from_file, args)
    else:
        sc = scenario_from_args(args)
    if args.tolerance_scale is not None:
        try:
            sc = sc.with_tolerance_scale(args.tolerance_scale)
        except ParameterError as err:  # the library names its argument; the user typed the flag
            raise UsageError(f"--tolerance-scale: {err.detail}") from None
    out_dir = output.check_out_dir(args.out, "--out") if args.out is not None else None
    with output.locked(out_dir, "simulate"):
        # what a user's law prints (a compiled print goes through sys.stdout) goes to stderr:
        # stdout holds the metrics, a JSON document with --json
        with contextlib.redirect_stdout(sys.stderr):
            res = simulate(sc, record=out_dir is not None)
        if res.status == "law-nonfinite" and not res.flat.get("steps"):
            # nothing was simulated: the law has no finite command at the scenario's initial state (or
            # within the first step), which is the law's input to fix; a non-finite command later
            # is a result, with exit 0 like any other status
            raise ParameterError("controller", f"law {sc.controller!r} returns a non-finite command or state rate "
                                 f"in the first step (t = {res.flat.get('t_event', 0.0):.3g} s, from the scenario's "
                                 "initial state): nothing was simulated")
        doc = dict(res.metrics)
        if res.law_failure:
            doc["law_failure"] = res.law_failure
        note = nominal_note(sc)
        if note:
            doc["nominal_note"] = note
        doc["params"] = res.params()
        doc["versions"] = output.versions()
        if out_dir is not None:
            columns = res.columns()
            output.write_csv(out_dir / "trajectory.csv", columns)
            output.write_units(out_dir / "trajectory.units.csv", list(columns))
            output.write_json(out_dir / "metrics.json", {**doc, "provenance": output.provenance()})
            output.plot_trajectory(res, out_dir / "trajectory.png")
    if args.json:
        print(json.dumps(output.to_jsonable(doc), indent=2))
    else:
        if args.from_file:
            line = _recorded_line(record)
            if line:
                print(line)
        _print_metrics(res)
        if out_dir is not None:
            print(f"wrote {out_dir}/trajectory.csv, trajectory.units.csv, metrics.json, trajectory.png")
    if res.status in fail_on or ("not-ok" in fail_on and res.status != "ok"):
        print(f"maglev-ftc simulate: status {res.status} is one of --fail-on {args.fail_on}: exit {EXIT_FAIL_ON}",
              file=sys.stderr)
        return EXIT_FAIL_ON
    return 0


def _fail_on_statuses() -> tuple[str, ...]:
    from .simulate import ERROR_STATUS, STATUS_NAMES

    return ("not-ok", *[n for n in STATUS_NAMES if n != "running"], ERROR_STATUS)


def _scenario_from_file(path: str, args) -> tuple[Scenario, dict | None]:
    """A scenario from a JSON file: a counterexample record (``{"params": {...}}``, or an
    interchange record with only its ``"set"`` list of ``KEY=VALUE`` items; both must then
    describe the same scenario), or a plain {dotted name: value} mapping; a file holding several
    records (a JSON list, or JSON Lines) needs ``--record N``. No other scenario flag may be
    given with it. The file is read once (bounded, regular: :func:`maglev.output.read_input`)
    and is data: the law it names must be built in or an entry point, unless the user trusts it
    with ``--trust-law``; a relative law path means the record's folder. Returns the scenario
    and the record (for :func:`_recorded_line`)."""
    if (args.controller or args.reference or args.model or args.fault or args.set or args.t_end is not None
            or args.seed is not None or args.gains is not None):
        raise UsageError("--from: give the scenario either in the file or with flags, not both")
    from pathlib import Path

    from .output import read_input

    trust_laws(args)
    data = read_input(path, "--from")   # a regular file of bounded size, or a one-line refusal
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise UsageError(f"--from: {path!r} is not a readable JSON file ({type(err).__name__})") from None
    doc = _json_document(path, text)
    if isinstance(doc, list):
        if not doc:
            raise UsageError(f"--from: {path!r} holds no records (an empty list)")
        if args.record is None:
            raise UsageError(f"--from: {path!r} holds {len(doc)} records; choose one with --record N (1..{len(doc)})")
        if not 1 <= args.record <= len(doc):
            raise UsageError(f"--record: must be in 1..{len(doc)} for {path!r}, got {args.record}")
        doc = doc[args.record - 1]
    elif args.record is not None and args.record != 1:
        raise UsageError(f"--record: {path!r} holds one record, got {args.record}")
    if not isinstance(doc, dict):
        raise UsageError(f"--from: {path!r} holds no scenario (expected an object with 'params' or 'set')")
    try:
        folder = Path(path).resolve().parent
    except OSError:
        folder = None
    with lawfiles.reading_data(f"--from {path}", base=folder):
        return _record_scenario(path, doc), doc


def _json_document(path: str, text: str):
    """A JSON document, or JSON Lines as a list; one line for anything else, an integer too
    long for Python to read (over 4 300 digits) included."""
    def refuse(err):
        what = ("an integer longer than Python reads (4 300 digits)" if "integer string conversion" in str(err)
                else type(err).__name__)
        return UsageError(f"--from: {path!r} is not a readable JSON file ({what})")

    try:
        return json.loads(text)
    except (ValueError, RecursionError) as err:   # JSONDecodeError is a ValueError; so is a 5 000-digit integer
        if "integer string conversion" in str(err):
            raise refuse(err) from None
        try:  # JSON Lines: one record per line
            return [json.loads(line) for line in text.splitlines() if line.strip()]
        except (ValueError, RecursionError) as err2:
            raise refuse(err2 if "integer string conversion" in str(err2) else err) from None


def _record_scenario(path: str, doc: dict) -> Scenario:
    def from_set(items) -> Scenario:
        if not (isinstance(items, list) and all(isinstance(x, str) for x in items)):
            raise UsageError(f"--from: {path!r}: 'set' must be a list of KEY=VALUE strings")
        upd = parse_set(items)
        if isinstance(upd.get("controller"), str):
            upd["controller"] = lawfiles.admit(upd["controller"])
        return Scenario().with_updates(upd)

    def from_params(params) -> Scenario:
        if not isinstance(params, dict):
            raise UsageError(f"--from: {path!r} holds no scenario (expected an object with 'params' or 'set')")
        if isinstance(params.get("controller"), str):
            params = {**params, "controller": lawfiles.admit(params["controller"])}
        return Scenario.from_dict(params)

    if "params" in doc:
        sc = from_params(doc["params"])
        if "set" in doc:  # an interchange record carries both: they must say the same
            try:
                other = from_set(doc["set"])
            except (UsageError, ParameterError) as err:
                raise UsageError(f"--from: {path!r}: its 'set' list is not a scenario ({err}), while its 'params' "
                                 "is: a record whose two descriptions contradict each other is refused") from None
            if other != sc:
                a, b = sc.to_dict(), other.to_dict()
                diff = next((k for k in a if a.get(k) != b.get(k)), None) or next(iter(set(b) - set(a)), "?")
                raise UsageError(f"--from: {path!r}: its 'params' and its 'set' list describe different scenarios "
                                 f"({diff}: {a.get(diff)!r} and {b.get(diff)!r}); a record that contradicts "
                                 "itself is refused")
        return sc
    if "set" in doc:
        return from_set(doc["set"])
    # parameter names are dotted (but controller and seed): an undotted unknown key means another
    # document (verify's claims.json, a summary), not a parameter map with a typo in a name
    other = [k for k in doc if "." not in k and not _is_parameter(k)]
    if other:
        shown = ", ".join(repr(k[:80]) for k in other[:4]) + (", ..." if len(other) > 4 else "")
        raise UsageError(f"--from: {path!r} holds no scenario (keys {shown} are not parameters): expected a "
                         "record with 'params' or 'set', a {parameter: value} map, or a list of these")
    return from_params(doc)


def _is_parameter(name) -> bool:
    if name in ("controller", "seed"):
        return True
    try:
        Scenario().get(name)
    except ParameterError:
        return False
    return True


def _recorded_line(doc: dict | None) -> str | None:
    """What a counterexample record says of itself (property, formula's robustness), to print
    beside the replay; None for a plain parameter file."""
    if not isinstance(doc, dict) or "property" not in doc:
        return None
    rob = doc.get("robustness")
    return (f"record: property {_brief(doc['property'])} on {_brief(doc.get('instance', '-'))}, falsified "
            f"{_brief(doc.get('falsified'))}, robustness {_brief(rob) if rob is not None else '-'} "
            f"(by {_brief(doc.get('falsifier', '-'))})")


def _brief(value, limit: int = 120) -> str:
    text = " ".join(str(value).split())
    return text if len(text) <= limit else text[:limit] + "..."


def _fmt(v, unit="", scale=1.0, digits=4):
    if v is None:
        return "-"
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return f"{v * scale:.{digits}g}{unit}"


#: The rows of simulate's metrics table: per-magnet metric name, shown unit, scale from SI.
_TABLE = (("peak_error_pct_after_fault", "%", 1.0), ("peak_error_m_after_fault", "mm", 1e3),
          ("final_error_m", "mm", 1e3), ("tail_error_m", "mm", 1e3), ("min_gap_m", "mm", 1e3),
          ("max_gap_m", "mm", 1e3), ("reach_time_s", "s", 1.0), ("settling_time_s", "s", 1.0),
          ("settling_time_after_fault_s", "s", 1.0), ("overshoot_pct", "%", 1.0), ("max_current_a", "A", 1.0),
          ("infeasible_time_s", "s", 1.0))


def _print_metrics(res) -> None:
    """The metrics table: every row a label and a unit from maglev.vocabulary, the same words
    as trajectory.units.csv and docs/core.md."""
    m = res.metrics
    sv = m["solver"]
    acc = (f"{sv['method']}, rtol {sv['rtol']:g}, {sv['steps']} steps" if sv["error_controlled"]
           else f"rk4 fixed step, NOT error-controlled, {sv['steps']} steps")
    print(f"status: {m['status']} (t = {m['t_end_s']:.6g} s; {acc}); Assumption 1 (|x_d''| <= g) held: "
          f"{m['assumption1_held']} (max |x_d''| {_fmt(m['max_abs_xdd_d'], ' m/s^2')})")
    note = nominal_note(res.scenario)
    if note:
        print(note)
    if getattr(res, "law_failure", None):
        print(f"{m['status']}: {res.law_failure}")
    left, right = m["magnets"]
    rows = [(f"{metric(key).label} [{unit}]", key, "", scale) for key, unit, scale in _TABLE]
    shown = {r[1] for r in rows}
    for key in left:  # the law's own metrics (final states, minimum diagnostics)
        if key not in shown and key != "side":
            q = metric(key)
            rows.append((q.axis() if q.unit != "?" else key, key, "", 1.0))
    width = max(30, max(len(r[0]) for r in rows) + 2)
    print(f"{'':{width}s}{'left':>14s}{'right':>14s}")
    for label, key, unit, scale in rows:
        print(f"{label:{width}s}{_fmt(left[key], unit, scale):>14s}{_fmt(right[key], unit, scale):>14s}")
    print(f"Lyapunov V of eq (23) [m^2/s^2]: initial {_fmt(m['v_initial'])}, final {_fmt(m['v_final'])}, "
          f"largest increase inside a constant-fault segment {_fmt(m['v_max_increase'])}")


def _cmd_params(args) -> int:
    from . import registry

    if args.controller:
        Scenario(controller=args.controller)  # registers a user's law, or raises naming it
    if args.laws and args.json:
        raise UsageError("--laws conflicts with --json: the list of laws is a table only")
    if args.laws:
        for name in registry.law_names():
            law = registry.get_law(name)
            tags = ",".join(sorted(law.tags)) or "-"
            print(f"{name:20s} section {law.section + '.*':14s} tags {tags:28s} {law.description}")
        return 0
    rows = settable_parameters()
    if args.json:
        print(json.dumps([{k: (("inf" if isinstance(v, float) and math.isinf(v) else v))
                           for k, v in r.items()} for r in rows], indent=2))
        return 0
    for r in rows:
        d = r["default"]
        d = "unset" if d is None else ("inf" if isinstance(d, float) and math.isinf(d) else d)
        print(f"{r['name']:30s} {str(d):>12s} {r['unit']:12s} {r['allowed']:32s} {r['doc']}")
    print("\nnote: nominal.* (the controller's copy of the plant) follows plant.* while unset: --set plant.m1=420 "
          "alone gives the law the true mass, so there is no model mismatch. For 'the magnet is 20 % heavier "
          "than the law thinks': --set plant.m1=420 --set nominal.m1=350.")
    return 0


def _versions_line() -> str:
    from importlib import metadata

    parts = []
    for pkg in ("maglev-ftc", "numba", "numpy", "scipy"):
        try:
            parts.append(f"{pkg} {metadata.version(pkg)}")
        except metadata.PackageNotFoundError:
            parts.append(f"{pkg} (not installed)")
    return ", ".join(parts)


class _Version(argparse.Action):
    def __init__(self, option_strings, dest, **kw):
        super().__init__(option_strings, dest, nargs=0, help="print the versions of maglev-ftc, numba, numpy and scipy and exit")

    def __call__(self, parser, namespace, values, option_string=None):
        print(_versions_line())
        parser.exit(0)


def _command_entry_points():
    from importlib import metadata

    try:
        return sorted(metadata.entry_points(group=COMMAND_GROUP), key=lambda ep: ep.name)
    except Exception:  # noqa: BLE001 - a broken environment leaves the core's own commands
        return []


def _unavailable(name: str, reason: str):
    def run(args) -> int:
        raise UsageError(f"maglev-ftc {name}: this command is unavailable here ({reason})")
    return run


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="maglev-ftc", formatter_class=_FORMATTER,
                     description="maglev-ftc: verify, by computation, the claims of an adaptive fault-tolerant "
                                 "maglev suspension controller, and study where they stop holding.",
                     epilog=_examples("maglev-ftc verify", "maglev-ftc simulate --fault left:0.5@5",
                                      "maglev-ftc params"))
    parser.add_argument("--version", action=_Version)
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bars, only results and errors (default: off)")
    parser.add_argument("-v", "--verbose", action="store_true", help="also say what is being done, step by step (default: off)")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser, metavar="COMMAND")
    p = sub.add_parser("simulate", help="simulate one scenario and print its metrics", formatter_class=_FORMATTER,
                       description="Simulate one scenario (the paper's Section 5 values unless changed) and "
                                   "print its metrics.\n\nexit codes: 0 the run finished (whatever its status, "
                                   "unless --fail-on lists it); 1 its status is one of\n--fail-on; 2 bad input "
                                   "(one line on stderr); 130 interrupted.",
                       epilog=_examples("maglev-ftc simulate --fault left:0.5@5 --out run1",
                                        "maglev-ftc simulate --set plant.m1=420 --set nominal.m1=350   # a model mismatch",
                                        "maglev-ftc simulate --gains g.json --fault left:0.5@5 --fail-on contact,drop"))
    add_scenario_arguments(p)
    p.add_argument("--from", dest="from_file", metavar="FILE", default=None,
                   help="replay the scenario of a JSON file: a counterexample record ('params', or an interchange "
                        "record's 'set' list), or a parameter map (default: none)")
    p.add_argument("--record", type=integer_arg, default=None, metavar="N",
                   help="with --from: the N-th record of a file holding several, a JSON list or JSON Lines (default: the only one)")
    p.add_argument("--json", action="store_true", help="print the metrics as one JSON object (default: a table)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="also write trajectory.csv (+ trajectory.units.csv), metrics.json and trajectory.png "
                        "into DIR (default: write nothing)")
    p.add_argument("--fail-on", metavar="STATUS[,STATUS]", default=None,
                   help="exit 1 when the run ends with one of these statuses, e.g. contact,drop, or not-ok for any "
                        "status but ok; the output is the same (default: exit 0 whatever the status)")
    p.set_defaults(func=_cmd_simulate)
    p = sub.add_parser("params", help="list every settable parameter with unit, default and allowed values",
                       formatter_class=_FORMATTER, description="Every dotted parameter name --set accepts.",
                       epilog=_examples("maglev-ftc params", "maglev-ftc params --laws",
                                        "maglev-ftc params --controller mypkg.laws:ISM --json"))
    p.add_argument("--json", action="store_true", help="print the list as JSON (default: a table)")
    p.add_argument("--laws", action="store_true", help="list the registered control laws instead (default: off)")
    p.add_argument("--controller", default=None, metavar="LAW",
                   help="load a user's law first, so that its parameters are listed (default: none)")
    p.set_defaults(func=_cmd_params)
    for ep in _command_entry_points():
        try:
            register = ep.load()
            register(sub)
        except Exception as err:  # noqa: BLE001 - a broken plugin must not break the others
            q = sub.add_parser(ep.name, help=f"(unavailable: {type(err).__name__})", add_help=False)
            q.add_argument("rest", nargs=argparse.REMAINDER, help="(ignored)")
            q.set_defaults(func=_unavailable(ep.name, f"{type(err).__name__}: {' '.join(str(err).split())}"))
    return parser


def configure_verbosity(args) -> None:
    """-q and -v (before or after the command name) and --json to :mod:`maglev.progress`:
    -q with -v is a conflict; --json turns the bars off (its stdout is the document)."""
    from . import progress

    quiet, verbose = bool(getattr(args, "quiet", False)), bool(getattr(args, "verbose", False))
    if quiet and verbose:
        raise UsageError("-q/--quiet conflicts with -v/--verbose: give one")
    progress.configure(quiet=quiet, verbose=verbose, bars=not getattr(args, "json", False))


#: The commands that compile or load kernels: the caches are checked before they run.
_SIMULATING = {"simulate", "study", "verify", "reproduce", "bench"}


def _note_caches() -> None:
    """Say once, on stderr, when a cache of compiled code cannot be used: numba's
    (``NUMBA_CACHE_DIR``) or the kernels' (``maglev.kernelgen.cache_root``), so that minutes of
    compiling are not silent. The run then goes on (numba falls back to its own locations or
    compiles anew; the kernels to a temporary directory); no usable place at all is an error."""
    import os
    from pathlib import Path

    numba_dir = os.environ.get("NUMBA_CACHE_DIR")
    if numba_dir:
        why = unwritable(Path(numba_dir))
        if why:
            print(f"maglev-ftc: note: NUMBA_CACHE_DIR={numba_dir} cannot be written ({why}): numba keeps no compiled "
                  "code there, so each kernel may compile anew in every run (minutes each)", file=sys.stderr, flush=True)

    env = os.environ.get("MAGLEV_FTC_CACHE_DIR")
    xdg = os.environ.get("XDG_CACHE_HOME")
    try:   # the first place cache_root tries (it then falls back to the others)
        wanted = Path(env) if env else Path(xdg) / "maglev-ftc" if xdg else Path.home() / ".cache" / "maglev-ftc"
    except RuntimeError:   # no home directory at all
        wanted = None
    try:
        root = cache_root()
    except OSError as err:
        raise UsageError(f"no writable directory for the compiled kernels ({err}): set MAGLEV_FTC_CACHE_DIR "
                         "to one") from None
    if Path(root) != wanted:
        print(f"maglev-ftc: note: the kernel cache {wanted} cannot be written; compiled kernels go to {root} "
              "instead (set MAGLEV_FTC_CACHE_DIR to choose)", file=sys.stderr, flush=True)


class _Terminate:
    """SIGTERM and SIGINT each raise an :class:`~maglev.errors.Interrupted` (a KeyboardInterrupt)
    in the main thread, once, so that locks, worker pools and partial outputs are dealt with the
    same way, and a second signal cannot cut that cleanup short; for the duration of one
    :func:`main` call."""

    #: How long after a dropped Interrupted the signal is delivered again [s] (see
    #: :meth:`_redeliver_swallowed`): the finalizer and the hook have long returned by then.
    REDELIVER_AFTER_S = 0.02

    def __enter__(self):
        import signal
        import threading

        self._old = {}
        self._hook = None
        self.stopping = False
        if threading.current_thread() is threading.main_thread():
            def stop(signum, frame):
                if self.stopping:   # a second signal while the first one's cleanup runs: let it finish
                    return
                self.stopping = True
                raise Interrupted(signal.Signals(signum).name)

            self._prev_hook = sys.unraisablehook
            self._hook = self._redeliver_swallowed(self._prev_hook)
            sys.unraisablehook = self._hook

            # the start-up guard's handlers (maglev/_startup.py) are replaced by these in one step
            # each; the handlers to put back are those the guard found
            before = _startup.take_over()
            self._old[signal.SIGTERM] = before.get(signal.SIGTERM, signal.getsignal(signal.SIGTERM))
            signal.signal(signal.SIGTERM, stop)
            # SIGINT the same way, unless it is ignored (a background job's, which must stay so)
            sigint = before.get(signal.SIGINT, signal.getsignal(signal.SIGINT))
            if sigint is signal.default_int_handler:
                self._old[signal.SIGINT] = sigint
                signal.signal(signal.SIGINT, stop)
        return self

    def _redeliver_swallowed(self, previous):
        """An unraisable-exception hook that re-delivers a signal whose Interrupted was raised
        inside a finalizer (a ``__del__``, a weakref callback, which a garbage collection runs
        at any bytecode): Python prints such an exception and drops it, so the command went on
        to its end with exit 0 while this object already counted itself as stopping (one of 18
        SIGINTs to a quick ``verify`` ended so; this is the way there that the tests show). The
        signal is raised again in the main
        thread once the finalizer is left (from another thread, REDELIVER_AFTER_S later: raised
        in the hook, it would be dropped the same way), and nothing is printed for the dropped
        one."""
        import _thread
        import signal
        import threading

        def hook(unraisable):
            err = unraisable.exc_value
            if isinstance(err, Interrupted) and self.stopping:
                self.stopping = False
                signum = signal.Signals[err.signal_name]
                later = threading.Timer(self.REDELIVER_AFTER_S, _thread.interrupt_main, args=(signum,))
                later.daemon = True
                later.start()
                return
            previous(unraisable)

        return hook

    def __exit__(self, *exc):
        import signal

        if self._hook is not None and sys.unraisablehook is self._hook:
            sys.unraisablehook = self._prev_hook
        for signum, old in self._old.items():
            # once stopped the process is on its way out: a second signal during the interpreter's
            # own shutdown (worker pools, atexit) would end it with -15 or -2 instead of 143 or 130
            signal.signal(signum, signal.SIG_IGN if self.stopping else old)
        return False


def _silence_stdout() -> None:
    """After a failed write to stdout (a full device, a closed pipe), point file descriptor 1 at
    /dev/null, so that the interpreter's own flush at exit does not fail a second time with a
    traceback-like message."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass


def _describe(err: OSError) -> str:
    where = f": {err.filename}" if getattr(err, "filename", None) else ""
    return f"{err.strerror or type(err).__name__}{where}" if err.strerror else str(err)


_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f]")


#: The longest error line: a longer message keeps its start (what is refused) and its end (what
#: is allowed), not the echo of a huge input in between.
MAX_ERROR_CHARS = 1000


def one_line(message) -> str:
    """``message`` as one line of stderr: a newline or another control character that reached it
    from the input (a path, a law's name) is shown escaped, so every error stays one line, and a
    message longer than :data:`MAX_ERROR_CHARS` is cut in the middle."""
    text = _CONTROL.sub(lambda m: repr(m.group())[1:-1], str(message))
    if len(text) > MAX_ERROR_CHARS:
        text = f"{text[:600]} ... [{len(text) - 900} characters cut] ... {text[-300:]}"
    return text


def _interrupt_in(err: BaseException) -> KeyboardInterrupt | None:
    """The KeyboardInterrupt (a signal's Interrupted) in ``err``'s chain of causes, if any."""
    seen = set()
    while err is not None and id(err) not in seen:
        if isinstance(err, KeyboardInterrupt):
            return err
        seen.add(id(err))
        err = err.__cause__ or err.__context__
    return None


def _interrupted(err: KeyboardInterrupt) -> int:
    from . import output

    output.discard_created_dirs()
    name = getattr(err, "signal_name", "SIGINT")
    detail = getattr(err, "detail", "")
    print(f"maglev-ftc: interrupted ({name}){': ' + one_line(detail) if detail else ''}", file=sys.stderr)
    return 143 if name == "SIGTERM" else 130


def main(argv: Sequence[str] | None = None) -> int:
    from . import output

    if sys.stdout is None:   # started with stdout closed (>&-): nothing it prints would arrive
        print("maglev-ftc: error: standard output is closed: give the command somewhere to print "
              "(a file, a pipe, or /dev/null)", file=sys.stderr)
        return 2
    output._CREATED.clear()
    stdout_failed = False
    with _Terminate():
        try:
            try:
                args = build_parser().parse_args(argv)
            except SystemExit as stop:   # --help, --version: printed, and argparse exits
                if stop.code in (0, None):
                    stdout_failed = True
                    sys.stdout.flush()   # a full stdout fails here, not silently at exit
                    stdout_failed = False
                raise
            configure_verbosity(args)
            output.pin_commit()  # the code this command loaded is the checkout as it is now
            if getattr(args, "command", None) in _SIMULATING and not any(a in ("-h", "--help") for a in (argv or sys.argv)):
                _note_caches()
            code = int(args.func(args) or 0)
            try:
                sys.stdout.flush()
            except OSError:
                stdout_failed = True
                raise
            return code
        except (UsageError, ParameterError) as err:
            output.discard_created_dirs()
            print(f"maglev-ftc: error: {one_line(err)}", file=sys.stderr)
            return 2
        except KeyboardInterrupt as err:
            return _interrupted(err)
        except ImportError as err:   # a signal that lands in a C extension's initialisation comes out as
            stop = _interrupt_in(err)   # "ImportError: initialization failed", the Interrupted as its context
            if stop is None:
                raise
            return _interrupted(stop)
        except BrokenPipeError:
            _silence_stdout()
            return 1
        except OutputError as err:
            output.discard_created_dirs()
            print(f"maglev-ftc: error: {one_line(err)}", file=sys.stderr)
            return 1
        except OSError as err:   # a write that failed after the start-up checks: a full disk, stdout
            output.discard_created_dirs()
            if stdout_failed or (err.filename is None and err.errno in (28, 5, 9)):
                _silence_stdout()
                print(f"maglev-ftc: error: cannot write to standard output ({one_line(_describe(err))})",
                      file=sys.stderr)
            else:
                print(f"maglev-ftc: error: cannot write ({one_line(_describe(err))})", file=sys.stderr)
            return 1
        finally:
            output.pin_commit(False)   # main() returns: a later caller in this process pins its own


if __name__ == "__main__":
    sys.exit(main())
