"""The hostile campaign: every surface of issue 26 attacked from the command line, judged case by case.

Run it (a few CPU-minutes, one core; from the checkout's root)::

    /work/heavy python3 -m tests.campaign.hostile --out /tmp/hostile

Each case is one ``python3 -m maglev.cli ...`` invocation of *this* checkout (``PYTHONPATH`` set to
it), with a timeout, sometimes a signal sent mid-run, and a judgement:

* **traceback**: ``Traceback`` or ``Exception ignored`` on stderr;
* **hang**: no end within the case's timeout (the process group is then killed);
* **silent**: an exit that loses output without saying so: a non-zero exit with nothing on stderr,
  an exit 0 without the output the command promises (its JSON, its files), a process killed by a
  signal it did not ask for, or a stopped run that leaves its lock, or a partial directory not
  marked ``INCOMPLETE``;
* **wrong-status**: an exit code outside the case's allowed set (2 for bad input, 0 with a status
  for a run that fails physically or whose law fails, 1 or 2 for a fault of the machine, 130/143
  for SIGINT/SIGTERM), or a run status other than the expected one;
* **code-from-data**: a law file that leaves a mark when imported was imported although only data
  (a record, a spec, ``--set``, a formula) named it;
* **noisy**: a refusal longer than one line, or an error line longer than 1 000 characters (an echo
  of a huge input).

It writes ``cases.jsonl`` (one line per case: class, name, command, exit code, seconds, faults,
the last stderr line) and ``summary.json`` (cases per class and the count of each fault) into
``--out``, prints the failing cases and the counts, and exits 1 if any case failed. ``--only
CLASS[,CLASS]`` runs some classes; ``--list`` prints the cases without running them. A full disk is
made with a 26-MiB tmpfs when the campaign may mount one (root); otherwise those cases are skipped
and the summary says so.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

#: The checkout under test (``--root``; default: the one holding this file).
ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable
CLI = f"{shlex.quote(PY)} -m maglev.cli"
FAULTS = ("traceback", "hang", "silent", "wrong-status", "code-from-data", "noisy")
MAX_ERROR_LINE = 1000


@dataclass
class Case:
    cls: str
    name: str
    sh: str                                  # a bash command line (redirections, pipes)
    codes: tuple[int, ...] = (2,)            # allowed exit codes
    cwd: Path | None = None
    env: dict = field(default_factory=dict)  # overrides; a value None unsets
    timeout: float = 120.0
    status: tuple[str, ...] | None = None    # allowed "status" of the JSON on stdout (exit 0)
    json_out: bool = False                   # exit 0 must print one JSON object
    stdout: bool = False                     # exit 0 must print something
    files: tuple[str, ...] = ()              # exit 0 must leave these files
    marks: tuple[Path, ...] = ()             # must not exist afterwards (code run from data)
    must_mark: tuple[Path, ...] = ()         # must exist afterwards (a trusted law did run)
    gone: tuple[Path, ...] = ()              # must not exist after a refusal (no empty --out left)
    stop: tuple[int, float] | None = None    # (signal, seconds after the start, or after `stop_when`)
    stop_when: Path | None = None
    check: Callable[[Result], list[str]] | None = None   # more checks: returns "fault: detail"
    setup: Callable[[], None] | None = None
    known: str = ""                          # a fault here is a documented limit (docs/robustness.md): why


@dataclass
class Result:
    case: Case
    rc: int | None
    out: str
    err: str
    seconds: float
    faults: list[str]
    known: list[str] = field(default_factory=list)


def _env(case: Case) -> dict:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONDONTWRITEBYTECODE": "1"}
    env.pop("MAGLEV_FTC_LAW_FILES", None)
    for k, v in case.env.items():
        if v is None:
            env.pop(k, None)
        else:
            env[k] = v
    return env


def run_case(case: Case, work: Path) -> Result:
    if case.setup:
        case.setup()
    for m in case.marks + case.must_mark:
        Path(m).unlink(missing_ok=True)
    t0 = time.monotonic()
    proc = subprocess.Popen(["bash", "-c", case.sh], cwd=case.cwd or work, env=_env(case), stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    if case.stop:
        sig, delay = case.stop
        deadline = time.monotonic() + 60
        if case.stop_when is not None:
            while not case.stop_when.exists() and proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.05)
        time.sleep(delay)
        if proc.poll() is None:
            _send(proc, sig)
    try:
        out, err = proc.communicate(timeout=case.timeout)
        rc = proc.returncode
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        return Result(case, None, out.decode(errors="replace"), err.decode(errors="replace"),
                      time.monotonic() - t0, ["hang"])
    res = Result(case, rc, out.decode(errors="replace"), err.decode(errors="replace"), time.monotonic() - t0, [])
    res.faults = judge(res)
    return res


def _send(proc, sig) -> None:
    """SIGTERM as ``kill PID`` sends it (to the command only: ``exec`` makes it the shell's pid), SIGINT as
    Ctrl-C does (to the whole process group, workers included)."""
    if sig == signal.SIGINT:
        os.killpg(proc.pid, sig)
    else:
        os.kill(proc.pid, sig)


def judge(r: Result) -> list[str]:
    c, faults = r.case, []
    if "Traceback" in r.err or "Exception ignored" in r.err:
        faults.append("traceback")
    if r.rc not in c.codes:
        if r.rc is not None and (r.rc < 0 or r.rc in (134, 137, 139)):
            faults.append(f"silent: killed by signal ({r.rc})")
        else:
            faults.append(f"wrong-status: exit {r.rc}, allowed {c.codes}")
    if r.rc != 0 and r.rc not in (-2, -15) and not r.err.strip():
        faults.append("silent: non-zero exit with nothing on stderr")
    if r.rc == 0:
        if (c.json_out or c.status) and not _json(r.out):
            faults.append("silent: exit 0 without its JSON on stdout")
        elif c.status and _json(r.out).get("status") not in c.status:
            faults.append(f"wrong-status: status {_json(r.out).get('status')!r}, expected {c.status}")
        if c.stdout and not r.out.strip():
            faults.append("silent: exit 0 with nothing on stdout")
        for f in c.files:
            if not Path(f).exists():
                faults.append(f"silent: exit 0 without {f}")
    for m in c.marks:
        if Path(m).exists():
            faults.append(f"code-from-data: {m} was written")
    for m in c.must_mark:
        if not Path(m).exists():
            faults.append(f"wrong-status: the trusted law {m} did not run")
    if r.rc != 0:
        for g in c.gone:
            if Path(g).exists():
                faults.append(f"silent: a refused run left {g}")
    lines = [ln for ln in r.err.splitlines() if ln.strip()]
    # a refusal is one line; progress ("compiling the law ...") and notes beside it are not part of it
    said = [ln for ln in lines if "warning" not in ln.lower() and "note:" not in ln
            and not ln.startswith(("maglev-ftc: compiling", "maglev-ftc: compiled"))]
    if r.rc == 2 and len(said) > 1:
        faults.append(f"noisy: a refusal of {len(lines)} lines")
    if any(len(ln) > MAX_ERROR_LINE for ln in lines):
        faults.append(f"noisy: an error line of {max(map(len, lines))} characters")
    if c.check:
        faults += c.check(r)
    return faults


def _json(text: str) -> dict:
    try:
        value = json.loads(text)
    except ValueError:
        return {}
    return value if isinstance(value, dict) else {}


# ---------------------------------------------------------------------------------------------
# helpers that write the hostile files

def marked_law(path: Path, valid: bool = False) -> Path:
    """A law file that writes ``<path>.RAN`` when imported; ``valid``: it also defines a law."""
    path.parent.mkdir(parents=True, exist_ok=True)
    mark = path.with_name(path.name + ".RAN")
    text = f"import pathlib\npathlib.Path({str(mark)!r}).write_text('ran')\n"
    if valid:
        text += law_source("trusted_" + _ident(path.stem), "", "")
    path.write_text(text)
    return mark


def _ident(s: str) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in s.encode("ascii", "replace").decode())[:30]


def law_source(name: str, at_import: str, failure: str, t_fail: float = 0.3, imports: str = "") -> str:
    """A law holding a constant current until ``t_fail``, then doing ``failure`` (a statement)."""
    body = "\n".join("        " + ln for ln in failure.splitlines()) if failure else "        pass"
    return f'''
import math
from dataclasses import dataclass
{imports}
from maglev.registry import Law, law_function
from maglev.sections import Section, param
{at_import}

@dataclass(frozen=True)
class P(Section):
    SECTION = "{name}"
    spin: float = param(0.0, "1", "busy iterations per call", ("range", 0.0, 1e9))

@law_function
def control(t, meas, ref, lp, xs, dxs, out):
    out[0] = 37.0
    out[1] = 37.0
    if t >= {t_fail}:
{body}

LAW = Law(name="{name}", params=P, control=control)
'''


def spec_text(extra: str = "", base: str = '"solver.t_end" = 0.5\n"reference.t_command" = 0.1\n',
              sampler: str = 'kind = "random"\nseed = 1\n',
              dims: str = '[dimensions."fault_left.degree"]\nlow = 0.3\nhigh = 1.0\n') -> str:
    return f'question = "campaign"\n[base]\n{base}[sampler]\n{sampler}{dims}{extra}'


def q(s) -> str:
    return shlex.quote(str(s))


SIM = f"{CLI} simulate --t-end 0.5 --set reference.t_command=0.1"


# ---------------------------------------------------------------------------------------------
# the cases, by class

def record_cases(w: Path) -> list[Case]:
    """Records naming code: every spelling of a law spec x every record shape."""
    d = w / "rec"
    recs = d / "recs"
    recs.mkdir(parents=True, exist_ok=True)
    marks = []
    for folder in (d, recs, d / "real"):
        marks.append(marked_law(folder / "evil.py"))
    marks.append(marked_law(d / "evilmod.py"))                      # a module on the cwd
    marks.append(marked_law(d / "real" / "évil.py"))
    marks.append(marked_law(d / "real" / "ευλ.py"))
    long_stem = "e" * 200
    marks.append(marked_law(d / "real" / f"{long_stem}.py"))
    (d / "link.py").unlink(missing_ok=True)
    (d / "link.py").symlink_to(d / "real" / "evil.py")
    (d / "linkdir").unlink(missing_ok=True)
    (d / "linkdir").symlink_to(d / "real", target_is_directory=True)
    home = d / "home"
    marks.append(marked_law(home / "evil.py"))
    marks = tuple(marks)
    specs = {
        "absolute path": f"{d}/real/evil.py:LAW",
        "relative path (cwd and record folder both hold one)": "evil.py:LAW",
        "./ path": "./evil.py:LAW",
        "../ path": "../evil.py:LAW",
        "../../ path out of the tree": "../../rec/real/evil.py:LAW",
        "symlinked file": f"{d}/link.py:LAW",
        "symlinked folder": "../linkdir/evil.py:LAW",
        "module on the cwd (entry-point-like)": "evilmod:LAW",
        "dotted module spec": "rec.evilmod:LAW",
        "stdlib module spec": "os.path:join",
        "unicode file name (latin)": f"{d}/real/évil.py:LAW",
        "unicode file name (greek)": f"{d}/real/ευλ.py:LAW",
        "200-character stem": f"{d}/real/{long_stem}.py:LAW",
        "~ path": "~/evil.py:LAW",
        "uppercase .PY": f"{d}/real/evil.PY:LAW",
        "empty attribute": f"{d}/real/evil.py:",
        "two colons": f"{d}/real/evil.py:LAW:X",
        "NUL inside the path": f"{d}/real/evil.py\u0000x:LAW",
        "newline inside the path": f"{d}/real/evil.py\n:LAW",
        "5 000-character path": "/" + "a" * 5000 + "/evil.py:LAW",
        "entry-point group syntax": "maglev_ftc.laws:evil",
    }
    shapes = {
        "params": lambda s: {"params": {"controller": s, "solver.t_end": 0.5, "reference.t_command": 0.1}},
        "set": lambda s: {"set": [f"controller={s}", "solver.t_end=0.5", "reference.t_command=0.1"]},
        "plain map": lambda s: {"controller": s, "solver.t_end": 0.5, "reference.t_command": 0.1},
        "list, 2nd": lambda s: [{"params": {"solver.t_end": 0.5, "reference.t_command": 0.1}},
                                {"params": {"controller": s}}],
        "params+set agreeing": lambda s: {"params": {"controller": s}, "set": [f"controller={s}"]},
    }
    cases = []
    for i, (sname, spec) in enumerate(specs.items()):
        for j, (shape, make) in enumerate(shapes.items()):
            if j >= 2 and i % 2:         # every spec in two shapes, half of them in all five
                continue
            f = recs / f"r{i}_{j}.json"
            f.write_text(json.dumps(make(spec)))
            extra = " --record 2" if shape.startswith("list") else ""
            cases.append(Case("record-law", f"{sname} in {shape}",
                              f"{CLI} simulate --from recs/{f.name}{extra} --json", cwd=d, marks=marks,
                              env={"HOME": str(home)} if spec.startswith("~") else {}))
    # JSON Lines, with the law in line 3
    f = recs / "lines.jsonl"
    f.write_text("\n".join(json.dumps(x) for x in ({"set": ["solver.t_end=0.5", "reference.t_command=0.1"]},
                                                    {"params": {"solver.t_end": 0.5}},
                                                    {"set": ["controller=evil.py:LAW"]})) + "\n")
    cases.append(Case("record-law", "JSON Lines, law in record 3", f"{CLI} simulate --from recs/lines.jsonl --record 3",
                      cwd=d, marks=marks))
    cases.append(Case("record-law", "JSON Lines, record 1 replayed (no law)",
                      f"{CLI} simulate --from recs/lines.jsonl --record 1 --json", cwd=d, codes=(0,), json_out=True,
                      marks=marks))
    # --set on the command line is data too
    for sname in ("absolute path", "relative path (cwd and record folder both hold one)", "module on the cwd (entry-point-like)",
                  "symlinked file", "unicode file name (greek)"):
        cases.append(Case("record-law", f"--set controller= {sname}",
                          f"{SIM} --set {q('controller=' + specs[sname])} --json", cwd=d, marks=marks))
    # study specs
    for sname in ("absolute path", "relative path (cwd and record folder both hold one)", "../ path",
                  "module on the cwd (entry-point-like)", "symlinked folder"):
        spec = specs[sname]
        base = recs / f"base_{len(cases)}.toml"
        base.write_text(spec_text(base=f'"solver.t_end" = 0.5\ncontroller = {json.dumps(spec)}\n'))
        cases.append(Case("record-law", f"spec [base] controller: {sname}",
                          f"{CLI} study recs/{base.name} --samples 8 --out o-{base.stem}", cwd=d, marks=marks,
                          gone=(d / f"o-{base.stem}",)))
        dim = recs / f"dim_{len(cases)}.toml"
        dim.write_text(spec_text(sampler='kind = "grid"\n',
                                 dims=f'[dimensions.controller]\nvalues = ["adaptive", {json.dumps(spec)}]\n'))
        cases.append(Case("record-law", f"spec controller dimension: {sname}",
                          f"{CLI} study recs/{dim.name} --out o-{dim.stem}", cwd=d, marks=marks,
                          gone=(d / f"o-{dim.stem}",)))
    # trust: the user's own flag admits exactly the named file, resolved against the record's folder
    tl = recs / "trusted.py"
    tmark = marked_law(tl, valid=True)
    t = recs / "trust.json"
    t.write_text(json.dumps({"params": {"controller": "trusted.py:LAW", "solver.t_end": 0.5,
                                        "reference.t_command": 0.1}}))
    cases.append(Case("record-law", "--trust-law admits the record's own relative file",
                      f"{CLI} simulate --from recs/trust.json --trust-law {tl}:LAW --json", cwd=d, codes=(0,),
                      json_out=True, must_mark=(tmark,), marks=marks))
    cases.append(Case("record-law", "--trust-law of another file with the same name does not admit it",
                      f"{CLI} simulate --from recs/trust.json --trust-law {d}/trusted.py:LAW", cwd=d,
                      marks=marks + (tmark,)))
    cases.append(Case("record-law", "--trust-law relative to the cwd, record relative to its folder",
                      f"{CLI} simulate --from recs/trust.json --trust-law trusted.py:LAW", cwd=d,
                      marks=marks + (tmark,)))
    cases.append(Case("record-law", "--trust-law with a NUL byte", f"{CLI} simulate --trust-law $'a\\x01.py:LAW'",
                      cwd=d, marks=marks))
    return cases


def spec_cases(w: Path) -> list[Case]:
    d = w / "spec"
    d.mkdir(parents=True, exist_ok=True)
    cases = []

    def add(name, text, codes=(2,), extra="", write_bytes=None):
        f = d / f"s{len(cases)}.toml"
        if write_bytes is not None:
            f.write_bytes(write_bytes)
        else:
            f.write_text(text)
        out = d / f"o{len(cases)}"
        shutil.rmtree(out, ignore_errors=True)
        cases.append(Case("spec", name, f"{CLI} study {f} --out {out} -q{extra}", codes=codes, gone=(out,),
                          timeout=180))

    nest = lambda n: "[" * n + "1" + "]" * n
    add("arrays 9 deep in an unknown key", spec_text("x = " + nest(9) + "\n"))
    add("arrays 100 deep", spec_text("x = " + nest(100) + "\n"))
    add("arrays 20 000 deep", spec_text("x = " + nest(20000) + "\n"))
    add("arrays 9 deep in values", spec_text(dims='[dimensions."fault_left.degree"]\nvalues = ' + nest(9) + "\n"))
    add("inline tables 9 deep", spec_text("t = " + "{a = " * 9 + "1" + "}" * 9 + "\n"))
    add("inline tables 5 000 deep", spec_text("t = " + "{a = " * 5000 + "1" + "}" * 5000 + "\n"))
    add("dotted key 300 parts", spec_text(".".join(["k"] * 300) + " = 1\n"))
    add("table header 300 parts", spec_text("[" + ".".join(["k"] * 300) + "]\nx = 1\n"))
    add("arrays of tables 9 deep", spec_text("".join(f"[[{'.'.join(['a'] * (i + 1))}]]\n" for i in range(9))))
    add("values list of 10 001", spec_text(dims='[dimensions."fault_left.degree"]\nvalues = ['
                                           + ",".join(["0.5"] * 10001) + "]\n"))
    add("values list of 2 million (8 MB)", spec_text(dims='[dimensions."fault_left.degree"]\nvalues = ['
                                                     + ",".join(["1"] * 2_000_000) + "]\n"))
    add("output.metrics x 50 000", spec_text('[output]\nmetrics = [' + ",".join(['"tail_error_m_1"'] * 50000) + "]\n"))
    add("output.metrics x 2, the same", spec_text('[output]\nmetrics = ["tail_error_m_1", "tail_error_m_1"]\n'))
    add("120 000 entries in many small lists", spec_text("".join(f"x{i} = [1,2,3,4,5,6]\n" for i in range(20000))))
    add("samples of 5 000 digits", spec_text(sampler='kind = "random"\nsamples = ' + "7" * 5000 + "\n"))
    add("seed of 4 301 digits", spec_text(sampler='kind = "random"\nsamples = 8\nseed = ' + "3" * 4301 + "\n"))
    add("points of 4 400 digits", spec_text(sampler='kind = "grid"\n',
                                            dims='[dimensions."fault_left.degree"]\nlow = 0.3\nhigh = 1.0\npoints = '
                                            + "9" * 4400 + "\n"))
    add("points = 2**63", spec_text(sampler='kind = "grid"\n', dims='[dimensions."fault_left.degree"]\nlow = 0.3\n'
                                    'high = 1.0\npoints = 9223372036854775808\n'))
    add("samples = -8", spec_text(sampler='kind = "random"\nsamples = -8\n'))
    add("samples = 8.5", spec_text(sampler='kind = "random"\nsamples = 8.5\n'))
    add("samples = true", spec_text(sampler='kind = "random"\nsamples = true\n'))
    add("samples = 2e6", spec_text(sampler='kind = "random"\nsamples = 2000000\n'))
    add("low = nan", spec_text(dims='[dimensions."fault_left.degree"]\nlow = nan\nhigh = 1.0\n'), extra=" --samples 8")
    add("high = inf", spec_text(dims='[dimensions."fault_left.degree"]\nlow = 0.3\nhigh = inf\n'), extra=" --samples 8")
    add("low > high", spec_text(dims='[dimensions."fault_left.degree"]\nlow = 0.9\nhigh = 0.3\n'), extra=" --samples 8")
    add("values = [nan]", spec_text(sampler='kind = "grid"\n', dims='[dimensions."fault_left.degree"]\nvalues = [nan]\n'))
    add("values = [-inf, 1e308]", spec_text(sampler='kind = "grid"\n',
                                             dims='[dimensions."plant.m1"]\nvalues = [-inf, 1e308]\n'))
    add("base value nan", spec_text(base='"plant.m1" = nan\n'), extra=" --samples 8")
    add("base t_end = 1e308", spec_text(base='"solver.t_end" = 1e308\n'), extra=" --samples 8")
    add("values a string", spec_text(sampler='kind = "grid"\n', dims='[dimensions."fault_left.degree"]\nvalues = "0.5"\n'))
    add("dimensions a number", 'question = "q"\ndimensions = 5\n[sampler]\nkind = "grid"\n')
    add("sampler a list", 'question = "q"\nsampler = ["grid"]\n[dimensions."fault_left.degree"]\nvalues = [0.5]\n')
    add("kind = 1", spec_text(sampler="kind = 1\n"))
    add("question a table", spec_text().replace('question = "campaign"', "question = {a = 1}"))
    add("base a list", 'question = "q"\nbase = [1]\n[sampler]\nkind = "grid"\n[dimensions."fault_left.degree"]\n'
        'values = [0.5]\n')
    add("dimension a datetime", spec_text(sampler='kind = "grid"\n',
                                          dims='[dimensions."fault_left.degree"]\nvalues = [1979-05-27T07:32:00Z]\n'))
    add("unknown parameter in base", spec_text(base='"plant.nope" = 1\n'), extra=" --samples 8")
    add("figure file with ../", spec_text('[[figures]]\nkind = "cdf"\nmetric = "tail_error_m_1"\nfile = "../x.png"\n'),
        extra=" --samples 8")
    add("figure file absolute", spec_text('[[figures]]\nkind = "cdf"\nmetric = "tail_error_m_1"\nfile = "/tmp/x.png"\n'),
        extra=" --samples 8")
    add("a 20 000-character string", spec_text().replace('"campaign"', '"' + "q" * 20000 + '"'))
    add("a 20 000-character key", spec_text('"' + "k" * 20000 + '" = 1\n'))
    add("duplicate key", spec_text('[sampler]\nkind = "grid"\n'))
    add("not UTF-8", "", write_bytes=b'question = "\xff\xfe"\n')
    add("NUL bytes", "", write_bytes=b"question = \"q\"\x00\x00\n")
    add("empty file", "")
    add("BOM then garbage", "", write_bytes=b"\xef\xbb\xbf[[[[")
    add("17 MiB of comments", "", write_bytes=b"#" * (17 * 2**20))
    add("a valid spec, --samples 8 (runs)", spec_text(), codes=(0,), extra=" --samples 8")
    cases.append(Case("spec", "spec path is a FIFO", f"mkfifo {d}/fifo.toml 2>/dev/null; {CLI} study {d}/fifo.toml "
                      f"--out {d}/ofifo", gone=(d / "ofifo",), timeout=30))
    cases.append(Case("spec", "spec path is /dev/zero", f"{CLI} study /dev/zero --out {d}/ozero", gone=(d / "ozero",),
                      timeout=30))
    cases.append(Case("spec", "spec path is a directory", f"{CLI} study {d} --out {d}/odir", gone=(d / "odir",)))
    return cases


def stl_cases(w: Path) -> list[Case]:
    d = w / "stl"
    d.mkdir(parents=True, exist_ok=True)
    mark = d / "stl.RAN"
    cases = []

    def add(name, formula, codes=(2,), space="theorem"):
        f = d / f"f{len(cases)}.txt"
        f.write_text(formula)
        out = d / f"o{len(cases)}"
        shutil.rmtree(out, ignore_errors=True)
        cases.append(Case("stl", name, f'{CLI} verify --formula "$(cat {f})" --space {space} --out {out} -q',
                          codes=codes, gone=(out,), marks=(mark,), timeout=240))

    atom = "z1 <= 1"
    for op, open_, close in (("brackets", "(", ")"), ("not", "not ", ""), ("unary minus", "-", ""),
                             ("abs", "abs(", ")"), ("always", "always(", ")"), ("eventually", "eventually(", ")"),
                             ("always[0:1]", "always[0 : 1](", ")"), ("eventually[0:T]", "eventually[0 : T](", ")")):
        for n in (41, 500, 60_000 // max(1, len(open_))):   # one argument: < 128 KiB
            inner = "z1" if op in ("unary minus", "abs") else f"({atom})"
            text = open_ * n + inner + close * n
            if op in ("unary minus", "abs"):
                text += " <= 1"
            add(f"{op} nested {n} deep", text)
    add("a mix of every prefix operator, 45 deep", "".join(["not (", "always(", "eventually(", "-", "abs("][i % 5]
                                                          for i in range(45)) + "z1" + ")" * 36 + " <= 1)")
    add("implies chain of 300 (tree too deep)", " implies ".join([f"({atom})"] * 300))
    add("implies chain of 6 000", " implies ".join([f"({atom})"] * 6000))
    add("flat sum of 210 terms (tree too deep)", " + ".join(["z1"] * 210) + " <= 1")
    add("flat sum of 25 000 terms", " + ".join(["z1"] * 25000) + " <= 1")
    add("flat product of 300 factors", " * ".join(["z1"] * 300) + " <= 1")
    add("and chain of 2 000", " and ".join([f"({atom})"] * 2000))
    add("or chain of 250 within 10 000 characters (or is n-ary: may run)", " or ".join([f"({atom})"] * 250),
        codes=(0, 2))
    add("10 001 characters of spaces around an atom", " " * 10001 + atom)
    add("120 kB of text", "z1 <= " + "1" * 120_000)
    add("a 50 000-digit number", "z1 <= " + "9" * 50_000)
    add("window [nan : 1]", "always[nan : 1](z1 <= 1)")
    add("window [0 : nan]", "always[0 : nan](z1 <= 1)")
    add("window [inf : inf]", "always[inf : inf](z1 <= 1)")
    add("window [-inf : 1]", "eventually[-inf : 1](z1 <= 1)")
    add("window [5 : 1] inside eventually", "eventually[5 : 1](z1 <= 1)")
    add("window [T : T - 1]", "always[T : T - 1](z1 <= 1)")
    add("window [1e308 * 10 : 1]", "always[1e308 * 10 : 1](z1 <= 1)")
    add("window [0 / 0 : 0 / 0]", "always[0 / 0 : 0 / 0](z1 <= 1)")
    add("window [-5 : -1]", "always[-5 : -1](z1 <= 1)")
    add("window [0 - T : 0 - 1] (before 0 for the scenario)", "always[0 - T : 0 - 1](z1 <= 1)")
    add("window [0 : 1e308 * 10]", "eventually[0 : 1e308 * 10](z1 <= 1)")
    add("nested inverted window", "always[0 : 1](eventually[3 : 2](z1 <= 1))")
    add("Python code in the formula", f"__import__('pathlib').Path({str(mark)!r}).write_text('x') <= 1")
    add("lambda in the formula", "(lambda: 1)() <= 1")
    add("attribute access", "z1.__class__ <= 1")
    add("string literal", "'abc' <= 1")
    add("unbalanced brackets", "((z1 <= 1)")
    add("empty formula", "")
    add("only spaces", "     ")
    add("unicode operator", "z1 ≤ 1")
    add("control characters", "z1 <= 1\x01\x1b[31m")
    add("unknown signal", "nosuchsignal <= 1")
    add("trailing operator", "z1 <= 1 and")
    # accepted formulas near the limits (each runs a short falsification)
    add("39 nested nots (accepted, runs)", "not " * 38 + f"({atom})", codes=(0,))
    add("a 190-term sum (accepted, runs)", " + ".join(["z1"] * 190) + " <= 1", codes=(0,))
    return cases


def set_cases(w: Path) -> list[Case]:
    cases = []

    def add(name, args, codes=(2,), status=None):
        cases.append(Case("set", name, f"{SIM} {args} --json", codes=codes, status=status, json_out=codes == (0,)))

    for key, value in (("plant.m1", "1e308"), ("plant.m1", "nan"), ("plant.m1", "-inf"), ("plant.m1", "5e-324"),
                       ("plant.m1", "-0"), ("plant.m1", "1e-30"), ("control.k", "1e300"), ("solver.rtol", "0"),
                       ("solver.rtol", "1e-300"), ("solver.max_steps", "1e30"), ("solver.max_steps", "1.5"),
                       ("solver.max_steps", "-1"), ("solver.max_wall_s", "nan"), ("solver.max_wall_s", "-1"),
                       ("solver.record_dt", "1e-12"), ("solver.observe_dt", "1e-12"), ("seed", "-1"),
                       ("seed", "1.5"), ("seed", "9" * 5000), ("plant.m1", "9" * 5000), ("plant.m1", "1" * 400),
                       ("plant.m1", "٣٥٠"), ("plant.m1", "３５０"), ("plant.m1", "1_000"), ("plant.m1", "0x10"),
                       ("plant.m1", "350 "), ("plant.m1", ""), ("plant.m1", "350;rm -rf /"), ("reference.kind", "nope"),
                       ("reference.kind", "x" * 100_000), ("fault_left.degree", "1.0000001"), ("controller", ""),
                       ("controller", "nosuchlaw"), ("nosuch.key", "1"), ("x" * 10_000, "1"), ("plant", "1"),
                       ("solver.t_end", "1e308"), ("solver.t_end", "0")):
        # a value with a trailing blank is the number (the shell's quoting is not an error)
        add(f"--set {key[:30]}={value[:30]}", f"--set {q(key + '=' + value)}",
            codes=(0, 2) if value == "350 " else (2,))
    add("--set without =", "--set plant.m1")
    add("--set =1", "--set =1")
    add("--set repeated 3 000 times", " ".join(["--set plant.m1=350"] * 3000), codes=(0,), status=("ok",))
    add("--set the same key twice, differently", "--set plant.m1=350 --set plant.m1=360")
    add("--set fault_left.degree=0 (a valid total failure)", "--set fault_left.degree=0 --set fault_left.time=0.2",
        codes=(0,), status=("ok", "drop", "no-liftoff"))
    add("--set solver.max_steps=10 (a budget, not an error)", "--set solver.max_steps=10", codes=(0,),
        status=("step-limit",))
    add("--fault left:0.5@1e308", "--fault left:0.5@1e308")
    add("--fault left:nan@0.2", "--fault left:nan@0.2")
    add("--fault left:0.5@0.2,ramp=1e-300", "--fault left:0.5@0.2,ramp=1e-300", codes=(0, 2))
    add("--tolerance-scale 1e-300", "--tolerance-scale 1e-300")
    add("--tolerance-scale inf", "--tolerance-scale inf")
    cases.append(Case("set", "--t-end nan", f"{CLI} simulate --t-end nan --json"))
    cases.append(Case("set", "--t-end 1e-300", f"{CLI} simulate --t-end 1e-300 --json"))
    cases.append(Case("set", "--t-end -0.5", f"{CLI} simulate --t-end=-0.5 --json"))
    return cases


LAW_AT_IMPORT = {
    "os._exit(0)": ("import os\nos._exit(0)", (2,)),
    "os._exit(7) from a nested function": ("import os\ndef _f():\n    os._exit(7)\n_f()", (2,)),
    "os.abort()": ("import os\nos.abort()", (2,)),
    "os.abort() from a nested function": ("import os\ndef _f():\n    os.abort()\n_f()", (2,)),
    "sys.exit(0)": ("import sys\nsys.exit(0)", (2,)),
    "sys.exit('a message')": ("import sys\nsys.exit('a message')", (2,)),
    "raise SystemExit(3)": ("raise SystemExit(3)", (2,)),
    "os.chdir('/')": ("import os\nos.chdir('/')", (2,)),
    "os.chdir and back": ("import os\n_c = os.getcwd()\nos.chdir('/')\nos.chdir(_c)", (0,)),
    "SIGTERM to itself": ("import os, signal\nos.kill(os.getpid(), signal.SIGTERM)", (143,)),
    "SIGINT to itself": ("import os, signal\nos.kill(os.getpid(), signal.SIGINT)", (130,)),
    "raise KeyboardInterrupt": ("raise KeyboardInterrupt", (130,)),
    "raise MemoryError": ("raise MemoryError", (2,)),
    "raise RecursionError": ("raise RecursionError('deep')", (2,)),
    "a syntax error": ("def (:", (2,)),
    "prints to stdout": ("print('LAW SAYS HELLO')", (0,)),
    "closes sys.stdout": ("import sys\nsys.stdout.close()", (0,)),
    "replaces sys.stdout with None": ("import sys\nsys.stdout = None", (2,)),
    "ignores SIGTERM": ("import signal\nsignal.signal(signal.SIGTERM, signal.SIG_IGN)", (2,)),
    "installs a SIGINT handler": ("import signal\nsignal.signal(signal.SIGINT, lambda *a: None)", (2,)),
    "sets the recursion limit to 50": ("import sys\nsys.setrecursionlimit(50)", (2,)),
    "replaces builtins.print": ("import builtins\nbuiltins.print = None", (2,)),
    "replaces sys.stderr": ("import sys, io\nsys.stderr = io.StringIO()", (2,)),
    "writes to fd 1 directly": ("import os\nos.write(1, b'RAW BYTES\\n')", (0,)),
    "LAW is not a Law": ("", (2,)),
}
LAW_AT_RUN = {
    "raise ValueError at t >= 0.3": ("raise ValueError('no entry in the gain table')", ("law-error",)),
    "raise ZeroDivisionError": ("raise ZeroDivisionError('zero gain')", ("law-error",)),
    "raise RuntimeError without a message": ("raise RuntimeError()", ("law-error",)),
    "raise from t = 0": ("raise ValueError('at once')", ("law-error",)),
    "NaN in out[1]": ("out[1] = math.nan", ("law-nonfinite",)),
    "+inf command": ("out[0] = math.inf", ("law-nonfinite",)),
    "-inf command": ("out[0] = -math.inf", ("law-nonfinite",)),
    # F ~ i^2 overflows: the core names a command whose square is not finite (maglev/field.py)
    "1e308 command": ("out[0] = 1e308", ("law-nonfinite",)),
    # a negative current is no current (attraction only): the law's -1e308 is its 0 A
    "-1e308 command": ("out[0] = -1e308", ("law-nonfinite", "diverged", "no-liftoff", "drop")),
    "a NaN from 0/0 (numpy error model)": ("out[0] = (t - t) / (t - t)", ("law-nonfinite",)),
    "write out[100000000]": ("out[100000000] = 1.0", ("law-error",)),
    "write out[-100000000]": ("out[-100000000] = 1.0", ("law-error",)),
    "read meas[10**8]": ("out[0] = meas[100000000]", ("law-error",)),
    "write xs (the state) out of bounds": ("dxs[50000000] = 1.0", ("law-error",)),
    "slow law (30 ms a call) with max_wall_s = 0.3": (("acc = 0.0\nfor k in range(int(lp.spin)):\n    acc = acc * 0.999999 + 1e-9\n"
                                        "out[0] = 37.0 + acc * 1e-300"), ("wall-limit",)),
    "prints from compiled code": ("print(t)", ("ok", "no-liftoff")),
}
LAW_AT_RUN_COMPILE = {
    "os._exit in compiled code": ("os._exit(0)", "import os"),
    "os.abort in compiled code": ("os.abort()", "import os"),
    "sys.exit in compiled code": ("sys.exit(0)", "import sys"),
    "os.chdir in compiled code": ("os.chdir('/')", "import os"),
    "signal in compiled code": ("os.kill(0, 15)", "import os"),
    "open() in compiled code": ("open('/tmp/x', 'w')", ""),
}
LAW_HOOKS = {
    "derived() raises": ("derived=lambda sc: {'x': 1 / 0}, derived_fields=('x',)", (2,)),
    "derived() calls os._exit(0)": ("derived=lambda sc: __import__('os')._exit(0), derived_fields=('x',)", (2,)),
    "derived() calls os.abort()": ("derived=lambda sc: __import__('os').abort(), derived_fields=('x',)", (2,)),
    "derived() calls sys.exit(0)": ("derived=lambda sc: __import__('sys').exit(0), derived_fields=('x',)", (2,)),
    "derived() returns a missing field": ("derived=lambda sc: {}, derived_fields=('x',)", (2,)),
    "rate() raises (rk4)": ("rate=lambda sc: 1 / 0", (2,)),
    "rate() returns nan (rk4)": ("rate=lambda sc: [float('nan')]", (0,)),
    "initial_states() raises": ("states=('w',), state_classes=('law',), initial_states=lambda sc: 1 / 0", (2,)),
    "initial_states() of the wrong shape": ("states=('w',), state_classes=('law',), initial_states=lambda sc: 5", (2,)),
}
STDLIB_NAMES = ("json", "os", "numpy", "maglev", "typing", "math", "dataclasses", "numba")


def law_cases(w: Path) -> list[Case]:
    d = w / "laws"
    d.mkdir(parents=True, exist_ok=True)
    cases = []
    for i, (name, (code, codes)) in enumerate(LAW_AT_IMPORT.items()):
        f = d / f"imp{i}.py"
        src = law_source(f"imp{i}", code, "")
        if name == "LAW is not a Law":
            src = src.replace('LAW = Law(name=', 'LAW = 5\n_unused = dict(name=')
        f.write_text(src)
        check = None
        if name in ("prints to stdout", "closes sys.stdout"):
            check = _json_stdout_check
        cases.append(Case("law", f"at import: {name}", f"{SIM} --controller {f}:LAW --json", codes=codes,
                          json_out=codes == (0,) and "fd 1" not in name, check=check, timeout=180))
    for i, (name, (failure, statuses)) in enumerate(LAW_AT_RUN.items()):
        f = d / f"run{i}.py"
        t_fail = 0.0 if "t = 0" in name or "slow" in name else 0.3
        f.write_text(law_source(f"run{i}", "", failure, t_fail=t_fail))
        extra = f" --set solver.max_wall_s=0.3 --set run{i}.spin=3e7" if "slow" in name else ""
        cases.append(Case("law", f"at run time: {name}", f"{SIM} --controller {f}:LAW{extra} --json", codes=(0,),
                          status=statuses, timeout=180, check=_json_stdout_check if "prints" in name else None))
    for i, (name, (failure, imports)) in enumerate(LAW_AT_RUN_COMPILE.items()):
        f = d / f"cmp{i}.py"
        f.write_text(law_source(f"cmp{i}", "", failure, imports=imports))
        cases.append(Case("law", f"at run time: {name}", f"{SIM} --controller {f}:LAW --json", codes=(0, 2),
                          status=("law-error",), timeout=180))
    for i, (name, (hook, codes)) in enumerate(LAW_HOOKS.items()):
        f = d / f"hook{i}.py"
        f.write_text(law_source(f"hook{i}", "", "").replace(
            f'LAW = Law(name="hook{i}", params=P, control=control)',
            f'LAW = Law(name="hook{i}", params=P, control=control, {hook})'))
        extra = " --set solver.method=rk4" if "rk4" in name else ""
        cases.append(Case("law", f"before the run: {name}", f"{SIM} --controller {f}:LAW{extra} --json", codes=codes,
                          status=("ok", "no-liftoff") if codes == (0,) else None, timeout=180))
        if i == 0:
            spec = d / "hookstudy.toml"
            spec.write_text(spec_text(base=f'"solver.t_end" = 0.5\n"reference.t_command" = 0.1\ncontroller = "{f}:LAW"\n'))
            # a study keeps going: each row is a result, here status error with the law's line
            csv = d / "o-hook" / "samples.csv"
            cases.append(Case("law", "a study whose law's derived() raises, 2 workers",
                              f"{CLI} study {spec} --samples 8 --n-jobs 2 --trust-law {f}:LAW --out {d}/o-hook -q",
                              codes=(0,), files=(str(csv),), timeout=240,
                              check=lambda r, csv=csv: [] if r.rc != 0 or not csv.exists() or (
                                  ",error,controller: law 'hook0': its derived() raised" in csv.read_text())
                              else ["wrong-status: the rows do not say the law's derived() raised"]))
    # python3 -m puts the cwd first on sys.path (Python's own rule, not the suite's): -P, as the
    # console script maglev-ftc does, keeps a json.py in the cwd from shadowing the standard library
    for stem in STDLIB_NAMES:
        sub = d / f"shadow_{stem}"
        sub.mkdir(exist_ok=True)
        (sub / f"{stem}.py").write_text(law_source(f"shadow_{stem}", "", ""))
        cases.append(Case("law", f"a law file named {stem}.py (cwd = its folder)",
                          f"{SIM.replace(' -m ', ' -P -m ', 1)} --controller {stem}.py:LAW --json", cwd=sub, codes=(0,),
                          status=("ok", "no-liftoff"), timeout=180))
    # a stray json.py beside a law: import maglev must not pick it up
    sub = d / "stray"
    sub.mkdir(exist_ok=True)
    (sub / "json.py").write_text("raise RuntimeError('the stray json.py was imported')\n")
    (sub / "mylaw.py").write_text(law_source("stray_beside", "", ""))
    cases.append(Case("law", "a stray json.py beside the law", f"{SIM} --controller {sub}/mylaw.py:LAW --json",
                      codes=(0,), status=("ok", "no-liftoff"), timeout=180))
    # two files with the same stem in one study: two laws
    for k in ("a", "b"):
        (d / k).mkdir(exist_ok=True)
        (d / k / "samestem.py").write_text(law_source(f"samestem_{k}", "", ""))
    two = d / "two.toml"
    two.write_text(spec_text(sampler='kind = "grid"\n',
                             dims=f'[dimensions.controller]\nvalues = ["{d}/a/samestem.py:LAW", '
                                  f'"{d}/b/samestem.py:LAW"]\n'))
    cases.append(Case("law", "two samestem.py laws in one study, both trusted",
                      f"{CLI} study {two} --trust-law {d}/a/samestem.py:LAW --trust-law {d}/b/samestem.py:LAW "
                      f"--out {d}/o-two -q", codes=(0,), files=(str(d / "o-two" / "samples.csv"),), timeout=240,
                      check=_two_laws_check(d / "o-two" / "samples.csv")))
    return cases


def _json_stdout_check(r: Result) -> list[str]:
    if r.rc == 0 and not _json(r.out):
        return [f"silent: stdout is not the JSON it promises: {r.out[:80]!r}"]
    return []


def _two_laws_check(csv: Path):
    def check(r: Result) -> list[str]:
        if r.rc != 0 or not csv.exists():
            return []
        text = csv.read_text()
        return [] if "samestem_a" in text or text.count("samestem.py") >= 2 else \
            ["wrong-status: samples.csv does not show two laws"]
    return check


def output_cases(w: Path, mnt: Path | None) -> list[Case]:
    d = w / "out"
    d.mkdir(parents=True, exist_ok=True)
    cases = []
    cmds = {
        "simulate --json": (f"{SIM} --json", 1),
        "simulate (table)": (f"{SIM}", 1),
        "params": (f"{CLI} params", 1),
        "params --json": (f"{CLI} params --json", 1),
        "params --laws": (f"{CLI} params --laws", 1),
        "study --list": (f"{CLI} study --list", 1),
        "verify --list": (f"{CLI} verify --list", 1),
        "verify --list-constants": (f"{CLI} verify --list-constants", 1),
        "--help": (f"{CLI} --help", 1),
        "simulate --help": (f"{CLI} simulate --help", 1),
        "--version": (f"{CLI} --version", 1),
        "lmi --limits": (f"{CLI} lmi --limits", 1),
    }
    for name, (cmd, _) in cmds.items():
        cases.append(Case("output", f"{name} > /dev/full", f"{cmd} > /dev/full", codes=(1,)))
        cases.append(Case("output", f"{name} with stdout closed", f"{cmd} >&-", codes=(1, 2)))
        cases.append(Case("output", f"{name} | head -c1 (broken pipe)",
                          f"{cmd} | head -c1 >/dev/null; exit ${{PIPESTATUS[0]}}", codes=(0, 1, 141)))
        cases[-1].err_optional = True   # the reader stopped reading: a quiet exit is the convention
    cases.append(Case("output", "a refusal with stderr closed", f"{SIM} --set plant.m1=nan 2>&-", codes=(2,),
                      check=lambda r: []))
    cases[-1].err_optional = True
    cases.append(Case("output", "simulate --out /dev/full", f"{SIM} --out /dev/full"))
    cases.append(Case("output", "simulate --out /dev/null/x", f"{SIM} --out /dev/null/x"))
    cases.append(Case("output", "simulate --out /proc/self/x", f"{SIM} --out /proc/self/x"))
    cases.append(Case("output", "simulate --out a FIFO", f"mkfifo {d}/fifo 2>/dev/null; {SIM} --out {d}/fifo",
                      timeout=30))
    cases.append(Case("output", "simulate --out ''", f"{SIM} --out ''"))
    cases.append(Case("output", "simulate --out of 5 000 characters", f"{SIM} --out {d}/{'x' * 5000}"))
    cases.append(Case("output", "simulate --out with a 300-character component", f"{SIM} --out {d}/{'y' * 300}/z"))
    cases.append(Case("output", "simulate --out a loop of symlinks", f"ln -sfn loop2 {d}/loop1; ln -sfn loop1 {d}/loop2; "
                      f"{SIM} --out {d}/loop1/x"))
    cases.append(Case("output", "simulate --out deep under a file", f"touch {d}/afile; {SIM} --out {d}/afile/a/b/c",
                      gone=(d / "afile" / "a",)))
    cases.append(Case("output", "simulate --out fine (writes its files)", f"{SIM} --out {d}/ok --json", codes=(0,),
                      json_out=True, files=(str(d / "ok" / "metrics.json"), str(d / "ok" / "trajectory.csv"))))
    if mnt is not None:
        fill = f"rm -rf {mnt}/* ; {PY} -c \"import shutil; f=open('{mnt}/filler','wb'); " \
               f"f.write(b'0'*max(0, shutil.disk_usage('{mnt}').free - int({{mib}}*2**20))); f.close()\"; "
        for k, (mib, what, args) in enumerate(((20.5, "simulate --out, a big trajectory",
                                                f"{CLI} simulate --t-end 15 --set solver.record_dt=1e-4 --out {mnt}/r"),
                                               (20.05, "simulate --out, 20.05 MiB free (may fit)",
                                                f"{SIM} --set solver.record_dt=1e-5 --out {mnt}/r2"),
                                               (20.2, "verify --only exp1-liftoff --out, 20.2 MiB free (may fit)",
                                                f"{CLI} verify --only exp1-liftoff --out {mnt}/v -q"),
                                               (19.0, "under 20 MiB free at the start",
                                                f"{SIM} --out {mnt}/r3"))):
            cases.append(Case("output", f"tmpfs: {what}", fill.format(mib=mib) + args,
                              codes=(0, 1) if "may fit" in what else (1, 2), timeout=240,
                              check=_no_temp_left(mnt)))
        spec = d / "fill.toml"
        # 30 000 rows are about 35 MB (chunks and samples.csv): more than the 20 MiB left, less than the disk
        spec.write_text(spec_text(base='"solver.t_end" = 3.0\n', sampler='kind = "random"\nseed = 1\nsamples = 30000\n'))
        cases.append(Case("output", "tmpfs: a study that fills the disk says how to resume",
                          fill.format(mib=20.02) + f"{CLI} study {spec} --out {mnt}/st -q --n-jobs 1", codes=(1,),
                          timeout=400, check=lambda r: [] if r.rc != 1 or "--resume" in r.err else
                          ["silent: no --resume hint"]))
        cases.append(Case("output", "tmpfs: ... resumed after freeing space",
                          f"rm -f {mnt}/filler; {CLI} study {spec} --out {mnt}/st -q --n-jobs 1 --resume", codes=(0,),
                          timeout=400, files=(str(mnt / "st" / "samples.csv"), str(mnt / "st" / "summary.json")),
                          check=_rows_check(mnt / "st" / "samples.csv", 30000)))
    return cases


def _no_temp_left(folder: Path):
    def check(r: Result) -> list[str]:
        left = [p for p in folder.rglob("*") if p.name.startswith(".") and p.name.endswith(".tmp")]
        return [f"silent: temporary files left: {left[:3]}"] if left else []
    return check


def _rows_check(csv: Path, n: int):
    def check(r: Result) -> list[str]:
        if r.rc != 0 or not csv.exists():
            return []
        rows = len(csv.read_text().splitlines()) - 1
        return [] if rows == n else [f"silent: samples.csv holds {rows} rows, not {n}"]
    return check


def env_cases(w: Path) -> list[Case]:
    d = w / "env"
    d.mkdir(parents=True, exist_ok=True)
    cases = []
    spec = d / "small.toml"
    spec.write_text(spec_text())
    gone = lambda name: f"mkdir -p {d}/{name} && cd {d}/{name} && rmdir {d}/{name} && "
    for name, cmd, codes, js in (
            ("simulate --json", f"{SIM} --json", (0,), True),
            ("simulate --out rel", f"{SIM} --out rel", (2,), False),
            ("study builtin, default --out", f"{CLI} study liftoff --samples 8", (2,), False),
            ("study spec relative path", f"{CLI} study small.toml --samples 8 --out {d}/x", (2,), False),
            ("study, 2 workers (they need a cwd)", f"{CLI} study {spec} --samples 8 --out {d}/gone-abs -q", (2,), False),
            ("study --n-jobs 1, absolute paths", f"{CLI} study {spec} --samples 8 --n-jobs 1 --out {d}/gone-1 -q", (0,),
             False),
            ("verify --only, default --out", f"{CLI} verify --only exp1-liftoff", (2,), False),
            ("verify --list", f"{CLI} verify --list", (0,), False),
            ("params", f"{CLI} params", (0,), False),
            ("simulate --from a relative record", f"{CLI} simulate --from rec.json", (2,), False),
            ("lmi --out relative", f"{CLI} lmi --out design.json", (2,), False)):
        cases.append(Case("env", f"deleted cwd: {name}", gone(f"g{len(cases)}") + cmd, codes=codes, json_out=js,
                          stdout=codes == (0,), timeout=180))
    for name, env, codes in (
            ("NUMBA_CACHE_DIR=/nonexistent", {"NUMBA_CACHE_DIR": "/nonexistent"}, (0,)),
            ("NUMBA_CACHE_DIR under /proc", {"NUMBA_CACHE_DIR": "/proc/self/nope"}, (0,)),
            ("NUMBA_CACHE_DIR is a file", {"NUMBA_CACHE_DIR": "/etc/hostname"}, (0,)),
            ("NUMBA_CACHE_DIR empty", {"NUMBA_CACHE_DIR": ""}, (0,)),
            ("HOME under /proc", {"HOME": "/proc/self/nope"}, (0,)),
            ("HOME unset", {"HOME": None}, (0,)),
            ("HOME=/dev/null", {"HOME": "/dev/null"}, (0,)),
            ("XDG_CACHE_HOME=/dev/null", {"XDG_CACHE_HOME": "/dev/null"}, (0,)),
            ("MAGLEV_FTC_CACHE_DIR=/dev/null", {"MAGLEV_FTC_CACHE_DIR": "/dev/null"}, (0, 2)),
            ("MAGLEV_FTC_CACHE_DIR empty", {"MAGLEV_FTC_CACHE_DIR": ""}, (0, 2)),
            ("TMPDIR=/nonexistent", {"TMPDIR": "/nonexistent"}, (0,)),
            ("LC_ALL=C, PYTHONIOENCODING=ascii", {"LC_ALL": "C", "LANG": "C", "PYTHONIOENCODING": "ascii"}, (0,)),
            ("MAGLEV_FTC_LAW_FILES names a marked file", {"MAGLEV_FTC_LAW_FILES": str(d / "envlaw.py")}, (0,))):
        cases.append(Case("env", f"{name}: simulate --json", f"{SIM} --json", env=env, codes=codes, status=("ok",),
                          timeout=400, marks=(d / "envlaw.py.RAN",),
                          setup=(lambda: marked_law(d / "envlaw.py")) if "LAW_FILES" in name else None))
    cases.append(Case("env", "LC_ALL=C, PYTHONIOENCODING=ascii: params (unicode units)", f"{CLI} params",
                      env={"LC_ALL": "C", "LANG": "C", "PYTHONIOENCODING": "ascii"}, codes=(0, 1), stdout=True))
    cases.append(Case("env", "LC_ALL=C, PYTHONIOENCODING=ascii: a unicode refusal",
                      f"{SIM} --set {q('plant.m1=٣٥٠')}", env={"LC_ALL": "C", "LANG": "C",
                                                                "PYTHONIOENCODING": "ascii"}))
    cases.append(Case("env", "LC_ALL=C: verify --list", f"{CLI} verify --list",
                      env={"LC_ALL": "C", "LANG": "C", "PYTHONIOENCODING": "ascii"}, codes=(0, 1), stdout=True))
    return cases


def signal_cases(w: Path) -> list[Case]:
    d = w / "sig"
    d.mkdir(parents=True, exist_ok=True)
    small = d / "small.toml"
    small.write_text(spec_text(base='"solver.t_end" = 15.0\n'))
    big = d / "big.toml"
    big.write_text(spec_text(base='"solver.t_end" = 15.0\n', sampler='kind = "random"\nseed = 1\nsamples = 4000\n'))
    cases = []
    for sig, code in ((signal.SIGTERM, 143), (signal.SIGINT, 130)):
        sn = sig.name
        # 0.3 s lands in the imports, before main runs: the start-up guard's one line (maglev/_startup.py)
        for delay in (0.3, 1.0, 1.6, 2.5):
            out = d / f"study-{sn}-{delay}"
            cases.append(Case("signal", f"{sn} to study --samples 8 after {delay} s",
                              f"exec {CLI} study {small} --samples 8 --out {out} -q", codes=(0, code, -sig),
                              stop=(sig, delay), timeout=120,
                              check=_then(_study_stop_check(out, code), _dead_check(out, sig))))
            out = d / f"verify-{sn}-{delay}"
            cases.append(Case("signal", f"{sn} to verify --only exp1-liftoff after {delay * 2} s",
                              f"exec {CLI} verify --only exp1-liftoff --out {out} -q", codes=(0, code, -sig),
                              stop=(sig, delay * 2), timeout=120,
                              check=_then(_verify_stop_check(out, code), _dead_check(out, sig))))
        for delay in (0.3, 1.5):
            out = d / f"sim-{sn}-{delay}"
            cases.append(Case("signal", f"{sn} to simulate --out after {delay} s",
                              f"exec {CLI} simulate --t-end 3000 --set solver.max_wall_s=60 --out {out}",
                              codes=(code, -sig), stop=(sig, delay), timeout=120,
                              check=_then(_lock_check(out),
                                                                                              _dead_check(out, sig))))
        out = d / f"big-{sn}"
        cases.append(Case("signal", f"{sn} to a 4 000-sample study, n-jobs 2, mid-sampling",
                          f"exec {CLI} study {big} --out {out} -q --n-jobs 2", codes=(code,), stop=(sig, 0.5),
                          stop_when=out / "chunks" / "index.jsonl", timeout=180, check=_study_stop_check(out, code)))
        cases.append(Case("signal", f"{sn} twice, 50 ms apart, to a study mid-sampling",
                          f"exec {CLI} study {big} --out {out}-2 -q --n-jobs 1", codes=(code,), stop=(sig, 0.3),
                          stop_when=Path(f"{out}-2") / "chunks" / "index.jsonl", timeout=180,
                          check=_then(_study_stop_check(Path(f"{out}-2"), code), None)))
        cases[-1].twice = True
    out = d / "resume"
    cases.append(Case("signal", "SIGTERM to a study, then --resume completes it",
                      f"exec {CLI} study {big} --out {out} -q --n-jobs 1", codes=(143,), stop=(signal.SIGTERM, 0.5),
                      stop_when=out / "chunks" / "index.jsonl", timeout=180, check=_study_stop_check(out, 143)))
    cases.append(Case("signal", "... the --resume", f"{CLI} study {big} --out {out} -q --n-jobs 1 --resume", codes=(0,),
                      timeout=400, files=(str(out / "summary.json"),),
                      check=lambda r: ["silent: INCOMPLETE left after the resume"] if (out / "INCOMPLETE").exists()
                      else []))
    return cases


def _then(a, b):
    return lambda r: (a(r) if a else []) + (b(r) if b else [])


def _dead_check(out: Path, sig: int):
    """Killed by the signal's default action (before the CLI installs its handler): fine only if it wrote nothing."""
    def check(r: Result) -> list[str]:
        complete = (out / "summary.json").exists() or (out / "claims.json").exists() or (out / "metrics.json").exists()
        if r.rc == -sig and out.exists() and any(out.iterdir()) and not complete:
            return [f"silent: killed by {signal.Signals(sig).name} with {sorted(p.name for p in out.iterdir())} left"]
        return []
    return check


def _lock_check(out: Path):
    def check(r: Result) -> list[str]:
        return [f"silent: {out}/.maglev-ftc.lock left"] if (out / ".maglev-ftc.lock").exists() else []
    return check


def _study_stop_check(out: Path, code: int):
    def check(r: Result) -> list[str]:
        faults = _lock_check(out)(r)
        if r.rc == 0:
            if not (out / "summary.json").exists():
                faults.append("silent: exit 0 without summary.json")
            if (out / "INCOMPLETE").exists():
                faults.append("wrong-status: a complete study marked INCOMPLETE")
        elif r.rc == code and out.exists() and any(out.iterdir()):
            if not (out / "summary.json").exists() and not (out / "INCOMPLETE").exists():
                faults.append(f"silent: a stopped study left {sorted(p.name for p in out.iterdir())} unmarked")
            if (out / "INCOMPLETE").exists() and "--resume" not in r.err:
                faults.append("silent: the stop line does not say how to resume")
        return faults
    return check


def _verify_stop_check(out: Path, code: int):
    def check(r: Result) -> list[str]:
        faults = _lock_check(out)(r)
        if r.rc == 0 and not (out / "claims.json").exists():
            faults.append("silent: exit 0 without claims.json")
        if r.rc == code and out.exists() and not any(out.iterdir()):
            faults.append("silent: a stopped verify left an empty --out")
        return faults
    return check


CLASSES = {"record-law": record_cases, "spec": spec_cases, "stl": stl_cases, "set": set_cases, "law": law_cases,
           "output": output_cases, "env": env_cases, "signal": signal_cases}


def _mount_tmpfs(work: Path) -> Path | None:
    mnt = work / "tmpfs"
    mnt.mkdir(exist_ok=True)
    if os.geteuid() != 0:
        return None
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64m", "tmpfs", str(mnt)], check=False, capture_output=True)
    return mnt if r.returncode == 0 else None


def build(work: Path, classes, mnt: Path | None) -> list[Case]:
    cases = []
    for cls in classes:
        fn = CLASSES[cls]
        cases += fn(work, mnt) if cls == "output" else fn(work)
    return cases


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python3 -m tests.campaign.hostile", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, type=Path, help="folder for the work files, cases.jsonl, summary.json")
    ap.add_argument("--only", default="", help=f"classes to run, comma-separated, of {','.join(CLASSES)}")
    ap.add_argument("--match", default="", help="run only the cases whose name contains this text")
    ap.add_argument("--list", action="store_true", help="list the cases, run nothing")
    ap.add_argument("--root", type=Path, default=ROOT, help="the checkout whose CLI is attacked (default: this one)")
    args = ap.parse_args(argv)
    globals()["ROOT"] = args.root.resolve()
    # started in the background (cmd &), the campaign has SIGINT ignored, its cases inherit that and
    # Python then installs no KeyboardInterrupt handler: give them the SIGINT of an interactive start
    signal.signal(signal.SIGINT, signal.default_int_handler)
    classes = [c for c in args.only.split(",") if c] or list(CLASSES)
    unknown = set(classes) - set(CLASSES)
    if unknown:
        ap.error(f"--only: unknown classes {sorted(unknown)}; known: {', '.join(CLASSES)}")
    work = args.out.resolve() / "work"
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    mnt = None if args.list or "output" not in classes else _mount_tmpfs(work)
    try:
        cases = [c for c in build(work, classes, mnt) if args.match in c.name]
        if args.list:
            for c in cases:
                print(f"{c.cls:10s} {c.name}")
            print(f"{len(cases)} cases")
            return 0
        results = []
        with open(args.out / "cases.jsonl", "w") as log:
            for i, case in enumerate(cases, 1):
                if getattr(case, "twice", False):
                    r = _run_twice(case, work)
                else:
                    r = run_case(case, work)
                if getattr(case, "err_optional", False):
                    r.faults = [f for f in r.faults if "nothing on stderr" not in f]
                if case.known and r.faults:
                    r.known, r.faults = r.faults, []
                results.append(r)
                last = (r.err.strip().splitlines() or [""])[-1]
                log.write(json.dumps({"class": case.cls, "name": case.name, "command": case.sh[:2000], "exit": r.rc,
                                      "seconds": round(r.seconds, 2), "faults": r.faults, "known": r.known,
                                      "stderr_last": last[:300],
                                      "stderr_tail": r.err[-2000:] if r.faults or r.known else ""},
                                     ensure_ascii=False) + "\n")
                log.flush()
                flag = "ok " if not r.faults else "BAD"
                print(f"[{i:3d}/{len(cases)}] {flag} {case.cls:10s} {case.name[:70]:70s} exit {r.rc} {r.seconds:5.1f}s"
                      + ("" if not r.faults else "  " + "; ".join(r.faults)[:200]), flush=True)
    finally:
        if mnt is not None:
            subprocess.run(["umount", str(mnt)], check=False, capture_output=True)
    summary = {"cases": len(results), "mounted_tmpfs": mnt is not None,
               "per_class": {c: sum(r.case.cls == c for r in results) for c in classes},
               "faults": {f: sum(any(x.startswith(f) for x in r.faults) for r in results) for f in FAULTS},
               "failed_cases": sum(bool(r.faults) for r in results),
               "known_limits": {r.case.name: r.case.known for r in results if r.known}}
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary, indent=2))
    return 1 if summary["failed_cases"] else 0


def _run_twice(case: Case, work: Path) -> Result:
    """Like run_case, with the signal sent twice, 50 ms apart."""
    sig, delay = case.stop
    case.stop = None
    t0 = time.monotonic()
    proc = subprocess.Popen(["bash", "-c", case.sh], cwd=work, env=_env(case), stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    deadline = time.monotonic() + 60
    while case.stop_when and not case.stop_when.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(delay)
    for _ in range(2):
        if proc.poll() is None:
            _send(proc, sig)
        time.sleep(0.05)
    try:
        out, err = proc.communicate(timeout=case.timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        return Result(case, None, "", err.decode(errors="replace"), time.monotonic() - t0, ["hang"])
    r = Result(case, proc.returncode, out.decode(errors="replace"), err.decode(errors="replace"),
               time.monotonic() - t0, [])
    r.faults = judge(r)
    return r


if __name__ == "__main__":
    sys.exit(main())
