"""JSBSim vehicles flown by HIL actuator messages (models.hil_vehicles + hil.HilSession), no sockets, no ROS.

The F450 and the Zagi answer an in-process "autopilot" that packs HIL_ACTUATOR_CONTROLS in
lockstep: what the HIL_SENSOR / HIL_GPS messages say is compared with the flight model's ground
truth, and the motor / elevon commands must move the aircraft the way PX4 expects.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from uav_sim_bridge import frames
from uav_sim_bridge.hil import EXACT, HilConfig, HilSession, isa_density, isa_pressure
from uav_sim_bridge.models.hil_vehicles import HilFlyingWing, HilMultirotor, make_hil_vehicle

G = 9.80665
DT = 0.004


class Autopilot:
    """Plays PX4's side in lockstep: one actuator message per sensor message."""

    def __init__(self, session: HilSession) -> None:
        self.session = session
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.inbox = self.mav.parse_buffer(session.sensors()) or []

    def fly(self, controls, seconds: float, armed: bool = True) -> list:
        """Send ``controls`` for ``seconds`` of simulated time; the sensor messages received meanwhile."""
        c = list(controls) + [0.0] * (16 - len(controls))
        mode = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
        got = []
        for _ in range(round(seconds / DT)):
            msg = self.mav.hil_actuator_controls_encode(self.session.time_usec, c, mode, 1)
            self.session.receive(msg.pack(self.mav))
            assert self.session.ready()
            got += self.mav.parse_buffer(self.session.advance()) or []
            assert not self.session.ready()  # lockstep: nothing moves without the next message
        self.inbox += got
        return got

    def last(self, kind: str):
        return next(m for m in reversed(self.inbox) if m.get_type() == kind)


def _gyro(msgs) -> np.ndarray:
    return np.array([(m.xgyro, m.ygyro, m.zgyro) for m in msgs if m.get_type() == "HIL_SENSOR"])


@pytest.fixture(scope="module")
def quad_on_ground():
    v = HilMultirotor(DT)
    return v, Autopilot(HilSession(v, HilConfig(noise=EXACT)))


def test_f450_at_rest_reads_gravity_on_the_accelerometer_and_the_isa_pressure(quad_on_ground):
    v, ap = quad_on_ground
    ap.fly([0.0] * 4, 0.2)
    s, truth = ap.last("HIL_SENSOR"), v.truth()
    assert s.zacc == pytest.approx(-G, abs=0.02)  # FRD: the ground pushes up
    assert abs(s.xacc) < 0.1 and abs(s.yacc) < 0.01
    assert max(abs(s.xgyro), abs(s.ygyro), abs(s.zgyro)) < 1e-3
    assert s.abs_pressure == pytest.approx(isa_pressure(truth.alt) / 100.0, abs=1e-3)
    assert s.pressure_alt == pytest.approx(truth.alt, abs=0.01)
    state = v.state()
    g = ap.last("HIL_GPS")
    assert (g.lat, g.lon) == (round(state.lat * 1e7), round(state.lon * 1e7))
    assert g.alt == pytest.approx(state.alt_msl * 1000.0, abs=1.0)
    assert state.position[2] == pytest.approx(v.aircraft.gear_height, abs=0.01)


def test_f450_disarmed_ignores_the_motor_outputs():
    v = HilMultirotor(DT)
    ap = Autopilot(HilSession(v, HilConfig(noise=EXACT)))
    ap.fly([0.8] * 4, 0.5, armed=False)
    assert v.state().position[2] < 0.2 and np.all(v.aircraft.last_motor_command == 0.0)


def test_f450_climbs_on_all_motors_above_hover_and_the_accelerometer_explains_the_climb():
    v = HilMultirotor(DT)
    ap = Autopilot(HilSession(v, HilConfig(noise=EXACT)))
    v0 = v.truth().velocity_ned
    msgs = ap.fly([0.7] * 4, 1.0)
    state = v.state()
    assert state.position[2] > 2.0 and state.velocity[2] > 5.0
    # integrate the sensed specific force in NED (+ gravity) and compare with the true velocity change
    dv = np.zeros(3)
    for m in (m for m in msgs if m.get_type() == "HIL_SENSOR"):
        w, x, y, z = ap_state_q(ap, m.time_usec)
        f_ned = frames.quaternion_rotate([x, y, z, w], [m.xacc, m.yacc, m.zacc])
        dv += (f_ned + [0.0, 0.0, G]) * DT
    np.testing.assert_allclose(dv, v.truth().velocity_ned - v0, atol=0.15)
    climb = [m for m in msgs if m.get_type() == "HIL_SENSOR"]
    assert min(m.zacc for m in climb) < -15.0  # thrust/weight ~ 2 at 0.7
    assert climb[-1].abs_pressure < climb[0].abs_pressure - 0.1
    g = ap.last("HIL_GPS")
    assert g.vd == pytest.approx(-state.velocity[2] * 100.0, abs=25.0)  # up to one GPS period old


