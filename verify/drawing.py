"""Figures drawn beside the checks: one worker process draws while the parent goes on.

A figure (a counterexample's, a failure region's) is a file, and no verdict reads it back. In a
quick ``verify`` drawing them took about 14 s of the parent's 73 (py-spy, idle machine), in
stretches when the parent ran one thread (oracle confirmations, serial re-runs) and a core stood
idle. :class:`Drawer` hands each figure to one loky worker process instead and collects them
before the report is written: the same function with the same arguments draws the same bytes
in either process, so the committed figures do not change.

The worker is the study runner's kind (:func:`studies.runner._in_worker`): it starts with
SIGINT blocked and exits when its parent is gone, so Ctrl-C is the parent's alone and a killed
parent leaves nothing behind. What a drawing raises is raised again by :meth:`Drawer.finish`
(a full disk is the same one-line :class:`maglev.errors.OutputError`); a worker that dies (the
kernel's signal, the OOM killer) has its figures drawn again in the parent, not lost.

``MAGLEV_VERIFY_ONE_PROCESS=1``, or a single usable core, draws in the parent as before (and
runs every claim there: :data:`verify.claims.AHEAD` uses a second instance of this class).
"""

from __future__ import annotations

import os
from typing import Any, Callable

#: Set to 1 to draw every figure, and run every claim, in the parent process.
INLINE_ENV = "MAGLEV_VERIFY_ONE_PROCESS"


def _background_wanted() -> bool:
    if os.environ.get(INLINE_ENV, "") not in ("", "0"):
        return False
    try:
        return len(os.sched_getaffinity(0)) > 1
    except AttributeError:  # pragma: no cover - not Linux
        return (os.cpu_count() or 1) > 1


class Drawer:
    """Draw figures in one background worker process (or inline, see the module doc).

    ``draw(fn, *args)`` queues ``fn(*args)``; :meth:`finish` waits for every queued figure and
    raises the first error; :meth:`close` (also the context manager's exit) ends the worker,
    at once when the block is left by an exception."""

    def __init__(self, background: bool | None = None):
        self.background = _background_wanted() if background is None else background
        self._pool = None
        self._queued: list[tuple[Any, Callable, tuple]] = []

    def _executor(self):
        if self._pool is None:
            from joblib.externals.loky import ProcessPoolExecutor

            from studies.runner import _deafen_loky

            _deafen_loky()
            self._pool = ProcessPoolExecutor(max_workers=1)
        return self._pool

    def draw(self, fn: Callable, *args) -> None:
        if not self.background:
            fn(*args)
            return
        self._queued.append(self.submit(fn, *args))

    def submit(self, fn: Callable, *args) -> tuple[Any, Callable, tuple]:
        """Start ``fn(*args)`` in the worker (in the background only); :meth:`result` of the
        handle returned gives its value. What :meth:`finish` waits for is only what ``draw`` queued."""
        from studies.runner import _in_worker

        return self._executor().submit(_in_worker, fn, os.getpid(), *args), fn, args

    @staticmethod
    def result(handle: tuple[Any, Callable, tuple]) -> Any:
        """The value of a :meth:`submit`: computed in this process instead when the worker died."""
        from joblib.externals.loky.process_executor import BrokenProcessPool

        fut, fn, args = handle
        try:
            return fut.result()
        except BrokenProcessPool:
            return fn(*args)

    def finish(self) -> None:
        """Wait for every queued figure; draw again here any the worker could not (it died)."""
        queued, self._queued = self._queued, []
        first: BaseException | None = None
        for handle in queued:
            try:
                self.result(handle)  # a worker gone: the figure is drawn here instead
            except Exception as err:  # noqa: BLE001 - raised below, after the others finished
                if first is None:
                    first = err
        if first is not None:
            raise first.with_traceback(None)

    def close(self, abandon: bool = False) -> None:
        """End the worker: after its figures (``abandon`` False), or at once, the figures not
        yet drawn given up (an interrupted run)."""
        pool, self._pool = self._pool, None
        queued, self._queued = self._queued, []
        if pool is None:
            return
        if abandon:
            # loky's own kill_workers races its manager thread (a KeyError traceback on stderr, or
            # a worker left for the exit to wait on): the pending figures are cancelled, the worker
            # killed, and the pool then shut down as a broken one
            for fut, _, _ in queued:
                fut.cancel()
            for proc in list(getattr(pool, "_processes", {}).values()):
                proc.terminate()
        pool.shutdown(wait=True)

    def __enter__(self) -> "Drawer":
        return self

    def __exit__(self, kind, err, tb) -> None:
        self.close(abandon=kind is not None)
