"""FDI residuals: detection times, no alarms on noisy nominal data, clearing."""

import numpy as np
import pytest

from uav_level2_formation.fdi.detectors import ENGINE_OUT, GPS_LOSS, HEARTBEAT_LOSS, FaultDetector, FdiConfig


def fly(det, t0, t1, rng, airspeed=lambda t: 15.0, climb=lambda t: 0.0, throttle=lambda t: 0.6, status=True):
    """Feed 50 Hz states and 5 Hz status, check at 10 Hz; return detections with their times."""
    out = []
    for k in range(int(round(t0 * 50)), int(round(t1 * 50))):
        t = k / 50
        det.on_state(t, airspeed(t) + rng.normal(0, 0.05), climb(t) + rng.normal(0, 0.1))
        if status and k % 10 == 0:
            det.on_status(t, throttle(t))
        if k % 5 == 0:
            out += det.check(t)
    return out


def test_noisy_nominal_flight_raises_no_alarm_including_full_throttle_climbs():
    det, rng = FaultDetector(), np.random.default_rng(0)
    found = fly(
        det,
        0,
        600,
        rng,
        climb=lambda t: 1.0 if (t // 20) % 2 else -0.5,
        throttle=lambda t: 1.0 if (t // 20) % 2 else 0.4,
    )
    assert found == []


def test_engine_out_is_detected_within_two_seconds():
    det, rng = FaultDetector(), np.random.default_rng(1)
    assert fly(det, 0, 30, rng) == []
    # engine out at t = 30: the autopilot saturates the throttle within 0.5 s, energy drains at about -50 W/kg
    found = fly(det, 30, 40, rng, airspeed=lambda t: 15.0 - 1.5 * (t - 30), throttle=lambda t: min(1.0, 0.6 + (t - 30)))
    d = next(x for x in found if x.fault == ENGINE_OUT)
    assert d.active and d.t - 30.0 <= 2.0 and d.residual < -15.0


def test_heartbeat_and_gps_losses_are_detected_and_cleared():
    det, rng = FaultDetector(FdiConfig(heartbeat_timeout=2.0, gps_timeout=2.0)), np.random.default_rng(2)
    fly(det, 0, 10, rng)
    found = fly(det, 10, 15, rng, status=False)
    hb = next(x for x in found if x.fault == HEARTBEAT_LOSS)
    assert hb.active and hb.t - hb.onset > 2.0 and hb.t - 10.0 <= 3.0
    found = fly(det, 15, 16, rng)
    assert any(x.fault == HEARTBEAT_LOSS and not x.active for x in found)
    gps = next(x for x in det.check(16.0 + 2.1) if x.fault == GPS_LOSS)  # no state at all since t = 16
    assert gps.active
    det2 = FaultDetector()
    det2.on_status(0.0, 0.6)
    det2.on_state(0.0, 15.0, 0.0, gps_valid=False)
    assert [x.fault for x in det2.check(0.1)] == [GPS_LOSS]  # a dead-reckoned estimate is flagged at once


def test_bad_configuration_is_refused():
    with pytest.raises(ValueError, match="throttle_trim"):
        FaultDetector(FdiConfig(throttle_trim=1.5))
