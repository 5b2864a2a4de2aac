"""Checkpoints that detect damage and tampering: every damaged or edited checkpoint is recomputed
(or, with ``strict``, refused), never used, so that a resumed study writes the same samples.csv,
byte for byte, as an uninterrupted one; a study never deletes or overwrites what it did not write."""

import json
import shutil
import textwrap
from pathlib import Path

import pytest

from maglev.errors import UsageError
from studies.spec import load_spec
from studies.study import INDEX, MANIFEST, StudyError, run_study

SPEC = """
question = "checkpoints"
[base]
"solver.t_end" = 1.0
"reference.t_command" = 0.2
"fault_left.kind" = "abrupt"
"fault_left.time" = 0.5
[sampler]
kind = "random"
samples = 12
seed = 5
[dimensions."fault_left.degree"]
low = 0.2
high = 1.0
[output]
metrics = ["tail_error_m_1", "min_gap_m_1"]
"""

#: 12 samples in chunks of 2: chunk-00000000-00000002.csv ... chunk-00000010-00000012.csv
SIZE = 2


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    root = tmp_path_factory.mktemp("ckpt")
    p = root / "spec.toml"
    p.write_text(textwrap.dedent(SPEC))
    spec = load_spec(p)
    ref = run_study(spec, root / "ref", n_jobs=1, chunk_size=SIZE, progress=False, analyse=False)
    return spec, ref.out_dir


def _copy(reference, tmp_path):
    spec, ref = reference
    out = tmp_path / "run"
    shutil.copytree(ref, out)
    return spec, ref, out


def _chunk(out, a):
    return out / "chunks" / f"chunk-{a:08d}-{a + SIZE:08d}.csv"


def _resume(spec, out, **kw):
    return run_study(spec, out, n_jobs=1, chunk_size=SIZE, resume=True, progress=False, analyse=False, **kw)


def _corrupt(out):
    p = _chunk(out, 4)
    p.write_bytes(p.read_bytes().replace(b"ok", b"ko", 1))
    return 2


def _flip_a_digit(out):
    p = _chunk(out, 6)
    data = bytearray(p.read_bytes())
    i = data.rindex(b"e-")   # inside a metric's exponent: the row still parses
    data[i - 1] = ord("1") if data[i - 1] != ord("1") else ord("2")
    p.write_bytes(bytes(data))
    return 2


def _truncate(out):
    p = _chunk(out, 2)
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])
    return 2


def _swap_lines(out):
    p = _chunk(out, 8)
    a, b = p.read_text().splitlines(keepends=True)
    p.write_text(b + a)
    return 2


def _swap_lines_between_chunks(out):
    p, q = _chunk(out, 0), _chunk(out, 2)
    pa, pb = p.read_text().splitlines(keepends=True)
    qa, qb = q.read_text().splitlines(keepends=True)
    p.write_text(pa + qb)
    q.write_text(qa + pb)
    return 4


def _binary(out):
    _chunk(out, 10).write_bytes(bytes(range(256)) * 4)
    return 2


def _delete(out):
    _chunk(out, 6).unlink()
    return 2


def _add_overlapping(out):
    # a hand-made checkpoint for sample 0 alone, placed before the real one in sorted order
    first = _chunk(out, 0).read_text().splitlines(keepends=True)[0]
    (out / "chunks" / "chunk-00000000-00000001.csv").write_text(first)
    return 0


def _add_outside(out):
    shutil.copy(_chunk(out, 0), out / "chunks" / "chunk-00000012-00000014.csv")
    return 0


def _add_listed_but_wrong(out):
    # added with a consistent index entry: the rows then do not carry the samples' indices
    src = _chunk(out, 0).read_bytes()
    (out / "chunks" / "chunk-00000000-00000001.csv").write_bytes(src.splitlines(keepends=True)[1])
    _chunk(out, 0).unlink()
    import hashlib

    with open(out / "chunks" / INDEX, "a") as fh:
        fh.write(json.dumps({"first": 0, "last": 1, "sha256": hashlib.sha256(src.splitlines(keepends=True)[1]).hexdigest()}) + "\n")
    return 2


