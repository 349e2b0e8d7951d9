"""sim_bridge against hostile inputs and dead controllers (issue 12).

1. Real time: /sim/spawn_vehicle at 1e30 m and 1e9 m/s, /sim/set_wind 1e9 m/s, /sim/inject_fault
   with absurd numbers and ids, setpoints 1e30 m away: every request refused with the input and
   the reason, the simulator alive, no vehicle's state non-finite, no vehicle moved by them; a
   HEADING_ALT_SPEED stream that stops turns into HOLD after setpoint_timeout (/diagnostics says so).
2. Lockstep: one of two controllers dies; it is dropped within lockstep_drop_after of wall time,
   the other goes on at full speed, and it is taken back when it answers again.
"""

from __future__ import annotations

import math
import time

NAN = math.nan
SCENARIO = """
name: hostile
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
duration: 0.0
vehicles:
  - {id: mav1, model: zagi_mav, position: [0.0, 0.0, 100.0], yaw_deg: 0.0, airspeed: 15.0}
  - {id: mav2, model: unicycle, position: [0.0, 300.0, 100.0], yaw_deg: 0.0, airspeed: 15.0}
"""


def _setpoint(vid, stamp, mode, **f):
    from uav_team_msgs.msg import AutopilotSetpoint

    m = AutopilotSetpoint(vehicle_id=vid, mode=mode)
    m.header.stamp = stamp
    m.header.frame_id = "map"
    for name in ("yaw", "yaw_rate", "altitude", "airspeed"):
        setattr(m, name, float(f.get(name, NAN)))
    m.position.x, m.position.y, m.position.z = f.get("position", (NAN, NAN, NAN))
    m.velocity.x, m.velocity.y, m.velocity.z = f.get("velocity", (NAN, NAN, NAN))
    return m


