"""The contract between the kernel and a control law or a plant model: what a law or a plant
is (:class:`Law`, :class:`PlantModel`), how its compiled functions are compiled
(:data:`law_function`), and the limits of the interface.

The paper's laws (``maglev.laws``), the plant models (``maglev.plants``) and a user's law are
written against this module; :mod:`maglev.registry` finds and registers them, and re-exports
these names (``from maglev.registry import Law, law_function`` is the documented spelling). This
module imports nothing of the project above the kernel's calling convention, so that the laws,
the plants and the registry do not import each other in a circle.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numba as nb

from .abi import NDIAG_MAX, NLAW_STATES_MAX

__all__ = ["Law", "PlantModel", "law_function", "STATE_CLASSES", "NOMINAL_FIELDS", "NDIAG_MAX", "NLAW_STATES_MAX",
           "CORE_SECTIONS"]

#: The dotted prefixes of the core's own parameter sections (maglev.params builds its sections
#: from them and checks that they are these); a law's section may not take one.
CORE_SECTIONS = ("plant", "nominal", "initial", "reference", "fault_left", "fault_right", "model", "full",
                 "limits", "control", "sensor", "track", "solver", "solver.atol")

#: Tolerance classes a state may belong to (each is a field of ``solver.atol``).
STATE_CLASSES = ("position", "velocity", "zeta", "current", "filter", "law")
#: Fields every law record starts with: the controller's nominal copy of the plant, and the
#: current limit (a law may know it, e.g. for anti-windup).
NOMINAL_FIELDS = ("nm1", "nm2", "nload", "nks", "nkap1", "nkap2", "ng", "i_max")

#: How every compiled function of a law is compiled: no NRT (it must not allocate arrays: it is
#: called at every stage of every step), numpy's error model (a division by zero gives inf, not
#: an exception), and bounds checking: an index past the end of one of its arrays raises
#: IndexError, which its unit (maglev.unit_law) turns into the status law-error, instead of
#: writing past the array into the kernel's memory (``maglev-ftc bench`` measures the cost). It is
#: compiled into the law's own unit (see maglev.kernelgen), never into the kernel.
law_function = nb.njit(cache=False, fastmath=False, error_model="numpy", _nrt=False, boundscheck=True)


@dataclass(frozen=True)
class Law:
    """A control law as the kernel sees it (see the module docstring)."""

    name: str
    params: type
    control: Any
    states: tuple[str, ...] = ()
    state_classes: tuple[str, ...] = ()
    initial_states: Callable[[Any], tuple] | None = None
    diagnostics: tuple[str, ...] = ()
    diagnostic_units: tuple[str, ...] = ()
    feasibility: str | None = None
    lyapunov: Any = None
    derived: Callable[[Any], dict] | None = None
    derived_fields: tuple[str, ...] = ()
    rate: Callable[[Any], float] | None = None
    tags: frozenset = frozenset()
    description: str = ""
    #: How this law was found (a spec such as "pkg.mod:NAME", an entry point, or "built-in").
    origin: str = "built-in"

    @property
    def section(self) -> str:
        return self.params.SECTION

    @property
    def n_states(self) -> int:
        return 2 * len(self.states)

    def state_names(self) -> list[str]:
        return [f"{s}{j}" for j in (1, 2) for s in self.states]

    def metric_names(self) -> list[str]:
        return ([f"{s}_final_{j}" for s in self.states for j in (1, 2)]
                + [f"min_{d}_{j}" for d in self.diagnostics for j in (1, 2)])

    def signal_names(self) -> list[str]:
        return self.state_names() + [f"{d}{j}" for d in self.diagnostics for j in (1, 2)]

    def applies_to(self, tags) -> bool:
        return set(tags) <= set(self.tags)


@dataclass(frozen=True)
class PlantModel:
    """A plant model: its compiled vector field, its states and their tolerance classes."""

    name: str
    deriv: Any
    initialize: Any
    states: tuple[str, ...]
    state_classes: tuple[str, ...]
    rate: Callable[[Any], list[float]] | None = None
    description: str = ""

    @property
    def n_states(self) -> int:
        return len(self.states)
