"""A user's law that misbehaves mid-run is a result with a status, never a crash or a wrong status.

Each law here is a file of its own (compiled as a unit of its own: seconds, not the kernel), and
each misbehaves from t = 1 s of a 3-s run, after a second of ordinary control (a constant holding
current), so that the failure is met inside the integration, not at the first command:

* ``raise ValueError`` -> ``law-error`` at t ~ 1 s, with the exception's type and message;
* an index past the end of ``out`` (bounds-checked) -> ``law-error``, and the process lives;
* a NaN command -> ``law-nonfinite`` at t ~ 1 s (it once ended ``step-limit`` after 39 steps);
* a law that takes milliseconds per call (from t = 0) -> ``wall-limit`` within the budget (the
  clock was read once every 256 step attempts, so a short slow run ended past its budget).
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from maglev import Scenario, simulate
from maglev.cli import main
from maglev.simulate import simulate_batch

ROOT = Path(__file__).resolve().parents[2]

_LAW = """\
import math
from dataclasses import dataclass
from maglev.registry import Law, law_function
from maglev.sections import Section, param

@dataclass(frozen=True)
class P(Section):
    SECTION = "{name}"
    spin: float = param(0.0, "1", "busy iterations per call", ("range", 0.0, 1e9))

@law_function
def control(t, meas, ref, lp, xs, dxs, out):
    out[0] = 37.0
    out[1] = 37.0
    if t >= {t_fail}:
{failure}

LAW = Law(name="{name}", params=P, control=control)
"""

#: What each law does from t = 1 s (the body of the ``if``).
FAILURES = {
    "raises": "raise ValueError('the gain table has no entry here')",
    "oob": "out[100000000] = 1.0",
    "nan": "out[0] = math.nan",
    "huge": "out[0] = 1e308",
    "prints": "print(t)",
    "slow": """acc = 0.0
for k in range(int(lp.spin)):
    acc = acc * 0.999999 + 1e-9
out[0] = 37.0 + acc * 1e-300""",
}


def _law(tmp_path, kind: str) -> str:
    name = f"misbehaving_{kind}"
    f = tmp_path / f"{name}.py"
    t_fail = 0.0 if kind == "slow" else 1.0
    f.write_text(_LAW.format(name=name, t_fail=t_fail, failure=textwrap.indent(FAILURES[kind], " " * 8)))
    return f"{f}:LAW"


def _scenario(spec: str, **upd) -> Scenario:
    return Scenario().with_updates({"controller": spec, "solver.t_end": 3.0, **upd})


def test_a_law_that_raises_mid_run_ends_law_error_with_its_message(tmp_path):
    res = simulate(_scenario(_law(tmp_path, "raises")))
    assert res.status == "law-error"
    assert 1.0 <= res.flat["t_event"] < 1.05
    assert "ValueError" in res.law_failure and "no entry here" in res.law_failure
    assert "misbehaving_raises" in res.law_failure and "t = 1" in res.law_failure
    # the run up to its last accepted step is kept: recorded and measured
    assert res.signals["t"][-1] < res.flat["t_event"] and res.flat["steps"] > 0


def test_the_cli_reports_a_law_error_as_a_status_with_exit_0(tmp_path, capsys):
    code = main(["simulate", "--controller", _law(tmp_path, "raises"), "--t-end", "3"])
    out, err = capsys.readouterr()
    assert code == 0 and "Traceback" not in err
    assert "law-error" in out and "ValueError" in out


def test_an_out_of_bounds_write_is_a_law_error_not_a_crash(tmp_path):
    res = simulate(_scenario(_law(tmp_path, "oob")))
    assert res.status == "law-error" and 1.0 <= res.flat["t_event"] < 1.05
    assert "IndexError" in res.law_failure


def test_a_nan_command_mid_run_is_law_nonfinite_at_its_time(tmp_path):
    spec = _law(tmp_path, "nan")
    res = simulate(_scenario(spec))
    assert res.status == "law-nonfinite" and 1.0 <= res.flat["t_event"] < 1.05
    assert "nan" in res.law_failure
    # a batch says the same
    assert simulate_batch([_scenario(spec)])[0]["status"] == "law-nonfinite"


def test_a_command_whose_square_overflows_is_law_nonfinite_at_its_time(tmp_path):
    """1e308 A is finite, but no force follows from it (i^2 overflows): the run ended
    step-limit, which verify counts as undecided, with the law's fault unnamed."""
    res = simulate(_scenario(_law(tmp_path, "huge")))
    assert res.status == "law-nonfinite" and 1.0 <= res.flat["t_event"] < 1.05
    assert "1e+308" in res.law_failure


