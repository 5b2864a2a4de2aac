"""The compiled kernels a test session uses, loaded once: what the ``maglev_kernel`` fixture gives.

The first simulation of each (plant, law) loads its compiled code from the on-disk cache, or
compiles what is missing: the core once per installation, a law's or a plant's small unit on its
first use (docs/core.md "Compile once"; results/bench/bench.md measures both); a
:class:`Simulator` pays that in :meth:`Simulator.warm`, at fixture
set-up, so that no test (and no hypothesis example, whose time hypothesis measures) pays it.
"""

from __future__ import annotations

from maglev.params import Scenario
from maglev.simulate import SimulationResult, simulate


class Simulator:
    """Runs scenarios on kernels warmed in advance. ``simulate`` (also the call itself) is
    :func:`maglev.simulate.simulate`, metrics only by default."""

    def __init__(self) -> None:
        self._warm: set[tuple[str, str]] = set()

    def warm(self, controller: str = "adaptive", plant: str = "simplified") -> "Simulator":
        """Compile or load the kernel of (``plant``, ``controller``) now, by simulating 10 ms of
        both magnets held at the target; a second call for the same pair costs nothing."""
        key = (plant, controller)
        if key not in self._warm:
            target = Scenario().reference.target
            simulate(Scenario(controller=controller).with_updates({
                "model.plant": plant, "reference.kind": "step", "reference.t_command": 0.0,
                "initial.gap1": target, "initial.gap2": target, "solver.t_end": 0.01}), record=False)
            self._warm.add(key)
        return self

    @property
    def warmed(self) -> frozenset[tuple[str, str]]:
        """The (plant, controller) pairs warmed so far."""
        return frozenset(self._warm)

    def simulate(self, scenario: Scenario, record: bool = False) -> SimulationResult:
        """One run of ``scenario`` (its kernel is warmed first if it was not)."""
        self.warm(scenario.controller, scenario.model.plant)
        return simulate(scenario, record=record)

    __call__ = simulate
