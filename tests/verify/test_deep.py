"""The deep profile's engine (verify/deep.py): the same metrics as the in-memory path, through
checkpoints; a resumed run keeps the finished chunks and gives the same table; the CLI's
deep-only flags. The 10^5-sample run itself is not run here (see docs/verify-bounds.md)."""

import json
import math

import numpy as np
import pytest

from maglev.cli import main
from maglev.seeds import streams
from verify import deep
from verify.evaluate import evaluate
from verify.space import GLOBAL


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


@pytest.fixture
def points():
    return GLOBAL.sample(20, streams(5, 1)[0], "sobol")


def _run(root, U, resume=False, **kw):
    with deep.DeepEngine(root, resume=resume, n_jobs=1, progress=False) as eng:
        scs, table = eng.points(GLOBAL, U, **kw)
    return eng, scs, table


def test_engine_gives_the_in_memory_metrics_bit_for_bit(tmp_path, points, monkeypatch):
    monkeypatch.setattr(deep, "CHUNK", 8)
    eng, scs, table = _run(tmp_path, points)
    ref = evaluate([GLOBAL.scenario(u) for u in points], n_jobs=1)
    assert len(table) == len(ref) == 20 and len(scs) == 20
    assert scs[3] == GLOBAL.scenario(points[3])
    for row, want in zip(table, ref):
        assert set(row) == set(want)
        bad = [k for k in want if not _same(row[k], want[k])]
        assert not bad, bad
    (st,) = eng.info()["stages"]
    assert st["computed"] == 20 and st["from_checkpoints"] == 0
    assert len(list((tmp_path / "chunks").glob("*/chunk-*.csv"))) == 3  # 8 + 8 + 4


def test_resume_keeps_finished_chunks_and_gives_the_same_table(tmp_path, points, monkeypatch):
    monkeypatch.setattr(deep, "CHUNK", 8)
    _, _, full = _run(tmp_path, points)
    (chunk_dir,) = (tmp_path / "chunks").iterdir()
    killed = sorted(chunk_dir.glob("chunk-*.csv"))[1]
    killed.unlink()  # as if the run had been killed before this chunk was written
    eng, _, resumed = _run(tmp_path, points, resume=True)
    (st,) = eng.info()["stages"]
    assert (st["computed"], st["from_checkpoints"]) == (8, 12)
    for a, b in zip(full, resumed):
        assert all(_same(a[k], b[k]) for k in a)
    # other points: their own checkpoints, computed anew; the first run's are still found after
    eng, _, _ = _run(tmp_path, points[::-1].copy(), resume=True)
    assert eng.info()["stages"][0]["computed"] == 20
    eng, _, _ = _run(tmp_path, points, resume=True)
    assert eng.info()["stages"][0]["from_checkpoints"] == 20


def test_checkpoints_of_another_run_are_refused_with_a_reason(tmp_path, points, monkeypatch):
    from studies.study import StudyError

    monkeypatch.setattr(deep, "CHUNK", 8)
    _run(tmp_path, points)
    (chunk_dir,) = (tmp_path / "chunks").iterdir()
    m = json.loads((chunk_dir / "manifest.json").read_text())
    (chunk_dir / "manifest.json").write_text(json.dumps({**m, "root_seed": m["root_seed"] + 1}))
    with pytest.raises(StudyError, match="different root seed"):
        _run(tmp_path, points, resume=True)


def _edit_with_checksum(chunk_dir, row, column, value):
    """Set ``column`` of ``row`` in its checkpoint and put the new bytes' SHA-256 in the index."""
    import csv
    import hashlib
    import io

    cols = json.loads((chunk_dir / "manifest.json").read_text())["columns"]
    for p in sorted(chunk_dir.glob("chunk-*.csv")):
        a, b = (int(x) for x in p.stem.split("-")[1:])
        if a <= row < b:
            break
    rows = list(csv.reader(io.StringIO(p.read_text())))
    assert rows[row - a][cols.index(column)] != value
    rows[row - a][cols.index(column)] = value
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(rows)
    p.write_text(buf.getvalue())
    digest = hashlib.sha256(p.read_bytes()).hexdigest()
    with open(chunk_dir / "index.jsonl", "a") as fh:  # the last line of a range is the one read
        fh.write(json.dumps({"first": a, "last": b, "sha256": digest}) + "\n")


