"""Faults of the machine, not of the input: a full disk after the start-up checks, stdout closed
or full, a deleted working directory, unusable caches, SIGTERM. Each ends in one line on stderr
and exit 1 or 2 (143 for SIGTERM), never a traceback; a study says what it kept and the
``--resume`` command that finishes it; a refused run leaves no directory it made.

A full disk is simulated by making ``fsync`` (which every atomic write calls) fail with ENOSPC;
the real thing (a full tmpfs) was run by hand, docs/robustness.md says how.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

from maglev import output
from maglev.cli import main

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def _cli(*args: str, cwd=None, env=None, shell_tail: str = "", timeout=600) -> subprocess.CompletedProcess:
    """The command line as a user types it (a shell, so that stdout can be closed or redirected)."""
    import shlex

    cmd = " ".join(shlex.quote(a) for a in [sys.executable, "-m", "maglev.cli", *args]) + shell_tail
    return subprocess.run(["sh", "-c", cmd], capture_output=True, text=True, cwd=cwd, env=env or ENV, timeout=timeout)


def _one_line(err: str) -> bool:
    return err.count("\n") == 1 and "Traceback" not in err and "Exception ignored" not in err


def _no_space(*_args, **_kw):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


# ---- stdout ---------------------------------------------------------------------------------------


def test_a_closed_stdout_is_an_error_not_a_silent_success():
    res = _cli("params", shell_tail=" >&-")
    assert res.returncode == 2 and _one_line(res.stderr) and "standard output is closed" in res.stderr


def test_a_full_stdout_is_one_line_and_exit_1():
    res = _cli("params", "--json", shell_tail=" > /dev/full")
    assert res.returncode == 1 and _one_line(res.stderr) and "standard output" in res.stderr, res.stderr


@pytest.mark.parametrize("argv", [["--help"], ["simulate", "--help"], ["--version"]])
def test_help_and_version_to_a_full_stdout_are_exit_1(argv):
    """argparse swallows the OSError of its own print: --help > /dev/full exited 0, the help lost."""
    res = _cli(*argv, shell_tail=" > /dev/full")
    assert res.returncode == 1 and _one_line(res.stderr) and "standard output" in res.stderr, res.stderr


# ---- the working directory ----------------------------------------------------------------------------


@pytest.mark.parametrize("argv", [["study", "liftoff"], ["simulate", "--out", "relative"]])
def test_a_deleted_cwd_is_one_line(argv, tmp_path):
    gone = tmp_path / "gone"
    gone.mkdir()
    import shlex

    cmd = (f"cd {shlex.quote(str(gone))} && rmdir {shlex.quote(str(gone))} && "
           + " ".join(shlex.quote(a) for a in [sys.executable, "-m", "maglev.cli", *argv]))
    res = subprocess.run(["sh", "-c", cmd], capture_output=True, text=True, env=ENV, timeout=300)
    assert res.returncode == 2 and _one_line(res.stderr) and "current directory is gone" in res.stderr, res.stderr


# ---- a refused run leaves nothing behind ------------------------------------------------------------------


def test_a_refused_run_leaves_no_directory_it_made(tmp_path, monkeypatch, capsys):
    import shutil

    usage = shutil.disk_usage

    def tiny(path):
        u = usage(path)
        return type(u)(u.total, u.total - 1024, 1024)   # 1 KiB free

    monkeypatch.setattr(shutil, "disk_usage", tiny)
    target = tmp_path / "a" / "b" / "c"
    assert main(["simulate", "--out", str(target)]) == 2
    assert "MiB free" in capsys.readouterr().err
    assert not (tmp_path / "a").exists()


def test_a_directory_that_was_there_stays(tmp_path, monkeypatch, capsys):
    import shutil

    usage = shutil.disk_usage
    monkeypatch.setattr(shutil, "disk_usage", lambda p: type(usage(p))(1, 0, 1))
    (tmp_path / "mine").mkdir()
    assert main(["simulate", "--out", str(tmp_path / "mine" / "new")]) == 2
    capsys.readouterr()
    assert (tmp_path / "mine").is_dir() and not (tmp_path / "mine" / "new").exists()


# ---- a full disk after the start-up checks -----------------------------------------------------------------


def test_simulate_on_a_full_disk_is_one_line_exit_1(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(output.os, "fsync", _no_space)
    out = tmp_path / "run"
    assert main(["simulate", "--t-end", "3", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert _one_line(err) and "No space left" in err and "trajectory.csv" in err
    assert not (out / "trajectory.csv").exists() and not list(out.glob(".*.tmp"))


SMALL_STUDY = """
    question = "A two-sample study for the fault tests"
    [base]
    "solver.t_end" = 3.0
    [sampler]
    kind = "grid"
    [dimensions."fault_left.degree"]
    values = [0.5, 0.9]
