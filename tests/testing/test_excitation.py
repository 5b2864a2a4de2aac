"""The documented property test catches a bad law: scenarios() excites the loop (initial offsets,
sensor noise; track and joint on request), shrinks to exactly the paper's values, and a failure
the oracle does not confirm is an UnconfirmedFailure, not a Counterexample."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import find, given, settings

from maglev import Scenario, simulate
from verify import tolerances as T
from verify.space import SPACES
from verify.testing import (Counterexample, UnconfirmedFailure, assert_converges, assert_no_contact,
                            hypothesis_settings, scenarios)
from verify.testing._strategies import DEFAULT_EXCITE, EXCITATIONS, NOISE_RATE_HZ, excited

KP10 = f"{Path(__file__).parent / 'laws' / 'kp10.py'}:LAW"


def _documented_test(controller: str | None):
    """docs/testing.md's first property test, word for word but for the law it runs."""
    @settings(**hypothesis_settings("ci"))
    @given(sc=scenarios("paper-gains", controller=controller))
    def test_the_law_converges_at_the_papers_gains(sc):
        res = simulate(sc, record=False)   # metrics only: what the assertions read
        assert_no_contact(res)
        assert_converges(res, premises=True)
    return test_the_law_converges_at_the_papers_gains


def _the_documented_test_fails_for_kp10():
    with pytest.raises((Counterexample, UnconfirmedFailure)) as err:
        _documented_test(KP10)()
    failure = err.value
    assert failure.check in ("assert_no_contact", "assert_converges")
    assert failure.kind == "stop" and "kp10-downstream" not in failure.summary
    assert "reproduce: maglev-ftc simulate --controller" in str(failure)
    return failure


def test_the_documented_property_test_fails_for_a_law_with_kp_10(monkeypatch):
    """The oracle compares the minimal example once, at the kernel's tolerances. The kernel is
    not compared again tightened (CONFIRM_TOLERANCE_SCALES, the oracle run again each time):
    no tolerance makes two integrations of this unstable loop agree, and each comparison is
    ~9 s of 10-kHz sampled control in the oracle; the tightening is test_confirm.py's subject,
    and the slow twin below runs this test with it."""
    monkeypatch.setattr(T, "CONFIRM_TOLERANCE_SCALES", ())
    failure = _the_documented_test_fails_for_kp10()
    assert failure.comparison["kernel_tolerance_scale"] == 1.0


@pytest.mark.slow
def test_the_documented_property_test_fails_for_a_law_with_kp_10_with_every_tightened_comparison():
    _the_documented_test_fails_for_kp10()


def test_the_documented_property_test_passes_for_the_papers_law():
    _documented_test(None)()


def test_the_default_excitation_moves_the_start_and_adds_noise():
    sp = excited(SPACES["paper-gains"])
    names = [d.name for d in sp.dims]
    assert names[:SPACES["paper-gains"].ndim] == [d.name for d in SPACES["paper-gains"].dims]
    assert {d.name for n in DEFAULT_EXCITE for d in EXCITATIONS[n]} <= set(names)
    u = sp.nominal_u()
    assert sp.scenario(u) == SPACES["paper-gains"].scenario(SPACES["paper-gains"].nominal_u())
    at = {d.name: i for i, d in enumerate(sp.dims)}
    u[at["excite.gap_offset1"]] = 1.0
    u[at["excite.velocity2"]] = 0.0
    u[at["excite.noise_std"]] = 1.0
    sc = sp.scenario(u)
    assert sc.initial_gaps[0] == pytest.approx(sc.plant.rest_gap - 0.003) and sc.initial_gaps[1] == sc.plant.rest_gap
    assert sc.initial.velocity2 == -0.05
    assert sc.sensor.noise_std == 1e-5 and sc.control.rate_hz == NOISE_RATE_HZ


def test_track_and_joint_are_on_request_and_regulate_the_gap():
    sp = excited(SPACES["paper-gains"], ("track", "joint"))
    u = sp.nominal_u()
    u[-2], u[-1] = 1.0, 0.0
    sc = sp.scenario(u)
    assert sc.track.roughness == pytest.approx(3.39e-6) and sc.track.joint_height == -0.001
    assert sc.model.target == "gap"
    with pytest.raises(ValueError, match="excite: unknown excitation 'payload'"):
        excited(SPACES["paper-gains"], ("payload",))


def test_a_load_step_is_on_request_after_the_last_scheduled_change():
    base = SPACES["paper-gains"]
    sp = excited(base, ("load",))
    assert sp.scenario(sp.nominal_u()) == base.scenario(base.nominal_u())   # no step at the paper's values
    u = sp.nominal_u()
    u[-2], u[-1] = 1.0, 1.0
    sc = sp.scenario(u)
    assert sc.plant.load_step == pytest.approx(0.2 * sc.plant.load_mass)
    fault_end = max(f.time for f in (sc.fault_left, sc.fault_right) if f.kind != "none")
    assert fault_end < sc.plant.load_step_time < sc.solver.t_end
    assert sc.nominal_value("load_mass") == sc.plant.load_mass   # the law's model: the carriage before the step


def test_the_global_space_keeps_its_own_initial_state():
    names = {d.name for d in excited(SPACES["global"]).dims}
    assert "excite.gap_offset1" not in names and "excite.noise_std" in names


def test_no_excitation_is_the_claim_space():
    a = find(scenarios("paper-gains", excite=()), lambda sc: sc.fault_left.degree < 0.3,
             settings=settings(database=None, max_examples=200))
    assert a.sensor.noise_std == 0.0 and a.initial.velocity1 == 0.0


def test_a_failure_shrinks_to_exactly_the_papers_values():
    """Every coordinate the failure does not need is exactly the paper's, excitations included."""
    sc = find(scenarios("paper-gains"), lambda sc: sc.plant.m1 > 400.0,
              settings=settings(database=None, max_examples=300))
    base = SPACES["paper-gains"].scenario(SPACES["paper-gains"].nominal_u())
    assert {k for k, v in sc.to_dict().items() if base.to_dict()[k] != v} == {"plant.m1"}


def test_the_scenario_repr_names_only_its_departures():
    assert repr(Scenario()) == "Scenario()"
    sc = Scenario().with_updates({"plant.m1": 420.0, "fault_left.kind": "abrupt", "fault_left.degree": 0.3})
    assert repr(sc) == "Scenario(plant.m1=420.0, fault_left.kind='abrupt', fault_left.degree=0.3)"
    assert len(repr(SPACES["theorem"].scenario([0.7] * SPACES["theorem"].ndim))) < 800
    assert Scenario.from_dict(sc.to_dict()) == sc


def test_an_unconfirmed_failure_is_not_a_counterexample():
    assert issubclass(UnconfirmedFailure, AssertionError) and not issubclass(UnconfirmedFailure, Counterexample)
