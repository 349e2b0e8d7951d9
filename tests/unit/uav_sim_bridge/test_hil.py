"""PX4 simulator MAVLink interface core (uav_sim_bridge.hil): ISA, frames, sensors, packing, lockstep."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from uav_sim_bridge import frames
from uav_sim_bridge.hil import (
    COG_UNKNOWN,
    EXACT,
    FIELDS_ACCEL,
    FIELDS_BARO,
    FIELDS_DIFF_PRESSURE,
    FIELDS_GYRO,
    FIELDS_MAG,
    ActuatorControls,
    FlyingWingChannels,
    HilConfig,
    HilSession,
    HilTruth,
    MagneticField,
    SensorNoise,
    SensorSynth,
    flying_wing_surfaces,
    isa_density,
    isa_pressure,
    isa_temperature,
    pressure_altitude,
    quad_motors,
    truth_from_state,
)
from uav_sim_bridge.models.types import AircraftState

G = 9.80665


def _truth(**kw) -> HilTruth:
    base = dict(
        lat=47.4,
        lon=8.5,
        alt=500.0,
        velocity_ned=np.zeros(3),
        euler=np.zeros(3),
        rates_frd=np.zeros(3),
        specific_force_frd=np.array([0.0, 0.0, -G]),
        airspeed=0.0,
    )
    base.update(kw)
    return HilTruth(**base)


class FakeVehicle:
    """Records what the session applies and steps; its truth is a constant."""

    def __init__(self, airspeed_sensor: bool = False, truth: HilTruth | None = None) -> None:
        self.airspeed_sensor = airspeed_sensor
        self.applied: list[ActuatorControls] = []
        self.steps = 0
        self._truth = truth or _truth()

    def apply(self, controls: ActuatorControls) -> None:
        self.applied.append(controls)

    def step(self) -> None:
        self.steps += 1

    def truth(self) -> HilTruth:
        return self._truth

    def state(self):  # pragma: no cover - the session never asks
        raise AssertionError


class Peer:
    """The autopilot's side: packs actuator messages, parses what the simulator sends."""

    def __init__(self) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)

    def actuators(self, controls=(0.0,) * 4, armed: bool = True, lockstep: bool = True, t: int = 0) -> bytes:
        c = list(controls) + [0.0] * (16 - len(controls))
        mode = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
        return self.mav.hil_actuator_controls_encode(t, c, mode, 1 if lockstep else 0).pack(self.mav)

    def parse(self, data: bytes) -> list:
        return self.mav.parse_buffer(data) or []


# ---------------------------------------------------------------------------
# ISA and the magnetic field
# ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("h", "p_hpa", "t_k"),
    [(0.0, 1013.25, 288.150), (1000.0, 898.76, 281.651), (5000.0, 540.48, 255.676), (15000.0, 121.11, 216.650)],
)
def test_isa_pressure_and_temperature_match_the_standard_atmosphere_table(h, p_hpa, t_k):
    # U.S. Standard Atmosphere 1976 (= ICAO ISA below 20 km), geometric heights
    assert isa_pressure(h) / 100.0 == pytest.approx(p_hpa, abs=0.01)
    assert isa_temperature(h) == pytest.approx(t_k, abs=1e-3)


def test_isa_sea_level_density():
    assert isa_density(0.0) == pytest.approx(1.2250, abs=1e-4)


@pytest.mark.parametrize("h", [-400.0, 0.0, 488.0, 3000.0, 10999.0, 11000.0, 18000.0])
def test_pressure_altitude_inverts_isa_pressure(h):
    assert pressure_altitude(isa_pressure(h)) == pytest.approx(h, abs=1e-6)


def test_magnetic_field_ned_from_declination_inclination_intensity():
    b = MagneticField(declination_deg=90.0, inclination_deg=60.0, intensity=0.5).ned()
    np.testing.assert_allclose(b, [0.0, 0.25, 0.5 * math.sin(math.radians(60.0))], atol=1e-12)
    assert np.linalg.norm(MagneticField().ned()) == pytest.approx(0.48)


