"""A vehicle taken out by a fault comes back only after the fault stayed cleared (a flapping detector does not
make level 3 re-plan back and forth)."""

import pytest

from uav_level3_planning.core.readmission import FaultLedger


def test_a_fault_that_flaps_keeps_the_vehicle_out_until_it_stays_cleared():
    led = FaultLedger(delay=10.0, sticky=frozenset())
    assert led.detected("uav2", "engine_out")  # out: re-plan
    assert not led.cleared("uav2", "engine_out", 100.0)  # cleared, but not for 10 s yet
    assert led.due(105.0) == []
    assert not led.detected("uav2", "engine_out")  # back again at 106 s: still out, no re-plan
    assert led.due(111.0) == [] and led.lost == {"uav2": "engine_out"}
    assert not led.cleared("uav2", "engine_out", 120.0)
    assert led.due(129.9) == []
    assert led.due(130.0) == ["uav2"] and led.lost == {}  # stayed cleared for 10 s: planned in again


def test_without_delay_a_clearing_readmits_at_once_and_only_the_fault_that_took_it_out_counts():
    led = FaultLedger(delay=0.0, sticky=frozenset())
    assert led.detected("a", "gps_loss", returning=True) and led.returning == {"a"}
    assert not led.detected("a", "engine_out")  # already out
    assert not led.cleared("a", "engine_out", 1.0)  # not the fault that took it out
    assert led.cleared("a", "gps_loss", 2.0) and led.lost == {} and led.returning == set()
    assert not led.cleared("b", "gps_loss", 3.0)  # never out


def test_a_negative_delay_is_refused():
    with pytest.raises(ValueError, match="re-admission delay"):
        FaultLedger(delay=-1.0)


def test_an_engine_out_keeps_the_vehicle_out_for_the_rest_of_the_mission_whatever_fdi_says_later():
    led = FaultLedger(delay=10.0)  # engine_out is sticky by default
    assert led.detected("uav2", "engine_out")
    assert not led.cleared("uav2", "engine_out", 100.0)
    assert led.due(1e6) == [] and led.lost == {"uav2": "engine_out"}
    led.clear()  # a new mission
    assert led.lost == {}
