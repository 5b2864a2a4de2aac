"""The study runner: results independent of jobs and chunks, resume after SIGKILL, errors per
sample, Dask equals loky."""

import math
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from studies.spec import load_spec
from studies.study import StudyError, read_samples, run_study

ROOT = Path(__file__).resolve().parents[2]

TINY = """
question = "tiny"
[base]
"solver.t_end" = 2.0
"reference.t_command" = 0.3
"fault_left.kind" = "abrupt"
"fault_left.time" = 1.0
"solver.max_steps" = 1500
[sampler]
kind = "lhs"
samples = {n}
seed = 11
[dimensions."fault_left.degree"]
low = 0.05
high = 1.0
[dimensions."gains.lam"]
low = 1.0
high = 1.0e5
distribution = "log-uniform"
[dimensions."solver.method"]
values = ["auto", "tsit5", "rk4"]
[output]
metrics = ["peak_error_pct_after_fault_1", "tail_error_m_1", "zeta_hat_final_1", "steps"]
[failure]
metric = "tail_error_m_1"
above = 2.4e-4
[boundary]
along = "fault_left.degree"
by = ["gains.lam"]
[[figures]]
kind = "heatmap"
x = "fault_left.degree"
y = "gains.lam"
metric = "peak_error_pct_after_fault_1"
[[figures]]
kind = "cdf"
metric = "peak_error_pct_after_fault_1"
[[figures]]
kind = "failure-scatter"
x = "fault_left.degree"
y = "solver.method"
"""


def _spec(tmp_path, n=24):
    p = tmp_path / "tiny.toml"
    p.write_text(textwrap.dedent(TINY.format(n=n)))
    return p, load_spec(p)


def test_results_are_bit_identical_for_any_jobs_and_chunk_size(tmp_path):
    _, sp = _spec(tmp_path)
    a = run_study(sp, tmp_path / "a", n_jobs=1, chunk_size=100, progress=False, analyse=False)
    b = run_study(sp, tmp_path / "b", n_jobs=2, chunk_size=5, progress=False, analyse=False)
    c = run_study(sp, tmp_path / "c", n_jobs=2, chunk_size=1, progress=False, analyse=False)
    ref = (a.out_dir / "samples.csv").read_bytes()
    assert ref == (b.out_dir / "samples.csv").read_bytes() == (c.out_dir / "samples.csv").read_bytes()
    assert len(list((c.out_dir / "chunks").glob("chunk-*.csv"))) == 24


def test_outputs_and_per_sample_errors(tmp_path):
    _, sp = _spec(tmp_path)
    run = run_study(sp, tmp_path / "out", n_jobs=1, progress=False)
    header, rows = read_samples(run.out_dir / "samples.csv")
    assert header[:4] == ["sample", "fault_left.degree", "gains.lam", "solver.method"]
    assert [r["sample"] for r in rows] == list(range(24))
    # rk4 at its default step (courant / fastest rate) needs 2000 steps over the 2-s horizon, more
    # than the budget solver.max_steps = 1500, so the core refuses every sample that drew it:
    # recorded as an error with the reason; the error-controlled samples ran (well inside it)
    errs = [r for r in rows if r["solver.method"] == "rk4"]
    assert errs and all(r["status"] == "error" and "max_steps" in r["error"] for r in errs)
    ran = [r for r in rows if r["solver.method"] != "rk4"]
    assert ran and all(r["status"] != "error" and 0 < r["steps"] < 1500 for r in ran)
    s = json.loads((run.out_dir / "summary.json").read_text())
    assert s["counts"]["error"] == len(errs) and s["n_samples"] == 24
    assert sum(s["counts"].values()) == 24
    assert s["spec_hash"] == sp.hash() and s["root_seed"] == 11
    n_ok_fail = sum(1 for r in rows if r["status"] == "ok" and r["tail_error_m_1"] > 2.4e-4)
    assert s["quantiles_succeeded"]["zeta_hat_final_1"]["n_finite"] == s["counts"]["ok"] - n_ok_fail
    # the default failure definition: any status but ok (step-limit, no-liftoff, wall-limit included)
    assert s["failure_definition"]["statuses"] == ["contact", "drop", "diverged", "step-limit", "no-liftoff",
                                                  "law-nonfinite", "wall-limit", "law-error", "error"]
    assert s["n_failures"] == 24 - s["counts"]["ok"] + n_ok_fail
    assert "versions" in s["provenance"]
    assert s["failure_boundary"] and all("direction" in e for e in s["failure_boundary"])
    for f in s["figures"]:
        assert (run.out_dir / f).stat().st_size > 1000
    readme = (run.out_dir / "README.md").read_text()
    assert f"{s['counts']['error']} error" in readme and "tiny" in readme


