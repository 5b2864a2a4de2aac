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

from maglev.asymptotic import last_event_time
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


#: What ``scenarios(..., excite=...)`` adds to a space, by name: coordinates that disturb the
#: closed loop away from the paper's undisturbed start, so that a law that cannot reject a
#: disturbance fails. Each is at 0 (no disturbance) at the paper's value, where shrinking goes.
#:
#: * ``initial``: the magnets start in the air, up to 3 mm above their skids (the reference is held
#:   at their mean gap until the command, so the two start with opposite errors), moving at up to
#:   +-0.05 m/s. Not for the ``global`` space, which draws the initial state itself.
#: * ``noise``: white gap-sensor noise of up to 10 um (sensor.noise_std). The noise acts at the
#:   controller's samples, so a draw with noise also samples the law at 10 kHz (control.rate_hz);
#:   the convergence tolerance grows with it (:func:`verify.testing.default_tolerance`).
#: * ``track``: guideway irregularity up to FRA class 6, a good railway (track.roughness up to
#:   3.39e-6 m rad), the law regulating the gap (model.target = gap). Theorem 1 has no track: the
#:   paper's law keeps a residual error of about 0.6 mm there, so with ``track`` a convergence test
#:   fails for it too; use it with assert_no_contact / assert_current_bounded.
#: * ``joint``: a guideway joint step of up to +-1 mm every girder (track.joint_height), the law
#:   regulating the gap. Like ``track``, outside Theorem 1.
#: * ``load``: a load step (plant.load_step) of up to +-20 % of the carriage M_h + M_c (passengers
#:   boarding or leaving), at a time drawn in the middle of what is left of the horizon after the
#:   space's last scheduled change (the command, the fault). The law is not told (its model keeps
#:   nominal.load_mass): outside Theorem 1, which assumes the plant known.
EXCITATIONS: dict[str, tuple[Dim, ...]] = {
    "initial": (Dim("excite.gap_offset1", 0.0, 0.003, nominal=0.0), Dim("excite.gap_offset2", 0.0, 0.003, nominal=0.0),
                Dim("excite.velocity1", -0.05, 0.05, nominal=0.0), Dim("excite.velocity2", -0.05, 0.05, nominal=0.0)),
    "noise": (Dim("excite.noise_std", 0.0, 1e-5, nominal=0.0),),
    "track": (Dim("excite.roughness", 0.0, 3.39e-6, nominal=0.0),),
    "joint": (Dim("excite.joint_height", -0.001, 0.001, nominal=0.0),),
    "load": (Dim("excite.load_fraction", -0.2, 0.2, nominal=0.0), Dim("excite.load_at", 0.25, 0.75, nominal=0.5)),
}
#: The excitations ``scenarios()`` adds unless told otherwise: those Theorem 1 still covers.
DEFAULT_EXCITE = ("initial", "noise")
#: The control rate a draw with sensor noise runs the law at [Hz].
NOISE_RATE_HZ = 10000.0


def _excitation_updates(sc: Scenario, pt: dict[str, Any]) -> dict[str, Any]:
    upd: dict[str, Any] = {}
    if "excite.gap_offset1" in pt:
        rest = sc.plant.rest_gap
        g1, g2 = sc.initial_gaps
        if pt["excite.gap_offset1"] > 0.0:
            upd["initial.gap1"] = min(g1, rest - pt["excite.gap_offset1"])
        if pt["excite.gap_offset2"] > 0.0:
            upd["initial.gap2"] = min(g2, rest - pt["excite.gap_offset2"])
        for j in (1, 2):
            if pt[f"excite.velocity{j}"] != 0.0:
                upd[f"initial.velocity{j}"] = pt[f"excite.velocity{j}"]
    if pt.get("excite.noise_std", 0.0) > 0.0:
        upd["sensor.noise_std"] = pt["excite.noise_std"]
        if sc.control.rate_hz == 0.0:
            upd["control.rate_hz"] = NOISE_RATE_HZ
    if pt.get("excite.roughness", 0.0) > 0.0:
        upd["track.roughness"] = pt["excite.roughness"]
        upd["model.target"] = "gap"
    if pt.get("excite.joint_height", 0.0) != 0.0:
        upd["track.joint_height"] = pt["excite.joint_height"]
        upd["model.target"] = "gap"
    if pt.get("excite.load_fraction", 0.0) != 0.0:
        t0 = last_event_time(sc)
        upd["plant.load_step"] = pt["excite.load_fraction"] * sc.plant.load_mass
        upd["plant.load_step_time"] = t0 + pt["excite.load_at"] * (sc.solver.t_end - t0)
    return upd


