"""The oracle confirms real failures and refuses to confirm non-failures."""

from maglev import Scenario
from verify.confirm import confirm
from maglev.experiments import experiment


def test_contact_from_the_papers_start_is_confirmed():
    sc = Scenario().with_updates({"reference.kind": "step", "reference.t_command": 0.0})
    c = confirm(sc, "stop")
    assert c["confirmed"] and c["oracle"]["status"] == "contact"


def test_a_converging_run_is_not_confirmed_as_a_failure():
    sc = experiment(1, 2)
    for kind in ("stop", "not-converged", "infeasible", "v-increase"):
        assert not confirm(sc, kind)["confirmed"], kind
    assert confirm(sc, "metric")["max_gap_difference_m"] < 1e-7


def test_unknown_kind_is_refused():
    import pytest

    with pytest.raises(ValueError, match="kind"):
        confirm(experiment(1, 1), "wrong")
