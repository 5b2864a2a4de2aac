"""Progress for a person at a terminal, silence everywhere else.

The long commands (``verify``, ``reproduce``, ``study``, ``bench``) show tqdm bars with rate and
ETA on stderr, and ``-v`` adds one line per step. Nothing is shown when stderr is not a terminal
(a pipe, a log file), in CI (environment variable ``CI`` set, as every CI service does), with
``--json`` or with ``-q``: there the output is only the results and the errors.

The state is process-wide and set once by the command line host (:func:`configure`); library
calls that never configure it get bars only on a terminal, as before. tqdm is imported only when a
bar is actually drawn.
"""

from __future__ import annotations

import os
import sys
from typing import Any

__all__ = ["configure", "enabled", "verbose", "notice", "say", "bar", "add_arguments", "NullBar"]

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


def verbose() -> bool:
    """Whether ``-v`` asked for a line per step."""
    return _STATE["verbose"]


def notice(message: str) -> None:
    """One line on stderr that a person waiting should see (a first-use compile), unless
    ``-q``; on a terminal, in a pipe and in CI alike."""
    if not _STATE["quiet"]:
        print(message, file=_stderr(), flush=True)


def say(message: str) -> None:
    """One line on stderr about what is being done, only with ``-v``."""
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


def bar(total: int | None, desc: str, unit: str = "it", leave: bool = True, position: int | None = None) -> Any:
    """A tqdm bar on stderr with rate and ETA where :func:`enabled`, else a :class:`NullBar`."""
    if not enabled():
        return NullBar()
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, dynamic_ncols=True, smoothing=0.1, file=_stderr(),
                leave=leave, position=position)


def add_arguments(parser) -> None:
    """``-q/--quiet`` and ``-v/--verbose`` on a subcommand (``maglev-ftc verify -q`` as well as
    ``maglev-ftc -q verify``). Their default is SUPPRESS so that a subcommand that is not given
    them keeps what was given before the command name."""
    import argparse

    parser.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                        help="no progress bars and no step lines, only results and errors (default: off)")
    parser.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                        help="also print one line per step on stderr (default: off)")
