"""The suite's two kinds of user mistake (one line, exit code 2), and two ways a run stops early."""

from __future__ import annotations

__all__ = ["ParameterError", "UsageError", "Interrupted", "OutputError"]


class ParameterError(ValueError):
    """A parameter value outside what is allowed; ``str(err)`` is a one-line message."""

    def __init__(self, name: str, message: str):
        if len(message) > MAX_DETAIL:   # a value quoted from the input may be huge (a 5 000-digit number)
            message = f"{message[:MAX_DETAIL]}... ({len(message)} characters)"
        self.name = name
        self.detail = message
        super().__init__(f"{name}: {message}")


#: The longest detail a :class:`ParameterError` shows (beyond it the message is cut and says so).
MAX_DETAIL = 600


class UsageError(Exception):
    """A command-line mistake (a flag, a path, a conflict): printed as one line, exit code 2."""


class Interrupted(KeyboardInterrupt):
    """A command stopped by a signal (SIGINT, SIGTERM) or by Ctrl-C, with what it left behind
    (``detail``: e.g. which checkpoints a study kept and how to finish it). A KeyboardInterrupt,
    so that every cleanup written for Ctrl-C (locks, worker pools) runs for SIGTERM too."""

    def __init__(self, signal_name: str = "SIGINT", detail: str = ""):
        super().__init__(signal_name)
        self.signal_name = signal_name
        self.detail = detail


class OutputError(OSError):
    """Writing a result failed after the start-up checks (a full disk, a directory removed):
    one line saying what was kept and how to finish, exit code 1. ``OutputError(errno, text)``."""

    def __str__(self) -> str:
        return self.strerror or super().__str__()
