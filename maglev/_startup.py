"""Ctrl-C or SIGTERM while the command line tool is still starting: one line, not a traceback.

``maglev-ftc`` spends most of its first second importing (numpy, numba, the registry) before
:func:`maglev.cli.main` can install the handlers that turn a signal into a clean stop
(``maglev.cli._Terminate``). A signal in that second was Python's own: a KeyboardInterrupt
traceback for SIGINT. :func:`guard` runs first thing in ``maglev/__init__.py`` and, only in a
process started as the command (the console script ``maglev-ftc`` or ``python -m maglev.cli``:
a library user's handlers are never touched), makes SIGINT and SIGTERM end the process at once
with one line and exit 130 or 143. Nothing has been written at that point, so nothing needs
cleaning up. A signal that is ignored (SIGINT in a background job) stays ignored.
:func:`take_over` hands the original handlers to ``main``, which replaces the guard with its
own in one step each (no moment without a handler).

What is left: the interpreter's own start (about 20 ms, before any of this package runs).
"""

from __future__ import annotations

import os
import signal
import sys

__all__ = ["guard", "take_over", "started_as_cli"]

#: the handlers the guard replaced, by signal number, while it is installed
_ORIGINAL: dict[int, object] = {}


def started_as_cli(argv: list[str] | None = None) -> bool:
    """Whether this process was started as the command: ``maglev-ftc ...`` or
    ``python -m maglev.cli ...`` (from the interpreter's own command line, ``sys.orig_argv``)."""
    argv = list(getattr(sys, "orig_argv", sys.argv) if argv is None else argv)
    if any(os.path.basename(a) == "maglev-ftc" for a in argv[:2]):
        return True
    return any(a == "-m" and argv[k + 1:k + 2] == ["maglev.cli"] for k, a in enumerate(argv))


def _stop(signum, frame):  # noqa: ARG001 - the signal handler's signature
    name = signal.Signals(signum).name
    os.write(2, f"maglev-ftc: interrupted ({name}) while starting; nothing was written\n".encode())
    os._exit(128 + signum)


def guard() -> None:
    """Install the start-up handlers (idempotent; only in a process started as the command)."""
    if _ORIGINAL or not started_as_cli():
        return
    for sig in (signal.SIGINT, signal.SIGTERM):
        old = signal.getsignal(sig)
        if old is signal.SIG_IGN or old is None:   # ignored (a background job's SIGINT), or not Python's
            continue
        _ORIGINAL[sig] = signal.signal(sig, _stop)


def take_over() -> dict[int, object]:
    """The handlers the guard replaced (none if it is not installed), and the guard is off: the
    caller installs its own at once (the guard's stay in place until it does)."""
    out = dict(_ORIGINAL)
    _ORIGINAL.clear()
    return out