def test_an_edit_with_a_fixed_checksum_is_caught_by_the_spot_check(tmp_path, points, monkeypatch):
    from studies.study import SPOT_CHECK_ROWS, spot_check_rows

    monkeypatch.setattr(deep, "CHUNK", 8)
    _, _, full = _run(tmp_path, points)
    (chunk_dir,) = (tmp_path / "chunks").iterdir()
    m = json.loads((chunk_dir / "manifest.json").read_text())
    done = {(a, min(a + 8, 20)): None for a in range(0, 20, 8)}
    checked = spot_check_rows(done, m["spec_hash"])
    assert len(checked) == SPOT_CHECK_ROWS and {i // 8 for i in checked} == {0, 1, 2}
    # the hostile tester's edit: a contact (or whatever the row was) turned into another status
    row = checked[0]
    _edit_with_checksum(chunk_dir, row, "status", "ok" if full[row]["status"] != "ok" else "contact")
    seen = []
    with deep.DeepEngine(tmp_path, resume=True, n_jobs=1, progress=False, log=seen.append) as eng:
        _, resumed = eng.points(GLOBAL, points)
    (st,) = eng.info()["stages"]
    assert (st["computed"], st["from_checkpoints"]) == (20, 0)
    (note,) = seen
    assert "spot check" in note and "all are recomputed" in note and "\n" not in note
    assert eng.info()["notes"] == seen
    for a, b in zip(full, resumed):
        assert all(_same(a[k], b[k]) for k in a)
    # the honest resume that follows keeps everything and says nothing
    with deep.DeepEngine(tmp_path, resume=True, n_jobs=1, progress=False, log=seen.append) as eng:
        eng.points(GLOBAL, points)
    assert eng.info()["stages"][0]["from_checkpoints"] == 20 and eng.info()["notes"] == []


def test_a_manifest_of_other_code_means_recomputing_with_a_note(tmp_path, points, monkeypatch):
    monkeypatch.setattr(deep, "CHUNK", 8)
    _, _, full = _run(tmp_path, points)
    (chunk_dir,) = (tmp_path / "chunks").iterdir()
    m = json.loads((chunk_dir / "manifest.json").read_text())
    (chunk_dir / "manifest.json").write_text(json.dumps({**m, "code_key": "0" * 16}))
    eng, _, resumed = _run(tmp_path, points, resume=True)
    assert eng.info()["stages"][0]["from_checkpoints"] == 0
    (note,) = eng.notes
    assert "made by other code" in note
    for a, b in zip(full, resumed):
        assert all(_same(a[k], b[k]) for k in a)


def test_the_code_key_is_the_shared_one_of_the_kernel_version_and_row_code(monkeypatch):
    import maglev

    key = deep._code_key(GLOBAL)
    assert key == deep._code_key(GLOBAL) and len(key) == 16
    monkeypatch.setattr(maglev, "__version__", "0.0.0-other")
    assert deep._code_key(GLOBAL) != key


def test_rerun_at_longer_horizons_is_its_own_stage(tmp_path, points):
    with deep.DeepEngine(tmp_path, n_jobs=1, progress=False) as eng:
        eng.points(GLOBAL, points[:2])
        scs, table = eng.points(GLOBAL, points[:2], t_ends=[20.0, 30.0])
    assert [s["stage"] for s in eng.info()["stages"]] == ["mc", "rerun-1"]
    assert [sc.solver.t_end for sc in scs] == [20.0, 30.0]
    assert len(table) == 2


@pytest.mark.parametrize("argv,flag", [(["--resume"], "--resume"), (["--samples", "10"], "--samples"),
                                       (["--jobs", "2"], "--jobs"), (["--scheduler", "tcp://x:1"], "--scheduler")])
def test_deep_only_flags_are_refused_elsewhere(capsys, argv, flag):
    assert main(["verify", "--only", "exp1-fault", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert flag in err and "deep" in err and "\n" not in err


def test_bad_sample_count_is_a_one_line_error(capsys):
    assert main(["verify", "--profile", "deep", "--samples", "0", "--only", "exp1-fault"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--samples" in err and "positive" in err and "\n" not in err


def test_deep_profile_has_at_least_1e5_samples_per_space():
    from verify.claims import PROFILES

    assert set(PROFILES["deep"].mc) == set(PROFILES["quick"].mc)
    assert min(PROFILES["deep"].mc.values()) >= 100_000


def test_dask_backend_gives_the_loky_table(tmp_path, points, monkeypatch):
    distributed = pytest.importorskip("dask.distributed")
    monkeypatch.setattr(deep, "CHUNK", 7)
    _, _, local = _run(tmp_path / "loky", points)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        with deep.DeepEngine(tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False) as eng:
            _, remote = eng.points(GLOBAL, points)
    assert eng.info()["stages"][0]["backend"] == "dask"
    for a, b in zip(local, remote):
        assert all(_same(a[k], b[k]) for k in a)


def test_a_spaces_integration_reaches_the_workers_and_names_its_own_checkpoints(tmp_path, points, monkeypatch):
    """A profile's integration choice (verify/profiles.py) is carried to the workers: the table
    is the in-memory evaluation of the chosen integration's scenarios, bit for bit, not the
    default's, and its checkpoints are not those of the default integration. (Tsit5 alone, not
    the deep profile's BDF: the same plumbing, without compiling the kernel's second entry
    run_bdf, about a minute on a cold CI runner.)"""
    from verify.space import Integration

    monkeypatch.setattr(deep, "CHUNK", 8)
    how = Integration("tsit5", tolerance_scale=0.1)
    space = GLOBAL.with_integration(how)
    with deep.DeepEngine(tmp_path, n_jobs=1, progress=False) as eng:
        scs, table = eng.points(space, points[:6])
        eng.points(GLOBAL, points[:6])
    assert scs[0].solver.method == "tsit5" and scs[0].solver.rtol == GLOBAL.scenario(points[0]).solver.rtol * 0.1
    want = evaluate([space.scenario(u) for u in points[:6]], n_jobs=1)
    default = evaluate([GLOBAL.scenario(u) for u in points[:6]], n_jobs=1)
    assert all(_same(row[k], w[k]) for row, w in zip(table, want) for k in w)
    assert [r["rhs_evaluations"] for r in table] != [d["rhs_evaluations"] for d in default]
    stages = eng.info()["stages"]
    assert stages[0]["integration"] == how.describe() and "own" in stages[1]["integration"]
    assert len(list((tmp_path / "chunks").iterdir())) == 2


def test_the_profile_integration_is_used_by_the_monte_carlo_stages_only():
    """Context.monte_carlo integrates a space as the profile says; the space the falsifiers
    and hypothesis use is left as it is (Tsit5 alone standing for BDF, as above)."""
    from dataclasses import replace

    from verify.context import Context
    from verify.profiles import PROFILES
    from verify.space import THEOREM, Integration

    how = Integration("tsit5", tolerance_scale=0.1)
    prof = replace(PROFILES["quick"], mc={**PROFILES["quick"].mc, "theorem": 2}, max_extended=0,
                   integration={"theorem": how})
    ctx = Context(prof, out_dir=None, figures=False)
    rec = ctx.monte_carlo(ctx.space(THEOREM))
    assert {sc.solver.method for sc in rec["scenarios"]} == {"tsit5"}
    assert rec["space"].integration == how and ctx.space(THEOREM).integration is None
    assert PROFILES["deep"].integration and not PROFILES["quick"].integration and not PROFILES["thorough"].integration
    assert {how.method for how in PROFILES["deep"].integration.values()} == {"bdf"}
