"""Evaluate many scenarios in parallel: joblib (loky by default, Dask on a cluster) over chunks of
scenarios, each chunk run by the core's :func:`maglev.simulate.simulate_batch`.

Every chunk is simulated with ``n_threads=1`` inside a worker process, so parallelism comes
from the workers and never from the core's threads fighting over the same cores. A
trajectory's result depends only on its own scenario (the kernels share no state between
trajectories, each scenario carries its own ``seed``, and the error-controlled integrator
chooses its steps from that trajectory alone), so the results are the same bit for bit
whatever the number of jobs and the chunk size.

``simulate_batch`` packs each scenario on its own and records one the core refuses (for example
an RK4 step too large for stability) as ``{"status": "error", "error": "<one line>"}``; the
other samples run on. Should the batch itself raise, the chunk is re-run one scenario at a time
so that only the culprit is recorded as an error.
"""

from __future__ import annotations

import math
import os
import signal
import sys
import threading
import time
from typing import Any, Callable, Iterator, Sequence

from maglev import progress
from maglev.errors import ParameterError, UsageError
from maglev.simulate import ERROR_STATUS, STATUS_NAMES

#: The core module itself (``maglev.simulate`` the package attribute is the function): a chunk calls
#: its ``simulate_batch`` through it, at call time, so that a substitute set on the module (a
#: test's failing batch) is the one a worker runs.
_CORE = sys.modules["maglev.simulate"]

__all__ = ["evaluate", "evaluate_chunks", "default_chunk_size", "resolve_n_jobs", "n_jobs_note", "progress_enabled",
           "map_chunks", "error_message", "connect_dask", "DASK_CONNECT_TIMEOUT_S",
           "ERROR_STATUS", "STATUS_NAMES"]

# Chunks big enough that the per-task overhead (pickling scenarios, a round trip to the worker)
# is small against the simulation, small enough that checkpoints are frequent and the last
# chunks do not leave a core idle for long.
_MAX_CHUNK = 256
_CHUNKS_PER_JOB = 4


def resolve_n_jobs(n_jobs: int | None, cap: bool = True) -> int:
    """Worker processes for ``n_jobs``: ``None`` or 0 means all usable cores, a negative value
    joblib's convention (-1: all, -2: all but one). ``cap``: never more than the usable cores
    (the work is CPU-bound: more local workers only compete for the same cores, and each holds a
    copy of the compiled kernels); off for a cluster, whose size is the scheduler's business."""
    import joblib

    cores = joblib.cpu_count()
    if n_jobs is None or n_jobs == 0:
        return cores
    if n_jobs < 0:
        return max(1, cores + 1 + n_jobs)
    return min(int(n_jobs), cores) if cap else int(n_jobs)


def n_jobs_note(n_jobs: int | None) -> str | None:
    """What :func:`resolve_n_jobs` did to an explicit request, in words; None if nothing."""
    import joblib

    if n_jobs is None or n_jobs <= 0 or n_jobs <= resolve_n_jobs(n_jobs):
        return None
    return (f"--n-jobs {n_jobs} capped at {resolve_n_jobs(n_jobs)}: the cores this process may use "
            f"({joblib.cpu_count()}); more workers would only compete for them")


#: How long a Dask client waits for the scheduler before the study is refused [s].
DASK_CONNECT_TIMEOUT_S = 10.0


def connect_dask(address: str):
    """A ``distributed.Client`` connected to ``address``, or a UsageError naming the address if
    no scheduler answers within :data:`DASK_CONNECT_TIMEOUT_S` (or the address is malformed)."""
    try:
        from dask.distributed import Client
    except ImportError:
        raise UsageError("--backend dask: needs dask.distributed (pip install 'maglev-ftc[cluster]')") from None
    try:
        return Client(address, timeout=DASK_CONNECT_TIMEOUT_S)
    except Exception as err:  # noqa: BLE001 - OSError/TimeoutError/ValueError: no usable scheduler there
        why = " ".join(str(err).split())[:160] or type(err).__name__
        raise UsageError(f"--scheduler: no Dask scheduler answered at {address!r} within "
                         f"{DASK_CONNECT_TIMEOUT_S:g} s ({why})") from None


#: A loky worker polls its parent this often [s], and exits once the parent is gone.
PARENT_POLL_S = 0.5
#: The exit code of a worker whose parent is gone.
PARENT_GONE_EXIT = 70
_watching = False


