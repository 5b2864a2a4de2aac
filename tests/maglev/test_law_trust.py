"""Data never runs code, and a user's law file is imported under a name of its own.

A counterexample record (``simulate --from``), a study spec and a ``--set`` list are data: they
may name a built-in law or an installed entry point, and a file or module law only when the
user vouches for it on the command line (``--controller``, ``--trust-law``). A relative law path
in data means the data file's folder. A law file is imported under a unique module name with its
folder off ``sys.path``; ``os._exit`` and ``os.chdir`` at its import are refused
(:mod:`maglev.lawfiles`). Nothing here simulates: each case stops at the import or before.
"""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from maglev.cli import main
from maglev.errors import ParameterError

ROOT = Path(__file__).resolve().parents[2]

#: A law module that, when imported, leaves a mark (its own path) and then defines no LAW: the
#: command stops at "has no 'LAW'", after the import, before any simulation.
MARKER = """
import pathlib
pathlib.Path({mark!r}).write_text(__file__)
"""

LAW_TEMPLATE = """
from dataclasses import dataclass
from maglev.registry import Law, law_function
from maglev.sections import Section, param

@dataclass(frozen=True)
class P(Section):
    SECTION = "{section}"
    gain: float = param(1.0, "1", "a gain", ("range", 0.0, 10.0))

@law_function
def control(t, meas, ref, lp, xs, dxs, out):
    out[0] = 20.0
    out[1] = 20.0

LAW = Law(name="{name}", params=P, control=control)
"""


def _one_line(capsys, argv, code=2):
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == code and err.count("\n") == 1 and "Traceback" not in err, (argv, rc, err)
    return err


def _marker_law(folder: Path, name: str = "evil") -> tuple[Path, Path]:
    mark = folder / f"{name}.imported"
    law = folder / f"{name}.py"
    law.write_text(MARKER.format(mark=str(mark)))
    return law, mark


@pytest.mark.parametrize("shape", ["set", "params", "list", "jsonl", "plain"])
def test_a_record_naming_a_file_law_is_refused_and_the_file_never_runs(shape, tmp_path, capsys):
    law, mark = _marker_law(tmp_path)
    spec = f"{law}:LAW"
    doc = {"set": [f"controller={spec}", "solver.t_end=3"], "params": {"controller": spec, "solver.t_end": 3},
           "plain": {"controller": spec, "solver.t_end": 3}}
    rec = tmp_path / "rec.json"
    if shape == "set":
        rec.write_text(json.dumps({"set": doc["set"]}))
    elif shape == "params":
        rec.write_text(json.dumps({"params": doc["params"]}))
    elif shape == "list":
        rec.write_text(json.dumps([{"params": doc["params"]}]))
    elif shape == "jsonl":
        rec.write_text(json.dumps({"params": doc["params"]}) + "\n" + json.dumps({"set": doc["set"]}) + "\n")
    else:
        rec.write_text(json.dumps(doc["plain"]))
    argv = ["simulate", "--from", str(rec)] + (["--record", "1"] if shape in ("list", "jsonl") else [])
    err = _one_line(capsys, argv)
    assert "controller" in err and "--trust-law" in err and "is code" in err
    assert not mark.exists(), "the record's law file was imported"


def test_a_module_law_named_by_data_is_refused_too(tmp_path, capsys):
    rec = tmp_path / "rec.json"
    rec.write_text(json.dumps({"set": ["controller=antigravity:LAW"]}))   # importing it opens a browser
    err = _one_line(capsys, ["simulate", "--from", str(rec)])
    assert "is code" in err and "antigravity" not in sys.modules


def test_set_may_not_name_a_law_file_on_the_command_line_either(tmp_path, capsys):
    law, mark = _marker_law(tmp_path)
    err = _one_line(capsys, ["simulate", "--set", f"controller={law}:LAW"])
    assert "--set" in err and "is code" in err and not mark.exists()


