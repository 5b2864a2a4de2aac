"""Hypothesis strategies of scenarios: the claim spaces of verify/space.py, and spaces of your own.

Every strategy here draws a point of a :class:`verify.space.Space` and returns the
:class:`maglev.params.Scenario` it maps to. A coordinate is drawn as v in [-1, 1] with v = 0 at
the paper's value (its Section 5 scenario) or, for a space built with :func:`space`, at the
base scenario's value; hypothesis shrinks towards v = 0, so a failing example shrinks to the
fewest, smallest departures from that scenario (the mapping is :meth:`Space.strategy`'s, the one
``maglev-ftc verify`` uses in its own hypothesis search).
"""

from __future__ import annotations

import math
from typing import Any, Iterable, Mapping

from maglev.errors import ParameterError
from maglev.experiments import experiment
from maglev.params import Scenario, settable_parameters
from maglev.registry import get_law

from ..space import SPACES, Dim, Space

#: The claim spaces of verify/space.py, by name.
SPACE_NAMES = tuple(SPACES)


def _kinds() -> dict[str, str]:
    return {row["name"]: row["kind"] for row in settable_parameters()}


def space(ranges: Mapping[str, tuple[float, float]], *, base: Scenario | None = None,
          log: Iterable[str] = (), choices: Mapping[str, Iterable[Any]] | None = None,
          name: str = "custom") -> Space:
    """A space of your own: ranges of settable parameters (``maglev-ftc params`` lists them) on
    top of ``base``.

    ``ranges`` maps dotted names to ``(low, high)`` [the parameter's unit]; names in ``log`` are
    drawn log-uniformly (low > 0); ``choices`` maps dotted names of choice parameters (or any
    parameter) to the values allowed. ``base`` defaults to the paper's Experiment 1, case 2
    (lift-off to 12 mm at 2 s, the left actuator at half effectiveness from 5 s). Shrinking goes
    towards the base scenario's value of each parameter, or towards the low end / first choice
    where the base value lies outside what is drawn. Integer parameters are rounded.

    Every name and both ends of every range are checked here, with the core's messages
    (:class:`maglev.errors.ParameterError`); rules *between* parameters (a fault inside the
    horizon, say) can only be checked per drawn point, where a violating draw raises the same
    error inside the test.
    """
    base = experiment(1, 2) if base is None else base
    if not isinstance(base, Scenario):
        raise TypeError(f"base must be a maglev Scenario, got {type(base).__name__}")
    log = set(log)
    choices = {k: tuple(v) for k, v in (choices or {}).items()}
    kinds = _kinds()
    unknown_log = log - set(ranges)
    if unknown_log:
        raise ParameterError(sorted(unknown_log)[0], "is in log but has no range")
    both = set(ranges) & set(choices)
    if both:
        raise ParameterError(sorted(both)[0], "has both a range and choices; give one")
    dims = []
    for pname, rng in ranges.items():
        base.get(pname)  # an unknown name raises, naming it
        if kinds.get(pname) in ("choice", "bool"):
            raise ParameterError(pname, f"is a {kinds[pname]} parameter: give its values in choices=, not a range")
        try:
            lo, hi = (float(x) for x in rng)
        except (TypeError, ValueError):
            raise ParameterError(pname, f"range must be (low, high), got {rng!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ParameterError(pname, f"range must be finite with low < high, got ({lo:g}, {hi:g})")
        if pname in log and lo <= 0.0:
            raise ParameterError(pname, f"a log-uniform range needs low > 0, got {lo:g}")
        for end in (lo, hi):
            base.with_updates({pname: _typed(kinds.get(pname), end)})  # the core's own check
        nominal = base.get(pname)
        inside = isinstance(nominal, (int, float)) and lo <= nominal <= hi
        dims.append(Dim(pname, lo, hi, "log" if pname in log else "linear",
                        nominal=float(nominal) if inside else None))
    for pname, values in choices.items():
        base.get(pname)
        if not values:
            raise ParameterError(pname, "choices must not be empty")
        for v in values:
            base.with_updates({pname: v})
        nominal = base.get(pname)
        dims.append(Dim(pname, scale="choice", choices=values, nominal=nominal if nominal in values else None))
    if not dims:
        raise ValueError("space() needs at least one range or choice")
    int_names = frozenset(n for n in ranges if kinds.get(n) == "int")

    def build(point: Mapping[str, Any]) -> Scenario:
        return base.with_updates({k: (round(v) if k in int_names else v) for k, v in point.items()})

    desc = ", ".join(f"{d.name} in {d.choices}" if d.scale == "choice" else
                     f"{d.name} in [{d.lo:g}, {d.hi:g}]{' (log)' if d.scale == 'log' else ''}" for d in dims)
    return Space(name, tuple(dims), build, f"user-defined: {desc}", controller=base.controller)


def _typed(kind: str | None, value: float):
    return round(value) if kind == "int" else value


def _resolve(space_or_name: Space | str) -> Space:
    if isinstance(space_or_name, Space):
        return space_or_name
    if space_or_name not in SPACES:
        raise ValueError(f"unknown space {space_or_name!r} (allowed: {'|'.join(SPACE_NAMES)}, or a "
                         "space built with verify.testing.space)")
    return SPACES[space_or_name]


def scenarios(space: Space | str = "paper-gains", *, controller: str | None = None):
    """A hypothesis strategy of :class:`~maglev.params.Scenario` over a claim space
    (``"theorem"``, ``"paper-gains"``, ``"full-model"``, ``"global"``; see
    ``verify/space.py`` for their ranges and why) or over a space built with :func:`space`.

    ``controller`` runs the space's scenarios with another registered control law (a name, an
    entry point of ``maglev_ftc.controllers`` or ``package.module:NAME``). The ``theorem`` space
    draws the paper's gains k, c, lambda and applies only to laws tagged ``paper-law``.
    """
    sp = _resolve(space)
    if controller is not None:
        law = get_law(controller)  # an unknown or broken law raises, naming it
        if sp.laws == "paper-law" and not law.applies_to({"paper-law"}):
            raise ParameterError("controller", f"space {sp.name!r} draws the gains of the paper's law "
                                 f"(gains.k, gains.c, gains.lam); law {controller!r} is not tagged "
                                 "'paper-law' (use 'paper-gains', which keeps each law's own gains)")
        sp = sp.with_controller(controller)
    return sp.strategy().map(sp.scenario)
