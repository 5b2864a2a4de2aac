"""Run a study spec: design -> chunks through the core's batch simulation -> checkpoints -> samples.csv.

Each chunk is a contiguous range of sample indices. A worker builds the chunk's scenarios
(base + the sample's dimension values + its own seed from ``SeedSequence(root).spawn(N)``; a
combination the core refuses becomes that sample's error), simulates them with
:func:`maglev.simulate_batch` on one thread and returns finished CSV lines; the parent
writes each chunk atomically to ``<out>/chunks/`` as it arrives. ``samples.csv`` is assembled
from the chunks in index order, so an interrupted and resumed study writes the same file, byte
for byte, as an uninterrupted one.

Checkpoints: ``chunks/manifest.json`` says which study they belong to (spec hash, sample count,
root seed, columns, checkpoint format) and which code made them (:func:`code_key`);
``chunks/index.jsonl`` has one line per chunk with its sample range and the SHA-256 of its
bytes, appended and flushed *before* the chunk is renamed into place, so every chunk on disk is
in the index. ``resume=True`` refuses another study's checkpoints and keeps a chunk only if it is
in the index, matches its checksum and holds exactly its samples' rows, in order, with their
input columns (sample, block, dimension values, seed) as the design gives them now; any other
chunk (damaged, edited, lines swapped, added by hand, from an interrupted write) is recomputed,
and said so; ``strict=True`` refuses instead. Checkpoints made by other code, or whose spot check
fails (:data:`SPOT_CHECK_ROWS` of their rows simulated again must come out identical), are all
discarded and recomputed, said so (refused when strict): a resumed run equals an uninterrupted
run of the code that resumes it. An unreadable manifest means starting over (said so, or
refused when strict). Only the runner's own files are ever deleted from ``chunks/``, and a
directory that holds files no study wrote is refused as ``--out``.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from maglev.output import LOCK_NAME, atomic_write_text, check_out_dir, locked, write_json
from maglev.params import ParameterError, Scenario

from .runner import (ERROR_STATUS, _bar, _evaluate_chunk, connect_dask, default_chunk_size, error_message,
                     map_chunks, n_jobs_note, progress_enabled, resolve_n_jobs)
from . import failures
from .spec import StudySpec, design, sample_seeds, updates_for

__all__ = ["StudyError", "StudyRun", "run_study", "columns_of", "read_samples", "default_out_dir",
           "load_checkpoints", "missing_ranges", "write_checkpoint", "write_chunks", "CHECKPOINT_FORMAT",
           "code_key", "spot_check_rows", "spot_check", "SPOT_CHECK_ROWS"]

_CHUNK_RE = re.compile(r"^chunk-(\d{8})-(\d{8})\.csv$")
MANIFEST = "manifest.json"
INDEX = "index.jsonl"
#: Version of the checkpoint layout; checkpoints of another version are not resumed.
CHECKPOINT_FORMAT = 2
#: On ``--resume``, this many checkpointed rows (all, if fewer; spread over the kept chunks, at
#: least one per chunk while there are at most this many, chosen by a hash of each chunk's range:
#: :func:`spot_check_rows`) are simulated again and compared with the checkpoint, every column as
#: written; one difference discards all the run's (a deep stage's) checkpoints. This is the only
#: place the number is set (studies and ``verify --profile deep`` both use it).
SPOT_CHECK_ROWS = 16
#: The study machinery that turns a simulation into a row (besides the maglev package itself).
_ROW_SOURCES = ("spec.py", "study.py", "runner.py")


class StudyError(ParameterError):
    """A study that cannot run as asked (e.g. ``--resume`` on another study's checkpoints)."""


@dataclass(frozen=True)
class StudyRun:
    spec: StudySpec
    out_dir: Path
    n_samples: int
    computed: int          # samples simulated by this call (the rest came from checkpoints)
    wall_s: float
    n_jobs: int
    backend: str
    notes: tuple[str, ...] = ()   # what was said about the checkpoints and the job count
    #: checkpointed rows simulated again and compared on resume (see SPOT_CHECK_ROWS); not in ``computed``
    spot_checked: int = 0
    #: What a partial run changed from the spec (e.g. ``{"samples": 64}``), None for the spec's own design.
    partial: dict | None = None


def default_out_dir(spec: StudySpec, partial: dict | None = None) -> Path:
    """``./results/studies/<name>`` of the current directory; a partial run (the spec with
    ``--samples``/``--seed`` changed) in its ``partial-<selection>`` subdirectory."""
    from maglev import output

    out = output.default_out_dir("studies") / spec.name
    return output.partial_dir(out, partial) if partial else out


def columns_of(spec: StudySpec) -> list[str]:
    cols = ["sample"]
    if spec.sobol_metrics:
        cols.append("block")
    return cols + list(spec.dimension_names) + ["seed", "status", "error"] + list(spec.metrics)


def _fmt(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return ""  # undefined for this run (e.g. the tail error of a run that stopped): empty, never 0
        return repr(v)  # shortest round-trip text: parsing it back gives the same double
    return str(v)


def _csv_lines(rows: Sequence[Sequence[Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    for r in rows:
        w.writerow([_fmt(v) for v in r])
    return buf.getvalue()


def _run_chunk(base: Scenario, spec_fields: tuple, items: list[tuple]) -> str:
    """Worker task: ``items`` are (sample, block, row values, seed); returns the chunk's CSV text."""
    dim_names, metrics, with_block = spec_fields
    scenarios, slots, results = [], [], [None] * len(items)
    for k, (_, _, upd, _) in enumerate(items):
        try:
            scenarios.append(base.with_updates(upd))
            slots.append(k)
        except Exception as err:  # noqa: BLE001 - an invalid combination is a sample's error
            results[k] = {"status": ERROR_STATUS, "error": error_message(err)}
    for k, res in zip(slots, _evaluate_chunk(scenarios)):
        results[k] = res
    rows = []
    for (sample, block, upd, seed), res in zip(items, results):
        row = [sample] + ([block] if with_block else []) + [upd[n] for n in dim_names]
        row += [seed, res["status"], res.get("error", "")]
        row += [res.get(m, math.nan) for m in metrics]
        rows.append(row)
    return _csv_lines(rows)


def code_key(pairs, files: Sequence[str | Path] = ()) -> str:
    """What a resumable run's rows depend on besides its inputs, as 16 hex digits: the compiled
    kernel's sources of every (plant, law) name pair in ``pairs``
    (:func:`maglev.kernelgen.source_key`), maglev's version, every source file of the maglev
    package (defaults such as the paper's gains live outside the kernel) and ``files`` (the
    machinery that turns a simulation into a row). Checkpoints with another key are not this
    code's: a resume recomputes them."""
    import maglev
    from maglev.kernelgen import source_key
    from maglev.registry import get_law, get_plant

    keys = set()
    for plant, law in pairs:
        try:
            keys.add(source_key(get_plant(plant), get_law(law)))
        except Exception as err:  # noqa: BLE001 - a law that cannot load: its samples are errors, keyed by why
            keys.add(f"{plant}/{law}: {type(err).__name__}: {err}")
    h = hashlib.sha256()
    for k in sorted(keys):
        h.update(k.encode() + b"\0")
    h.update(maglev.__version__.encode() + b"\0")
    pkg = Path(maglev.__file__).resolve().parent
    for p in sorted(pkg.rglob("*.py")):
        h.update(p.relative_to(pkg).as_posix().encode() + b"\0" + p.read_bytes() + b"\0")
    for f in files:
        f = Path(f)
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def _pairs(spec: StudySpec) -> list[tuple[str, str]]:
    """Every (plant, law) a sample of ``spec`` can simulate: the base's, and every value of a
    dimension that sets the model or the controller."""
    base = spec.base_scenario()
    plants, laws = {base.model.plant}, {base.controller}
    for d in spec.dimensions:
        names = (d.name, *d.also)
        if "model.plant" in names:
            plants.update(d.values or ())
        if "controller" in names:
            laws.update(d.values or ())
    return [(str(p), str(c)) for p in sorted(plants, key=str) for c in sorted(laws, key=str)]


def _manifest(spec: StudySpec, n: int) -> dict[str, Any]:
    here = Path(__file__).resolve().parent
    return {"format": CHECKPOINT_FORMAT, "spec_hash": spec.hash(), "n_samples": n,
            "root_seed": spec.sampler.seed, "columns": columns_of(spec),
            "code_key": code_key(_pairs(spec), [here / f for f in _ROW_SOURCES])}


def _chunk_name(a: int, b: int) -> str:
    return f"chunk-{a:08d}-{b:08d}.csv"


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _is_ours(p: Path) -> bool:
    """A file the runner writes into ``chunks/`` (checkpoints, their manifest and index, or the
    temporary file of an interrupted atomic write of one of them)."""
    name = p.name
    if _CHUNK_RE.match(name) or name in (MANIFEST, INDEX):
        return True
    return name.startswith(".") and name.endswith(".tmp") and (
        name.startswith(".chunk-") or name.startswith(f".{MANIFEST}.") or name.startswith(f".{INDEX}."))


def _clear_checkpoints(chunk_dir: Path) -> None:
    """Remove the runner's own files from ``chunk_dir`` (nothing else: never a whole tree)."""
    if not chunk_dir.is_dir():
        return
    for p in chunk_dir.iterdir():
        if p.is_file() and _is_ours(p):
            p.unlink()


def _check_chunk_dir(chunk_dir: Path) -> None:
    """Refuse to write checkpoints into a ``chunks/`` directory the runner did not make."""
    if chunk_dir.exists() and not chunk_dir.is_dir():
        raise StudyError("--out", f"{chunk_dir} is a file, not the checkpoint directory; choose another --out")
    if chunk_dir.is_dir() and not (chunk_dir / MANIFEST).exists():
        foreign = sorted(p.name for p in chunk_dir.iterdir() if not _is_ours(p))
        if foreign:
            raise StudyError("--out", f"{chunk_dir} holds files the study runner did not write "
                             f"({', '.join(foreign[:3])}{' ...' if len(foreign) > 3 else ''}); choose another --out")


def _read_index(chunk_dir: Path, notes: list[str]) -> dict[tuple[int, int], str]:
    """The index of written chunks: (first, last) -> sha256 of the file's bytes. A damaged line
    (an interrupted append, an edit) is dropped, with a note: its chunk is then recomputed."""
    path = chunk_dir / INDEX
    out: dict[tuple[int, int], str] = {}
    if not path.exists():
        return out
    bad = 0
    for line in path.read_bytes().split(b"\n"):
        if not line.strip():
            continue
        try:
            e = json.loads(line)
            a, b, digest = e["first"], e["last"], e["sha256"]
            if not (isinstance(a, int) and isinstance(b, int) and isinstance(digest, str) and len(digest) == 64):
                raise ValueError
        except (ValueError, KeyError, TypeError, UnicodeDecodeError):
            bad += 1
            continue
        out[(a, b)] = digest
    if bad:
        notes.append(f"{bad} damaged line(s) in {path.name} ignored; their chunks are recomputed")
    return out


def _chunk_problem(p: Path, a: int, b: int, digest: str | None,
                   inputs: Callable[[int], list[str]] | None) -> str | None:
    """Why the checkpoint ``p`` of samples a..b-1 cannot be used, or None if it can: it must be
    listed in the index, match its checksum, and hold exactly the rows a..b-1 in order, each
    starting with its sample's input columns exactly as ``inputs(i)`` gives them (the sampler's
    values now, as text: an edited input is caught whatever the checksum says)."""
    if digest is None:
        return "not in the checkpoint index"
    data = p.read_bytes()
    if _sha256(data) != digest:
        return "its checksum does not match the index (modified or damaged)"
    try:
        rows = list(csv.reader(io.StringIO(data.decode())))
    except (UnicodeDecodeError, csv.Error):
        return "not a CSV file"
    if len(rows) != b - a:
        return f"{len(rows)} rows, expected {b - a}"
    if inputs is None:  # a checkpoint of another resumable run (verify's deep profile): no input columns
        return None
    for i, row in zip(range(a, b), rows):
        want = inputs(i)
        if row[:len(want)] != want:
            return (f"its rows are not samples {a}..{b - 1} in order with their input columns "
                    f"(first at sample {i})")
    return None


def _load_resumable(chunk_dir: Path, manifest: dict[str, Any], inputs: Callable[[int], list[str]] | None,
                    strict: bool, notes: list[str]) -> dict[tuple[int, int], Path]:
    """Checkpointed chunks that belong to this exact study and pass their checks.

    Another study's checkpoints (a different spec, sample count, root seed or columns) are
    refused. A manifest that cannot be read, or one of other code (its ``code_key``, if the
    run has one), means starting over, with a note. A chunk that fails its checks is recomputed,
    with a note; ``strict`` refuses instead.
    """
    mpath = chunk_dir / MANIFEST
    if not mpath.exists():
        if any(_CHUNK_RE.match(p.name) for p in chunk_dir.iterdir()) if chunk_dir.is_dir() else False:
            return _damaged(chunk_dir, f"{MANIFEST} is missing", strict, notes)
        return {}
    try:
        old = json.loads(mpath.read_bytes())
        if not isinstance(old, dict):
            raise ValueError("not a JSON object")
    except (ValueError, UnicodeDecodeError) as err:
        return _damaged(chunk_dir, f"{MANIFEST} is unreadable ({type(err).__name__})", strict, notes)
    if old.get("format") != CHECKPOINT_FORMAT:
        return _damaged(chunk_dir, f"{MANIFEST} is of another checkpoint format ({old.get('format')!r}, "
                        f"this version writes {CHECKPOINT_FORMAT}: chunks without checksums)", strict, notes)
    for key in ("root_seed", "n_samples", "spec_hash", "columns"):
        if old.get(key) != manifest[key]:
            raise StudyError("--resume", f"the checkpoints in {chunk_dir} were made with a different "
                             f"{key.replace('_', ' ')} ({old.get(key)!r}, now {manifest[key]!r}); "
                             "run without --resume to start over")
    if "code_key" in manifest and old.get("code_key") != manifest["code_key"]:
        return _damaged(chunk_dir, f"made by other code: code key {old.get('code_key')!r}, now "
                        f"{manifest['code_key']!r}", strict, notes)
    index = _read_index(chunk_dir, notes)
    n = manifest["n_samples"]
    good, rejected = {}, []
    for p in sorted(chunk_dir.iterdir()):
        m = _CHUNK_RE.match(p.name)
        if not m:
            continue
        a, b = int(m.group(1)), int(m.group(2))
        problem = ("its range is outside the study" if not 0 <= a < b <= n
                   else _chunk_problem(p, a, b, index.get((a, b)), inputs))
        if problem is None:
            good[(a, b)] = p
        else:
            rejected.append(f"{p.name}: {problem}")
    if rejected:
        if strict:
            raise StudyError("--strict", f"{len(rejected)} checkpoint(s) in {chunk_dir} fail their checks "
                             f"({rejected[0]}{'; ...' if len(rejected) > 1 else ''}); run without --strict to "
                             "recompute them, or without --resume to start over")
        notes.append(f"{len(rejected)} checkpoint(s) fail their checks and are recomputed: " + "; ".join(rejected[:5])
                     + ("; ..." if len(rejected) > 5 else ""))
    # overlapping ranges (from runs with different chunk sizes) keep the first of each
    kept, covered = {}, set()
    for (a, b) in sorted(good):
        if not covered.intersection(range(a, b)):
            kept[(a, b)] = good[(a, b)]
            covered.update(range(a, b))
    return kept


def _damaged(chunk_dir: Path, why: str, strict: bool, notes: list[str]) -> dict:
    if strict:
        raise StudyError("--strict", f"the checkpoints in {chunk_dir} cannot be trusted: {why}; run without "
                         "--strict to start over")
    notes.append(f"the checkpoints in {chunk_dir} cannot be trusted ({why}): starting over")
    _clear_checkpoints(chunk_dir)
    return {}


def _missing_ranges(n: int, done: dict[tuple[int, int], Path], size: int) -> list[tuple[int, int]]:
    covered = bytearray(n)
    for a, b in done:
        covered[a:b] = b"\x01" * (b - a)
    out, i = [], 0
    while i < n:
        if covered[i]:
            i += 1
            continue
        j = i
        while j < n and not covered[j] and j - i < size:
            j += 1
        out.append((i, j))
        i = j
    return out


def _append_index(chunk_dir: Path, a: int, b: int, digest: str) -> None:
    """One line per written chunk, appended and flushed to disk before the chunk itself is put in
    place: a checkpoint on disk is always in the index (an entry whose file never arrived only
    makes that chunk be recomputed)."""
    line = json.dumps({"first": a, "last": b, "sha256": digest}, separators=(",", ":")) + "\n"
    with open(chunk_dir / INDEX, "a", encoding="ascii") as fh:
        fh.write(line)
        fh.flush()
        os.fsync(fh.fileno())


# -- the checkpoint machinery, public for other resumable runs (verify --profile deep) ------------


def write_checkpoint(chunk_dir: Path, a: int, b: int, text: str) -> Path:
    """The finished chunk [a, b) (``text``: its b - a CSV lines): its index line appended and
    flushed, then the file written atomically; its path."""
    chunk_dir = Path(chunk_dir)
    _append_index(chunk_dir, a, b, _sha256(text.encode()))
    path = chunk_dir / _chunk_name(a, b)
    atomic_write_text(path, text)
    return path


def write_chunks(chunk_dir: Path, todo: list[tuple[int, int]], results, done: dict[tuple[int, int], Path],
                 bar=None) -> None:
    """Each ``(k, text)`` of ``results`` (task k computed the range ``todo[k]``) written as its
    checkpoint as it arrives, entered in ``done`` and ticked on ``bar``."""
    for k, text in results:
        a, b = todo[k]
        done[(a, b)] = write_checkpoint(chunk_dir, a, b, text)
        if bar is not None:
            bar.update(b - a)


def load_checkpoints(chunk_dir: Path, manifest: dict[str, Any], strict: bool = False,
                     notes: list[str] | None = None) -> dict[tuple[int, int], Path]:
    """The chunks in ``chunk_dir`` that belong to the run ``manifest`` describes (keys
    ``format`` = :data:`CHECKPOINT_FORMAT`, ``spec_hash``, ``n_samples``, ``root_seed``,
    ``columns``) and pass their checks (in the index, checksum, row count), as {(a, b): path};
    a :class:`StudyError` if the directory holds another run's checkpoints."""
    return _load_resumable(Path(chunk_dir), manifest, None, strict, [] if notes is None else notes)


def spot_check_rows(done: dict[tuple[int, int], Path], salt: str = "") -> list[int]:
    """The rows of the checkpoints ``done`` to simulate again on resume: :data:`SPOT_CHECK_ROWS`
    of them (all, if there are fewer), spread over the chunks in turn (at least one per chunk
    while there are no more chunks than that), the chunks' order and each pick chosen by a hash
    of the chunk's range, ``salt`` and the pick's number: deterministic, the same on every
    resume of the same checkpoints."""
    ranked = sorted(done, key=lambda r: _sha256(f"{salt}:{r[0]}-{r[1]}".encode()))
    want = min(SPOT_CHECK_ROWS, sum(b - a for a, b in done))
    picks = {r: 0 for r in ranked}
    picked: set[int] = set()
    j = 0
    while len(picked) < want:
        a, b = ranked[j % len(ranked)]
        j += 1
        if picks[(a, b)] >= b - a:  # every row of this chunk is already checked
            continue
        i = a + int(_sha256(f"{salt}:{a}-{b}:{picks[(a, b)]}".encode())[:16], 16) % (b - a)
        while i in picked:
            i = a + (i - a + 1) % (b - a)
        picked.add(i)
        picks[(a, b)] += 1
    return sorted(picked)


def _row_of(done: dict[tuple[int, int], Path], i: int) -> list[str]:
    (a, b), p = next(((r, p) for r, p in done.items() if r[0] <= i < r[1]))
    return list(csv.reader(io.StringIO(p.read_text())))[i - a]


def spot_check(done: dict[tuple[int, int], Path], rows: Sequence[int], text: str) -> str | None:
    """None if ``text`` (the CSV lines of ``rows`` simulated again, in order) holds exactly the
    checkpoints' rows, every column as written; otherwise which row differs, in words."""
    again = list(csv.reader(io.StringIO(text)))
    if len(again) != len(rows):
        return f"{len(again)} rows came back for {len(rows)} re-simulated"
    for i, row in zip(rows, again):
        old = _row_of(done, i)
        if old != row:
            cols = [k for k in range(max(len(old), len(row))) if old[k:k + 1] != row[k:k + 1]]
            return f"row {i} simulated again differs from its checkpoint (column {cols[0] + 1} of {len(row)})"
    return None


def _spot_failed(chunk_dir: Path, why: str, n_rows: int, strict: bool, notes: list[str]) -> None:
    if strict:
        raise StudyError("--strict", f"the checkpoints in {chunk_dir} fail their spot check ({why}): they are "
                         "not this code's or were edited; run without --strict to recompute them all")
    notes.append(f"the checkpoints in {chunk_dir} fail their spot check ({why}; {n_rows} row(s) simulated "
                 "again): they are not this code's or were edited; all are recomputed")


def missing_ranges(n: int, done: dict[tuple[int, int], Path], size: int) -> list[tuple[int, int]]:
    """The index ranges of at most ``size`` samples that no chunk in ``done`` covers."""
    return _missing_ranges(n, done, size)


def _check_out(out: Path) -> None:
    """The output directory is usable and, if not empty, one a study wrote (it is about to get a
    README.md, samples.csv and figures, and its chunks/ emptied): refuse an unrelated directory."""
    _check_chunk_dir(out / "chunks")
    entries = sorted(p.name for p in out.iterdir()
                     if p.name not in (LOCK_NAME, "chunks") and not p.name.startswith(".probe-"))
    if entries and not ({"samples.csv", "summary.json"} & set(entries) or (out / "chunks" / MANIFEST).exists()):
        raise StudyError("--out", f"{str(out)!r} holds files no study wrote ({', '.join(entries[:3])}"
                         f"{' ...' if len(entries) > 3 else ''}); give a new or empty directory")


def run_study(spec: StudySpec, out_dir: str | Path | None = None, n_jobs: int | None = None,
              resume: bool = False, backend: str = "loky", scheduler: str | None = None,
              chunk_size: int | None = None, progress: bool = True, analyse: bool = True,
              strict: bool = False, log: Callable[[str], None] | None = None,
              partial: dict | None = None) -> StudyRun:
    """Run ``spec`` into ``out_dir`` (default :func:`default_out_dir`): samples.csv and, with
    ``analyse``, summary.json, the figures and README.md (see :mod:`studies.report`).
    ``partial``: what the command line changed from the spec's own design (the reports say
    they are partial and list it; a partial run never replaces a complete summary.json).

    The directory is checked (usable, and empty or a study's own) and locked before anything is
    computed. ``resume``: keep the checkpoints that pass their checks (see the module docstring);
    ``strict``: refuse damaged ones instead of recomputing them. ``log`` receives each note about
    the checkpoints as it is made (they are also in :attr:`StudyRun.notes`).
    """
    if backend not in ("loky", "dask"):
        raise StudyError("--backend", f"must be loky|dask, got {backend!r}")
    if backend == "dask" and not scheduler:
        raise StudyError("--scheduler", "the dask backend needs a scheduler address (e.g. tcp://host:8786)")
    if chunk_size is not None and (isinstance(chunk_size, bool) or chunk_size < 1):
        raise StudyError("chunk_size", f"must be a positive integer, got {chunk_size!r}")
    if strict and not resume:
        raise StudyError("--strict", "only with --resume (it decides what to do with damaged checkpoints)")
    from maglev.output import refuse_partial_over_complete

    out = check_out_dir(default_out_dir(spec, partial) if out_dir is None else out_dir, "--out")
    refuse_partial_over_complete(out, "summary.json", partial is not None)
    _check_out(out)
    with locked(out, "study"):
        return _run_locked(spec, out, n_jobs, resume, backend, scheduler, chunk_size, progress, analyse,
                           strict, log, partial)


def _run_locked(spec, out, n_jobs, resume, backend, scheduler, chunk_size, progress, analyse, strict,
                log, partial) -> StudyRun:
    # a cluster that is not there is refused before any checkpoint is touched
    client = connect_dask(scheduler) if backend == "dask" else None
    try:
        return _run_connected(spec, out, n_jobs, resume, backend, chunk_size, progress, analyse, strict, log,
                              partial)
    finally:
        if client is not None:
            client.close()


def _run_connected(spec, out, n_jobs, resume, backend, chunk_size, progress, analyse, strict, log,
                   partial) -> StudyRun:
    chunk_dir = out / "chunks"
    rows, blocks = design(spec)
    n = len(rows)
    seeds = sample_seeds(spec.sampler.seed, n)
    manifest = _manifest(spec, n)
    notes: list[str] = []

    def say(text: str) -> None:
        notes.append(text)
        if log is not None:
            log(text)

    base = spec.base_scenario()
    fields = (spec.dimension_names, spec.metrics, bool(spec.sobol_metrics))
    with_block = bool(spec.sobol_metrics)

    def items_of(indices) -> list[tuple]:
        # the row values shown in the CSV are the dimension values, not the tied copies
        return [(i, blocks[i], updates_for(spec, rows[i], seeds[i]), seeds[i]) for i in indices]

    def inputs(i: int) -> list[str]:
        upd = updates_for(spec, rows[i], seeds[i])
        return [_fmt(v) for v in [i] + ([blocks[i]] if with_block else []) + [upd[d] for d in spec.dimension_names]
                + [seeds[i]]]

    jobs = resolve_n_jobs(n_jobs, cap=backend == "loky")

    def run_tasks(tasks):
        if backend == "dask":
            import joblib

            with joblib.parallel_config(backend="dask"):
                yield from map_chunks(_run_chunk, tasks, n_jobs=n_jobs, backend=backend)
        else:
            yield from map_chunks(_run_chunk, tasks, n_jobs=jobs, backend=backend)

    if resume:
        found: list[str] = []
        done = _load_resumable(chunk_dir, manifest, inputs, strict, found)
        checked = spot_check_rows(done, manifest["spec_hash"])
        n_checked = len(checked)
        if checked:
            # in as many tasks as workers (they are then the ones that compute the rest)
            parts = [checked[k::jobs] for k in range(min(jobs, len(checked)))]
            got = dict(run_tasks([(base, fields, items_of(part)) for part in parts]))
            order = [i for part in parts for i in part]
            why = spot_check(done, order, "".join(got[k] for k in range(len(parts))))
            if why is not None:
                _spot_failed(chunk_dir, why, len(checked), strict, found)
                done = {}
        for text in found:
            say(text)
        # chunks that are not kept are rewritten or unused: remove them so that the directory
        # holds only what samples.csv is made of
        for p in (chunk_dir.iterdir() if chunk_dir.is_dir() else ()):
            m = _CHUNK_RE.match(p.name)
            if m and (int(m.group(1)), int(m.group(2))) not in done:
                p.unlink()
    else:
        done, n_checked = {}, 0
        _clear_checkpoints(chunk_dir)
    chunk_dir.mkdir(parents=True, exist_ok=True)
    write_json(chunk_dir / MANIFEST, manifest)
    # the index lists exactly the chunks kept (rewritten atomically), then grows by appends
    atomic_write_text(chunk_dir / INDEX, "".join(
        json.dumps({"first": a, "last": b, "sha256": _sha256(p.read_bytes())}, separators=(",", ":")) + "\n"
        for (a, b), p in sorted(done.items())))

    capped = n_jobs_note(n_jobs) if backend == "loky" else None
    if capped is not None:
        say(capped)
    size = chunk_size or default_chunk_size(n, jobs)
    todo = _missing_ranges(n, done, size)
    tasks = [(base, fields, items_of(range(a, b))) for a, b in todo]
    n_done = sum(b - a for a, b in done)
    bar = _bar(n, spec.name, initial=n_done) if (progress_enabled(progress) and todo) else None
    t0 = time.perf_counter()
    try:
        write_chunks(chunk_dir, todo, run_tasks(tasks), done, bar)
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    body = "".join(done[k].read_text() for k in sorted(done))
    atomic_write_text(out / "samples.csv", with_failure_kinds(spec, base, body))
    run = StudyRun(spec=spec, out_dir=out, n_samples=n, computed=sum(b - a for a, b in todo),
                   wall_s=wall, n_jobs=jobs, backend=backend, notes=tuple(notes), partial=partial,
                   spot_checked=n_checked)
    if analyse:
        from .report import write_outputs

        write_outputs(run)
    return run


def with_failure_kinds(spec: StudySpec, base: Scenario, body: str) -> str:
    """samples.csv's text: the chunks' rows with the failure kind of each failed sample appended
    (studies/failures.py; the classifier re-simulates the ok runs above an error threshold)."""
    cols = columns_of(spec)
    parsed = [{k: _parse(k, v) for k, v in zip(cols, rec)} for rec in csv.reader(io.StringIO(body))]

    def scenario_of(k: int) -> Scenario | None:
        r = parsed[k]
        try:
            return base.with_updates(updates_for(spec, r, int(r["seed"])))
        except Exception:  # noqa: BLE001 - a sample the core refused has no scenario
            return None

    extra = failures.kinds(spec, parsed, scenario_of)
    lines = [cols + list(failures.COLUMNS)]
    for rec, k in zip(csv.reader(io.StringIO(body)), extra):
        lines.append(rec + [k[c] if c in failures.TEXT_COLUMNS else _fmt(k[c]) for c in failures.COLUMNS])
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(lines)
    return buf.getvalue()


def read_samples(path: str | Path) -> tuple[list[str], list[dict[str, Any]]]:
    """samples.csv back into typed rows: numbers as int/float (exactly as written), text as str."""
    with open(path, newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader)
        rows = []
        for rec in reader:
            rows.append({k: _parse(k, v) for k, v in zip(header, rec)})
    return header, rows


def _parse(key: str, text: str):
    if key in ("status", "error", "block") + failures.TEXT_COLUMNS:
        return text
    if text == "":
        return math.nan  # an undefined metric (written empty by _fmt)
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return {"true": True, "false": False}.get(text, text)