# ---------------------------------------------------------------------------
# Frames and sensors
# ---------------------------------------------------------------------------
def test_truth_from_state_converts_enu_flu_to_ned_frd():
    s = AircraftState(
        t=0.0,
        position=[0.0, 0.0, 0.0],
        velocity=[1.0, 2.0, 3.0],  # east, north, up
        rpy=[0.1, 0.2, 0.3],  # REP 103: pitch > 0 nose down
        body_rates=[0.4, 0.5, 0.6],  # FLU
        airspeed=7.0,
        lat=47.0,
        lon=8.0,
        alt_msl=500.0,
    )
    t = truth_from_state(s, [0.0, 0.0, G])
    np.testing.assert_allclose(t.velocity_ned, [2.0, 1.0, -3.0])
    np.testing.assert_allclose(t.euler, [0.1, -0.2, math.pi / 2 - 0.3])
    np.testing.assert_allclose(t.rates_frd, [0.4, -0.5, -0.6])
    np.testing.assert_allclose(t.specific_force_frd, [0.0, 0.0, -G])
    assert (t.lat, t.lon, t.alt, t.airspeed) == (47.0, 8.0, 500.0, 7.0)
    w, x, y, z = t.quaternion()
    np.testing.assert_allclose(frames.euler_from_quaternion([x, y, z, w]), t.euler, atol=1e-12)


def test_exact_sensors_read_the_ground_truth():
    synth = SensorSynth(HilConfig(noise=EXACT))
    t = _truth(rates_frd=np.array([0.1, -0.2, 0.3]), specific_force_frd=np.array([1.0, 2.0, -9.0]))
    np.testing.assert_array_equal(synth.accel(t), [1.0, 2.0, -9.0])
    np.testing.assert_array_equal(synth.gyro(t), [0.1, -0.2, 0.3])
    b = synth.baro(t)
    assert b.abs_pressure == pytest.approx(isa_pressure(500.0) / 100.0)
    assert b.pressure_alt == pytest.approx(500.0)
    assert b.temperature == pytest.approx(isa_temperature(500.0) - 273.15)
    assert b.diff_pressure == 0.0


def test_magnetometer_reads_the_earth_field_rotated_into_the_body():
    synth = SensorSynth(HilConfig(noise=EXACT))
    b = MagneticField().ned()
    np.testing.assert_allclose(synth.mag(_truth()), b, atol=1e-12)  # level, nose north: body = NED
    east = synth.mag(_truth(euler=np.array([0.0, 0.0, math.pi / 2])))  # nose east: right wing points south
    np.testing.assert_allclose(east, [b[1], -b[0], b[2]], atol=1e-12)
    rolled = synth.mag(_truth(euler=np.array([math.pi, 0.0, 0.0])))  # upside down, nose north
    np.testing.assert_allclose(rolled, [b[0], -b[1], -b[2]], atol=1e-12)


def test_differential_pressure_is_the_dynamic_pressure_of_the_airspeed():
    b = SensorSynth(HilConfig(noise=EXACT)).baro(_truth(alt=0.0, airspeed=20.0))
    assert b.diff_pressure == pytest.approx(0.5 * 1.225 * 400.0 / 100.0, rel=1e-4)


def test_exact_gps_encodes_position_velocity_and_course():
    synth = SensorSynth(HilConfig(noise=EXACT))
    g = synth.gps(_truth(lat=47.397742, lon=8.545594, alt=488.25, velocity_ned=np.array([0.0, 5.0, -1.0])))
    assert (g.lat_e7, g.lon_e7, g.alt_mm) == (473977420, 85455940, 488250)
    assert (g.vn, g.ve, g.vd, g.vel, g.cog) == (0, 500, -100, 500, 9000)
    still = synth.gps(_truth(velocity_ned=np.array([0.05, 0.0, 0.0])))
    assert still.cog == COG_UNKNOWN and still.vel == 5
    southwest = synth.gps(_truth(velocity_ned=np.array([-3.0, -3.0, 0.0])))
    assert southwest.cog == 22500


