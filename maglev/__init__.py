"""maglev: the simulation core of maglev-ftc: parameters, plant models, faults, references,
track, the control-law registry, the error-controlled integrator and the compiled closed-loop
kernels, metrics. No I/O (that is maglev.output), and nothing from lmi/, verify/ or studies/.

**Stability promise** (semantic versioning of the distribution ``maglev-ftc`` from 0.2.0 on, as
for :mod:`verify.testing`): the names in ``__all__``, their documented parameters, the documented
attributes and methods of :class:`Scenario` (``with_updates``, ``with_tolerance_scale``,
``to_dict``, ``from_dict``, ``get``, ``departures``, ``nominal_value``) and of
:class:`SimulationResult` (``status``, ``metrics``, ``flat``, ``signals``, ``scenario``, ``ok``,
``error_controlled``, ``params``, ``units``, ``columns``, ``to_dataframe``; ``help()`` lists the
signals and their units), and :func:`maglev.vocabulary.signal`, ``metric`` and ``label`` are
public. They are removed or changed incompatibly only with a new major version (while the major
version is 0: a new minor version, announced in CHANGELOG.md). Every other module and name of
``maglev`` (the kernel, the integrator, the registry's internals, the observer) is private and
may change in any release. ``tests/testing/public_api.txt`` is the committed list a test checks.
"""

from . import _startup

_startup.guard()  # first: a signal while the command imports is one line (maglev/_startup.py)

from .errors import ParameterError, UsageError  # noqa: E402
from .params import Scenario, settable_parameters  # noqa: E402
from .simulate import SimulationResult, fastest_rate, holding_current_a, pack, simulate, simulate_batch  # noqa: E402

__all__ = ["ParameterError", "UsageError", "Scenario", "settable_parameters", "SimulationResult",
           "simulate", "simulate_batch", "pack", "fastest_rate", "holding_current_a"]
__version__ = "0.2.0"
