"""maglev: the simulation core of maglev-ftc (parameters, plant models, faults, references,
track, controllers, the compiled closed-loop kernel, metrics). No I/O."""

from .params import ParameterError, Scenario, settable_parameters
from .simulate import SimulationResult, fastest_rate, holding_current_a, pack, simulate, simulate_batch

__all__ = ["ParameterError", "Scenario", "settable_parameters", "SimulationResult", "simulate",
           "simulate_batch", "pack", "fastest_rate", "holding_current_a"]
__version__ = "0.1.0"