def test_sensor_noise_has_the_configured_sigma_and_the_seed_fixes_it():
    noise = SensorNoise(accel=0.2, gyro=0.01, mag=0.005, baro=0.1, gps_horizontal=2.0, gps_vertical=3.0)
    cfg = HilConfig(noise=noise)
    synth = SensorSynth(cfg, seed=7)
    t = _truth()
    acc = np.array([synth.accel(t) for _ in range(4000)])
    gyr = np.array([synth.gyro(t) for _ in range(4000)])
    mag = np.array([synth.mag(t) for _ in range(4000)])
    baro = np.array([synth.baro(t).abs_pressure for _ in range(4000)])
    np.testing.assert_allclose(acc.std(axis=0), 0.2, rtol=0.06)
    np.testing.assert_allclose(acc.mean(axis=0), [0.0, 0.0, -G], atol=0.02)
    np.testing.assert_allclose(gyr.std(axis=0), 0.01, rtol=0.06)
    np.testing.assert_allclose(mag.std(axis=0), 0.005, rtol=0.06)
    assert baro.std() == pytest.approx(0.1, rel=0.06)
    fixes = [synth.gps(t) for _ in range(2000)]
    north = np.array([(g.lat_e7 * 1e-7 - 47.4) * math.radians(1.0) * 6.366e6 for g in fixes])
    up = np.array([g.alt_mm * 1e-3 - 500.0 for g in fixes])
    assert north.std() == pytest.approx(2.0, rel=0.08)
    assert up.std() == pytest.approx(3.0, rel=0.08)
    assert (fixes[0].eph, fixes[0].epv) == (200, 300)
    a, b = SensorSynth(cfg, seed=7), SensorSynth(cfg, seed=7)
    np.testing.assert_array_equal([a.accel(t) for _ in range(5)], [b.accel(t) for _ in range(5)])
    c = SensorSynth(cfg, seed=8)
    assert not np.array_equal(SensorSynth(cfg, seed=7).accel(t), c.accel(t))


def test_config_rejects_what_the_interface_cannot_serve():
    with pytest.raises(ValueError, match="dt_us"):
        HilConfig(dt_us=4000.0).validate()  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="gps_rate"):
        HilConfig(gps_rate=500.0).validate()  # faster than the 250 Hz physics
    with pytest.raises(ValueError, match="accel"):
        HilConfig(noise=SensorNoise(accel=-1.0)).validate()


# ---------------------------------------------------------------------------
# Actuator mapping
# ---------------------------------------------------------------------------
def test_quad_motors_are_the_first_four_outputs_clipped_and_off_while_disarmed():
    peer = Peer()
    (m,) = peer.parse(peer.actuators([0.5, 1.5, -0.2, math.nan, 0.9]))
    ac = ActuatorControls.from_message(m)
    assert ac.armed and ac.lockstep
    np.testing.assert_array_equal(quad_motors(ac), [0.5, 1.0, 0.0, 0.0])
    (m,) = peer.parse(peer.actuators([0.5] * 4, armed=False, lockstep=False))
    ac = ActuatorControls.from_message(m)
    assert not ac.armed and not ac.lockstep
    np.testing.assert_array_equal(quad_motors(ac), [0.0] * 4)


def test_flying_wing_elevons_map_to_the_jsbsim_virtual_aileron_and_elevator():
    def ac(left, right, throttle, armed=True):
        c = [0.0] * 16
        c[0], c[1], c[3] = left, right, throttle
        return ActuatorControls(0, tuple(c), armed, True)

    roll_right = flying_wing_surfaces(ac(-1.0, 1.0, 0.5))  # right elevon up, left down
    assert (roll_right.aileron, roll_right.elevator, roll_right.throttle) == (1.0, 0.0, 0.5)
    nose_up = flying_wing_surfaces(ac(0.4, 0.4, 0.0))  # both trailing edges up
    assert (nose_up.aileron, nose_up.elevator) == (0.0, -0.4)  # JSBSim elevator > 0 is nose down
    assert flying_wing_surfaces(ac(0.0, 0.0, 0.8, armed=False)).throttle == 0.0
    swapped = flying_wing_surfaces(ac(0.0, 0.6, 0.0), FlyingWingChannels(left_elevon=1, right_elevon=0))
    assert swapped.aileron == pytest.approx(-0.3)


