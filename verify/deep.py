"""``maglev-ftc verify --profile deep``: >= 10^5 samples per space, resumable, loky or Dask.

The deep profile runs the same checks as the other profiles (:mod:`verify.claims`); only the
engine behind :meth:`verify.claims.Context.monte_carlo` changes. :class:`DeepEngine` evaluates
the points of a space in chunks through :func:`studies.runner.map_chunks` (joblib loky
workers, or a Dask cluster with ``--scheduler``). Each worker builds its chunk's scenarios from
the cube points itself (a few floats to send, not pickled scenarios), simulates them with the
core's batch kernel on one thread and returns CSV lines, which the parent writes as a
checkpoint with the studies' machinery (:func:`studies.checkpoints.write_checkpoint`,
:func:`~studies.checkpoints.load_checkpoints`: a manifest with a hash of what is evaluated, one file
per finished chunk). After a kill, ``--resume`` keeps every finished chunk of the same run
(same points, same code) and computes only the rest; the results are the same, bit for bit,
as an uninterrupted run's (a trajectory depends only on its own scenario). A chunk holds no
input columns (the points are drawn again on every run and never read back), so only outputs
can be edited: before a stage keeps its checkpoints, :data:`studies.checkpoints.SPOT_CHECK_ROWS` of
their rows are simulated again and must come out identical, or the stage's checkpoints are all
discarded and recomputed, with a note (``DeepEngine.notes``, stderr, ``claims.json``).

Metrics come back as a :class:`MetricTable` (one numpy column per metric, rows read as
mappings) and scenarios as :class:`LazyScenarios` (built on access), so that 10^5 samples
per space fit in memory and the checks read them as they read the quick profile's lists.

Checkpoints live in ``<out>/chunks/<space>-<law>-{mc,rerun}-<hash>/`` (not committed; delete
the directory to reclaim the space): ``mc`` holds the sample, ``rerun`` the slow trajectories
re-run over a longer horizon; the hash is of the points, horizons, metric fields and the code
they depend on, so a stage is found again by what it computes, not by the order it ran in.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import shutil
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from maglev.output import write_json
from maglev.params import Scenario
from studies.runner import ERROR_STATUS, _bar, _evaluate_chunk, error_message, map_chunks, progress_enabled
import studies.runner
from studies.study import (CHECKPOINT_FORMAT, code_key, load_checkpoints, missing_ranges, spot_check, spot_check_rows,
                           write_chunks)
from maglev.simulate import result_fields

from .space import SPACES, Integration, Space

#: Samples per worker task: a checkpoint is written every this many trajectories.
CHUNK = 256


# ---------------------------------------------------------------------------------------------
# Metrics as columns, scenarios on demand
# ---------------------------------------------------------------------------------------------


class MetricTable(Sequence):
    """Flat metric dicts stored column-wise; ``table[i]`` is row i as a read-only mapping with
    Python scalars (a refused scenario's row is ``{"status": "error", "error": msg}``, as
    :func:`maglev.simulate.simulate_batch` gives it)."""

    def __init__(self, columns: dict[str, np.ndarray], errors: dict[int, str]):
        self.columns = columns
        self.errors = errors
        self._n = len(next(iter(columns.values()))) if columns else 0

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(self._n))]
        i = int(i)
        if i < 0:
            i += self._n
        if not 0 <= i < self._n:
            raise IndexError(i)
        if i in self.errors:
            return {"status": "error", "error": self.errors[i]}
        return MetricRow(self, i)


class MetricRow(Mapping):
    __slots__ = ("_t", "_i")

    def __init__(self, table: MetricTable, i: int):
        self._t, self._i = table, i

    def __getitem__(self, key):
        v = self._t.columns[key][self._i]
        return v.item() if isinstance(v, np.generic) else v

    def __iter__(self):
        return iter(self._t.columns)

    def __len__(self) -> int:
        return len(self._t.columns)

    def __repr__(self) -> str:
        return f"MetricRow({dict(self)!r})"


class LazyScenarios(Sequence):
    """``space.scenario(U[i])`` (at horizon ``t_ends[i]`` if given), built when asked for."""

    def __init__(self, space: Space, U: np.ndarray):
        self.space, self.U = space, U

    def __len__(self) -> int:
        return len(self.U)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        return self.space.scenario(self.U[i])


# ---------------------------------------------------------------------------------------------
# The worker task and the CSV round trip
# ---------------------------------------------------------------------------------------------


def _fmt(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)  # shortest text that reads back as the same double
    return str(v)


def _point_scenario(space: Space, u, t_end: float | None) -> Scenario:
    sc = space.scenario(u)
    return sc if t_end is None else sc.with_updates({"solver.t_end": float(t_end)})


def _points_chunk(space_name: str, controller: str, integration: Integration | None, rows: np.ndarray, t_ends,
                  fields: list[str]) -> str:
    """Worker task: simulate the points ``rows`` of a space (integrated as ``integration`` says,
    at horizons ``t_ends`` or the space's own); CSV lines ``error, *fields`` in row order."""
    space = SPACES[space_name].with_controller(controller).with_integration(integration)
    results: list[dict | None] = [None] * len(rows)
    scenarios, slots = [], []
    for k, u in enumerate(rows):
        try:
            scenarios.append(_point_scenario(space, u, None if t_ends is None else t_ends[k]))
            slots.append(k)
        except Exception as err:  # noqa: BLE001 - a point the core refuses is that sample's error
            results[k] = {"status": ERROR_STATUS, "error": error_message(err)}
    for k, res in zip(slots, _evaluate_chunk(scenarios)):
        results[k] = res
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    for res in results:
        if res["status"] == ERROR_STATUS:
            w.writerow([res.get("error", "")] + ["error" if f == "status" else "" for f in fields])
        else:
            w.writerow([""] + [_fmt(res[f]) for f in fields])
    return buf.getvalue()


def _parse_column(texts: list[str]) -> np.ndarray:
    """One CSV column back into numbers (exactly as written), flags or text."""
    probe = next((t for t in texts if t != ""), "")
    if probe in ("true", "false"):
        return np.array([t == "true" for t in texts], dtype=bool)
    try:
        int(probe)
        return np.array([int(t) if t else 0 for t in texts], dtype=np.int64)
    except ValueError:
        pass
    try:
        float(probe)
        return np.array([t if t else "nan" for t in texts], dtype=float)
    except ValueError:
        return np.array(texts, dtype=object)


def read_table(paths: list[Path], fields: list[str]) -> MetricTable:
    """The chunk files (in index order) as one :class:`MetricTable`."""
    rows: list[list[str]] = []
    for p in paths:
        with open(p, newline="") as fh:
            rows.extend(csv.reader(fh))
    errors = {i: r[0] for i, r in enumerate(rows) if r[0] != ""}
    cols = {}
    for j, f in enumerate(fields, start=1):
        texts = [r[j] for r in rows]
        good = [t for i, t in enumerate(texts) if i not in errors]
        col = _parse_column(good) if good else np.array(texts, dtype=object)
        if errors and good:
            full = np.empty(len(rows), dtype=col.dtype)
            keep = np.array([i not in errors for i in range(len(rows))])
            full[keep] = col
            col = full
        cols[f] = col
    return MetricTable(cols, errors)


# ---------------------------------------------------------------------------------------------
# The engine
# ---------------------------------------------------------------------------------------------


def _code_key(space: Space) -> str:
    """What the results depend on besides the points (:func:`studies.checkpoints.code_key`): the
    kernel's sources (plant, law), the core's version and sources, the spaces' definitions and
    the code that turns a simulation into a row (this module, the studies' runner)."""
    sc = space.scenario(space.nominal_u())
    here = Path(__file__).resolve()
    return code_key([(sc.model.plant, sc.controller)],
                    [here.with_name("space.py"), here, Path(studies.runner.__file__).resolve()])


class DeepEngine:
    """Evaluates points of a space through :func:`studies.runner.map_chunks`, checkpointed
    under ``root / "chunks"``. Use as a context manager (it holds the Dask client)."""

    def __init__(self, root: str | Path, resume: bool = False, n_jobs: int | None = None,
                 scheduler: str | None = None, root_seed: int = 0, progress: bool = True, log=None):
        self.root = Path(root)
        #: what was said about the checkpoints (also passed to ``log`` as each is made)
        self.notes: list[str] = []
        self._log = log
        self.resume = resume
        self.n_jobs = n_jobs
        self.scheduler = scheduler
        self.root_seed = root_seed
        self.progress = progress
        self.stages: list[dict[str, Any]] = []
        self._client = None
        self._counts: dict[str, int] = {}

    def __enter__(self) -> "DeepEngine":
        if self.scheduler:
            from dask.distributed import Client

            self._client = Client(self.scheduler)
        return self

    def __exit__(self, *exc) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None

    @property
    def backend(self) -> str:
        return "dask" if self.scheduler else "loky"

    def points(self, space: Space, U: np.ndarray, t_ends: Sequence[float] | None = None,
               stage: str | None = None) -> tuple[LazyScenarios, MetricTable]:
        """Scenarios and metrics of the points ``U`` of ``space`` (horizons ``t_ends``, or the
        space's own). ``stage`` labels the call in :meth:`info` (default: ``mc`` for the first
        call per space, ``rerun-1``, ``rerun-2``, ... after); the checkpoint directory is named by
        a hash of the points, horizons, fields and code, so that ``--resume`` finds it again."""
        U = np.ascontiguousarray(U, dtype=float)
        key = f"{space.name}-{space.controller}"
        if stage is None:
            k = self._counts.get(key, 0)
            stage = "mc" if k == 0 else f"rerun-{k}"
            self._counts[key] = k + 1
        fields = list(result_fields(space.scenario(space.nominal_u()).law))
        code = _code_key(space)
        how = None if space.integration is None else [space.integration.method, space.integration.tolerance_scale]
        h = hashlib.sha256(json.dumps([space.name, space.controller, code, fields] + ([how] if how else [])).encode())
        h.update(U.tobytes())
        if t_ends is not None:
            h.update(np.asarray(t_ends, dtype=float).tobytes())
        # The directory is named by what it holds, so a resumed run finds each stage's chunks
        # whatever order the checks ask for them in (e.g. with another --only).
        name = f"{key}-{'mc' if t_ends is None else 'rerun'}-{h.hexdigest()[:12]}"
        chunk_dir = self.root / "chunks" / "".join(c if c.isalnum() or c in "-_." else "_" for c in name)
        manifest = {"format": CHECKPOINT_FORMAT, "spec_hash": h.hexdigest()[:32], "n_samples": len(U),
                    "root_seed": self.root_seed, "columns": ["error"] + fields, "code_key": code}
        if self.resume:
            found: list[str] = []
            done = load_checkpoints(chunk_dir, manifest, notes=found)
            checked = spot_check_rows(done, manifest["spec_hash"])
            if checked:
                why = self._spot_check(space, U, t_ends, fields, done, checked)
                if why is not None:
                    found.append(f"the checkpoints in {chunk_dir} fail their spot check ({why}; {len(checked)} "
                                 "row(s) simulated again): they are not this code's or were edited; all are "
                                 "recomputed")
                    done = {}
                    shutil.rmtree(chunk_dir)
            for text in found:
                self._say(f"{key} {stage}: {text}")
        else:
            done = {}
            if chunk_dir.exists():
                shutil.rmtree(chunk_dir)
        chunk_dir.mkdir(parents=True, exist_ok=True)
        write_json(chunk_dir / "manifest.json", manifest)
        todo = missing_ranges(len(U), done, CHUNK)
        tasks = [(space.name, space.controller, space.integration, U[a:b],
                  None if t_ends is None else list(t_ends[a:b]), fields) for a, b in todo]
        kept = sum(b - a for a, b in done)
        bar = _bar(len(U), f"{key} {stage}", initial=kept) if (self.progress and progress_enabled() and todo) else None
        t0 = time.perf_counter()
        try:
            write_chunks(chunk_dir, todo, self._map(tasks), done, bar)
        finally:
            if bar is not None:
                bar.close()
        wall = time.perf_counter() - t0
        table = read_table([done[r] for r in sorted(done)], fields)
        self.stages.append({"space": space.name, "controller": space.controller, "stage": stage,
                            "integration": "the scenarios' own solver settings" if space.integration is None else space.integration.describe(),
                            "points": len(U), "computed": len(U) - kept, "from_checkpoints": kept,
                            "wall_s": round(wall, 2), "backend": self.backend})
        return LazyScenarios(space, U) if t_ends is None else _AtHorizons(space, U, t_ends), table

    def _say(self, text: str) -> None:
        self.notes.append(text)
        if self._log is not None:
            self._log(text)

    def _spot_check(self, space: Space, U: np.ndarray, t_ends, fields: list[str], done, checked: list[int]):
        """None if the rows ``checked`` of the checkpoints ``done``, simulated again, come out
        identical (every column as written); otherwise which differs, in words."""
        jobs = 1 if self.n_jobs == 1 else 2  # a handful of rows: two tasks at most
        parts = [checked[k::jobs] for k in range(min(jobs, len(checked)))]
        tasks = [(space.name, space.controller, space.integration, U[part],
                  None if t_ends is None else [t_ends[i] for i in part], fields) for part in parts]
        got = dict(self._map(tasks))
        order = [i for part in parts for i in part]
        return spot_check(done, order, "".join(got[k] for k in range(len(parts))))

    def _map(self, tasks):
        if self.scheduler:
            import joblib

            with joblib.parallel_config(backend="dask"):
                yield from map_chunks(_points_chunk, tasks, n_jobs=self.n_jobs, backend="dask")
        else:
            yield from map_chunks(_points_chunk, tasks, n_jobs=self.n_jobs, backend="loky")

    def info(self) -> dict[str, Any]:
        """What the engine did, for the report: per stage points, how many were computed now and
        how many came from checkpoints, and the wall time."""
        return {"engine": f"verify.deep.DeepEngine over studies.runner.map_chunks ({self.backend})",
                "chunk_size": CHUNK, "checkpoints": str(self.root / "chunks"), "resume": self.resume,
                "stages": self.stages, "computed": sum(s["computed"] for s in self.stages),
                "from_checkpoints": sum(s["from_checkpoints"] for s in self.stages), "notes": list(self.notes)}


class _AtHorizons(LazyScenarios):
    def __init__(self, space: Space, U: np.ndarray, t_ends: Sequence[float]):
        super().__init__(space, U)
        self.t_ends = list(t_ends)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        return _point_scenario(self.space, self.U[i], self.t_ends[i])


def load_average() -> list[float] | None:
    """The 1-, 5- and 15-minute load averages (the machine is shared: a wall time means little
    without them)."""
    import os

    try:
        return [round(x, 2) for x in os.getloadavg()]
    except (AttributeError, OSError):
        return None


__all__ = ["DeepEngine", "MetricTable", "LazyScenarios", "read_table", "load_average", "CHUNK"]
