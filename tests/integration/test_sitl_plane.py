"""A real ArduPlane SITL flown through mavlink_bridge and level1_stack: take-off, orbit, return.

Level 1's fixed-wing take-off order on the ground is accepted for an ArduPilot autopilot
(the simulator's fixed wings are refused: tests/unit/uav_level1_vehicle); the bridge sets
TKOFF_ALT to the ordered height above home (ArduPlane answers NAV_TAKEOFF with FAILED and
climbs in mode TAKEOFF to TKOFF_ALT), arms and switches to TAKEOFF. Then an orbit order
(the vector field of level 1 as HEADING_ALT_SPEED, DO_REPOSITION points ahead in GUIDED)
and rtl (level 1: home, then its loiter there). Every check uses SITL's own telemetry on
its second port. Printed: the take-off altitude, TKOFF_ALT read back, the orbit's radius
(mean and spread over one revolution), the distance to home at the end.
"""

from __future__ import annotations

import math
import os
import time

import numpy as np
import pytest

from helpers.sitl import (
    Monitor,
    enu_of,
    home_of,
    order,
    order_ok,
    origin_args,
    refusal_passes,
    sitl_dir_or_skip,
    start_sitl,
    subscribe_status,
)

SPEEDUP = min(2.0, float(os.environ.get("UAV_SITL_SPEEDUP", "3")))  # ROS-side latency scales with it
INSTANCE = 4
# The ground side's latency from the autopilot's state to its heading command (bridge -> sensing -> vehicle
# control -> bridge), wall seconds: about 1 s on the loaded 2-core test machine (fitted from the orbit
# radius at speedup 2 and 3: the error scales with the speedup, so it is wall-clock latency).
HEADING_LATENCY = float(os.environ.get("UAV_SITL_HEADING_LATENCY", "1.0"))
TAKEOFF_Z = 60.0
CENTER, RADIUS, ORBIT_Z, SPEED = (300.0, 500.0), 150.0, 80.0, 18.0


def rel_alt(mon: Monitor) -> float:
    g = mon.latest("GLOBAL_POSITION_INT")
    return math.nan if g is None else g.relative_alt * 1e-3