def _watch_parent(parent: int) -> None:
    """In a worker process: exit as soon as ``parent`` (the process that submitted the work) is
    gone. loky keeps idle workers for 300 s and does not notice a parent killed with SIGKILL;
    they would hold its pipes open and its memory for that long. The check runs in a daemon
    thread, which can run while the worker is in the compiled kernel (it releases the GIL)."""
    global _watching
    if _watching or os.getpid() == parent:
        return
    _watching = True

    def watch():
        while True:
            if os.getppid() != parent:
                os._exit(PARENT_GONE_EXIT)
            time.sleep(PARENT_POLL_S)

    threading.Thread(target=watch, name="maglev-ftc-parent-watch", daemon=True).start()


def _deaf_to_sigint(fork_exec: Callable) -> Callable:
    """loky's process launcher, wrapped so that every worker starts with SIGINT blocked.

    Ctrl-C reaches the whole process group. A worker still importing its modules when it comes
    printed a KeyboardInterrupt traceback of fifty lines before :func:`_in_worker` could make it
    deaf. A blocked signal mask is inherited through fork and kept through exec, and Python never
    unblocks SIGINT, so a worker started this way cannot receive it at all. The parent blocks it
    only for the fork itself (on the thread that forks, the main one or loky's manager): a Ctrl-C
    in that window is held pending and delivered to the parent when the mask is restored, not lost.
    The parent, which handles SIGINT, ends the pool."""
    if getattr(fork_exec, "_maglev_deaf", False):
        return fork_exec

    def launch(*args, **kwargs):
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            return fork_exec(*args, **kwargs)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)

    launch._maglev_deaf = True
    return launch


def _deafen_loky() -> None:
    """Install :func:`_deaf_to_sigint` on loky's launcher (idempotent). loky's POSIX Popen
    imports ``fork_exec`` from its module at each launch, so the module attribute is what it calls;
    with another loky layout nothing is patched and the workers keep the guard of _in_worker."""
    try:
        from joblib.externals.loky.backend import fork_exec as fe
    except ImportError:  # pragma: no cover - a loky without the module (not the pinned one)
        return
    if hasattr(fe, "fork_exec"):
        fe.fork_exec = _deaf_to_sigint(fe.fork_exec)


def _in_worker(func: Callable, parent: int, *args):
    """A task as a loky worker runs it: watching its parent first, and deaf to SIGINT (the
    workers start with it blocked, :func:`_deaf_to_sigint`; ignoring it too keeps them deaf under a
    launcher that was not wrapped): Ctrl-C reaches the whole process group, and the parent, which
    handles it, ends the pool."""
    _watch_parent(parent)
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    return func(*args)


def default_chunk_size(n: int, n_jobs: int) -> int:
    return max(1, min(_MAX_CHUNK, math.ceil(n / max(1, n_jobs * _CHUNKS_PER_JOB))))


def progress_enabled(requested: bool = True) -> bool:
    """Whether to show progress at all: asked for, and not silenced by -q. What is shown (a bar
    on a terminal, a line every 10 s into a pipe or a file) is :func:`maglev.progress.bar`'s
    choice."""
    return bool(requested) and not progress.quiet()


def _evaluate_chunk(scenarios: Sequence) -> list[dict[str, Any]]:
    """Worker task: one flat metric dict per scenario, in input order (the core's
    :func:`~maglev.simulate.simulate_batch` on one thread)."""
    scenarios = list(scenarios)
    try:
        return _CORE.simulate_batch(scenarios, n_threads=1)
    except Exception:  # noqa: BLE001 - isolate the culprit by running one at a time
        pass
    out = []
    for sc in scenarios:
        try:
            out.extend(_CORE.simulate_batch([sc], n_threads=1))
        except Exception as err:  # noqa: BLE001 - a sample that raises is data, not a crash
            out.append({"status": ERROR_STATUS, "error": error_message(err)})
    return out


def error_message(err: BaseException) -> str:
    """One line for a sample's ``error`` column, in the core's form: a
    :class:`~maglev.errors.ParameterError` as ``name: what is wrong`` (as ``simulate_batch``
    records a refused scenario), anything else prefixed with its type."""
    text = str(err) if isinstance(err, ParameterError) else f"{type(err).__name__}: {err}"
    return " ".join(text.split())


