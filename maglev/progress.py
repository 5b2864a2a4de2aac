"""What a long command says while it runs, on stderr (stdout is only the results).

The long commands (``verify``, ``reproduce``, ``study``, ``bench``) show:

* on a terminal, tqdm bars with rate and ETA;
* into a pipe or a file, in CI (environment variable ``CI`` set, as every CI service does) or
  with ``--json``, a progress line at most every :data:`LINE_INTERVAL_S` seconds over the whole
  process (``study liftoff: 120/444 sim (27 %), 0:42 elapsed, about 1:53 remaining``), and
  one closing line if any was printed; a run shorter than that prints none. An inner bar
  (``leave=False``: the simulations of one claim) speaks too, within the same budget of one
  line per interval, and without a closing line. A command's outer bar (``heartbeat``) also
  speaks when nothing else did for an interval, its count unchanged (a claim's search, a
  classification, a compile): a line every interval while the command works, never a silence
  of minutes;
* with ``-v``, also one line per stage (:func:`say`);
* with ``-q``, nothing at all: the output is only the results and the errors.

The state is process-wide and set once by the command line host (:func:`configure`); library
calls that never configure it get the same defaults. tqdm is imported only when a bar is
actually drawn. Time is read from :data:`_clock` (a test replaces it by a fake clock).
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time
from typing import Any, Callable

__all__ = ["configure", "enabled", "quiet", "lines_enabled", "verbose", "notice", "say", "bar", "add_arguments", "NullBar", "LineBar",
           "LINE_INTERVAL_S", "HEARTBEAT_POLL_S"]

#: Off a terminal, the least time between two progress lines of the process [s].
LINE_INTERVAL_S = 10.0
#: Where the time comes from (monotonic seconds); replaced by a fake clock in the tests.
_clock = time.monotonic
#: How often an outer bar's heartbeat looks whether a line is due [s, real time].
HEARTBEAT_POLL_S = 1.0
#: When the last progress line of this process was printed (None: not yet).
_LAST_LINE: dict[str, float | None] = {"t": None}
#: Held while a line is due-checked and printed (a heartbeat prints from its own thread).
_PRINT_LOCK = threading.Lock()

_STATE = {"quiet": False, "verbose": False, "bars": True}


def configure(quiet: bool = False, verbose: bool = False, bars: bool = True) -> None:
    """Set the verbosity of this process: ``quiet`` (no bars, no step lines), ``verbose`` (a
    line per step on stderr), ``bars`` False (no bars, e.g. with ``--json``; step lines still
    follow ``verbose``)."""
    _STATE["quiet"] = bool(quiet)
    _STATE["verbose"] = bool(verbose) and not quiet
    _STATE["bars"] = bool(bars)


def _stderr():
    """Where bars and step lines go (looked up at each call: a test, or a caller that redirects
    stderr, is followed)."""
    return sys.stderr


def _is_tty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


def enabled(stream=None) -> bool:
    """Whether a progress bar may be drawn on ``stream`` (default stderr): not quiet, bars not
    turned off, not in CI, and ``stream`` is a terminal."""
    if _STATE["quiet"] or not _STATE["bars"] or os.environ.get("CI"):
        return False
    return _is_tty(_stderr() if stream is None else stream)


def quiet() -> bool:
    """Whether ``-q`` silenced all progress."""
    return _STATE["quiet"]


def lines_enabled(stream=None) -> bool:
    """Whether progress lines are printed instead of a bar: not quiet, and no bar may be drawn."""
    return not _STATE["quiet"] and not enabled(stream)


def verbose() -> bool:
    """Whether ``-v`` asked for a line per step."""
    return _STATE["verbose"]


def notice(message: str) -> None:
    """One line on stderr that a person waiting should see (a first-use compile), unless
    ``-q``; on a terminal, in a pipe and in CI alike."""
    if not _STATE["quiet"]:
        print(message, file=_stderr(), flush=True)


def say(message: str) -> None:
    """One line on stderr about the stage begun or ended, only with ``-v``."""
    if _STATE["verbose"]:
        print(message, file=_stderr(), flush=True)


class NullBar:
    """What :func:`bar` returns where no bar is shown: the same methods, doing nothing."""

    n = 0

    def update(self, n: int = 1) -> None:
        self.n += n

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        pass

    def set_description_str(self, s: str = "", refresh: bool = True) -> None:
        pass

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _duration(seconds: float) -> str:
    """``0:42``, ``12:05``, ``1:02:03``."""
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    m, sec = divmod(rest, 60)
    return f"{h}:{m:02d}:{sec:02d}" if h else f"{m}:{sec:02d}"


class LineBar:
    """A bar for a pipe or a file: the same methods as tqdm's that the commands use; a line
    ``desc: done/total unit (pct), elapsed, about remaining`` on stderr when work was done and
    :data:`LINE_INTERVAL_S` have passed since the process's last line, and a closing line if
    this bar printed any. The estimate is the elapsed time per unit done in this run (``initial``
    units, e.g. checkpoints, came for free) times the units left, or ``estimate(elapsed)``
    (seconds left, None for no estimate) when given: units of unequal cost (the claims).

    ``heartbeat``: a daemon thread also prints the line when :data:`LINE_INTERVAL_S` have passed
    since the process's last line, work done or not, until the bar is closed."""

    def __init__(self, total: int | None, desc: str, unit: str = "it", initial: int = 0, closing: bool = True,
                 heartbeat: bool = False, estimate: Callable[[float], float | None] | None = None):
        self.total, self.desc, self.unit, self._closing = total, desc, unit, closing
        self.n = self._initial = int(initial)
        self._t0 = _clock()
        self._postfix = ""
        self._printed = False
        self._closed = False
        self._estimate = estimate
        self._stop = threading.Event()
        if heartbeat:
            threading.Thread(target=self._beat, name="maglev-progress-heartbeat", daemon=True).start()

    def _beat(self) -> None:
        while not self._stop.wait(HEARTBEAT_POLL_S):
            try:
                self._maybe_print()
            except (OSError, ValueError):  # stderr closed (a pipe whose reader left): stop, quietly
                return

    def line(self, now: float | None = None) -> str:
        now = _clock() if now is None else now
        elapsed = now - self._t0
        done = self.n - self._initial
        if self.total:
            head = f"{self.desc}: {self.n}/{self.total} {self.unit} ({100 * self.n / self.total:.0f} %)"
        else:
            head = f"{self.desc}: {self.n} {self.unit}"
        parts = [head + (f", {self._postfix}" if self._postfix else ""), f"{_duration(elapsed)} elapsed"]
        left = None
        if self.total and self.n < self.total:
            if self._estimate is not None:
                left = self._estimate(elapsed)
            elif done > 0:
                left = elapsed / done * (self.total - self.n)
        if left is not None and math.isfinite(left) and left >= 0:
            parts.append(f"about {_duration(left)} remaining")
        return ", ".join(parts)

    def _maybe_print(self) -> None:
        with _PRINT_LOCK:
            if self._closed:
                return
            now = _clock()
            last = _LAST_LINE["t"]
            since = now - (self._t0 if last is None or last < self._t0 else last)
            if since >= LINE_INTERVAL_S:
                print(self.line(now), file=_stderr(), flush=True)
                _LAST_LINE["t"] = now
                self._printed = True

    def update(self, n: int = 1) -> None:
        self.n += n
        self._maybe_print()

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        self._postfix = s

    def set_description_str(self, s: str = "", refresh: bool = True) -> None:
        self.desc = s

    def close(self) -> None:
        self._stop.set()
        with _PRINT_LOCK:
            if self._closed:
                return
            self._closed = True
            if self._printed and self._closing:
                now = _clock()
                print(f"{self.line(now)} (done)" if self.total is None or self.n >= self.total else self.line(now),
                      file=_stderr(), flush=True)
                _LAST_LINE["t"] = now

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def bar(total: int | None, desc: str, unit: str = "it", leave: bool = True, position: int | None = None,
        initial: int = 0, heartbeat: bool = False, estimate: Callable[[float], float | None] | None = None) -> Any:
    """A tqdm bar on stderr with rate and ETA where :func:`enabled`; else, unless quiet, a
    :class:`LineBar` (with a closing line only if ``leave``; ``heartbeat`` and ``estimate``: see
    there); else a :class:`NullBar`."""
    if enabled():
        from tqdm import tqdm

        return tqdm(total=total, initial=initial, desc=desc, unit=unit, dynamic_ncols=True, smoothing=0.1,
                    file=_stderr(), leave=leave, position=position)
    if lines_enabled():
        return LineBar(total, desc, unit, initial, closing=leave, heartbeat=heartbeat, estimate=estimate)
    nb = NullBar()
    nb.n = initial
    return nb


def add_arguments(parser) -> None:
    """``-q/--quiet`` and ``-v/--verbose`` on a subcommand (``maglev-ftc verify -q`` as well as
    ``maglev-ftc -q verify``). Their default is SUPPRESS so that a subcommand that is not given
    them keeps what was given before the command name."""
    import argparse

    parser.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                        help="no progress bars and no step lines, only results and errors (default: off)")
    parser.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                        help="also print one line per step on stderr (default: off)")