# ---------------------------------------------------------------------------
# Session: messages, rates, lockstep
# ---------------------------------------------------------------------------
def _run_free(session: HilSession, peer: Peer, steps: int) -> list:
    msgs = peer.parse(session.sensors())
    for _ in range(steps):
        msgs += peer.parse(session.advance())
    return msgs


def test_hil_sensor_carries_accel_and_gyro_every_step_and_mag_baro_at_their_rates():
    session, peer = HilSession(FakeVehicle(), HilConfig(noise=EXACT)), Peer()
    msgs = _run_free(session, peer, 248)  # 249 states, t = 4 ms ... 996 ms: one of each 1 s period
    sensors = [m for m in msgs if m.get_type() == "HIL_SENSOR"]
    assert len(sensors) == 249
    assert [m.time_usec for m in sensors] == [4000 * (k + 1) for k in range(249)]
    assert all(m.fields_updated & (FIELDS_ACCEL | FIELDS_GYRO) == FIELDS_ACCEL | FIELDS_GYRO for m in sensors)
    assert sum(m.fields_updated & FIELDS_MAG == FIELDS_MAG for m in sensors) == 100
    assert sum(m.fields_updated & FIELDS_BARO == FIELDS_BARO for m in sensors) == 50
    assert not any(m.fields_updated & FIELDS_DIFF_PRESSURE for m in sensors)  # no pitot on a multirotor
    assert all(m.id == 0 for m in sensors)
    s = sensors[0]
    assert (s.xacc, s.yacc, s.zacc) == (0.0, 0.0, pytest.approx(-G))
    assert s.abs_pressure == pytest.approx(isa_pressure(500.0) / 100.0)
    assert s.pressure_alt == pytest.approx(500.0, abs=1e-3)
    gps = [m for m in msgs if m.get_type() == "HIL_GPS"]
    assert len(gps) == 10 and all(g.fix_type == 3 and g.satellites_visible == 10 for g in gps)
    assert sum(m.get_type() == "HIL_STATE_QUATERNION" for m in msgs) == 50
    assert session.sent == {"HIL_SENSOR": 249, "HIL_GPS": 10, "HIL_STATE_QUATERNION": 50}


def test_fixed_wing_sends_differential_pressure_with_the_barometer():
    v = FakeVehicle(airspeed_sensor=True, truth=_truth(alt=0.0, airspeed=15.0))
    session, peer = HilSession(v, HilConfig(noise=EXACT, airspeed_sensor=True)), Peer()
    (s, *_) = peer.parse(session.sensors())
    assert s.fields_updated & FIELDS_DIFF_PRESSURE
    assert s.diff_pressure == pytest.approx(0.5 * 1.225 * 225.0 / 100.0, rel=1e-4)


def test_hil_state_quaternion_is_the_ground_truth_in_mavlink_units():
    t = _truth(
        euler=np.array([0.1, -0.2, 2.0]),
        rates_frd=np.array([0.01, 0.02, 0.03]),
        velocity_ned=np.array([1.0, -2.0, 0.5]),
        airspeed=12.0,
    )
    session, peer = HilSession(FakeVehicle(truth=t), HilConfig(noise=EXACT)), Peer()
    (q,) = [m for m in peer.parse(session.sensors()) if m.get_type() == "HIL_STATE_QUATERNION"]
    w, x, y, z = q.attitude_quaternion
    np.testing.assert_allclose(frames.euler_from_quaternion([x, y, z, w]), [0.1, -0.2, 2.0], atol=1e-6)
    assert (q.rollspeed, q.pitchspeed, q.yawspeed) == pytest.approx((0.01, 0.02, 0.03))
    assert (q.vx, q.vy, q.vz, q.true_airspeed) == (100, -200, 50, 1200)
    assert q.ind_airspeed == round(1200 * math.sqrt(isa_density(500.0) / isa_density(0.0)))
    assert (q.xacc, q.yacc, q.zacc) == (0, 0, -1000)  # specific force, mG
    assert (q.lat, q.lon, q.alt) == (474000000, 85000000, 500000)