def test_resume_after_sigkill_reproduces_the_uninterrupted_run(tmp_path):
    n = 300   # with one sample per chunk, far more chunks than can finish between two polls
    path, sp = _spec(tmp_path, n=n)
    ref = run_study(sp, tmp_path / "ref", n_jobs=1, progress=False, analyse=False)
    out = tmp_path / "killed"
    # what 'maglev-ftc study PATH --out OUT --n-jobs 1 --chunk-size 1 --json' runs, in a process
    # of its own, started from the repository root so that its packages are the ones tested
    child = ("import sys; from studies.spec import load_spec; from studies.study import run_study; "
             "run_study(load_spec(sys.argv[1]), sys.argv[2], n_jobs=1, chunk_size=1, progress=False)")
    cmd = [sys.executable, "-c", child, str(path), str(out)]
    env = {**os.environ, "CI": "1"}
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env, cwd=ROOT)
    chunks = out / "chunks"
    deadline = time.time() + 120
    try:
        while time.time() < deadline and proc.poll() is None:
            if len(list(chunks.glob("chunk-*.csv"))) >= 5:
                break
            time.sleep(0.005)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    child_err = proc.stderr.read().decode(errors="replace")[-2000:]
    before = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in chunks.glob("chunk-*.csv")}
    assert 5 <= len(before) < n, f"the kill must land mid-run; the child said: {child_err}"
    assert not (out / "samples.csv").exists()
    resumed = run_study(sp, out, n_jobs=2, chunk_size=7, resume=True, progress=False, analyse=False)
    assert resumed.computed == n - len(before)           # nothing recomputed
    for name, (mtime, data) in before.items():           # the old checkpoints were kept as they were
        p = chunks / name
        assert p.stat().st_mtime_ns == mtime and p.read_bytes() == data
    assert (out / "samples.csv").read_bytes() == (ref.out_dir / "samples.csv").read_bytes()
    again = run_study(sp, out, n_jobs=1, resume=True, progress=False, analyse=False)
    assert again.computed == 0


def test_resume_refuses_another_studys_checkpoints(tmp_path):
    _, sp = _spec(tmp_path, n=6)
    run_study(sp, tmp_path / "o", n_jobs=1, progress=False, analyse=False)
    with pytest.raises(StudyError, match="--resume.*root seed"):
        run_study(sp.with_overrides(seed=12), tmp_path / "o", n_jobs=1, resume=True, progress=False)
    with pytest.raises(StudyError, match="--resume.*n samples"):
        run_study(sp.with_overrides(samples=7), tmp_path / "o", n_jobs=1, resume=True, progress=False)


def test_dask_backend_equals_loky(tmp_path):
    from dask import distributed   # the test extra installs it: missing is a failure, not a skip
    _, sp = _spec(tmp_path, n=12)
    loky = run_study(sp, tmp_path / "loky", n_jobs=2, chunk_size=4, progress=False, analyse=False)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        dask = run_study(sp, tmp_path / "dask", backend="dask", scheduler=cluster.scheduler_address,
                         chunk_size=3, progress=False, analyse=False)
    assert (dask.out_dir / "samples.csv").read_bytes() == (loky.out_dir / "samples.csv").read_bytes()