def excited(sp: Space, excite: Iterable[str] = DEFAULT_EXCITE) -> Space:
    """``sp`` with the coordinates of :data:`EXCITATIONS` named in ``excite`` added (``initial``
    is left out for a space that draws the initial state itself)."""
    names = tuple(excite)
    unknown = [n for n in names if n not in EXCITATIONS]
    if unknown:
        raise ValueError(f"excite: unknown excitation {unknown[0]!r} (allowed: {', '.join(EXCITATIONS)})")
    own = {d.name for d in sp.dims}
    if "gap1" in own or "initial.gap1" in own:
        names = tuple(n for n in names if n != "initial")
    extra = tuple(d for n in names for d in EXCITATIONS[n])
    if not extra:
        return sp
    def build(pt: Mapping[str, Any]) -> Scenario:
        base_pt = {k: v for k, v in pt.items() if not k.startswith("excite.")}
        sc = sp.build(base_pt)
        upd = _excitation_updates(sc, dict(pt))
        return sc.with_updates(upd) if upd else sc

    return Space(sp.name, sp.dims + extra, build, f"{sp.description}; excited: {', '.join(names)}",
                 laws=sp.laws, controller=sp.controller)


def strategy(sp: Space):
    """A hypothesis strategy of the cube points of ``sp`` that shrinks each coordinate to exactly
    the paper's value: each is drawn as v in [-1, 1] (v = 0 the paper's value) or as exactly 0,
    and hypothesis shrinks a choice towards its first branch, the exact value (a float alone
    shrinks towards it but often stops short: m1 = 389.3 kg where 350 kg fails the same way)."""
    from hypothesis import strategies as st

    v = st.one_of(st.just(0.0), st.floats(-1.0, 1.0, allow_nan=False))
    nominal = sp.nominal_u()

    def to_cube(vs):
        return [n + x * ((1.0 - n) if x > 0 else n) for n, x in zip(nominal, vs)]

    return st.tuples(*([v] * sp.ndim)).map(to_cube)


def scenarios(space: Space | str = "paper-gains", *, controller: str | None = None,
              excite: Iterable[str] | None = DEFAULT_EXCITE):
    """A hypothesis strategy of :class:`~maglev.params.Scenario` over a claim space
    (``"theorem"``, ``"paper-gains"``, ``"full-model"``, ``"global"``; see
    ``verify/space.py`` for their ranges and why) or over a space built with :func:`space`.

    ``controller`` runs the space's scenarios with another registered control law (a name, an
    entry point of ``maglev_ftc.controllers`` or ``package.module:NAME``). The ``theorem`` space
    draws the paper's gains k, c, lambda and applies only to laws tagged ``paper-law``.

    ``excite`` adds disturbances a law has to reject (:data:`EXCITATIONS`: ``initial`` gap and
    velocity offsets, sensor ``noise``, ``track`` irregularity, a guideway ``joint`` step); the
    default ``("initial", "noise")`` keeps every draw inside Theorem 1's reach. ``excite=()`` (or
    None) draws the claim space alone, as ``maglev-ftc verify`` does. Every coordinate shrinks to
    exactly the paper's value (:func:`strategy`), so a failure shrinks to its fewest departures.
    """
    sp = _resolve(space)
    if controller is not None:
        law = get_law(controller)  # an unknown or broken law raises, naming it
        if sp.laws == "paper-law" and not law.applies_to({"paper-law"}):
            raise ParameterError("controller", f"space {sp.name!r} draws the gains of the paper's law "
                                 f"(gains.k, gains.c, gains.lam); law {controller!r} is not tagged "
                                 "'paper-law' (use 'paper-gains', which keeps each law's own gains)")
        sp = sp.with_controller(controller)
    if isinstance(excite, str):
        excite = (excite,)
    sp = excited(sp, excite or ())
    return strategy(sp).map(sp.scenario)
