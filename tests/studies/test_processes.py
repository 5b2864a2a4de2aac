"""The study runner's processes: workers die with their parent, --n-jobs is capped at the usable
cores (and says so), an unreachable Dask scheduler is refused in one line naming it within the
stated timeout, and two runs started together into one --out never both write there."""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import joblib
import psutil

from studies import runner
from studies.spec import load_spec
from studies.study import run_study

ROOT = Path(__file__).resolve().parents[2]

#: 1-kg magnets over 1000 s: millions of steps a sample, so the workers are busy in the kernel
#: when their parent is killed (each sample bounded by solver.max_wall_s).
SLOW = """
question = "a parent killed while its workers compute"
[base]
"plant.m1" = 1.0
"plant.m2" = 1.0
"solver.t_end" = 1000.0
"solver.max_wall_s" = 60.0
[sampler]
kind = "random"
samples = 4
seed = 1
[dimensions."gains.lam"]
low = 100.0
high = 1000.0
[output]
metrics = ["tail_error_m_1"]
"""

FAST = """
question = "two runs at once"
[base]
"solver.t_end" = 1.0
"reference.t_command" = 0.2
[sampler]
kind = "random"
samples = 16
seed = 2
[dimensions."gains.lam"]
low = 100.0
high = 1000.0
[output]
metrics = ["tail_error_m_1"]
"""


def _write(tmp_path, text, name="spec.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def test_workers_exit_soon_after_their_parent_is_killed(tmp_path):
    spec = _write(tmp_path, SLOW)
    child = ("import sys; from studies.spec import load_spec; from studies.study import run_study; "
             "run_study(load_spec(sys.argv[1]), sys.argv[2], n_jobs=2, chunk_size=1, progress=False)")
    proc = subprocess.Popen([sys.executable, "-c", child, str(spec), str(tmp_path / "out")],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT,
                            env={**os.environ, "CI": "1"})
    parent = psutil.Process(proc.pid)
    workers: list[psutil.Process] = []
    try:
        deadline = time.monotonic() + 120
        # loky's workers: the parent's descendants that run Python and burn CPU (in the kernel)
        while time.monotonic() < deadline and len(workers) < 2:
            time.sleep(0.5)
            workers = [c for c in parent.children(recursive=True)
                       if "loky" in " ".join(c.cmdline()) and c.cpu_times().user > 1.0]
        assert len(workers) >= 1, "no loky worker started computing within 120 s"
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    # loky alone keeps them for 300 s; the parent watch polls every PARENT_POLL_S
    gone, alive = psutil.wait_procs(workers, timeout=10 * runner.PARENT_POLL_S + 5)
    for p in alive:
        p.kill()
    assert not alive, f"{len(alive)} worker(s) outlived their killed parent by more than 10 s"


def test_n_jobs_is_capped_at_the_usable_cores_and_says_so(tmp_path, capsys, study_main):
    cores = joblib.cpu_count()
    assert runner.resolve_n_jobs(1000) == cores and runner.resolve_n_jobs(1) == 1
    assert runner.resolve_n_jobs(1000, cap=False) == 1000   # a cluster's size is its own business
    note = runner.n_jobs_note(1000)
    assert note and f"capped at {cores}" in note and runner.n_jobs_note(cores) is None
    spec = _write(tmp_path, FAST)
    assert study_main(["study", str(spec), "--out", str(tmp_path / "o"), "--n-jobs", "1000", "--json"]) == 0
    assert f"--n-jobs 1000 capped at {cores}" in capsys.readouterr().err


def test_an_unreachable_dask_scheduler_is_refused_naming_it(tmp_path, capsys, study_main, monkeypatch):
    monkeypatch.setattr(runner, "DASK_CONNECT_TIMEOUT_S", 2.0)
    spec = _write(tmp_path, FAST)
    t0 = time.monotonic()
    rc = study_main(["study", str(spec), "--out", str(tmp_path / "o"), "--backend", "dask",
                     "--scheduler", "tcp://127.0.0.1:1"])
    elapsed = time.monotonic() - t0
    err = capsys.readouterr().err
    assert rc == 2 and "tcp://127.0.0.1:1" in err and "within 2 s" in err and err.count("\n") == 1, err
    assert elapsed < 30   # a hang guard (the stated timeout is 2 s here), not a speed test
    assert not (tmp_path / "o" / "samples.csv").exists()


def test_two_runs_started_together_into_one_out_never_both_write(tmp_path):
    spec = _write(tmp_path, FAST)
    ref = run_study(load_spec(spec), tmp_path / "ref", n_jobs=1, progress=False, analyse=False)
    expected = (ref.out_dir / "samples.csv").read_bytes()
    cmd = [sys.executable, "-m", "maglev.cli", "study", str(spec), "--n-jobs", "1", "--json"]
    for trial in range(3):
        out = tmp_path / f"shared{trial}"
        procs = [subprocess.Popen(cmd + ["--out", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                  cwd=ROOT, env={**os.environ, "CI": "1"}) for _ in range(2)]
        results = [(p.wait(timeout=300), p.stderr.read().decode()) for p in procs]
        for rc, err in results:
            assert "Traceback" not in err, err
            assert rc == 0 or (rc == 2 and "in use by process" in err and err.count("\n") == 1), (rc, err)
        assert any(rc == 0 for rc, _ in results), results
        # whichever ran (one, or both one after the other), the samples are the study's own
        assert (out / "samples.csv").read_bytes() == expected
