"""Frozen, validated parameter sections with units: the machinery every section uses.

A section is a frozen dataclass whose fields are declared with :func:`param`: a default, a unit,
a one-line meaning and a constraint. Validation runs once, on construction; a bad value raises
:class:`~maglev.errors.ParameterError` naming the dotted parameter, the allowed range with its
unit, and the value given. The core's sections live in :mod:`maglev.params`; a control law
declares its own section the same way (see :mod:`maglev.laws`).

Constraints (the ``check`` tuple):

* ``("range", lo, hi)`` closed interval, ``("range", lo, hi, "open_lo")`` / ``"open_hi"`` /
  ``"open"`` half-open or open; ``math.inf`` as hi allows infinity;
* ``("choice", (a, b, ...))``; ``("int", lo, hi)``; ``("bool",)``;
* a trailing ``"optional"`` allows ``None`` (meaning: derived from another parameter).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import field
from typing import Any

from .errors import ParameterError

__all__ = ["param", "Section", "check_value", "kind_of", "describe_check", "parse_number"]


def param(default, unit: str, doc: str, check: tuple = (), **kw):
    """A dataclass field carrying its unit, documentation and constraint."""
    return field(default=default, metadata={"unit": unit, "doc": doc, "check": check, **kw})


def _fmt(v: float) -> str:
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return f"{v:g}"


def describe_check(check: tuple, unit: str = "") -> str:
    """The allowed values of a constraint, as the error messages and ``maglev-ftc params`` say it."""
    if not check:
        return "any value"
    kind = check[0]
    u = f" {unit}" if unit and unit != "1" else ""
    if kind == "choice":
        return "one of " + "|".join(check[1])
    if kind == "bool":
        return "true or false"
    if kind == "int":
        return f"an integer in [{check[1]}, {check[2]}]{u}"
    lo, hi = check[1], check[2]
    flags = [c for c in check[3:] if c != "optional"]
    openness = flags[0] if flags else ""
    left = "(" if openness in ("open_lo", "open") else "["
    right = ")" if openness in ("open_hi", "open") else "]"
    return f"in {left}{_fmt(lo)}, {_fmt(hi)}{right}{u}"


def check_value(full: str, value: Any, check: tuple, unit: str = "") -> Any:
    """Validate one value; return it normalised (int -> float for numbers), or raise."""
    if not check:
        return value
    kind = check[0]
    if kind == "choice":
        if not isinstance(value, str) or value not in check[1]:
            raise ParameterError(full, f"must be one of {'|'.join(check[1])}, got {value!r}")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise ParameterError(full, f"must be true or false, got {value!r}")
        return value
    if kind == "int":
        lo, hi = check[1], check[2]
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            raise ParameterError(full, f"must be {describe_check(check, unit)}, got {value!r}")
        return value
    optional = "optional" in check[3:]
    if value is None:
        if optional:
            return None
        raise ParameterError(full, f"must be a number {describe_check(check, unit)}, got nothing")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(full, f"must be a number {describe_check(check, unit)}, got {value!r}")
    try:
        v = float(value)
    except OverflowError:
        raise ParameterError(full, f"must be {describe_check(check, unit)}, got {value!r}") from None
    if math.isnan(v):
        raise ParameterError(full, f"must be a number {describe_check(check, unit)}, got NaN")
    lo, hi = check[1], check[2]
    flags = [c for c in check[3:] if c != "optional"]
    openness = flags[0] if flags else ""
    ok_lo = v > lo if openness in ("open_lo", "open") else v >= lo
    ok_hi = v < hi if openness in ("open_hi", "open") else v <= hi  # hi = inf admits inf ("no limit")
    if not (ok_lo and ok_hi):
        raise ParameterError(full, f"must be {describe_check(check, unit)}, got {_fmt(v)}")
    return v


def parse_number(full: str, text: str, integer: bool = False):
    """A number typed by a user (``--set``, a flag), or a one-line ParameterError naming ``full``.

    Python's ``int()``/``float()`` also read other scripts' digits (Arabic-Indic three-five-zero is 350) and
    underscores (``1_000``); a typo or a pasted character must not become a value, so only plain
    ASCII decimal forms pass (``12``, ``-0.5``, ``.5``, ``5.``, ``1e-3``, ``inf``)."""
    what = "an integer" if integer else "a number"
    if not text.isascii() or "_" in text:
        raise ParameterError(full, f"must be {what} in plain decimal ASCII digits (no underscores), got {text!r}")
    try:
        return int(text) if integer else float(text)
    except ValueError:
        raise ParameterError(full, f"must be {what}, got {text!r}") from None


def kind_of(f: dataclasses.Field) -> str:
    check = f.metadata.get("check", ())
    if check and check[0] in ("choice", "int", "bool"):
        return check[0]
    return "float"


class Section:
    """Mixin: validate every field against its metadata after construction.

    ``SECTION`` is the dotted prefix of the section's parameters (``plant``, ``gains``,
    ``solver.atol`` ...); the scenario may rename it (``fault_left``) when reporting an error.
    """

    SECTION = ""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = check_value(f"{self.SECTION}.{f.name}", getattr(self, f.name),
                            f.metadata.get("check", ()), f.metadata.get("unit", ""))
            object.__setattr__(self, f.name, v)
        self._check_fields()

    def _check_fields(self) -> None:
        """Rules between the fields of this one section (override where needed)."""