def test_bad_service_calls_and_setpoints_are_refused_and_a_silent_stream_holds(launcher, probe, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray

    from uav_team_common import names
    from uav_team_msgs.msg import AutopilotSetpoint, AutopilotStatus, TrackArray
    from uav_team_msgs.srv import InjectFault, SetWind, SpawnVehicle

    f = tmp_path / "hostile.yaml"
    f.write_text(SCENARIO)
    sim = launcher.run(
        "uav_sim_bridge", "sim_bridge", "-p", f"scenario_file:={f}", "-p", "real_time_factor:=2.0", name="sim"
    )
    truth = probe.subscribe(TrackArray, names.SIM_GROUND_TRUTH, names.SENSOR_QOS)
    diag = probe.subscribe(DiagnosticArray, "/diagnostics", names.COMMAND_QOS)
    status = probe.subscribe(AutopilotStatus, names.vehicle_topic("mav1", names.AUTOPILOT_STATUS), names.COMMAND_QOS)
    probe.spin_until(lambda: len(truth) > 3, 60.0, "ground truth")

    def spawn(vid, pos, speed, model="zagi_mav"):
        r = SpawnVehicle.Request(vehicle_id=vid, model=model, yaw=0.0, speed=speed)
        r.position.x, r.position.y, r.position.z = pos
        return probe.call(SpawnVehicle, names.SPAWN_VEHICLE_SRV, r)

    refused = []
    for args, needle in (
        (("x1", (1e30, 0.0, 100.0), 15.0), "position.x"),
        (("x2", (0.0, 0.0, 100.0), 1e9), "speed"),
        (("x3", (NAN, 0.0, 100.0), 15.0), "not finite"),
        (("x4", (0.0, 0.0, 1e7), 15.0), "position.z"),
        (("bad/id", (0.0, 0.0, 100.0), 15.0), "vehicle_id"),
        (("x5", (0.0, 0.0, 100.0), 15.0, "no_such_model"), "unknown model"),
    ):
        res = spawn(*args)
        assert not res.success and needle in res.message, res.message
        refused.append(res.message)
    for wind, turb, needle in (((1e9, 0.0, 0.0), 0.0, "wind"), ((NAN, 0, 0), 0.0, "wind"), ((1, 0, 0), 1e6, "turb")):
        r = SetWind.Request(turbulence=turb)
        r.wind.x, r.wind.y, r.wind.z = wind
        res = probe.call(SetWind, names.SET_WIND_SRV, r)
        assert not res.success and needle in res.message, res.message
    for vid, mag, dur, needle in (("mav1", 1e300, 1.0, "magnitude"), ("mav1", 0.0, -5.0, "duration"),
                                  ("mav1", 0.0, math.inf, "duration"), ("ghost", 0.0, 1.0, "ghost")):  # fmt: skip
        res = probe.call(
            InjectFault,
            names.INJECT_FAULT_SRV,
            InjectFault.Request(vehicle_id=vid, fault=1, magnitude=mag, duration=dur),
        )
        assert not res.success and needle in res.message, res.message

    def mav1():
        return next(t for t in truth[-1].tracks if t.track_id == "mav1")

    # Hostile setpoints: refused, mav1 keeps flying its initial heading (east) at its altitude.
    pub = probe.node.create_publisher(
        AutopilotSetpoint, names.vehicle_topic("mav1", names.AUTOPILOT_SETPOINT), names.COMMAND_QOS
    )
    probe.spin_until(lambda: pub.get_subscription_count() > 0, 20.0, "sim_bridge's setpoint subscription")
    now = probe.node.get_clock().now().to_msg
    for bad in (
        dict(mode=2, position=(1e30, 0.0, 100.0)),
        dict(mode=2, position=(1e7, 0.0, 100.0)),
        dict(mode=1, yaw=0.0, altitude=1e30, airspeed=15.0),
        dict(mode=1, yaw=math.inf, altitude=100.0, airspeed=15.0),
        dict(mode=3, velocity=(1e9, 0.0, 0.0)),
    ):
        pub.publish(_setpoint("mav1", now(), **bad))
    probe.spin_for(2.0)
    assert sim.alive()
    s = [mav1()]
    assert all(math.isfinite(x) for x in (s[0].position.x, s[0].position.y, s[0].position.z))
    assert abs(s[0].position.y) < 30.0 and abs(s[0].position.z - 100.0) < 15.0  # not turned by a refused setpoint
    out = sim.output()
    assert "rejected setpoint (position.x: 1e+30 m is outside" in out, out[-3000:]

    # A HEADING_ALT_SPEED stream (north, 120 m) for 3 s, then silence: HOLD after setpoint_timeout.
    t_end = time.monotonic() + 3.0
    while time.monotonic() < t_end:
        pub.publish(_setpoint("mav1", now(), 1, yaw=math.pi / 2, altitude=120.0, airspeed=15.0))
        probe.spin_for(0.1)
    probe.spin_until(
        lambda: any("mav1: no setpoint for" in st.message and "holds" in st.message for d in diag for st in d.status),
        20.0,
        "/diagnostics: mav1 holds after its setpoint stream stopped",
    )
    probe.spin_until(lambda: status and status[-1].setpoint_mode == AutopilotSetpoint.MODE_HOLD, 10.0, "mav1 in HOLD")
    assert sim.alive()
    for m in truth[-20:]:
        for tr in m.tracks:
            assert all(math.isfinite(x) for x in (tr.position.x, tr.position.y, tr.position.z, tr.velocity.x))


def test_lockstep_drops_a_dead_controller_within_the_bound_and_takes_it_back(launcher, probe, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock

    from uav_team_common import names
    from uav_team_msgs.msg import AutopilotSetpoint

    f = tmp_path / "lockstep.yaml"
    f.write_text(SCENARIO)
    ids = ("mav1", "mav2")
    pubs = {
        v: probe.node.create_publisher(
            AutopilotSetpoint, names.vehicle_topic(v, names.AUTOPILOT_SETPOINT), names.COMMAND_QOS
        )
        for v in ids
    }
    keep = [
        probe.node.create_subscription(Odometry, names.vehicle_topic(v, names.SIM_ODOM), lambda m: None, 1) for v in ids
    ]
    alive = {"mav1": True, "mav2": True}
    ticks: list[tuple[float, float]] = []  # (sim t, wall)

    def on_clock(msg):
        t = msg.clock.sec + msg.clock.nanosec * 1e-9
        if not ticks or t > ticks[-1][0]:
            ticks.append((t, time.monotonic()))
        for v in ids:
            if alive[v]:
                pubs[v].publish(_setpoint(v, msg.clock, 1, yaw=0.0, altitude=100.0, airspeed=15.0))

    keep.append(probe.node.create_subscription(Clock, names.CLOCK, on_clock, names.CLOCK_QOS))
    diag = probe.subscribe(DiagnosticArray, "/diagnostics", names.COMMAND_QOS)
    sim = launcher.run(
        "uav_sim_bridge", "sim_bridge", "-p", f"scenario_file:={f}", "-p", "lockstep:=true",
        "-p", "lockstep_drop_after:=2.0", "-p", "lockstep_timeout:=60.0", name="sim",
    )  # fmt: skip
    probe.spin_until(lambda: ticks and ticks[-1][0] > 3.0, 90.0, "3 s of lockstep")
    alive["mav2"] = False
    t_dead = time.monotonic()
    probe.spin_until(
        lambda: any("mav2 has not answered" in st.message for d in diag for st in d.status), 15.0, "mav2 dropped"
    )
    detected = time.monotonic() - t_dead
    assert detected < 5.0, detected
    t0 = ticks[-1][0]
    after = t_dead + detected + 0.5  # wall time from which every tick is one without mav2

    def ticks_after() -> list:
        return [tk for tk in ticks if tk[1] > after]

    # With one member left the lockstep is fast (5 s simulated can pass in well under 0.5 s of wall time, as in
    # the CI run of d35d068, which left no tick to measure): wait for 5 s more simulated and 50 ticks after `after`.
    probe.spin_until(
        lambda: ticks[-1][0] > t0 + 5.0 and len(ticks_after()) >= 50, 60.0, "5 s and 50 ticks of lockstep without mav2"
    )
    # no tick after the drop waited anywhere near the bound
    late = [(b[1] - a[1]) for a, b in zip(ticks, ticks[1:], strict=False) if a[1] > after]
    assert late and max(late) < 2.0, max(late) if late else "no tick after the drop"
    alive["mav2"] = True
    probe.spin_until(
        lambda: any("mav2 answers again" in st.message for d in diag for st in d.status), 15.0, "mav2 taken back"
    )
    assert sim.alive()
    for s in keep:
        probe.node.destroy_subscription(s)
