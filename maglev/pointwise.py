"""The compiled closed loop of one scenario as plain Python functions of (t, y).

For analyses that need the kernel's own maps outside a run: the oracle's confirmation of a
counterexample (the law's outputs and V at the oracle's states), linearisations (the plant's
vector field at given currents), tests. Every value comes from the same compiled functions the
kernel integrates; nothing is re-implemented here.
"""

from __future__ import annotations

import math

import numpy as np

from . import layout as L
from .integrate import NMAX
from .params import Scenario
from .simulate import kernel, pack

__all__ = ["ClosedLoop"]


class ClosedLoop:
    """Pointwise maps of one scenario's closed loop (continuous-time decisions taken on the
    side of ``tseg``, a time inside the segment of interest; default: t itself)."""

    def __init__(self, sc: Scenario):
        self.scenario = sc
        self.kernel = kernel(sc)
        pk = pack(sc)
        self.P, self.L = pk.P, pk.L
        self.law, self.plant = pk.law, pk.plant
        self.n = self.plant.n_states + self.law.n_states
        self.states = list(self.plant.states) + self.law.state_names()
        self._w = np.zeros(L.NW)
        self._ms = np.zeros(L.NMS)
        self._y0 = np.zeros(NMAX)
        self.kernel.prepare(self.P, self.L, self._w, self._ms, self._y0)
        self._dy = np.zeros(NMAX)
        self._y = np.zeros(NMAX)

    def initial_state(self) -> np.ndarray:
        return self._y0[: self.n].copy()

    def _at(self, t: float, y, tseg: float | None) -> None:
        self._y[: self.n] = y
        self._w[L.W_TSEG] = t if tseg is None else tseg
        self.kernel.rhs_w(self.P, self.L, self._w, self._ms, float(t), self._y, self._dy)

    def rhs(self, t: float, y, tseg: float | None = None) -> np.ndarray:
        """dy/dt of the continuous-time closed loop."""
        self._at(t, y, tseg)
        return self._dy[: self.n].copy()

    def outputs(self, t: float, y, tseg: float | None = None) -> dict[str, float]:
        """What the kernel records at (t, y): reference, commands, currents, forces, the law's
        diagnostics, varpi, the track, and V."""
        self._at(t, y, tseg)
        w = self._w
        out = {"x_d": w[L.W_EX + L.E_XD], "i_cmd1": w[L.W_ICMD], "i_cmd2": w[L.W_ICMD + 1],
               "i_act1": w[L.W_PAUX], "i_act2": w[L.W_PAUX + 1], "force1": w[L.W_PAUX + 2],
               "force2": w[L.W_PAUX + 3], "varpi1": w[L.W_EX + L.E_W1], "varpi2": w[L.W_EX + L.E_W2],
               "z_g1": w[L.W_EX + L.E_ZG1], "z_g2": w[L.W_EX + L.E_ZG2],
               "done": w[L.W_EX + L.E_DONE]}
        for d, name in enumerate(self.law.diagnostics):
            for j in (1, 2):
                out[f"{name}{j}"] = w[L.W_OUT + 2 + 2 * d + (j - 1)]
        out["V"] = (float(self.kernel.lyapunov_at(self.P, self.L, w, float(t), self._y))
                    if self.law.lyapunov is not None else math.nan)
        return out

    def plant_rhs(self, t: float, y_plant, currents, tseg: float | None = None) -> np.ndarray:
        """The plant's vector field at (t, y_plant) driven by the coil-current commands
        ``currents`` (the law bypassed; the actuator's faults and limits act as in the loop)."""
        self._y[: self.plant.n_states] = y_plant
        dy = np.zeros(NMAX)
        self.kernel.plant_at(self.P, self.L, self._w, float(t), float(t if tseg is None else tseg),
                             self._y, float(currents[0]), float(currents[1]), dy)
        return dy[: self.plant.n_states].copy()

    def next_breakpoint(self, t: float) -> float:
        return float(self.kernel.next_breakpoint(self.P, float(t)))