"""


def test_a_study_that_fills_the_disk_in_its_report_keeps_its_samples_and_says_how_to_finish(
        tmp_path, monkeypatch, capsys):
    import studies.study as report  # the orchestration calls write_outputs by the name it imported

    spec = tmp_path / "small.toml"
    spec.write_text(textwrap.dedent(SMALL_STUDY))
    out = tmp_path / "out"
    real = report.write_outputs
    monkeypatch.setattr(report, "write_outputs", lambda run: _no_space())
    assert main(["study", str(spec), "--out", str(out), "--n-jobs", "1", "-q"]) == 1
    err = capsys.readouterr().err
    assert _one_line(err) and "No space left" in err and "--resume" in err and str(out) in err
    assert len((out / "samples.csv").read_text().splitlines()) == 3     # header + both samples
    monkeypatch.setattr(report, "write_outputs", real)
    assert main(["study", str(spec), "--out", str(out), "--n-jobs", "1", "-q", "--resume"]) == 0
    capsys.readouterr()
    assert json.loads((out / "summary.json").read_text())["n_samples"] == 2


# ---- caches ---------------------------------------------------------------------------------------------


def test_an_unusable_numba_cache_is_said_once():
    env = {**ENV, "NUMBA_CACHE_DIR": "/proc/maglev-ftc-cannot-be-here"}
    res = _cli("simulate", "--t-end", "-1", env=env)   # refused after the note: nothing compiles
    assert res.returncode == 2
    assert res.stderr.count("NUMBA_CACHE_DIR") == 1 and "note:" in res.stderr


def test_an_unwritable_kernel_cache_is_said_once(tmp_path):
    env = {k: v for k, v in ENV.items() if k not in ("MAGLEV_FTC_CACHE_DIR", "XDG_CACHE_HOME")}
    env["HOME"] = "/proc"   # not writable, even by root
    res = _cli("simulate", "--t-end", "-1", env=env)
    assert res.returncode == 2
    assert res.stderr.count("kernel cache") == 1 and "/proc/.cache/maglev-ftc" in res.stderr


# ---- SIGTERM --------------------------------------------------------------------------------------------


BIG_STUDY = """
    question = "Long enough to be stopped"
    [base]
    "solver.t_end" = 15.0
    [sampler]
    kind = "random"
    samples = 200000
    [dimensions."fault_left.degree"]
    low = 0.3
    high = 1.0
