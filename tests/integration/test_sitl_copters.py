"""Three real ArduCopter SITL instances flown through one mavlink_bridge and level1_stack.

Each copter is SITL instance I (TCP 5760+10*I for the bridge, system id I+1), at its own
home east of the map origin. The test orders each vehicle through level 1
(``/<id>/vehicle_control/command``): takeoff to 20 m, goto a point of its own, land; and
checks every step against the autopilot's own telemetry, read by an independent
pymavlink client on the instance's second port (5762+10*I), not against anything
the bridge reports. Skipped (one line saying how to get them) without SITL binaries.

Measured and printed: each takeoff altitude, each copter's distance to its ordered point
after arrival (must be within 1 m), and the time to disarm after landing.
"""

from __future__ import annotations

import math
import os
import time

import numpy as np
import pytest

from helpers.sitl import (
    REPO,
    Monitor,
    SitlProcess,
    armed,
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

SPEEDUP = float(os.environ.get("UAV_SITL_SPEEDUP", "3"))
VEHICLES = ("uav1", "uav2", "uav3")
HOME_EAST = (0.0, 15.0, 30.0)  # m east of the origin: instance I's home
TAKEOFF_Z = 20.0
GOALS = {"uav1": (40.0, 30.0, 30.0), "uav2": (-20.0, 45.0, 25.0), "uav3": (60.0, -25.0, 35.0)}


def wait_status(probe, statuses: dict, vid: str, cond, timeout: float, what: str) -> None:
    probe.spin_until(lambda: bool(statuses[vid]) and cond(statuses[vid][-1]), timeout, f"{vid}: {what}")


def start_team(launcher, tmp_path, n: int, *bridge_args: str, speedup: float = SPEEDUP):
    """n SITL copters, the bridge linked to all of them, level1_stack for their vehicles, a monitor each."""
    sitl_dir_or_skip()
    sitls: list[SitlProcess] = []
    for i in range(n):
        sitls.append(start_sitl("copter", i, home_of(HOME_EAST[i]), tmp_path / f"sitl{i}", speedup=speedup))
    links = ",".join(f"'{VEHICLES[i]}=tcp://127.0.0.1:{sitls[i].port}'" for i in range(n))
    launcher.run(
        "uav_sim_bridge", "mavlink_bridge", "-p", f"links:=[{links}]", *origin_args(),
        "-p", "heartbeat_rate:=2.0", *bridge_args, name="bridge",
    )  # fmt: skip
    launcher.run("uav_level1_vehicle", "level1_stack", args=("--vehicles", ",".join(VEHICLES[:n])), name="level1")
    monitors = [Monitor(s.monitor_port) for s in sitls]
    return sitls, monitors


def stop(sitls, monitors) -> None:
    for m in monitors:
        m.close()
    for s in sitls:
        s.kill()


def take_off_all(probe, statuses, monitors, vids, z: float, timeout: float) -> dict[str, float]:
    """Order takeoff as soon as level 1 knows each vehicle's type; the altitude each reached (its own telemetry)."""
    t0 = time.monotonic()
    pending = list(vids)
    while pending:
        for v in list(pending):
            if statuses[v] and statuses[v][-1].vehicle_model == "quadrotor":
                res = order(probe, v, order="takeoff", altitude=z)
                if res.accepted:
                    pending.remove(v)
                else:
                    assert refusal_passes(res.message), res.message
        probe.spin_for(0.5)
        assert time.monotonic() - t0 < 60.0, f"takeoff orders not accepted for {pending}"

    def up() -> bool:
        return all(
            (g := m.latest("GLOBAL_POSITION_INT")) is not None and g.relative_alt * 1e-3 > z - 0.5 for m in monitors
        )

    probe.spin_until(up, timeout, f"every copter at {z:g} m (SITL's own GLOBAL_POSITION_INT)")
    probe.spin_for(3.0)
    return {v: m.latest("GLOBAL_POSITION_INT").relative_alt * 1e-3 for v, m in zip(vids, monitors, strict=True)}


@pytest.mark.scenario
def test_three_sitl_copters_takeoff_goto_land(launcher, probe, tmp_path):
    sitls, monitors = start_team(launcher, tmp_path, 3)
    try:
        statuses = subscribe_status(probe, VEHICLES)
        t_start = time.monotonic()
        alts = take_off_all(probe, statuses, monitors, VEHICLES, TAKEOFF_Z, 240.0)
        print(f"\ntakeoff {time.monotonic() - t_start:.1f} s after start (speedup {SPEEDUP:g}); altitudes", alts)
        for v, a in alts.items():
            assert abs(a - TAKEOFF_Z) < 1.0, f"{v} took off to {a:.2f} m, ordered {TAKEOFF_Z:g} m"
        for v in VEHICLES:
            order_ok(probe, v, order="goto", position=GOALS[v], speed=5.0)

        def dists() -> dict[str, float]:
            out = {}
            for v, m in zip(VEHICLES, monitors, strict=True):
                g = m.latest("GLOBAL_POSITION_INT")
                out[v] = float(np.linalg.norm(enu_of(g) - np.array(GOALS[v])))
            return out

        probe.spin_until(lambda: max(dists().values()) < 1.0, 180.0, "every copter within 1 m of its goto point")
        probe.spin_for(5.0)  # settled: the error after arrival, not the first crossing of 1 m
        errs = dists()
        print("goto errors (m, SITL's own position):", {v: round(e, 2) for v, e in errs.items()})
        for v, e in errs.items():
            assert e < 1.0, f"{v} is {e:.2f} m from its ordered point {GOALS[v]}"
        t_land = time.monotonic()
        for v in VEHICLES:
            order_ok(probe, v, order="land")
        probe.spin_until(lambda: all(armed(m) is False for m in monitors), 240.0, "every copter landed and disarmed")
        print(f"landed and disarmed {time.monotonic() - t_land:.1f} s after the land orders")
        for v, m in zip(VEHICLES, monitors, strict=True):
            g = m.latest("GLOBAL_POSITION_INT")
            assert g.relative_alt * 1e-3 < 1.0, f"{v} disarmed at {g.relative_alt * 1e-3:.1f} m"
            assert math.hypot(*(enu_of(g)[:2] - np.array(GOALS[v][:2]))) < 3.0, f"{v} landed away from its point"
        for s in sitls:
            assert s.alive(), f"SITL instance {s.instance} exited:\n{s.output()[-2000:]}"
    finally:
        stop(sitls, monitors)


FORMATION_MISSION = REPO / "tests" / "data" / "sitl_copters_formation.yaml"
T1, FORMATION_R = (15.0, 60.0), 80.0  # the mission file's target and radius
COPTER_AVOIDANCE = ("-p", "safety_radius:=15.0", "-p", "horizon:=6.0", "-p", "margin:=5.0")


@pytest.mark.scenario
def test_three_sitl_copters_fly_a_level2_formation(launcher, probe, tmp_path):
    """A formation order flown from level 2 on three real autopilots: level 3 gives the three SITL copters
    one track_target task (bearing-only circular law about t1, radius 80 m, 20 m up); level2_stack flies
    it through level 1 and the bridge. With no simulator in this team, the test plays the part of the
    world that sim_bridge would publish on /sim/ground_truth, from which each sensing agent makes its
    bearings (there is no camera on a SITL copter): the stationary target t1, and the copters where
    their own SITL says they are. Checked on each SITL's own GLOBAL_POSITION_INT over 40 s: every
    copter near the circle, going round t1, at the altitude, and the three kept apart. Speedup 1: the
    levels run on the wall clock, as they would with real aircraft."""
    from uav_team_common import names
    from uav_team_msgs.msg import Detection, TaskStatus, Track, TrackArray

    sitls, monitors = start_team(launcher, tmp_path, 3, speedup=1.0)
    world = probe.node.create_publisher(TrackArray, names.SIM_GROUND_TRUTH, names.SENSOR_QOS)

    def publish_world() -> None:
        msg = TrackArray()
        msg.header.stamp = probe.node.get_clock().now().to_msg()
        msg.header.frame_id = "map"
        t1 = Track(track_id="t1", object_class=Detection.CLASS_TARGET)
        t1.header.stamp = msg.header.stamp
        t1.position.x, t1.position.y = T1
        msg.tracks.append(t1)
        for v, m in zip(VEHICLES, monitors, strict=True):
            g = m.latest("GLOBAL_POSITION_INT")
            if g is None:
                continue
            tr = Track(track_id=v, object_class=Detection.CLASS_VEHICLE, radius=0.5)
            tr.header.stamp = msg.header.stamp
            tr.position.x, tr.position.y, tr.position.z = (float(c) for c in enu_of(g))
            tr.velocity.x, tr.velocity.y, tr.velocity.z = g.vy * 0.01, g.vx * 0.01, -g.vz * 0.01  # NED cm/s -> ENU
            msg.tracks.append(tr)
        world.publish(msg)

    world_timer = probe.node.create_timer(0.1, publish_world)
    try:
        statuses = subscribe_status(probe, VEHICLES)
        alts = take_off_all(probe, statuses, monitors, VEHICLES, TAKEOFF_Z, 240.0)
        print("\ntakeoff altitudes (SITL's own):", {v: round(a, 2) for v, a in alts.items()})
        tasks = {
            v: probe.subscribe(TaskStatus, names.vehicle_topic(v, names.MISSION_STATUS), names.COMMAND_QOS)
            for v in VEHICLES
        }
        # level 2 only once the copters are up: with no task yet it orders a hold, which would end a climb
        # obstacle avoidance sized for 8 m/s copters (its defaults, a 40 m safety radius over a 15 s
        # horizon, are a 15 m/s fixed wing's: on the circle they turned the copters out to 110 m)
        launcher.run(
            "uav_level2_formation",
            "level2_stack",
            *COPTER_AVOIDANCE,
            args=("--vehicles", ",".join(VEHICLES)),
            name="level2",
        )
        launcher.run(
            "uav_level3_planning", "mission_planning_agent", "-p", f"mission_file:={FORMATION_MISSION}", name="level3"
        )
        probe.spin_until(
            lambda: all(
                t and t[-1].task_id == "orbit_t1" and t[-1].current_order == "follow_guidance" for t in tasks.values()
            ),
            120.0,
            "every copter following level 2's guidance for orbit_t1",
        )
        probe.spin_for(60.0)  # joining the circle
        t0 = time.monotonic()
        tracks: dict[str, list[np.ndarray]] = {v: [] for v in VEHICLES}
        while time.monotonic() - t0 < 40.0:
            probe.spin_for(0.5)
            for v, m in zip(VEHICLES, monitors, strict=True):
                tracks[v].append(enu_of(m.latest("GLOBAL_POSITION_INT")))
        report, min_sep = {}, math.inf
        for v in VEHICLES:
            p = np.array(tracks[v])
            r = np.hypot(p[:, 0] - T1[0], p[:, 1] - T1[1])
            ang = np.unwrap(np.arctan2(p[:, 1] - T1[1], p[:, 0] - T1[0]))
            report[v] = (float(np.median(r)), float(r.min()), float(r.max()), float(np.median(p[:, 2])),
                         float(np.degrees(abs(ang[-1] - ang[0]))))  # fmt: skip
        for i, a in enumerate(VEHICLES):
            for b in VEHICLES[i + 1 :]:
                d = np.linalg.norm(np.array(tracks[a])[:, :2] - np.array(tracks[b])[:, :2], axis=1)
                min_sep = min(min_sep, float(d.min()))
        print(
            "level-2 formation on three SITL copters over 40 s (SITL's own positions): "
            + "; ".join(
                f"{v} r {m:.1f} m ({lo:.1f}-{hi:.1f}), z {z:.1f} m, swept {sw:.0f} deg"
                for v, (m, lo, hi, z, sw) in report.items()
            )
            + f"; closest pair {min_sep:.1f} m"
        )
        for v, (med, _lo, _hi, z, sw) in report.items():
            assert abs(med - FORMATION_R) < 0.3 * FORMATION_R, (
                f"{v} median {med:.1f} m from t1, ordered {FORMATION_R:g}"
            )
            assert sw > 45.0, f"{v} went {sw:.0f} deg round t1 in 40 s"
            assert abs(z - TAKEOFF_Z) < 3.0, f"{v} at {z:.1f} m"
        assert min_sep > 5.0, f"two copters came within {min_sep:.1f} m"
        for s in sitls:
            assert s.alive(), f"SITL instance {s.instance} exited:\n{s.output()[-2000:]}"
    finally:
        probe.node.destroy_timer(world_timer)
        probe.node.destroy_publisher(world)
        stop(sitls, monitors)