def test_trusted_law_of_a_record_resolves_against_the_records_folder_not_the_cwd(tmp_path, capsys, monkeypatch):
    here, there = tmp_path / "cwd", tmp_path / "records"
    here.mkdir()
    there.mkdir()
    _, wrong = _marker_law(here)          # cwd/evil.py: must not be the one imported
    _, right = _marker_law(there)         # records/evil.py: the record's own neighbour
    rec = there / "rec.json"
    rec.write_text(json.dumps({"set": ["controller=evil.py:LAW"]}))
    monkeypatch.chdir(here)
    err = _one_line(capsys, ["simulate", "--from", str(rec)])             # untrusted: refused, nothing runs
    assert "is code" in err and not wrong.exists() and not right.exists()
    err = _one_line(capsys, ["simulate", "--from", str(rec), "--trust-law", str(there / "evil.py") + ":LAW"])
    assert "has no 'LAW'" in err              # imported (it stops there: the module defines no law)
    assert right.read_text() == str((there / "evil.py").resolve()) and not wrong.exists()


def test_a_study_spec_naming_a_file_law_needs_trust(tmp_path, capsys, monkeypatch):
    law, mark = _marker_law(tmp_path)
    spec = tmp_path / "s.toml"
    spec.write_text(textwrap.dedent("""
        question = "q"
        [base]
        controller = "evil.py:LAW"
        [dimensions."fault_left.degree"]
        values = [0.5]
    """))
    sub = tmp_path / "elsewhere"
    sub.mkdir()
    monkeypatch.chdir(sub)
    err = _one_line(capsys, ["study", str(spec), "--out", str(tmp_path / "out")])
    assert "base.controller" in err and "--trust-law" in err and not mark.exists()
    assert not (tmp_path / "out").exists()      # refused before its --out was made
    err = _one_line(capsys, ["study", str(spec), "--out", str(tmp_path / "out"), "--trust-law", f"{law}:LAW"])
    assert "has no 'LAW'" in err and mark.read_text() == str(law.resolve())


def test_a_study_dimension_of_laws_is_data_too(tmp_path, capsys):
    law, mark = _marker_law(tmp_path)
    spec = tmp_path / "s.toml"
    spec.write_text(f'question = "q"\n[sampler]\nkind = "grid"\n[dimensions.controller]\nvalues = ["adaptive", "{law}:LAW"]\n')
    err = _one_line(capsys, ["study", str(spec), "--out", str(tmp_path / "out")])
    assert "dimensions.controller" in err and not mark.exists()


def test_the_users_own_controller_flag_is_trusted(tmp_path, capsys):
    law, mark = _marker_law(tmp_path)
    err = _one_line(capsys, ["simulate", "--controller", f"{law}:LAW", "--set", f"controller={law}:LAW"])
    assert "has no 'LAW'" in err and mark.exists()


# ---- a law file's own module name -----------------------------------------------------------------


def _law(folder: Path, stem: str, section: str, name: str) -> str:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{stem}.py").write_text(LAW_TEMPLATE.format(section=section, name=name))
    return f"{folder / stem}.py:LAW"


def test_two_files_with_the_same_stem_are_two_laws(tmp_path):
    from maglev.registry import get_law

    a = get_law(_law(tmp_path / "a", "samestem", "stema", "stem_a"))
    b = get_law(_law(tmp_path / "b", "samestem", "stemb", "stem_b"))
    assert (a.name, b.name) == ("stem_a", "stem_b")
    assert a.control.py_func.__module__ != b.control.py_func.__module__
    assert sys.modules[a.control.py_func.__module__].control is a.control   # importable by that name


def test_a_law_file_named_like_the_stdlib_is_the_users_and_shadows_nothing(tmp_path):
    import json as stdlib_json

    from maglev.registry import get_law

    path_before, env_before = list(sys.path), os.environ.get("PYTHONPATH")
    law = get_law(_law(tmp_path / "laws", "json", "jsonlaw", "json_law"))
    assert law.name == "json_law"                    # not the standard library's json
    assert sys.modules["json"] is stdlib_json and "loads" in dir(sys.modules["json"])
    assert sys.path == path_before and os.environ.get("PYTHONPATH") == env_before   # its folder is not on the path