def _damage_index_line(out):
    p = out / "chunks" / INDEX
    lines = p.read_text().splitlines(keepends=True)
    lines[3] = lines[3][:20] + "\n"
    p.write_text("".join(lines))
    return 2


CASES = {
    "corrupt": _corrupt, "flip-a-digit": _flip_a_digit, "truncate": _truncate, "swap-lines": _swap_lines,
    "swap-lines-between-chunks": _swap_lines_between_chunks, "binary-chunk": _binary, "delete": _delete,
    "add-overlapping": _add_overlapping, "add-outside-the-range": _add_outside,
    "add-listed-with-wrong-rows": _add_listed_but_wrong, "damaged-index-line": _damage_index_line,
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_damaged_or_edited_checkpoint_is_recomputed_never_used(reference, tmp_path, case):
    spec, ref, out = _copy(reference, tmp_path)
    recompute = CASES[case](out)
    seen = []
    run = _resume(spec, out, log=seen.append)
    assert (out / "samples.csv").read_bytes() == (ref / "samples.csv").read_bytes()
    assert run.computed == recompute
    if case not in ("delete",):
        assert run.notes and seen == list(run.notes)
    # what is left is exactly the checkpoints samples.csv was made of, and all of them check out
    again = _resume(spec, out, strict=True)
    assert again.computed == 0 and again.notes == ()


@pytest.mark.parametrize("case", sorted(set(CASES) - {"delete"}))
def test_strict_refuses_a_damaged_checkpoint_naming_it(reference, tmp_path, case):
    spec, _, out = _copy(reference, tmp_path)
    CASES[case](out)
    before = {p.name: p.read_bytes() for p in (out / "chunks").iterdir()}
    with pytest.raises(StudyError, match=r"^--strict: .*chunk-\d{8}-\d{8}\.csv.*without --strict"):
        _resume(spec, out, strict=True)
    assert {p.name: p.read_bytes() for p in (out / "chunks").iterdir()} == before  # nothing touched


@pytest.mark.parametrize("manifest", [b"", b'{"format": 2, "spec_h', b"\x00\xff garbage", b"[1, 2]",
                                      b'{"spec_hash": "x"}'])
def test_an_unreadable_or_old_manifest_means_starting_over_and_saying_so(reference, tmp_path, manifest):
    spec, ref, out = _copy(reference, tmp_path)
    (out / "chunks" / MANIFEST).write_bytes(manifest)
    run = _resume(spec, out)
    assert run.computed == 12 and (out / "samples.csv").read_bytes() == (ref / "samples.csv").read_bytes()
    assert any("starting over" in n for n in run.notes)
    (out / "chunks" / MANIFEST).write_bytes(manifest)
    with pytest.raises(StudyError, match=r"^--strict: the checkpoints .* cannot be trusted"):
        _resume(spec, out, strict=True)


def test_a_missing_manifest_beside_chunks_means_starting_over(reference, tmp_path):
    spec, ref, out = _copy(reference, tmp_path)
    (out / "chunks" / MANIFEST).unlink()
    run = _resume(spec, out)
    assert run.computed == 12 and any("missing" in n for n in run.notes)
    assert (out / "samples.csv").read_bytes() == (ref / "samples.csv").read_bytes()


def test_the_cli_says_what_it_recomputes_on_stderr(reference, tmp_path, capsys, study_main):
    spec, ref, out = _copy(reference, tmp_path)
    _swap_lines(out)
    assert study_main(["study", spec.source, "--out", str(out), "--resume", "--n-jobs", "1",
                       "--chunk-size", str(SIZE)]) == 0
    err = capsys.readouterr().err
    assert "chunk-00000008-00000010.csv" in err and "recomputed" in err
    assert (out / "samples.csv").read_bytes() == (ref / "samples.csv").read_bytes()
    _swap_lines(out)
    assert study_main(["study", spec.source, "--out", str(out), "--resume", "--strict", "--n-jobs", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--strict" in err and "Traceback" not in err


def test_strict_needs_resume(reference, tmp_path, study_main, capsys):
    spec, _ = reference
    assert study_main(["study", spec.source, "--out", str(tmp_path / "x"), "--strict"]) == 2
    assert "--strict: only with --resume" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------
# edits with a recomputed checksum, and checkpoints of other code
# ---------------------------------------------------------------------------------------------


def _edit_with_checksum(out, a, edit):
    """``edit`` the rows (lists of fields) of the chunk starting at sample ``a`` and put the new
    bytes' SHA-256 in the index, as a careful hand would: the checksum then holds."""
    import csv
    import hashlib
    import io

    p = _chunk(out, a)
    rows = list(csv.reader(io.StringIO(p.read_text())))
    edit(rows)
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(rows)
    p.write_text(buf.getvalue())
    idx = out / "chunks" / INDEX
    lines = [json.loads(x) for x in idx.read_text().splitlines()]
    for e in lines:
        if e["first"] == a:
            e["sha256"] = hashlib.sha256(p.read_bytes()).hexdigest()
    idx.write_text("".join(json.dumps(e) + "\n" for e in lines))


def _set(sample, column, value):
    def edit(rows):
        header = SPEC_COLUMNS
        row = next(r for r in rows if r[0] == str(sample))
        row[header.index(column)] = value
    return edit


SPEC_COLUMNS = ["sample", "fault_left.degree", "seed", "status", "error", "tail_error_m_1", "min_gap_m_1"]


def test_an_edited_input_column_is_caught_whatever_the_checksum_says(reference, tmp_path):
    # the hostile tester's edit: a metric and sample 4's input column, the index's sha256 fixed
    spec, ref, out = _copy(reference, tmp_path)

    def edit(rows):
        _set(4, "tail_error_m_1", "0.123")(rows)
        _set(4, "fault_left.degree", "0.5")(rows)
    _edit_with_checksum(out, 4, edit)
    before = {p.name: p.read_bytes() for p in (out / "chunks").iterdir()}
    with pytest.raises(StudyError, match=r"^--strict: .*chunk-00000004-00000006\.csv: its rows are not samples "
                                         r"4\.\.5 in order with their input columns.*without --strict"):
        _resume(spec, out, strict=True)
    assert {p.name: p.read_bytes() for p in (out / "chunks").iterdir()} == before
    run = _resume(spec, out)
    assert run.computed == 2 and any("chunk-00000004-00000006.csv" in n and "input columns" in n for n in run.notes)
    assert (out / "samples.csv").read_bytes() == (ref / "samples.csv").read_bytes()


def test_an_edited_output_is_caught_by_the_spot_check_and_everything_recomputed(reference, tmp_path):
    spec, ref, out = _copy(reference, tmp_path)
    _edit_with_checksum(out, 6, _set(7, "min_gap_m_1", "0.123"))
    before = {p.name: p.read_bytes() for p in (out / "chunks").iterdir()}
    with pytest.raises(StudyError, match=r"^--strict: the checkpoints .* fail their spot check \(row 7 .*\): "
                                         r"they are not this code's or were edited; run without --strict"):
        _resume(spec, out, strict=True)
    assert {p.name: p.read_bytes() for p in (out / "chunks").iterdir()} == before  # nothing touched
    run = _resume(spec, out)
    assert run.computed == 12 and run.spot_checked == 12  # 12 rows: all are re-checked
    (note,) = run.notes
    assert "spot check" in note and "all are recomputed" in note and "\n" not in note
    assert (out / "samples.csv").read_bytes() == (ref / "samples.csv").read_bytes()
    again = _resume(spec, out, strict=True)
    assert again.computed == 0 and again.notes == ()


def test_the_spot_check_rechecks_a_bounded_deterministic_sample(reference, tmp_path, monkeypatch):
    """What it does not guarantee: only SPOT_CHECK_ROWS rows are re-simulated, so an edit of a row
    it does not re-check (with the checksum fixed) is kept. The choice is the same on every resume."""
    import studies.checkpoints as S

    spec, ref, out = _copy(reference, tmp_path)
    monkeypatch.setattr(S, "SPOT_CHECK_ROWS", 3)
    done = {(a, a + SIZE): _chunk(out, a) for a in range(0, 12, SIZE)}
    rows = S.spot_check_rows(done, json.loads((out / "chunks" / MANIFEST).read_text())["spec_hash"])
    assert len(rows) == 3 and len({i // SIZE for i in rows}) == 3 and rows == S.spot_check_rows(
        dict(reversed(done.items())), json.loads((out / "chunks" / MANIFEST).read_text())["spec_hash"])
    unchecked = next(i for i in range(12) if i not in rows)
    _edit_with_checksum(out, unchecked - unchecked % SIZE, _set(unchecked, "min_gap_m_1", "0.123"))
    run = _resume(spec, out)
    assert run.spot_checked == 3 and run.computed == 0 and run.notes == ()
    assert b",0.123," in (out / "samples.csv").read_bytes()  # the documented limit (then the failure columns)
    checked = rows[0]
    _edit_with_checksum(out, checked - checked % SIZE, _set(checked, "min_gap_m_1", "0.125"))
    run = _resume(spec, out)
    assert run.computed == 12 and "spot check" in run.notes[0]
    assert (out / "samples.csv").read_bytes() == (ref / "samples.csv").read_bytes()


def test_checkpoints_of_other_code_are_recomputed_and_said(reference, tmp_path):
    spec, ref, out = _copy(reference, tmp_path)
    m = json.loads((out / "chunks" / MANIFEST).read_text())
    (out / "chunks" / MANIFEST).write_text(json.dumps({**m, "code_key": "0" * 16}))
    with pytest.raises(StudyError, match=r"^--strict: the checkpoints .* cannot be trusted: made by other code: "
                                         r"code key '0{16}', now '[0-9a-f]{16}'; run without --strict"):
        _resume(spec, out, strict=True)
    run = _resume(spec, out)
    assert run.computed == 12 and (out / "samples.csv").read_bytes() == (ref / "samples.csv").read_bytes()
    (note,) = run.notes
    assert "made by other code" in note and "starting over" in note
    # a manifest of a version that wrote no code key is other code too
    m.pop("code_key")
    (out / "chunks" / MANIFEST).write_text(json.dumps(m))
    assert _resume(spec, out).computed == 12


def test_the_code_key_covers_the_kernel_the_version_and_the_row_machinery(reference, monkeypatch):
    import maglev
    import studies.checkpoints as S

    spec, _ = reference
    key = S._manifest(spec, 12)["code_key"]
    assert S._manifest(spec, 12)["code_key"] == key  # deterministic
    monkeypatch.setattr(maglev, "__version__", "0.0.0-other")
    assert S._manifest(spec, 12)["code_key"] != key
    monkeypatch.undo()
    assert ("simplified", "adaptive") in S._pairs(spec)
    assert S.code_key([("simplified", "adaptive")]) != S.code_key([("simplified", "passive")])
    assert S.code_key([("simplified", "adaptive")]) != S.code_key([("simplified", "adaptive")],
                                                                  [Path(S.__file__).with_name("spec.py")])


def test_a_resume_by_changed_code_equals_an_uninterrupted_run_of_that_code(reference, tmp_path, monkeypatch):
    """The rule: a resumed run equals an uninterrupted run of the code that resumes it. Here the
    change is one the code key cannot see (the row computation patched in memory): the spot check
    finds it. The run was killed after four of its six chunks."""
    import studies.rows as S   # the worker task that simulates a chunk

    spec, ref, out = _copy(reference, tmp_path)
    for a in (8, 10):
        _chunk(out, a).unlink()
    real = S._evaluate_chunk

    def changed(scenarios):  # as if a default gain had changed: every tail error a little larger
        res = real(scenarios)
        return [{**r, "tail_error_m_1": r["tail_error_m_1"] * 1.5} if "tail_error_m_1" in r else r for r in res]
    monkeypatch.setattr(S, "_evaluate_chunk", changed)
    clean = run_study(spec, tmp_path / "clean", n_jobs=1, chunk_size=SIZE, progress=False, analyse=False)
    run = _resume(spec, out)
    assert run.computed == 12 and "spot check" in run.notes[0]
    assert (out / "samples.csv").read_bytes() == (clean.out_dir / "samples.csv").read_bytes()
    assert (out / "samples.csv").read_bytes() != (ref / "samples.csv").read_bytes()


def test_the_cli_refuses_other_code_with_strict_in_one_line(reference, tmp_path, capsys, study_main):
    spec, ref, out = _copy(reference, tmp_path)
    m = json.loads((out / "chunks" / MANIFEST).read_text())
    (out / "chunks" / MANIFEST).write_text(json.dumps({**m, "code_key": "0" * 16}))
    assert study_main(["study", spec.source, "--out", str(out), "--resume", "--strict", "--n-jobs", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "made by other code" in err and "Traceback" not in err
    assert study_main(["study", spec.source, "--out", str(out), "--resume", "--n-jobs", "1",
                       "--chunk-size", str(SIZE), "--json"]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "made by other code" in err and "starting over" in err
    assert (out / "samples.csv").read_bytes() == (ref / "samples.csv").read_bytes()


# ---------------------------------------------------------------------------------------------
# what a study may write over and delete
# ---------------------------------------------------------------------------------------------


def test_a_directory_holding_other_files_is_refused_and_left_alone(reference, tmp_path):
    spec, _ = reference
    other = tmp_path / "project"
    other.mkdir()
    (other / "README.md").write_text("mine")
    with pytest.raises(StudyError, match=r"^--out: .*holds files no study wrote \(README\.md\)"):
        run_study(spec, other, n_jobs=1, progress=False)
    assert (other / "README.md").read_text() == "mine"
    # a chunks/ directory of someone else's, in an otherwise empty directory
    (other / "README.md").unlink()
    (other / "chunks").mkdir()
    (other / "chunks" / "notes.txt").write_text("mine too")
    with pytest.raises(StudyError, match=r"chunks holds files the study runner did not write \(notes\.txt\)"):
        run_study(spec, other, n_jobs=1, progress=False)
    assert (other / "chunks" / "notes.txt").read_text() == "mine too"


def test_a_fresh_run_deletes_only_its_own_checkpoints(reference, tmp_path):
    spec, ref, out = _copy(reference, tmp_path)
    keep = out / "chunks" / "keep.txt"
    keep.write_text("not a checkpoint")
    run = run_study(spec, out, n_jobs=1, chunk_size=3, progress=False, analyse=False)
    assert keep.read_text() == "not a checkpoint" and run.computed == 12
    assert sorted(p.name for p in (out / "chunks").glob("chunk-*.csv")) == [
        f"chunk-{a:08d}-{a + 3:08d}.csv" for a in range(0, 12, 3)]
    assert (out / "samples.csv").read_bytes() == (ref / "samples.csv").read_bytes()


@pytest.mark.parametrize("bad", ["", "   "])
def test_an_empty_out_is_refused(reference, bad):
    spec, _ = reference
    with pytest.raises(UsageError, match="--out: must name a directory"):
        run_study(spec, bad, n_jobs=1, progress=False)
