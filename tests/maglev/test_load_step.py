"""The load step (plant.load_step): payload added to the carriage at a time, unknown to the law.
Not in the paper; a disturbance a law has to reject (verify.testing's ``excite=("load",)``)."""

import numpy as np
import pytest

from maglev import ParameterError, Scenario, pack, simulate
from maglev.experiments import experiment
from maglev.pointwise import ClosedLoop

from .test_kernel import gap_difference

#: Experiment 1, case 2 (the left actuator at half effectiveness from 5 s), 20 % heavier from 9 s
STEP_T = 9.0


def _stepped(dm: float, model: str = "simplified") -> Scenario:
    return experiment(1, 2).with_updates({"solver.t_end": 14.0, "model.plant": model,
                                          "plant.load_step": dm, "plant.load_step_time": STEP_T})


def _errors(sc: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """The left magnet's error e = z1 - x_d [m] over the second before the step and the two after."""
    s = simulate(sc).signals
    t, e = s["t"], s["z1"] - s["x_d"]
    return e[(t > STEP_T - 1.0) & (t < STEP_T)], e[(t > STEP_T) & (t < STEP_T + 2.0)]


@pytest.mark.parametrize("model", ["simplified", "full"])
def test_a_heavier_carriage_sags_the_magnets_and_a_lighter_one_lifts_them(model):
    before, heavier = _errors(_stepped(+420.0, model))
    _, lighter = _errors(_stepped(-420.0, model))
    quiet = max(np.abs(before).max(), 1e-9)
    assert heavier.max() > 10.0 * quiet and heavier.max() > abs(heavier.min())   # the gap opens: it sags
    assert lighter.min() < -10.0 * quiet and abs(lighter.min()) > lighter.max()  # and closes: it rises


@pytest.mark.parametrize("model", ["simplified", "full"])
def test_the_kernel_agrees_with_the_oracle_across_a_load_step(model):
    res, o, diff = gap_difference(_stepped(+420.0, model))
    assert res.status == o.status == "ok"
    assert diff <= 1e-9, f"gaps differ from the oracle by {diff:.3g} m"


def test_the_load_step_is_a_breakpoint_and_without_one_its_time_changes_nothing():
    pw = ClosedLoop(_stepped(+420.0))
    assert pw.next_breakpoint(STEP_T - 0.5) == pytest.approx(STEP_T)
    assert ClosedLoop(_stepped(0.0)).next_breakpoint(STEP_T - 0.5) > STEP_T
    a = simulate(experiment(1, 2), record=False).flat
    b = simulate(experiment(1, 2).with_updates({"plant.load_step_time": 3.0}), record=False).flat
    assert a == b
    assert np.isinf(pack(experiment(1, 2)).P[0]["t_load"])


def test_the_law_is_not_told_of_the_load_step():
    sc = _stepped(+420.0)
    assert sc.nominal_value("load_mass") == sc.plant.load_mass == experiment(1, 2).plant.load_mass


@pytest.mark.parametrize("updates, name", [
    ({"plant.load_step": -2000.0}, "plant.load_step"),           # no carriage left above the hover frame
    ({"plant.load_step": 100.0, "plant.load_step_time": 30.0}, "plant.load_step_time"),   # past the horizon
])
def test_a_load_step_that_cannot_be_is_refused_by_name(updates, name):
    with pytest.raises(ParameterError) as err:
        Scenario().with_updates({"solver.t_end": 10.0, **updates})
    assert err.value.name == name
