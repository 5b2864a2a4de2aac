"""Every command that writes refuses an unusable ``--out`` before any computation, in one line
with exit code 2, and holds its output directory against a second run.

The computation of each command is replaced by a tripwire: if a bad ``--out`` reached it, the
test fails with the command's name. So these tests fail both when a bad path gets a traceback
(the state before issue 12 for ``verify``, ``reproduce``) and when it is found only after
minutes of work (``bench``, before), or silently ignored (``lmi --out ""``, before).
"""

import os
import shutil

import pytest

from maglev import output
from maglev.cli import main
from tests._preload import import_every_project_module

#: argv of each writing command, without --out; cheap options where the command has them.
COMMANDS = {
    "simulate": ["simulate", "--t-end", "3"],
    "lmi": ["lmi"],
    "study": ["study", "liftoff", "--n-jobs", "1"],
    "verify": ["verify", "--only", "paper-gains-convergence"],
    "bench": ["bench", "--quick"],
    "reproduce": ["reproduce", "--no-figures", "--no-calibrate"],
}


class Tripwire(Exception):
    pass


@pytest.fixture
def no_computation(monkeypatch):
    """The entry of each command's work raises Tripwire instead of running."""
    import importlib

    import lmi.design
    import studies.study
    import verify.bench.sections
    import verify.claims
    import verify.reproduce

    core = importlib.import_module("maglev.simulate")   # the module: the package exports the function
    import_every_project_module()   # none imported during the test binds a tripwire (tests/_preload.py)

    def trip(name):
        def f(*a, **k):
            raise Tripwire(f"{name} computed before refusing the bad --out")
        return f

    for mod, attr in ((core, "simulate"), (core, "simulate_batch"),
                      (lmi.design, "design_and_certify"), (studies.study, "_run_locked"),
                      (verify.claims, "run_claims"), (verify.bench.sections, "run_all"),
                      (verify.reproduce, "reproduce")):
        monkeypatch.setattr(mod, attr, trip(f"{mod.__name__}.{attr}"))


def _bad_paths(tmp_path):
    a_file = tmp_path / "a-file"
    a_file.write_text("not a directory\n")
    return {
        "empty": ("", "must name a"),
        "blank": ("   ", "must name a"),
        "a file": (str(a_file), "a file"),
        "under a file": (str(a_file / "sub"), "under a file"),
        "unwritable": ("/proc/maglev-ftc-no-such-dir/out", "cannot write"),
        "NUL": ("x\0y", "NUL"),
    }


@pytest.mark.parametrize("case", ["empty", "blank", "a file", "under a file", "unwritable", "NUL"])
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_an_unusable_out_is_refused_before_any_computation(command, case, tmp_path, capsys, no_computation):
    path, words = _bad_paths(tmp_path)[case]
    if command == "lmi" and case == "a file":
        path, words = str(tmp_path), "is a directory"   # lmi --out names a file: a directory is the bad case
    rc = main(COMMANDS[command] + ["--out", path])
    out, err = capsys.readouterr()
    assert rc == 2, (command, case, err)
    assert err.count("\n") == 1 and "Traceback" not in err and "--out" in err, err
    assert words in err, err


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_no_space_is_refused_before_any_computation(command, tmp_path, capsys, no_computation, monkeypatch):
    real = shutil.disk_usage
    monkeypatch.setattr(shutil, "disk_usage", lambda p: real(p)._replace(free=1 << 20))
    target = tmp_path / ("g.json" if command == "lmi" else "out")
    rc = main(COMMANDS[command] + ["--out", str(target)])
    err = capsys.readouterr().err
    assert rc == 2 and "MiB free" in err and err.count("\n") == 1, err


@pytest.mark.parametrize("command", ["simulate", "study", "verify", "bench", "reproduce"])
def test_a_held_out_directory_is_refused_naming_its_holder(command, tmp_path, capsys, no_computation):
    out = tmp_path / "out"
    out.mkdir()
    with output.locked(out, "some-other-run"):   # a live holder (a second open file: flock conflicts)
        rc = main(COMMANDS[command] + ["--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert f"in use by process {os.getpid()}" in err and "some-other-run" in err and err.count("\n") == 1, err


def test_a_stale_lock_file_is_taken_over(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    # what a SIGKILLed run leaves: the file with its pid, but no process holding the flock
    (out / output.LOCK_NAME).write_text("999999999 simulate\n")
    rc = main(["simulate", "--t-end", "3", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    assert (out / "metrics.json").exists() and not (out / output.LOCK_NAME).exists()


def test_lmi_out_with_a_mode_that_ignores_it_is_refused(tmp_path, capsys):
    rc = main(["lmi", "--limits", "--out", str(tmp_path / "g.json")])
    err = capsys.readouterr().err
    assert rc == 2 and "--out" in err and err.count("\n") == 1