def test_the_cli_reports_a_nan_command_mid_run_as_a_status_with_exit_0(tmp_path, capsys):
    """The CLI turned every law-nonfinite into the refusal meant for a law with no finite first
    command ("at the first step (t = 0)... nothing was simulated", exit 2), even at t = 1 s."""
    import json

    code = main(["simulate", "--controller", _law(tmp_path, "nan"), "--t-end", "3", "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    doc = json.loads(out)
    assert doc["status"] == "law-nonfinite" and "nan" in doc["law_failure"] and "t = 1" in doc["law_failure"]


@pytest.mark.parametrize("budget", [0.05])
def test_the_wall_clock_budget_holds_for_a_slow_law(tmp_path, budget):
    """1e7 dependent multiply-adds per call, from t = 0: >= 10 ms on any machine, and even a run
    that rests on its skids needs tens of evaluations, so it needs several times the budget; with
    the clock read only every 256 step attempts such a run ended past its budget, with its
    physical status."""
    res = simulate(_scenario(_law(tmp_path, "slow"), **{"misbehaving_slow.spin": 1e7, "solver.max_wall_s": budget}),
                   record=False)
    assert res.status == "wall-limit"
    assert res.flat["t_event"] < 3.0


# ---- fuzz: any misbehaviour at any time is its status -------------------------------------------

_FUZZ_LAW = """\
import math
from dataclasses import dataclass
from maglev.registry import Law, law_function
from maglev.sections import Section, param

@dataclass(frozen=True)
class P(Section):
    SECTION = "fuzzlaw"
    mode: float = param(0.0, "1", "0 none, 1 raise, 2 NaN command, 3 out-of-bounds write, 4 infinite state rate",
                        ("range", 0.0, 4.0))
    t_fail: float = param(1.0, "s", "when it starts misbehaving", ("range", 0.0, 10.0))

@law_function
def control(t, meas, ref, lp, xs, dxs, out):
    out[0] = 37.0
    out[1] = 37.0
    dxs[0] = 0.0
    dxs[1] = 0.0
    if t >= lp.t_fail:
        m = int(lp.mode)
        if m == 1:
            raise ValueError("fuzz")
        elif m == 2:
            out[1] = math.nan
        elif m == 3:
            out[int(1e6 * (1.0 + t))] = 1.0
        elif m == 4:
            dxs[0] = math.inf

LAW = Law(name="fuzzlaw", params=P, control=control, states=("q",), state_classes=("law",),
          initial_states=lambda sc: ((0.0,), (0.0,)))
"""

#: The status each misbehaviour must end in.
_EXPECTED = {1: "law-error", 2: "law-nonfinite", 3: "law-error", 4: "law-nonfinite"}


def test_any_misbehaviour_at_any_time_ends_in_its_status(tmp_path_factory):
    """Hypothesis draws a misbehaviour and the time it starts; the run ends in that
    misbehaviour's status at or after that time, never a crash, never another status. Every
    example is counted, and each misbehaviour must have been drawn (a harness that let nothing
    through would fail)."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    f = tmp_path_factory.mktemp("fuzzlaw") / "fuzzlaw.py"
    f.write_text(_FUZZ_LAW)
    spec = f"{f}:LAW"
    seen: dict[int, int] = {}

    @settings(max_examples=24, deadline=None, derandomize=True)
    @given(mode=st.sampled_from(sorted(_EXPECTED)), t_fail=st.floats(0.0, 2.5))
    def check(mode, t_fail):
        res = simulate(_scenario(spec, **{"fuzzlaw.mode": float(mode), "fuzzlaw.t_fail": t_fail}), record=False)
        assert res.status == _EXPECTED[mode], (mode, t_fail, res.status)
        assert res.flat["t_event"] >= t_fail - 1e-12 and res.law_failure
        seen[mode] = seen.get(mode, 0) + 1

    check()
    assert set(seen) == set(_EXPECTED), seen


# ---- a law's Python functions, called before the run -----------------------------------------

_HOOK_LAW = """\
import os
from dataclasses import dataclass
from maglev.registry import Law, law_function
from maglev.sections import Section, param

@dataclass(frozen=True)
class P(Section):
    SECTION = "{name}"
    gain: float = param(1.0, "1", "a gain", ("range", 0.0, 10.0))

@law_function
def control(t, meas, ref, lp, xs, dxs, out):
    out[0] = 37.0
    out[1] = 37.0
    dxs[0] = 0.0
    dxs[1] = 0.0

def failing(sc):
    {failure}

LAW = Law(name="{name}", params=P, control=control, states=("w",), state_classes=("law",),
          initial_states=failing if "{hook}" == "initial_states" else (lambda sc: ((0.0,), (0.0,))),
          derived=failing if "{hook}" == "derived" else None, derived_fields=("dg",) if "{hook}" == "derived" else (),
          rate=failing if "{hook}" == "rate" else None)
"""


def _hook_law(tmp_path, hook: str, failure: str) -> str:
    name = f"hook_{hook}"
    f = tmp_path / f"{name}.py"
    f.write_text(_HOOK_LAW.format(name=name, hook=hook, failure=failure))
    return f"{f}:LAW"


@pytest.mark.parametrize("hook", ["derived", "initial_states", "rate"])
def test_a_laws_python_function_that_raises_is_a_one_line_refusal(tmp_path, capsys, hook):
    """derived(), initial_states() and rate() are Python, called as a run is set up: a raise there
    was a traceback with exit 1."""
    spec = _hook_law(tmp_path, hook, "raise KeyError('no table for this plant')")
    argv = ["simulate", "--controller", spec, "--t-end", "0.5", "--set", "reference.t_command=0.1"]
    if hook == "rate":   # the law's rate is asked for only to choose the RK4 step
        argv += ["--set", "solver.method=rk4"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "controller" in err and f"hook_{hook}" in err and f"{hook}()" in err and "KeyError" in err


@pytest.mark.parametrize("hook, value", [("derived", "{}"), ("initial_states", "5"), ("rate", "None")])
def test_what_a_laws_python_function_returns_wrong_is_a_one_line_refusal(tmp_path, capsys, hook, value):
    """derived() without its fields (KeyError) and initial_states() of the wrong shape (TypeError)
    were tracebacks."""
    spec = _hook_law(tmp_path, hook, f"return {value}")
    argv = ["simulate", "--controller", spec, "--t-end", "0.5", "--set", "reference.t_command=0.1"]
    if hook == "rate":
        argv += ["--set", "solver.method=rk4"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert f"hook_{hook}" in err and f"{hook}() returned" in err and "cannot be used" in err


@pytest.mark.parametrize("call", ["os._exit(0)", "os.abort()", "os.chdir('/')"])
def test_a_laws_python_function_cannot_end_the_process_or_move_it(tmp_path, call):
    """os._exit(0) in derived() ended the run with exit 0 and no output."""
    spec = _hook_law(tmp_path, "derived", call)
    res = subprocess.run([sys.executable, "-m", "maglev.cli", "simulate", "--controller", spec, "--t-end", "0.5",
                          "--set", "reference.t_command=0.1", "--json"], check=False, capture_output=True, text=True,
                         timeout=300, cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert res.returncode == 2 and res.stdout == "", (res.returncode, res.stderr)
    assert res.stderr.count("\n") == 1 and "derived()" in res.stderr and "controller" in res.stderr


def test_what_a_compiled_law_prints_goes_to_stderr_not_into_the_json(tmp_path, capsys):
    """A compiled print goes through sys.stdout: its lines came before the JSON document."""
    import json

    code = main(["simulate", "--controller", _law(tmp_path, "prints"), "--t-end", "3", "--json"])
    out, err = capsys.readouterr()
    assert code == 0 and json.loads(out)["status"] and "1." in err


def test_the_guard_admits_one_thread_at_a_time():
    """simulate_batch packs its chunks in several threads, each calling a law's Python functions
    under the guard, which swaps sys.stdout and puts it back: a second thread entering while the
    first was inside took the first's swapped stdout for the real one, and reported the first's
    swap as its own law's change ("changed sys.stdout"), or left stdout on stderr."""
    import threading
    import time

    from maglev import lawfiles

    real = sys.stdout
    inside = threading.Event()
    seen: dict[str, float] = {}
    errors: list[BaseException] = []

    def first():
        with lawfiles.guarded_import("a", "its derived()", "while the run was set up"):
            inside.set()
            time.sleep(0.3)
            seen["first_out"] = time.perf_counter()

    def second():
        inside.wait()
        try:
            with lawfiles.guarded_import("b", "its derived()", "while the run was set up"):
                seen["second_in"] = time.perf_counter()
        except BaseException as err:  # noqa: BLE001 - the assertion below says what it was
            errors.append(err)

    threads = [threading.Thread(target=first), threading.Thread(target=second)]
    for th in threads:
        th.start()
    for th in threads:
        th.join(timeout=30)
    assert not errors, errors
    assert seen["second_in"] >= seen["first_out"]
    assert sys.stdout is real
