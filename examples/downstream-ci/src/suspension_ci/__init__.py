"""The requirements a (fictional) suspension team checks in CI, stated once.

The vehicle's magnets weigh 300-420 kg, its load (hover frame and carriage) 1.7-2.5 t, the left
actuator may lose up to 70 % of its effectiveness at any time from 3 to 10 s into the paper's
Experiment 1, and the coil chopper is rated for 100 A.
"""

from verify.testing import space

#: The parameters the vehicle's fleet spans [kg, kg, kg, 1, s] (``maglev-ftc params`` lists names).
VEHICLE_RANGES = {
    "plant.m1": (300.0, 420.0),
    "plant.m2": (300.0, 420.0),
    "plant.load_mass": (1700.0, 2500.0),
    "fault_left.degree": (0.3, 1.0),
    "fault_left.time": (3.0, 10.0),
}

#: The chopper's current rating [A].
COIL_RATING_A = 100.0


def vehicle_space():
    """The fleet's space on top of the paper's Experiment 1, case 2 (shrinks towards it); the
    fault degree is drawn log-uniformly, as the suite draws it."""
    return space(VEHICLE_RANGES, log=["fault_left.degree"], name="vehicle")