def check_cwd_for_workers(jobs: int, backend: str | None = None) -> None:
    """loky starts its worker processes in the current directory (``os.getcwd()``), so with a
    deleted one a pool fails with a bare ``FileNotFoundError``: refuse first, in one line."""
    if backend not in (None, "loky") or jobs <= 1:
        return
    try:
        os.getcwd()
    except OSError:
        raise UsageError("--n-jobs: worker processes start in the current directory, and it is gone: cd into an "
                         "existing directory, or run with --n-jobs 1") from None


def map_chunks(func: Callable, tasks: Sequence[tuple], n_jobs: int | None = None,
               backend: str | None = None) -> Iterator[tuple[int, Any]]:
    """Run ``func(*task)`` for every task; yield ``(task index, result)`` in task order.

    loky (default): a pool of ``n_jobs`` worker processes; with one job the tasks run in this
    process instead (no worker start-up, the same results). dask: the caller has entered
    ``joblib.parallel_config(backend="dask")`` with a ``distributed.Client`` connected.
    """
    jobs = resolve_n_jobs(n_jobs)
    if not tasks:
        return
    if backend in (None, "loky") and jobs == 1:
        for k, task in enumerate(tasks):
            yield k, func(*task)
        return
    import joblib

    if backend in (None, "loky"):
        check_cwd_for_workers(min(jobs, len(tasks)), backend)
        _deafen_loky()
        par = joblib.Parallel(n_jobs=min(jobs, len(tasks)), backend="loky", return_as="generator")
        parent = os.getpid()
        yield from enumerate(par(joblib.delayed(_in_worker)(func, parent, *task) for task in tasks))
    elif backend == "dask":
        par = joblib.Parallel(n_jobs=-1 if n_jobs is None else resolve_n_jobs(n_jobs, cap=False),
                              return_as="generator")
        yield from enumerate(par(joblib.delayed(func)(*task) for task in tasks))
    else:
        raise ValueError(f"backend must be loky|dask, got {backend!r}")


def evaluate_chunks(chunks: Sequence[Sequence], n_jobs: int | None = None,
                    backend: str | None = None) -> Iterator[tuple[int, list[dict[str, Any]]]]:
    """Evaluate chunks of scenarios; yield ``(chunk index, results)`` in chunk order."""
    yield from map_chunks(_evaluate_chunk, [(list(c),) for c in chunks], n_jobs=n_jobs, backend=backend)


def evaluate(scenarios: list, n_jobs: int | None = None, chunk_size: int | None = None,
             progress: bool = False) -> list[dict[str, Any]]:
    """Simulate ``scenarios`` in joblib loky workers; one flat dict per scenario, in input order.

    Each dict is the core's (:func:`maglev.simulate.simulate_batch`): ``status`` (one of
    :data:`maglev.simulate.STATUS_NAMES`, or ``error`` with an ``error`` message when the core
    refused the scenario or it raised), every metric of
    :func:`maglev.simulate.metric_names` for the scenario's law (counts as int, flags as bool,
    undefined values as ``float('nan')``), and ``assumption1_held``, ``max_abs_xdd``,
    ``method``, ``rtol``.

    ``n_jobs``: workers (None: all cores). ``chunk_size``: scenarios per task (None: about four
    tasks per worker, at most 256). ``progress``: a tqdm bar with rate and ETA, shown only on a
    terminal and not in CI.
    """
    scenarios = list(scenarios)
    n = len(scenarios)
    if n == 0:
        return []
    jobs = resolve_n_jobs(n_jobs)
    if chunk_size is not None and (isinstance(chunk_size, bool) or int(chunk_size) < 1):
        raise ValueError(f"chunk_size must be a positive integer, got {chunk_size!r}")
    size = int(chunk_size) if chunk_size is not None else default_chunk_size(n, jobs)
    chunks = [scenarios[a:a + size] for a in range(0, n, size)]
    bar = _bar(n, "simulate", leave=False) if progress_enabled(progress) else None
    out: list[dict[str, Any]] = []
    try:
        for _, res in evaluate_chunks(chunks, n_jobs=jobs):
            out.extend(res)
            if bar is not None:
                bar.update(len(res))
    finally:
        if bar is not None:
            bar.close()
    return out


def _bar(total: int, desc: str, initial: int = 0, leave: bool = True):
    """Progress over ``total`` simulations (:func:`maglev.progress.bar`); a study's own bar
    (``leave``) has a heartbeat, a batch's inside another command does not."""
    return progress.bar(total, desc, unit="sim", leave=leave, initial=initial, heartbeat=leave)