"""


def _wait_for(path: Path, proc: subprocess.Popen, limit_s: float = 600) -> None:
    t0 = time.monotonic()
    while not path.exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < limit_s, f"{path} never appeared"
        time.sleep(0.2)


def _children(pid: int) -> list[int]:
    res = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True)
    return [int(x) for x in res.stdout.split()]


def test_sigterm_stops_a_study_like_ctrl_c_and_says_what_it_kept(tmp_path):
    spec = tmp_path / "big.toml"
    spec.write_text(textwrap.dedent(BIG_STUDY))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "maglev.cli", "study", str(spec), "--out", str(out),
                             "--n-jobs", "2", "--chunk-size", "500", "-q"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    _wait_for(out / "chunks" / "index.jsonl", proc)
    workers = _children(proc.pid)
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143 and _one_line(err), (proc.returncode, err)
    assert "SIGTERM" in err and "--resume" in err and "INCOMPLETE" in err
    assert (out / "INCOMPLETE").is_file() and not (out / output.LOCK_NAME).exists()
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and any(Path(f"/proc/{w}").exists() for w in workers):
        time.sleep(0.5)
    assert not [w for w in workers if Path(f"/proc/{w}/status").exists()
                and "zombie" not in Path(f"/proc/{w}/status").read_text()], "workers outlived the study"


def _sigterm_verify(out: Path) -> tuple[int, str]:
    """A quick one-claim verify into ``out``, stopped by SIGTERM a second after it took its lock:
    (exit code, stderr)."""
    proc = subprocess.Popen([sys.executable, "-m", "maglev.cli", "verify", "--only", "theorem1-convergence",
                             "--out", str(out), "-q"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    _wait_for(out / output.LOCK_NAME, proc)
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    return proc.returncode, err


def test_sigterm_stops_verify_with_one_line_and_no_lock_left(tmp_path):
    out = tmp_path / "verify"
    code, err = _sigterm_verify(out)
    assert code == 143 and _one_line(err) and "SIGTERM" in err, (code, err)
    assert not (out / output.LOCK_NAME).exists()


def test_a_verify_stopped_over_an_earlier_report_marks_it_incomplete(tmp_path):
    """A stopped verify may have written figures beside an earlier run's claims.json (the deep
    profile stopped at 5 of 16 claims had redrawn 11 figures of results/verify/deep): the
    directory says so in INCOMPLETE, which the next complete run removes."""
    out = tmp_path / "verify"
    out.mkdir()
    (out / "claims.md").write_text("an earlier run's report\n")
    code, err = _sigterm_verify(out)
    assert code == 143, (code, err)
    assert "stopped (SIGTERM)" in (out / "INCOMPLETE").read_text()
    assert not (out / output.LOCK_NAME).exists()


def test_a_study_with_workers_in_a_deleted_cwd_is_refused_in_one_line(tmp_path):
    """loky starts its workers in the current directory: with a deleted one the pool failed with
    a bare FileNotFoundError, reported as a full disk ("free space, then finish with ...")."""
    spec = tmp_path / "s.toml"
    spec.write_text('question = "q"\n[base]\n"solver.t_end" = 0.5\n"reference.t_command" = 0.1\n'
                    '[sampler]\nkind = "random"\nseed = 1\n[dimensions."fault_left.degree"]\nlow = 0.3\nhigh = 1.0\n')
    gone = tmp_path / "gone"
    gone.mkdir()
    code = ("import os, sys; os.chdir(sys.argv[1]); os.rmdir(sys.argv[1]); from maglev.cli import main; "
            "sys.exit(main(['study', sys.argv[2], '--samples', '8', '--n-jobs', '2', '--out', sys.argv[3], '-q']))")
    res = subprocess.run([sys.executable, "-c", code, str(gone), str(spec), str(tmp_path / "out")], check=False,
                         capture_output=True, text=True, timeout=300, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert res.returncode == 2, (res.returncode, res.stderr)
    assert res.stderr.count("\n") == 1 and "--n-jobs" in res.stderr and "current directory" in res.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_after_a_stop_a_second_signal_cannot_cut_the_exit_short(sig):
    """Two SIGINTs (Ctrl-C twice) 50 ms apart to a study ended it with -2: the second raised
    KeyboardInterrupt again in the first one's cleanup or the interpreter's shutdown."""
    from maglev.cli import _Terminate
    from maglev.errors import Interrupted

    before = signal.getsignal(sig)
    if sig == signal.SIGINT:   # Python's own (a run started in the background has SIGINT ignored)
        signal.signal(sig, signal.default_int_handler)
    try:
        with pytest.raises(Interrupted) as info, _Terminate():
            os.kill(os.getpid(), sig)
            time.sleep(5)   # the handler raises in the main thread at once
        assert info.value.signal_name == sig.name
        assert signal.getsignal(sig) == signal.SIG_IGN
    finally:
        signal.signal(sig, before)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_that_lands_in_a_finalizer_still_stops_the_command(sig):
    """One SIGINT to a quick verify, of 18 sent at 5-48 s, ended it with exit 0 after the whole
    run. This is a way to get there (that run's stderr was not kept, so not caught in the act):
    the handler's Interrupted raised inside a finalizer (a __del__ or weakref callback that a
    garbage collection runs), where Python prints an exception and drops it, while the handler
    already counts itself as stopping. The signal is now delivered again."""
    from maglev.cli import _Terminate
    from maglev.errors import Interrupted

    class Finalized:
        def __del__(self):
            os.kill(os.getpid(), sig)
            for _ in range(100_000):   # the handler runs at a bytecode in here
                pass

    before = signal.getsignal(sig)
    if sig == signal.SIGINT:
        signal.signal(sig, signal.default_int_handler)
    seen = []
    hook = sys.unraisablehook
    try:
        with pytest.raises(Interrupted) as info, _Terminate():
            Finalized()   # its finalizer runs here, and swallows the first Interrupted
            seen.append("after the finalizer")
            time.sleep(5)   # the signal, delivered again, interrupts this
        assert info.value.signal_name == sig.name
        assert seen == ["after the finalizer"]
    finally:
        signal.signal(sig, before)
        sys.unraisablehook = hook


def test_after_a_sigterm_a_second_one_cannot_cut_the_exit_short():
    """Two SIGTERMs 50 ms apart to a study: the first was handled (INCOMPLETE, one line), the
    second arrived during the interpreter's shutdown, with the default handler back: exit -15, not 143."""
    from maglev.cli import _Terminate
    from maglev.errors import Interrupted

    before = signal.getsignal(signal.SIGTERM)
    try:
        with pytest.raises(Interrupted), _Terminate():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)   # the handler raises in the main thread at once
        assert signal.getsignal(signal.SIGTERM) == signal.SIG_IGN
        with _Terminate():   # a main() not stopped puts the handler back
            pass
    finally:
        signal.signal(signal.SIGTERM, before)
    with _Terminate():
        pass
    assert signal.getsignal(signal.SIGTERM) == before