def test_before_the_first_actuator_message_the_simulator_free_runs_with_everything_off():
    v = FakeVehicle()
    session = HilSession(v, HilConfig(noise=EXACT))
    assert session.ready() and not session.lockstep
    for _ in range(3):
        session.advance()
    assert v.steps == 3 and session.time_usec == 4 * 4000
    assert all(not c.armed and not any(c.controls) for c in v.applied)


def test_lockstep_steps_exactly_once_per_actuator_message_in_order():
    v, peer = FakeVehicle(), Peer()
    session = HilSession(v, HilConfig(noise=EXACT))
    session.receive(peer.actuators([0.1] * 4))
    assert session.lockstep and session.ready()
    session.advance()
    assert not session.ready()
    with pytest.raises(RuntimeError, match="no actuator message"):
        session.advance()
    session.receive(peer.actuators([0.2] * 4) + peer.actuators([0.3] * 4) + peer.actuators([0.4] * 4))
    stamps = []
    while session.ready():
        (s, *_) = peer.parse(session.advance())
        stamps.append(s.time_usec)
    assert v.steps == 4 and stamps == [12000, 16000, 20000]
    assert [c.controls[0] for c in v.applied[1:]] == pytest.approx([0.1, 0.2, 0.3, 0.4])
    assert session.received["HIL_ACTUATOR_CONTROLS"] == 4
    assert any("lockstep on" in line for line in session.drain_log())


def test_without_the_lockstep_flag_the_newest_controls_apply_and_stepping_never_waits():
    v, peer = FakeVehicle(), Peer()
    session = HilSession(v, HilConfig(noise=EXACT))
    session.receive(peer.actuators([0.2] * 4, lockstep=False) + peer.actuators([0.6] * 4, lockstep=False))
    session.advance()
    session.advance()
    assert not session.lockstep and session.ready()
    assert [c.controls[0] for c in v.applied[1:]] == pytest.approx([0.6, 0.6])


def test_set_message_interval_changes_the_ground_truth_rate_and_is_acknowledged():
    session, peer = HilSession(FakeVehicle(), HilConfig(noise=EXACT, state_rate=0.0)), Peer()

    def interval(msg_id, us):
        data = peer.mav.command_long_encode(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, us, 0, 0, 0, 0, 0)
        (ack,) = peer.parse(b"".join(session.receive(data.pack(peer.mav))))
        return ack

    assert sum(m.get_type() == "HIL_STATE_QUATERNION" for m in _run_free(session, peer, 249)) == 0
    ack = interval(mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, 5000)  # what PX4 asks for: 200 Hz
    assert ack.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL and ack.result == mavlink.MAV_RESULT_ACCEPTED
    msgs = [peer.parse(session.advance()) for _ in range(250)]  # 1 s
    assert abs(sum(m.get_type() == "HIL_STATE_QUATERNION" for ms in msgs for m in ms) - 200) <= 1
    interval(mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, -1)
    msgs = [peer.parse(session.advance()) for _ in range(50)]
    assert sum(m.get_type() == "HIL_STATE_QUATERNION" for ms in msgs for m in ms) == 0
    assert interval(mavlink.MAVLINK_MSG_ID_ATTITUDE, 1000).result == mavlink.MAV_RESULT_UNSUPPORTED


def test_a_new_link_starts_free_running_again_and_keeps_the_time():
    v, peer = FakeVehicle(), Peer()
    session = HilSession(v, HilConfig(noise=EXACT))
    session.receive(peer.actuators([0.5] * 4) + peer.actuators([0.5] * 4))
    session.advance()
    session.reset_link()
    assert not session.lockstep and not session.queue and session.ready()
    session.advance()
    assert session.time_usec == 3 * 4000
