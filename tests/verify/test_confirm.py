"""The oracle confirms real failures, on trajectories that agree, and refuses the rest."""

import pytest

from maglev import Scenario
from maglev.experiments import experiment
from verify import tolerances as T
from verify.confirm import confirm


def test_contact_from_the_papers_start_is_confirmed_on_an_agreeing_trajectory():
    sc = Scenario().with_updates({"reference.kind": "step", "reference.t_command": 0.0})
    c = confirm(sc, "stop")
    assert c["confirmed"] and c["oracle"]["status"] == "contact" and c["trajectories_agree"]
    assert c["max_gap_difference_m"] <= T.CONFIRM_GAP_M
    assert c["event_time_difference_s"] <= T.CONFIRM_EVENT_S


def test_a_converging_run_is_not_confirmed_as_a_failure():
    sc = experiment(1, 2)
    for kind in ("stop", "not-converged", "infeasible", "v-increase"):
        assert not confirm(sc, kind)["confirmed"], kind
    c = confirm(sc, "metric")
    assert c["max_gap_difference_m"] < 1e-9 and c["trajectories_agree"]


def test_a_kernel_trajectory_that_disagrees_with_the_oracle_confirms_nothing():
    # RK4 at a step near its stability limit on the paper's step command: the kernel's own
    # trajectory is wrong (the old default kernel's contact at 4 ms); the oracle's is not.
    sc = Scenario().with_updates({"reference.kind": "step", "reference.t_command": 0.0,
                                  "solver.method": "rk4", "solver.dt": 2e-3})
    c = confirm(sc, "stop")
    assert not c["trajectories_agree"] and not c["confirmed"]
    assert c["oracle"]["status"] == "contact"


def test_unknown_kind_is_refused():
    with pytest.raises(ValueError, match="kind"):
        confirm(experiment(1, 1), "wrong")