def test_a_study_worker_leaves_ctrl_c_to_its_parent():
    """Ctrl-C reaches the whole process group: each loky worker printed its own KeyboardInterrupt
    traceback beside the parent's one line; the parent alone handles it and ends the pool."""
    from studies import runner

    before = signal.getsignal(signal.SIGINT)
    try:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        seen = runner._in_worker(lambda: signal.getsignal(signal.SIGINT), os.getppid())
        assert seen == signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, before)


def _blocked_signals() -> set:
    """Worker task: the signals the calling thread has blocked."""
    return set(signal.pthread_sigmask(signal.SIG_BLOCK, []))


def test_a_study_worker_is_deaf_to_ctrl_c_from_its_start():
    """A worker still importing its modules when Ctrl-C came printed fifty lines of
    KeyboardInterrupt traceback (the hostile campaign's one traceback, a 2-job study interrupted at
    2.2 s): its guard in _in_worker had not run yet. The workers now start with SIGINT blocked."""
    from joblib.externals.loky import reusable_executor
    from studies import runner

    if reusable_executor._executor is not None:  # workers started by an earlier test: start afresh
        reusable_executor._executor.shutdown(wait=True, kill_workers=True)
    masks = [m for _, m in runner.map_chunks(_blocked_signals, [()] * 4, n_jobs=2)]
    assert masks and all(signal.SIGINT in m for m in masks)
    assert signal.SIGINT not in _blocked_signals()   # the parent, which handles it, is not deaf


def test_the_deaf_launcher_blocks_sigint_only_for_the_fork_and_loses_none():
    """The parent blocks SIGINT only around the launch, on the launching thread; one sent to that
    thread meanwhile is held pending and delivered once the mask is restored (a KeyboardInterrupt
    in the parent, not lost). Sent to the process, another thread takes it, as it always could."""
    from studies import runner

    seen = []

    def fork_exec(*args):
        seen.append(signal.SIGINT in _blocked_signals())
        signal.pthread_kill(threading.main_thread().ident, signal.SIGINT)   # Ctrl-C during the fork
        time.sleep(0.05)
        seen.append("still running")          # held pending: not raised inside the launch
        return 12345

    before = signal.getsignal(signal.SIGINT)
    try:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        launch = runner._deaf_to_sigint(fork_exec)
        assert runner._deaf_to_sigint(launch) is launch   # wrapping twice is once
        with pytest.raises(KeyboardInterrupt):
            launch("python")
            time.sleep(1)   # delivered at the restore, before this
        assert seen == [True, "still running"]
        assert signal.SIGINT not in _blocked_signals()
    finally:
        signal.signal(signal.SIGINT, before)


