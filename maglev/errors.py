"""The suite's two kinds of user mistake. Both print as one line and exit with code 2."""

from __future__ import annotations

__all__ = ["ParameterError", "UsageError"]


class ParameterError(ValueError):
    """A parameter value outside what is allowed; ``str(err)`` is a one-line message."""

    def __init__(self, name: str, message: str):
        self.name = name
        self.detail = message
        super().__init__(f"{name}: {message}")


class UsageError(Exception):
    """A command-line mistake (a flag, a path, a conflict): printed as one line, exit code 2."""
