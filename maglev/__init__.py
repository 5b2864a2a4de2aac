"""maglev: the simulation core of maglev-ftc: parameters, plant models, faults, references,
track, the control-law registry, the error-controlled integrator and the compiled closed-loop
kernels, metrics. No I/O (that is maglev.output), and nothing from lmi/, verify/ or studies/."""

from .errors import ParameterError, UsageError
from .params import Scenario, settable_parameters
from .simulate import SimulationResult, fastest_rate, holding_current_a, pack, simulate, simulate_batch

__all__ = ["ParameterError", "UsageError", "Scenario", "settable_parameters", "SimulationResult",
           "simulate", "simulate_batch", "pack", "fastest_rate", "holding_current_a"]
__version__ = "0.2.0"