_AS_CLI = "import sys; sys.orig_argv = [sys.executable, '-m', 'maglev.cli', 'simulate']\n"


def _signal_during_import(sig: int, as_cli: bool) -> subprocess.CompletedProcess:
    """A process that imports maglev (started as the command or not) and gets ``sig`` right after,
    before any main could run: the moment the campaign's 0.3-s signals hit."""
    code = (_AS_CLI if as_cli else "") + textwrap.dedent(f"""
        import os, signal, time
        signal.signal(signal.SIGINT, signal.default_int_handler)   # as an interactive start has them (a test
        signal.signal(signal.SIGTERM, signal.SIG_DFL)              # before may have left them ignored)
        import maglev
        os.kill(os.getpid(), {int(sig)})
        time.sleep(10)
        print("not stopped")
    """)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_while_the_command_imports_is_one_line(sig, code):
    """SIGINT in the first second of ``maglev-ftc`` (the imports, before main) was Python's own
    KeyboardInterrupt traceback: the campaign's two known limits. The start-up guard makes it
    one line and exit 130 (143 for SIGTERM)."""
    r = _signal_during_import(sig, as_cli=True)
    assert r.returncode == code, r.stderr
    assert r.stderr.strip() == f"maglev-ftc: interrupted ({signal.Signals(sig).name}) while starting; nothing was written"
    assert "not stopped" not in r.stdout


def test_importing_maglev_as_a_library_leaves_the_signal_handlers_alone():
    r = _signal_during_import(signal.SIGINT, as_cli=False)
    assert "KeyboardInterrupt" in r.stderr and "maglev-ftc" not in r.stderr


def test_main_takes_over_the_start_up_guard_and_puts_the_original_handlers_back():
    code = _AS_CLI + textwrap.dedent("""
        import signal
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        import maglev
        from maglev import _startup
        from maglev.cli import _Terminate
        assert signal.getsignal(signal.SIGINT) is _startup._stop
        with _Terminate() as t:
            assert signal.getsignal(signal.SIGINT) not in (_startup._stop, signal.default_int_handler)
            assert signal.getsignal(signal.SIGTERM) is not _startup._stop
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
        print("ok")
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.stdout.strip() == "ok", r.stderr


@pytest.mark.parametrize("argv, cli", [
    (["/venv/bin/python3", "/venv/bin/maglev-ftc", "verify"], True),
    (["python3", "-m", "maglev.cli", "simulate"], True),
    (["python3", "-X", "importtime", "-m", "maglev.cli"], True),
    (["python3", "-m", "pytest", "tests"], False),
    (["python3", "my_script.py", "maglev-ftc"], False),
    (["python3", "-c", "import maglev"], False),
])
def test_only_the_command_gets_the_start_up_guard(argv, cli):
    from maglev import _startup

    assert _startup.started_as_cli(argv) is cli


def test_a_signal_inside_an_extensions_import_is_an_interruption(monkeypatch, capsys):
    """SIGTERM while scipy initialised a C extension came out as 'ImportError: initialization
    failed' (the Interrupted as its context): a traceback with exit 1, not the stop's one line."""
    from maglev import cli
    from maglev.errors import Interrupted

    def stopped_in_an_import(args):
        try:
            raise Interrupted("SIGTERM")
        except Interrupted:
            raise ImportError("initialization failed")  # what the C import does

    parser = cli.build_parser
    monkeypatch.setattr(cli, "build_parser", lambda: _with_func(parser(), stopped_in_an_import))
    assert cli.main(["params"]) == 143
    assert capsys.readouterr().err == "maglev-ftc: interrupted (SIGTERM)\n"


def _with_func(parser, func):
    parser.set_defaults(func=func)
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    for p in sub.choices.values():
        p.set_defaults(func=func)
    return parser