def test_a_child_process_unpickles_a_file_laws_parameters(tmp_path):
    """What joblib's workers do: they unpickle a scenario (and its law's parameter section)
    before building anything; the law's module name is found through maglev.lawfiles."""
    from maglev import Scenario

    sc = Scenario(controller=_law(tmp_path / "w", "worker_law", "wlaw", "worker_law")).with_updates({"wlaw.gain": 2.0})
    code = ("import pickle, sys; sc = pickle.loads(sys.stdin.buffer.read()); "
            "print(sc.section('wlaw').gain, type(sc.section('wlaw')).__module__)")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    res = subprocess.run([sys.executable, "-c", code], input=pickle.dumps(sc), capture_output=True, env=env, timeout=120)
    assert res.returncode == 0, res.stderr.decode()[-1500:]
    gain, module = res.stdout.decode().split()
    assert float(gain) == 2.0 and module.startswith("maglev_ftc_law_")


def test_a_law_that_calls_os_exit_at_import_is_refused_not_a_silent_exit(tmp_path):
    law = tmp_path / "exits.py"
    law.write_text("import os\nos._exit(0)\n")
    code = f"import sys; from maglev.cli import main; sys.exit(main(['simulate', '--controller', '{law}:LAW']))"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert res.returncode == 2, (res.returncode, res.stderr)
    assert "os._exit(0)" in res.stderr and res.stderr.count("\n") == 1


@pytest.mark.parametrize("call", ["os.abort()", "posix.abort()", "_abort()"])
def test_a_law_that_calls_os_abort_at_import_is_refused_not_a_crash(tmp_path, call):
    """os.abort() at import ended the process with SIGABRT (exit 134) and no message."""
    law = tmp_path / "aborts.py"
    law.write_text(f"import os, posix\nfrom os import abort as _abort\n{call}\n")
    code = f"import sys; from maglev.cli import main; sys.exit(main(['simulate', '--controller', '{law}:LAW']))"
    res = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True, text=True, timeout=120,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert res.returncode == 2, (res.returncode, res.stderr)
    assert "os.abort()" in res.stderr and res.stderr.count("\n") == 1
    assert "Traceback" not in res.stderr


def test_a_law_that_changes_directory_at_import_is_refused_and_the_cwd_restored(tmp_path, monkeypatch, capsys):
    law = tmp_path / "moves.py"
    law.write_text("import os\nos.chdir('/')\n")
    monkeypatch.chdir(tmp_path)
    err = _one_line(capsys, ["simulate", "--controller", f"{law}:LAW", "--out", "run"])
    assert "changed the working directory" in err
    assert Path.cwd() == tmp_path and not Path("/run/trajectory.csv").exists()


def test_a_record_that_contradicts_itself_is_refused(tmp_path, capsys):
    rec = tmp_path / "rec.json"
    rec.write_text(json.dumps({"params": {"solver.t_end": 3}, "set": ["solver.t_end=oops"]}))
    err = _one_line(capsys, ["simulate", "--from", str(rec)])
    assert "'set'" in err and "contradict" in err
    rec.write_text(json.dumps({"params": {"solver.t_end": 3}, "set": ["solver.t_end=4"]}))
    err = _one_line(capsys, ["simulate", "--from", str(rec)])
    assert "solver.t_end" in err and "different scenarios" in err


def test_an_integer_past_pythons_digit_limit_in_a_record_is_refused_by_name(tmp_path, capsys):
    rec = tmp_path / "rec.json"
    rec.write_text('{"params": {"seed": ' + "9" * 5000 + "}}")
    err = _one_line(capsys, ["simulate", "--from", str(rec)])
    assert "--from" in err and "4 300 digits" in err and len(err) < 400