def test_cli_list_json_and_usage_errors(tmp_path, capsys, study_main):
    main = study_main
    assert main(["study", "--list"]) == 0
    assert "fault-gain-map" in capsys.readouterr().out
    path, _ = _spec(tmp_path, n=4)
    assert main(["study", str(path), "--out", str(tmp_path / "j"), "--n-jobs", "1", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["n_samples"] == 4 and doc["study"] == "tiny"
    assert main(["study", str(path), "--backend", "dask"]) == 2
    assert "--scheduler" in capsys.readouterr().err
    assert main(["study", str(path), "--n-jobs", "0"]) == 2
    assert main(["study"]) == 2


def test_a_builtin_study_runs_end_to_end_from_the_cli(tmp_path, capsys, study_main):
    main = study_main
    out = tmp_path / "liftoff"
    assert main(["study", "liftoff", "--samples", "12", "--n-jobs", "1", "--out", str(out)]) == 0
    assert "liftoff:" in capsys.readouterr().out
    s = json.loads((out / "summary.json").read_text())
    assert s["study"] == "liftoff" and s["n_samples"] == 2 * 2 * 6   # 2 gap points x 2 kinds x 6 durations
    assert (out / "README.md").read_text().startswith("# Study `liftoff`")
    assert "--samples 12" in (out / "README.md").read_text()


def test_a_combination_the_core_refuses_is_that_samples_error(tmp_path):
    p = tmp_path / "x.toml"
    p.write_text(textwrap.dedent("""
        question = "delay without a sample rate is refused per sample"
        [base]
        "solver.t_end" = 1.0
        "reference.t_command" = 0.2
        [sampler]
        kind = "grid"
        [dimensions."control.rate_hz"]
        values = [0.0, 2000.0]
        [dimensions."control.delay_steps"]
        values = [0, 1]
        """))
    run = run_study(load_spec(p), tmp_path / "o", n_jobs=1, progress=False)
    _, rows = read_samples(run.out_dir / "samples.csv")
    bad = [r for r in rows if r["control.rate_hz"] == 0.0 and r["control.delay_steps"] == 1]
    assert len(bad) == 1 and bad[0]["status"] == "error" and "control.delay_steps" in bad[0]["error"]
    assert all(r["status"] != "error" for r in rows if r is not bad[0])


def test_an_undefined_metric_is_an_empty_csv_cell_and_reads_back_as_nan(tmp_path):
    from studies.study import _csv_lines, read_samples

    path = tmp_path / "s.csv"
    path.write_text(_csv_lines([["sample", "status", "error", "tail_error_m_1"], [0, "contact", "", math.nan],
                                [1, "ok", "", 1.5e-9]]))
    assert path.read_text().splitlines()[1] == "0,contact,,"  # empty, never 0 or 'nan'
    _, rows = read_samples(path)
    assert math.isnan(rows[0]["tail_error_m_1"]) and rows[1]["tail_error_m_1"] == 1.5e-9
    assert rows[0]["error"] == ""


def test_heatmap_cells_tell_no_sample_none_ok_and_undefined_apart():
    import numpy as np
    from studies.report import cell_values

    rows = [{"status": "contact", "m": math.nan}, {"status": "ok", "m": math.nan}, {"status": "ok", "m": 2.0},
            {"status": "ok", "m": 4.0}]
    grid, none_ok, undefined = cell_values(None, rows, ix=[0, 1, 2, 2], iy=[0, 0, 0, 0], shape=(1, 4), metric="m")
    assert none_ok.tolist() == [[True, False, False, False]]
    assert undefined.tolist() == [[False, True, False, False]]
    assert grid[0, 2] == 3.0 and np.isnan(grid[0, 3]) and not none_ok[0, 3] and not undefined[0, 3]


def test_a_changed_design_is_a_partial_run_in_its_own_subdirectory(tmp_path, monkeypatch, capsys, study_main):
    """No --out: ./results/studies/NAME of the current directory; --samples other than the
    spec's is partial (its own subdirectory, marked in summary.json and README.md) and never
    replaces the complete summary."""
    main = study_main
    path, _ = _spec(tmp_path, n=4)
    monkeypatch.chdir(tmp_path)
    assert main(["study", str(path), "--n-jobs", "1", "-q"]) == 0
    full = tmp_path / "results" / "studies" / "tiny"
    assert json.loads((full / "summary.json").read_text())["partial"] is False
    assert main(["study", str(path), "--samples", "3", "--n-jobs", "1", "-q"]) == 0
    part = full / "partial-samples-3"
    s = json.loads((part / "summary.json").read_text())
    assert s["partial"] is True and s["selection"] == {"samples": 3} and s["n_samples"] == 3
    assert "**Partial run**" in (part / "README.md").read_text()
    assert json.loads((full / "summary.json").read_text())["n_samples"] == 4
    assert main(["study", str(path), "--samples", "4", "--n-jobs", "1", "-q"]) == 0  # the spec's own: complete
    assert not (full / "partial-samples-4").exists()
    capsys.readouterr()
    assert main(["study", str(path), "--samples", "3", "--n-jobs", "1", "--out", str(full)]) == 2
    assert "complete report" in capsys.readouterr().err


def test_a_failure_scatter_without_a_threshold_is_drawn(tmp_path):
    """A study with no [failure] threshold (track-irregularity's kind) still gets its
    failure-scatter figure, its legend naming the statuses only (the legend once read the
    threshold's metric, None there, and the whole report failed)."""
    text = textwrap.dedent(TINY.format(n=6))
    text = text.replace('[failure]\nmetric = "tail_error_m_1"\nabove = 2.4e-4\n', "")
    p = tmp_path / "nothreshold.toml"
    p.write_text(text)
    sp = load_spec(p)
    assert sp.failure.metric is None
    run_study(sp, tmp_path / "out", n_jobs=1, progress=False)
    assert list((tmp_path / "out").glob("failure-scatter-*.png"))