@pytest.mark.scenario
def test_sitl_plane_takeoff_orbit_rtl(launcher, probe, tmp_path):
    sitl_dir_or_skip()
    sitl = start_sitl("plane", INSTANCE, home_of(0.0), tmp_path / "plane", speedup=SPEEDUP)
    mon = None
    try:
        launcher.run(
            "uav_sim_bridge", "mavlink_bridge", "-p", f"links:=['uav5=tcp://127.0.0.1:{sitl.port}']", *origin_args(),
            "-p", "heartbeat_rate:=2.0", "-p", "reposition_period:=0.2", "-p", f"heading_latency:={HEADING_LATENCY}", name="bridge",
        )  # fmt: skip
        launcher.run("uav_level1_vehicle", "level1_stack", args=("--vehicles", "uav5"), name="level1")
        mon = Monitor(sitl.monitor_port)
        statuses = subscribe_status(probe, ["uav5"])
        probe.spin_until(
            lambda: bool(statuses["uav5"]) and statuses["uav5"][-1].vehicle_model == "fixed_wing",
            60.0,
            "the bridge reporting the ArduPlane",
        )
        t0 = time.monotonic()
        while True:  # until level 1 has a state of the plane
            res = order(probe, "uav5", order="takeoff", altitude=TAKEOFF_Z)
            if res.accepted or not refusal_passes(res.message):
                break
            probe.spin_for(0.5)
            assert time.monotonic() - t0 < 60.0, res.message
        assert res.accepted, res.message
        assert "autopilot's take-off" in res.message, res.message
        probe.spin_until(lambda: rel_alt(mon) > TAKEOFF_Z - 3.0, 240.0, f"the plane above {TAKEOFF_Z - 3:g} m")
        probe.spin_for(10.0)
        alts = [g.relative_alt * 1e-3 for g in mon.positions_since(time.monotonic() - 8.0)]
        tkoff = mon.param("TKOFF_ALT")
        print(
            f"\ntake-off: TKOFF_ALT read back {tkoff}, altitude {np.mean(alts):.1f} m "
            f"(min {min(alts):.1f}, max {max(alts):.1f}) ordered {TAKEOFF_Z:g} m; "
            f"{time.monotonic() - t0:.0f} s after the order at speedup {SPEEDUP:g}"
        )
        assert tkoff is not None and abs(tkoff - TAKEOFF_Z) < 0.1, f"TKOFF_ALT {tkoff}"
        assert abs(np.mean(alts) - TAKEOFF_Z) < 5.0, f"took off to {np.mean(alts):.1f} m, ordered {TAKEOFF_Z:g}"

        order_ok(probe, "uav5", order="orbit", position=(*CENTER, ORBIT_Z), radius=RADIUS, speed=SPEED)

        def radius_now() -> float:
            p = enu_of(mon.latest("GLOBAL_POSITION_INT"))
            return math.hypot(p[0] - CENTER[0], p[1] - CENTER[1])

        t_order = time.monotonic()
        probe.spin_until(lambda: radius_now() < 1.5 * RADIUS, 120.0, "the plane at its orbit")
        t_join = time.monotonic()
        while time.monotonic() - t_join < 40.0 and abs(radius_now() - RADIUS) > 10.0:  # settle (or measure as it is)
            probe.spin_for(1.0)
        print(f"orbit joined {time.monotonic() - t_order:.0f} s after the order")
        t_orbit = time.monotonic()
        lap_wall = 2 * math.pi * RADIUS * 1.25 / SPEED / SPEEDUP * 1.1
        probe.spin_for(lap_wall)
        pts = np.array([enu_of(g) for g in mon.positions_since(t_orbit)])
        r = np.hypot(pts[:, 0] - CENTER[0], pts[:, 1] - CENTER[1])
        ang = np.unwrap(np.arctan2(pts[:, 1] - CENTER[1], pts[:, 0] - CENTER[0]))
        hud = mon.latest("VFR_HUD")
        print(
            f"airspeed {hud.airspeed:.1f} m/s (ordered {SPEED:g}); orbit ordered R {RADIUS:g} m: mean radius {r.mean():.1f} m ({(r.mean() / RADIUS - 1) * 100:+.1f} %), "
            f"min {r.min():.1f}, max {r.max():.1f}; altitude {pts[:, 2].mean():.1f} m (ordered {ORBIT_Z:g}); "
            f"swept {abs(ang[-1] - ang[0]) / (2 * math.pi):.2f} laps"
        )
        assert abs(ang[-1] - ang[0]) > 1.8 * math.pi, "the plane did not fly round the centre"
        assert abs(r.mean() - RADIUS) <= 0.1 * RADIUS, f"mean orbit radius {r.mean():.1f} m, ordered {RADIUS:g}"
        assert r.max() - r.min() < 0.3 * RADIUS, f"orbit radius from {r.min():.0f} to {r.max():.0f} m"

        order_ok(probe, "uav5", order="rtl")

        def home_dist() -> float:
            p = enu_of(mon.latest("GLOBAL_POSITION_INT"))
            return math.hypot(p[0], p[1])

        probe.spin_until(lambda: home_dist() < 200.0, 240.0, "the plane back within 200 m of home")
        probe.spin_for(10.0)
        d = [math.hypot(*enu_of(g)[:2]) for g in mon.positions_since(time.monotonic() - 8.0)]
        print(f"rtl: {np.mean(d):.0f} m from home (level 1 loiters there), mode {statuses['uav5'][-1].mode}")
        assert max(d) < 200.0
        assert sitl.alive(), f"ArduPlane SITL exited:\n{sitl.output()[-2000:]}"
    finally:
        if mon is not None:
            mon.close()
        sitl.kill()