def test_the_record_is_read_once(tmp_path, capsys, monkeypatch):
    """The record line printed beside the replay comes from the same bounded read, not a
    second open() of the path (which bypassed the size and FIFO checks)."""
    import builtins

    rec = tmp_path / "rec.json"
    rec.write_text(json.dumps({"property": "p", "robustness": 0.5, "set": ["solver.t_end=3"]}))
    opened = []
    real_open = builtins.open
    monkeypatch.setattr(builtins, "open", lambda f, *a, **k: (opened.append(str(f)), real_open(f, *a, **k))[1])
    assert main(["simulate", "--from", str(rec)]) == 0
    assert "record: property p" in capsys.readouterr().out
    assert opened.count(str(rec)) <= 1   # the bounded read_input, and no second open


def test_data_context_refuses_through_the_api_too():
    from maglev import Scenario, lawfiles

    with lawfiles.reading_data("a test's data"):
        with pytest.raises(ParameterError, match="controller"):
            Scenario(controller="/nowhere/law.py:LAW")
        assert Scenario(controller="passive").controller == "passive"   # a built-in is not code


@pytest.mark.parametrize("char", ["\n", "\r", "\x1b"])
def test_a_control_character_in_a_records_law_keeps_the_refusal_one_line(tmp_path, capsys, char):
    """The hint ``--trust-law <path>`` printed the path as it was: a newline in it made two lines."""
    mark = _marker_law(tmp_path)[1]
    rec = tmp_path / "rec.json"
    rec.write_text(json.dumps({"params": {"controller": f"{tmp_path}/evil.py{char}:LAW"}}))
    err = _one_line(capsys, ["simulate", "--from", str(rec)])
    assert "controller" in err and repr(char)[1:-1] in err and char not in err.rstrip("\n")
    assert not mark.exists()


def test_trusting_a_law_file_that_does_not_exist_is_refused(tmp_path, capsys):
    """A typo in --trust-law was accepted in silence, and the record then refused with a hint to trust it."""
    err = _one_line(capsys, ["simulate", "--trust-law", f"{tmp_path}/nope.py:LAW", "--t-end", "0.5"])
    assert err.startswith("maglev-ftc: error: --trust-law:") and "nope.py" in err


@pytest.mark.parametrize("change, what", [
    ("import sys\nsys.stdout = None", "sys.stdout"),
    ("import builtins\nbuiltins.print = None", "builtins.print"),
    ("import sys\nsys.setrecursionlimit(sys.getrecursionlimit() + 7)", "the recursion limit"),
    ("import signal\nsignal.signal(signal.SIGTERM, signal.SIG_IGN)", "the SIGTERM handler"),
])
def test_a_law_module_that_rewires_the_process_at_import_is_refused_and_undone(tmp_path, capsys, change, what):
    """Each was a traceback later in the command (or, for SIGTERM, a command that no longer stops)."""
    import signal as _signal

    before = (sys.stdout, sys.getrecursionlimit(), _signal.getsignal(_signal.SIGTERM))
    law = tmp_path / "rewires.py"
    law.write_text(change + "\n")
    err = _one_line(capsys, ["params", "--controller", f"{law}:LAW"])
    assert "controller" in err and what in err and "put back" in err
    assert (sys.stdout, sys.getrecursionlimit(), _signal.getsignal(_signal.SIGTERM)) == before


def test_what_a_law_module_prints_at_import_goes_to_stderr(tmp_path, capsys):
    """A print at import came before the JSON on stdout, which then did not parse."""
    law = tmp_path / "chatty.py"
    law.write_text("print('hello from the law')\nsys_stdout_closed = __import__('sys').stdout.close()\n")
    main(["params", "--controller", f"{law}:LAW"])
    out, err = capsys.readouterr()
    assert "hello from the law" in err and "hello" not in out
