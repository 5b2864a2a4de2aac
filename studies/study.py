"""Run a study spec: design -> chunks through the core's batch simulation -> checkpoints -> samples.csv.

Each chunk is a contiguous range of sample indices. A worker builds the chunk's scenarios
(base + the sample's dimension values + its own seed from ``SeedSequence(root).spawn(N)``; a
combination the core refuses becomes that sample's error), simulates them with
:func:`maglev.simulate_batch` on one thread and returns finished CSV lines; the parent
writes each chunk atomically to ``<out>/chunks/`` as it arrives. ``samples.csv`` is assembled
from the chunks in index order, so an interrupted and resumed study writes the same file, byte
for byte, as an uninterrupted one.

The checkpoints (what they hold, when one is kept, refused or recomputed) are
:mod:`studies.checkpoints`; the rows and their CSV text are :mod:`studies.rows`; this module
orchestrates: it checks and locks the output directory, designs the samples, keeps what the
store can vouch for, sends the rest to the workers (:mod:`studies.runner`), assembles
``samples.csv`` and hands the run to :mod:`studies.report`. ``resume=True`` refuses another
study's checkpoints; ``strict=True`` refuses damaged ones instead of recomputing them; a
directory that holds files no study wrote is refused as ``--out``.
"""

from __future__ import annotations

import csv
import io
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from maglev import output
from maglev.output import LOCK_NAME, atomic_write_text, check_out_dir, locked, refuse_partial_over_complete, write_json
from maglev.params import Scenario
from maglev.progress import say as say_stage
from maglev.errors import Interrupted, OutputError

from .checkpoints import (CHECKPOINT_FORMAT, INDEX, MANIFEST, SPOT_CHECK_ROWS, StudyError, _check_chunk_dir,
                          _clear_checkpoints, _CHUNK_RE, _load_resumable, _manifest, _missing_ranges, _sha256,
                          _spot_failed, code_key, load_checkpoints, missing_ranges, spot_check, spot_check_rows,
                          write_checkpoint, write_chunks)
from .report import write_outputs
from .rows import _csv_lines, _fmt, _parse, _run_chunk, columns_of, read_samples  # noqa: F401 - _csv_lines re-exported
from .runner import _bar, check_cwd_for_workers, connect_dask, default_chunk_size, map_chunks, n_jobs_note, progress_enabled, resolve_n_jobs
from .design import design, sample_seeds, updates_for
from .spec import StudySpec
from . import failures

# The checkpoint store's and the rows' names are re-exported: callers (verify.deep, the tests)
# reach them through this module, the study runner's public face.
__all__ = ["StudyError", "StudyRun", "run_study", "columns_of", "read_samples", "default_out_dir",
           "load_checkpoints", "missing_ranges", "write_checkpoint", "write_chunks", "CHECKPOINT_FORMAT",
           "code_key", "spot_check_rows", "spot_check", "SPOT_CHECK_ROWS", "MANIFEST", "INDEX"]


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
    out = output.default_out_dir("studies") / spec.name
    return output.partial_dir(out, partial) if partial else out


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
    say_stage(f"study {spec.name}: designed {n} samples ({spec.sampler.kind} sampler, seed {spec.sampler.seed})")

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
    check_cwd_for_workers(jobs, backend)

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
    finish = resume_command(spec, out, partial)
    bar = None
    try:   # from here on the directory holds this run's checkpoints: a stop says what they keep
        tasks = [(base, fields, items_of(range(a, b))) for a, b in todo]
        n_done = sum(b - a for a, b in done)
        say_stage(f"study {spec.name}: {n_done} samples from checkpoints, {n - n_done} to simulate in {len(todo)} "
                  f"chunks on {jobs} {backend} job(s)")
        bar = _bar(n, f"study {spec.name}", initial=n_done) if (progress_enabled(progress) and todo) else None
        t0 = time.perf_counter()
        write_chunks(chunk_dir, todo, run_tasks(tasks), done, bar)
    except KeyboardInterrupt as err:   # Ctrl-C, or SIGTERM (maglev.cli raises Interrupted for it)
        kept = sum(b - a for a, b in done)
        why = getattr(err, "signal_name", "SIGINT")
        _mark_incomplete(out, f"interrupted ({why}) with {kept} of {n} samples in chunks/")
        raise Interrupted(why, f"{out} keeps {kept} of {n} samples in its checkpoints and is marked {INCOMPLETE}; "
                          f"finish with: {finish}") from None
    except OSError as err:   # a full disk, most often: the chunks written so far are kept
        kept = sum(b - a for a, b in done)
        raise OutputError(err.errno, f"{err}; {out} keeps {kept} of {n} samples in its checkpoints: free space, "
                          f"then finish with: {finish}") from None
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    body = "".join(done[k].read_text() for k in sorted(done))
    try:
        atomic_write_text(out / "samples.csv", with_failure_kinds(spec, base, body))
        say_stage(f"study {spec.name}: wrote {out / 'samples.csv'} ({wall:.1f} s simulating)")
        run = StudyRun(spec=spec, out_dir=out, n_samples=n, computed=sum(b - a for a, b in todo),
                       wall_s=wall, n_jobs=jobs, backend=backend, notes=tuple(notes), partial=partial,
                       spot_checked=n_checked)
        if analyse:
            t1 = time.perf_counter()
            written = write_outputs(run)
            n_fig = len(written.get("figures", ())) if isinstance(written, dict) else 0
            say_stage(f"study {spec.name}: wrote summary.json, README.md and {n_fig} figure(s) "
                      f"({time.perf_counter() - t1:.1f} s)")
    except OSError as err:
        done_csv = (out / "samples.csv").is_file()
        raise OutputError(err.errno, f"{err}; all {n} samples are in the checkpoints of {out}"
                          f"{' and in samples.csv' if done_csv else ''}: free space, then finish the report with: "
                          f"{finish}") from None
    (out / INCOMPLETE).unlink(missing_ok=True)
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


#: The file that marks a study's output directory as interrupted (removed by the run that
#: completes it).
INCOMPLETE = "INCOMPLETE"


def resume_command(spec: StudySpec, out: Path, partial: dict | None) -> str:
    """The command that finishes an interrupted run of ``spec`` into ``out``."""
    import shlex

    what = spec.source or spec.name
    extra = "".join(f" --{k} {v}" for k, v in (partial or {}).items())
    return f"maglev-ftc study {shlex.quote(str(what))}{extra} --out {shlex.quote(str(out))} --resume"


def _mark_incomplete(out: Path, why: str) -> None:
    try:
        atomic_write_text(out / INCOMPLETE, f"This directory holds an unfinished study: {why}.\n"
                          "Any samples.csv or summary.json here are from an earlier run. Finish with --resume.\n")
    except OSError:
        pass   # a full disk: the stop line still says it


