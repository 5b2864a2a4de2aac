"""The regression corpus: hard points a deeper search found, re-checked by every profile.

The quick profile samples a few hundred points per space; a failure that occupies 0.03-2 % of a
space can hide from it and show up only in ``--profile thorough``. Every point here was found
that way, and :meth:`verify.claims.Context.monte_carlo` appends it to the random sample of its
space, so the main job decides each claim on the random sample *and* on every hard case met
so far, re-simulated at the current code (a point that stops failing after a change to the core
simply counts as a success). The evidence says how many of the samples came from here.

Points are given in a space's own coordinates (:mod:`verify.space`), as departures from the
paper's Section 5 values; a coordinate not named takes the paper's value. Add a point with the
command that found it; never remove one because of what it does to a verdict.
"""

from __future__ import annotations

from typing import Any

from maglev import paper

from .space import SPACES, Space

_PL = paper.PLANT

#: space name -> list of {"point": departures, "found": how, "shows": what it exhibits}
CORPUS: dict[str, list[dict[str, Any]]] = {
    "theorem": [
        {"point": {"sides": "both", "varpi_left": 0.011700774584972784, "varpi_right": 0.13727125630719414,
                   "fault_time": 9.357380124578814, "m1_scale": 320.15557269647496 / _PL["m1"],
                   "m2_scale": 242.0710719074996 / _PL["m2"], "load_scale": 1207.893372777065 / _PL["load_mass"],
                   "ks_scale": 68024904.25474894 / _PL["ks"], "k": 479.0685348509736, "c": 98.44289919055046,
                   "lam": 607.4241687977963, "target": 0.013873337175062981,
                   "liftoff_duration": 0.5796273044341478},
         "found": "maglev-ftc verify --profile thorough (2026-12-13), theorem-space Monte Carlo",
         "shows": "slow adaptation: zeta_1 = M_1/varpi_1 = 27 000 kg, zeta_hat_1 climbs ~200 kg/s; the "
                  "error falls from 0.29 to 0.17 mm between 20 and 80 s (decided over 16x the horizon)"},
        {"point": {"sides": "both", "varpi_left": 0.011484085140050681, "varpi_right": 0.36716299840968425,
                   "fault_time": 7.425243156030774, "m1_scale": 1.8476502941448, "m2_scale": 1.936718336220574,
                   "load_scale": 0.8728338271702883, "ks_scale": 7.238998961113352, "k": 250.22148558640816,
                   "c": 90.7956880846327, "lam": 460.4970905133477, "reference": "sine",
                   "target": 0.009142461843788623, "liftoff_duration": 1.8176757099030945,
                   "amplitude": 0.0014840281354263425, "omega": 3.827075966553684},
         "found": "maglev-ftc verify --profile deep (2026-12-14), theorem-space Monte Carlo sample 22631 of 100 000",
         "shows": "slower adaptation under a sine target (varpi_1 = 0.0115): feasible and in the gap, the left error "
                  "is 0.34 mm at 20 s and 0.20 mm at 320 s (16x), so the rule calls it not converging; the kernel "
                  "finds it at 5e-11 m by 1280 s"},
        {"point": {"sides": "both", "varpi_left": 0.2793462961957806, "varpi_right": 0.013173592411007884,
                   "fault_time": 4.832338863052428, "m1_scale": 1.2956625156641897, "m2_scale": 1.8194391289459353,
                   "load_scale": 0.5718706441049696, "ks_scale": 5.87521476013339, "k": 165.1906560159972,
                   "c": 50.556282230672494, "lam": 471.5551342872776, "reference": "sine",
                   "target": 0.012629278190433978, "liftoff_duration": 0.3555121607468126,
                   "amplitude": 0.0014653724916279317, "omega": 0.5268288386766187},
         "found": "maglev-ftc verify --profile deep (2026-12-14), theorem-space Monte Carlo sample 59860 of 100 000",
         "shows": "the same on the right (varpi_2 = 0.0132): 0.33 mm at 20 s, 0.32 mm at 320 s (oracle-confirmed "
                  "over 320 s); the kernel finds 0.18 mm at 1280 s and 4e-11 m at 5120 s"},
        {"point": {"sides": "right", "varpi_left": 0.12140486621933406, "varpi_right": 0.9998813246306197,
                   "fault_time": 4.8538396041840315, "m1_scale": 1.2486010884208516,
                   "m2_scale": 0.6616655905165552, "load_scale": 1.9821659216935041,
                   "ks_scale": 0.12311669048268378, "k": 397.333392406063, "c": 173.63382430422732,
                   "lam": 24190.164244712214, "reference": "liftoff", "target": 0.012200182639062404,
                   "liftoff_duration": 0.6488319060894158, "amplitude": 0.0010788102736696602,
                   "omega": 2.9819205439656162},
         "found": "maglev-ftc verify --profile deep (2026-12-14), theorem-space Monte Carlo sample 39474 of 100 000",
         "shows": "what was a kernel-only rise of V (3.4e-4) on a feasible run: inside a seconds-long Rodas4 "
                  "step the Hermite dense output then read v2 = 0.026 m/s while z2 stayed on target; the step "
                  "ends, Tsit5 and the oracle showed no rise. Fixed (Rodas4's own interpolant, error-controlled "
                  "inside the step; tests/maglev/test_integrate.py::"
                  "test_the_stiff_steps_keep_every_state_on_the_trajectory): no rise now"},
    ],
    "paper-gains": [
        {"point": {"varpi_left": 0.04272469687596721, "fault_time": 2.5058312144942922,
                   "m1_scale": 1.6124568023921055, "load_scale": 1.5894531208316756,
                   "ks_scale": 0.31391597030303503, "target": 0.014266782055984892,
                   "liftoff_duration": 1.4664649792445563},
         "found": "maglev-ftc verify --profile thorough (2026-12-13), paper-gains Monte Carlo, reduced",
         "shows": "a feasible run at the paper's gains that lands on the skids after a deep left fault"},
    ],
    "full-model": [
        {"point": {"sides": "right", "varpi_right": 0.4322093521683527, "fault_time": 5.636858062573955,
                   "reference": "sine", "target": 0.010855990808085594,
                   "liftoff_duration": 0.3109061047706327, "amplitude": 0.0023081195945340994,
                   "omega": 18.94623234165867},
         "found": "maglev-ftc verify --profile thorough (2026-12-13), full-model Monte Carlo, reduced",
         "shows": "on eq (9) a fast sine (18.9 rad/s) leaves a periodic tracking error of ~1.2 um that does "
                  "not decay between 20 and 80 s (oracle-confirmed); the design model converges there"},
    ],
}


def unit_point(space: Space, departures: dict[str, Any]) -> list[float]:
    """The cube coordinates of the paper's point with ``departures`` applied."""
    names = [d.name for d in space.dims]
    unknown = set(departures) - set(names)
    if unknown:
        raise ValueError(f"corpus point names {sorted(unknown)}, not coordinates of space {space.name}")
    u = space.nominal_u()
    for name, value in departures.items():
        u[names.index(name)] = space.dims[names.index(name)].unit(value)
    return u


def corpus_points(space_name: str) -> list[list[float]]:
    """The corpus points of one space, in its cube coordinates (empty if it has none)."""
    return [unit_point(SPACES[space_name], e["point"]) for e in CORPUS.get(space_name, [])]
