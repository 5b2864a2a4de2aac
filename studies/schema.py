"""A declared schema for the tables of a study spec: which keys a table has, what each holds
(its type and its own range), its default, and what to say when it is wrong.

A :class:`Table` is data: a tuple of :class:`Key` in the order they are checked. Reading a TOML
table through it refuses a value that is not a table, an unknown key (naming the allowed ones), a
missing required key and a value its key's check refuses, each as a one-line
:class:`SpecError` naming the key (``sampler.kind: must be grid|random|sobol|lhs, got 'halton'``),
and returns the table with every default filled in. What involves more than one key, or the
scenario, the laws' metrics and the other tables (a range's low below its high, a failure metric
among the kept ones, a figure's axes among the dimensions), is not a schema's job: those rules are
studies/spec.py's, stated one by one after the tables are read.

The checks are small constructors (:func:`string`, :func:`choice`, :func:`number`, ...) so that a
table's declaration reads like its documentation.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any, Callable

from maglev.params import ParameterError

__all__ = ["SpecError", "Key", "Table", "REQUIRED", "describe", "string", "choice", "number", "boolean",
           "count", "seed", "points", "name_list", "nonempty_list", "table", "file_name", "any_value"]


class SpecError(ParameterError):
    """A spec the runner refuses; ``str(err)`` is ``KEY: what is wrong`` on one line."""


#: The default of a key that must be given.
REQUIRED = object()

Check = Callable[[str, Any], Any]   # (the key's dotted path, the value) -> the value, or SpecError


@dataclass(frozen=True)
class Key:
    """One key of a table: its ``check`` and its ``default`` (:data:`REQUIRED`: must be given, and
    ``missing`` says what to give; ``None``: optional, absent is None)."""

    name: str
    check: Check
    default: Any = None
    missing: str = "missing"


@dataclass(frozen=True)
class Table:
    keys: tuple[Key, ...]

    @property
    def names(self) -> set[str]:
        return {k.name for k in self.keys}

    def read(self, path: str, value: Any) -> dict[str, Any]:
        """``value`` checked as the table at ``path`` ("" for the document itself): every key
        declared here, with its default where absent (a default is copied, never shared)."""
        t = table(path, value) if path else value
        extra = sorted(set(t) - self.names)
        if extra:
            raise SpecError(f"{path}.{extra[0]}" if path else extra[0],
                            f"unknown key (allowed: {', '.join(sorted(self.names))})")
        out = {}
        for k in self.keys:
            where = f"{path}.{k.name}" if path else k.name
            if k.name in t:
                out[k.name] = k.check(where, t[k.name])
            elif k.default is REQUIRED:
                raise SpecError(where, k.missing)
            else:
                out[k.name] = k.default() if callable(k.default) else k.default
        return out


# ---------------------------------------------------------------------------------------------
# checks
# ---------------------------------------------------------------------------------------------


def describe(v) -> str:
    """What a TOML value is, for a message: 'an integer', 'a table', ..."""
    for types, what in ((bool, "a boolean"), (int, "an integer"), (float, "a float"), (dict, "a table"),
                        (list, "an array"), (str, "a string")):
        if isinstance(v, types):
            return what
    return "a date or time" if hasattr(v, "isoformat") else type(v).__name__


def any_value(key: str, v):
    """Any TOML value (checked later against what it is for)."""
    return v


def table(key: str, v) -> dict:
    if not isinstance(v, dict):
        raise SpecError(key, f"must be a table, got {type(v).__name__}")
    return v


def string(meaning: str) -> Check:
    """A string; the message says what it is for."""
    def check(key, v):
        if not isinstance(v, str):
            raise SpecError(key, f"must be a string ({meaning}), got {describe(v)}: {v!r}")
        return v
    return check


def choice(options: tuple[str, ...]) -> Check:
    """One of ``options``."""
    def check(key, v):
        if v not in options:
            raise SpecError(key, f"must be {'|'.join(options)}, got {v!r}")
        return v
    return check


def number(key: str, v) -> float:
    """A finite number (an integer is read as a float)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise SpecError(key, f"must be a finite number, got {v!r}")
    return float(v)


def boolean(key: str, v) -> bool:
    if not isinstance(v, bool):
        raise SpecError(key, "must be true or false")
    return v


def count(most: int) -> Check:
    """A positive integer number of samples, at most ``most``."""
    def check(key, n):
        if isinstance(n, bool) or not isinstance(n, int) or not 0 < n <= most:
            raise SpecError(key, f"must be a positive integer number of samples, at most {most:.0e}, got {n!r}")
        return n
    return check


def seed(key: str, s) -> int:
    """A root seed: an integer in [0, 2^63)."""
    if isinstance(s, bool) or not isinstance(s, int) or not 0 <= s < 2**63:
        raise SpecError(key, f"must be an integer in [0, 2^63), got {s!r}")
    return s


def points(most: int) -> Check:
    """A positive integer number of grid points, at most ``most``."""
    def check(key, n):
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= most:
            raise SpecError(key, f"must be a positive integer, at most {most:.0e}, got {n!r}")
        return n
    return check


def nonempty_list(message: str) -> Check:
    """A non-empty array; ``message`` says of what."""
    def check(key, v):
        if not isinstance(v, list) or not v:
            raise SpecError(key, message)
        return v
    return check


def name_list(message: str, one_allowed: bool = False) -> Check:
    """An array (possibly empty) of names; with ``one_allowed`` a single string stands for a
    list of one. Whether each name is a known one is the caller's rule."""
    def check(key, v):
        if one_allowed and isinstance(v, str):
            v = [v]
        if not isinstance(v, list):
            raise SpecError(key, message)
        return v
    return check


_PLAIN_PNG = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.=+-]*\.png")


def file_name(key: str, v) -> str:
    """A plain file name ending in .png: no directory, so it cannot leave the output directory."""
    if not (isinstance(v, str) and _PLAIN_PNG.fullmatch(v)):
        raise SpecError(key, f"must be a plain file name ending in .png (letters, digits, _.=+-; "
                        f"no directories), got {v!r}")
    return v
