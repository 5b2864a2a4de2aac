"""Run a study spec: design -> chunks through the core's batch simulation -> checkpoints -> samples.csv.

Each chunk is a contiguous range of sample indices. A worker builds the chunk's scenarios
(base + the sample's dimension values + its own seed from ``SeedSequence(root).spawn(N)``; a
combination the core refuses becomes that sample's error), simulates them with
:func:`maglev.simulate_batch` on one thread and returns finished CSV lines; the parent
writes each chunk atomically to ``<out>/chunks/`` as it arrives. ``resume=True`` keeps the
chunks that match the spec (hash), sample count and root seed and computes only the missing
indices; ``samples.csv`` is assembled from the chunks in index order, so an interrupted and
resumed study writes the same file, byte for byte, as an uninterrupted one.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

from maglev.params import ParameterError, Scenario

from .runner import (ERROR_STATUS, _bar, _evaluate_chunk, default_chunk_size, error_message, map_chunks,
                     progress_enabled, resolve_n_jobs)
from .spec import StudySpec, design, sample_seeds, updates_for

__all__ = ["StudyError", "StudyRun", "run_study", "columns_of", "read_samples", "default_out_dir",
           "load_checkpoints", "missing_ranges", "write_checkpoint"]

_CHUNK_RE = re.compile(r"^chunk-(\d{8})-(\d{8})\.csv$")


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


def _manifest(spec: StudySpec, n: int) -> dict[str, Any]:
    return {"spec_hash": spec.hash(), "n_samples": n, "root_seed": spec.sampler.seed,
            "columns": columns_of(spec)}


def _existing_chunks(chunk_dir: Path) -> dict[tuple[int, int], Path]:
    out = {}
    if chunk_dir.is_dir():
        for p in chunk_dir.iterdir():
            m = _CHUNK_RE.match(p.name)
            if m:
                out[(int(m.group(1)), int(m.group(2)))] = p
    return out


def _load_resumable(chunk_dir: Path, manifest: dict[str, Any]) -> dict[tuple[int, int], Path]:
    """Checkpointed chunks that belong to this exact study; refuse another study's."""
    mpath = chunk_dir / "manifest.json"
    if not mpath.exists():
        return {}
    old = json.loads(mpath.read_text())
    for key in ("root_seed", "n_samples", "spec_hash", "columns"):
        if old.get(key) != manifest[key]:
            raise StudyError("--resume", f"the checkpoints in {chunk_dir} were made with a different "
                             f"{key.replace('_', ' ')} ({old.get(key)!r}, now {manifest[key]!r}); "
                             "run without --resume to start over")
    good = {}
    for (a, b), p in _existing_chunks(chunk_dir).items():
        # a chunk is written atomically, so it is complete; check its row count all the same
        if 0 <= a < b <= manifest["n_samples"] and p.read_text().count("\n") == b - a:
            good[(a, b)] = p
    # overlapping ranges (from runs with different chunk sizes) keep the first of each
    kept, covered = {}, set()
    for (a, b) in sorted(good):
        if not covered.intersection(range(a, b)):
            kept[(a, b)] = good[(a, b)]
            covered.update(range(a, b))
    return kept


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


# -- the checkpoint machinery, public for other resumable runs (verify --profile deep) ------------
#
# A checkpoint directory holds manifest.json (what the run is: a hash of its definition, the
# number of samples, the root seed, the columns) and one CSV file per finished chunk of sample
# indices [a, b), with b - a lines and no header, written atomically.


def write_checkpoint(chunk_dir: Path, a: int, b: int, text: str) -> Path:
    """Write the finished chunk [a, b) (``text``: its b - a CSV lines) atomically; its path."""
    from maglev.output import atomic_write_text

    path = Path(chunk_dir) / f"chunk-{a:08d}-{b:08d}.csv"
    atomic_write_text(path, text)
    return path


def load_checkpoints(chunk_dir: Path, manifest: dict[str, Any]) -> dict[tuple[int, int], Path]:
    """The chunks in ``chunk_dir`` that belong to the run ``manifest`` describes (keys
    ``spec_hash``, ``n_samples``, ``root_seed``, ``columns``), as {(a, b): path}; a
    :class:`StudyError` if the directory holds another run's checkpoints."""
    return _load_resumable(Path(chunk_dir), manifest)