def ap_state_q(ap: Autopilot, t_us: int):
    """The attitude (HIL_STATE_QUATERNION) at t_us, or the last before it."""
    qs = [m for m in ap.inbox if m.get_type() == "HIL_STATE_QUATERNION" and m.time_usec <= t_us]
    return qs[-1].attitude_quaternion


@pytest.mark.parametrize(
    ("delta", "axis", "what"),
    [
        ((-1, 1, 1, -1), 0, "left motors faster: rolls right, p > 0"),
        ((1, -1, 1, -1), 1, "front motors faster: nose up, q > 0"),
        ((1, 1, -1, -1), 2, "FR + AL (CCW props) faster: yaws clockwise from above, r > 0"),
    ],
)
def test_f450_differential_motor_commands_turn_it_the_px4_quad_x_way(delta, axis, what):
    v = HilMultirotor(DT, z=10.0)  # hovering, rotors at the hover speed
    ap = Autopilot(HilSession(v, HilConfig(noise=EXACT)))
    hover = v.aircraft.hover_throttle
    msgs = ap.fly([hover + 0.05 * d for d in delta], 0.3)
    gyro = _gyro(msgs)[-1]
    truth = v.truth()
    assert gyro[axis] > 0.3, what
    assert gyro[axis] == pytest.approx(truth.rates_frd[axis], abs=1e-6)
    others = [i for i in range(3) if i != axis]
    assert np.all(np.abs(gyro[others]) < 0.2 * gyro[axis]), what
    assert truth.euler[axis] - (math.pi / 2 if axis == 2 else 0.0) > 0.02, what  # yaw 0 ENU = heading 90 deg


@pytest.fixture(scope="module")
def wing_trim_elevon():
    """PX4 elevon output (both) that holds the Zagi's trim: JSBSim elevator e -> elevons -e."""
    v = HilFlyingWing(DT)
    return -v.aircraft.trim_point.elevator, v.aircraft.trim_point.throttle


def _wing_fly(left, right, throttle, seconds):
    v = HilFlyingWing(DT)
    ap = Autopilot(HilSession(v, HilConfig(noise=EXACT, airspeed_sensor=True)))
    msgs = ap.fly([left, right, 0.0, throttle], seconds)
    return v, ap, msgs


def test_zagi_in_trim_senses_lift_and_airspeed(wing_trim_elevon):
    e, thr = wing_trim_elevon
    v, ap, msgs = _wing_fly(e, e, thr, 0.2)
    s, truth = ap.last("HIL_SENSOR"), v.truth()
    theta = truth.euler[1]
    # level flight: the specific force is the weight's reaction, tilted back by the pitch angle
    assert (s.xacc, s.zacc) == (
        pytest.approx(G * math.sin(theta), abs=0.1),
        pytest.approx(-G * math.cos(theta), abs=0.1),
    )
    assert abs(s.xgyro) < 0.01 and abs(s.ygyro) < 0.02
    sensors = [
        m for m in msgs if m.get_type() == "HIL_SENSOR" and m.fields_updated & mavlink.HIL_SENSOR_UPDATED_DIFF_PRESSURE
    ]
    q = sensors[-1].diff_pressure * 100.0
    assert q == pytest.approx(0.5 * isa_density(truth.alt) * truth.airspeed**2, rel=1e-3)
    assert truth.airspeed == pytest.approx(15.0, abs=0.3)


def test_zagi_elevons_and_throttle_move_it_the_px4_way(wing_trim_elevon):
    e, thr = wing_trim_elevon
    _, _, up = _wing_fly(e + 0.3, e + 0.3, thr, 0.2)  # both trailing edges up: nose up
    _, _, down = _wing_fly(e - 0.3, e - 0.3, thr, 0.2)
    assert _gyro(up)[-1][1] > 0.2 and _gyro(down)[-1][1] < -0.2
    _, _, right = _wing_fly(e - 0.3, e + 0.3, thr, 0.2)  # right elevon up, left down: roll right
    assert _gyro(right)[-1][0] > 0.5
    _, _, full = _wing_fly(e, e, 1.0, 0.3)
    _, _, idle = _wing_fly(e, e, 0.0, 0.3)
    xacc = [m.xacc for m in full if m.get_type() == "HIL_SENSOR"][-1] - [
        m.xacc for m in idle if m.get_type() == "HIL_SENSOR"
    ][-1]
    assert xacc > 2.0  # thrust


def test_only_the_f450_and_the_zagi_can_be_flown_in_the_loop():
    with pytest.raises(ValueError, match="unicycle"):
        make_hil_vehicle("unicycle", DT)
    with pytest.raises(ValueError, match="4 motor channels"):
        HilMultirotor(DT, channels=(0, 1, 2))