def missing_ranges(n: int, done: dict[tuple[int, int], Path], size: int) -> list[tuple[int, int]]:
    """The index ranges of at most ``size`` samples that no chunk in ``done`` covers."""
    return _missing_ranges(n, done, size)


def run_study(spec: StudySpec, out_dir: str | Path | None = None, n_jobs: int | None = None,
              resume: bool = False, backend: str = "loky", scheduler: str | None = None,
              chunk_size: int | None = None, progress: bool = True, analyse: bool = True,
              partial: dict | None = None) -> StudyRun:
    """Run ``spec`` into ``out_dir`` (default :func:`default_out_dir`): samples.csv and, with
    ``analyse``, summary.json, the figures and README.md (see :mod:`studies.report`).
    ``partial``: what the command line changed from the spec's own design (the reports say
    they are partial and list it; a partial run never replaces a complete summary.json)."""
    if backend not in ("loky", "dask"):
        raise StudyError("--backend", f"must be loky|dask, got {backend!r}")
    if backend == "dask" and not scheduler:
        raise StudyError("--scheduler", "the dask backend needs a scheduler address (e.g. tcp://host:8786)")
    if chunk_size is not None and (isinstance(chunk_size, bool) or chunk_size < 1):
        raise StudyError("chunk_size", f"must be a positive integer, got {chunk_size!r}")
    from maglev.output import refuse_partial_over_complete

    out = Path(out_dir) if out_dir is not None else default_out_dir(spec, partial)
    refuse_partial_over_complete(out, "summary.json", partial is not None)
    chunk_dir = out / "chunks"
    rows, blocks = design(spec)
    n = len(rows)
    seeds = sample_seeds(spec.sampler.seed, n)
    manifest = _manifest(spec, n)
    from maglev.output import atomic_write_text, write_json

    if resume:
        done = _load_resumable(chunk_dir, manifest)
    else:
        done = {}
        if chunk_dir.exists():
            shutil.rmtree(chunk_dir)
    chunk_dir.mkdir(parents=True, exist_ok=True)
    write_json(chunk_dir / "manifest.json", manifest)

    jobs = resolve_n_jobs(n_jobs)
    size = chunk_size or default_chunk_size(n, jobs)
    todo = _missing_ranges(n, done, size)
    base = spec.base_scenario()
    fields = (spec.dimension_names, spec.metrics, bool(spec.sobol_metrics))
    tasks = []
    for a, b in todo:
        items = [(i, blocks[i], updates_for(spec, rows[i], seeds[i]), seeds[i]) for i in range(a, b)]
        # the row values shown in the CSV are the dimension values, not the tied copies
        tasks.append((base, fields, items))
    n_done = sum(b - a for a, b in done)
    bar = _bar(n, spec.name, initial=n_done) if (progress_enabled(progress) and todo) else None
    t0 = time.perf_counter()
    client = None
    try:
        if backend == "dask":
            import joblib
            from dask.distributed import Client

            client = Client(scheduler)
            ctx = joblib.parallel_config(backend="dask")
        else:
            import contextlib

            ctx = contextlib.nullcontext()
        with ctx:
            for k, text in map_chunks(_run_chunk, tasks, n_jobs=jobs if backend == "loky" else n_jobs,
                                      backend=backend):
                a, b = todo[k]
                done[(a, b)] = write_checkpoint(chunk_dir, a, b, text)
                if bar is not None:
                    bar.update(b - a)
    finally:
        if bar is not None:
            bar.close()
        if client is not None:
            client.close()
    wall = time.perf_counter() - t0
    header = _csv_lines([columns_of(spec)])
    body = "".join(done[k].read_text() for k in sorted(done))
    atomic_write_text(out / "samples.csv", header + body)
    run = StudyRun(spec=spec, out_dir=out, n_samples=n, computed=sum(b - a for a, b in todo),
                   wall_s=wall, n_jobs=jobs, backend=backend, partial=partial)
    if analyse:
        from .report import write_outputs

        write_outputs(run)
    return run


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
    if key in ("status", "error", "block"):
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
