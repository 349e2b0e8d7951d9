"""Link loss in flight with a real ArduCopter SITL, and recovery after the autopilot restarts.

The copter takes off through level 1 and flies to a point; then its SITL process is
killed (SIGKILL: the autopilot is gone, as on a power loss or a crash). Checked:
the bridge's heartbeat-loss FaultReport and ``link_ok`` false within ``link_timeout``
+ 1 s; every order to level 1 refused with the reason while the link is down; the
autopilot restarted in its run directory (parameters kept, as a reboot does): the
bridge reconnects by itself, ``link_ok`` comes back with a FaultReport ``active`` false,
and a new takeoff order is flown by the restarted autopilot (its own telemetry on its
second port). Printed: detection time, reconnect time, the second takeoff's altitude.
"""

from __future__ import annotations

import os
import time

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

SPEEDUP = float(os.environ.get("UAV_SITL_SPEEDUP", "3"))
INSTANCE = 6
LINK_TIMEOUT = 3.0


def rel_alt(mon: Monitor) -> float:
    g = mon.latest("GLOBAL_POSITION_INT")
    return float("nan") if g is None else g.relative_alt * 1e-3


def take_off(probe, statuses, mon, z: float) -> float:
    t0 = time.monotonic()
    while True:
        if statuses["uav6"] and statuses["uav6"][-1].vehicle_model == "quadrotor" and statuses["uav6"][-1].link_ok:
            res = order(probe, "uav6", order="takeoff", altitude=z)
            if res.accepted:
                break
            assert refusal_passes(res.message), res.message
        probe.spin_for(0.5)
        assert time.monotonic() - t0 < 90.0, "takeoff order not accepted"
    probe.spin_until(lambda: rel_alt(mon) > z - 0.5, 180.0, f"the copter at {z:g} m (its own telemetry)")
    probe.spin_for(2.0)
    return rel_alt(mon)


@pytest.mark.scenario
def test_sitl_copter_link_loss_refusals_and_recovery_after_restart(launcher, probe, tmp_path):
    from uav_team_common import names
    from uav_team_msgs.msg import FaultReport

    sitl_dir_or_skip()
    run = tmp_path / "copter"
    sitl = start_sitl("copter", INSTANCE, home_of(0.0), run, speedup=SPEEDUP)
    mons: list[Monitor] = []
    try:
        launcher.run(
            "uav_sim_bridge", "mavlink_bridge", "-p", f"links:=['uav6=tcp://127.0.0.1:{sitl.port}']", *origin_args(),
            "-p", "heartbeat_rate:=2.0", "-p", f"link_timeout:={LINK_TIMEOUT}", name="bridge",
        )  # fmt: skip
        launcher.run("uav_level1_vehicle", "level1_stack", args=("--vehicles", "uav6"), name="level1")
        mons.append(Monitor(sitl.monitor_port))
        statuses = subscribe_status(probe, ["uav6"])
        faults = probe.subscribe(FaultReport, names.vehicle_topic("uav6", names.FDI_FAULTS), names.EVENT_QOS)
        alt1 = take_off(probe, statuses, mons[0], 20.0)
        order_ok(probe, "uav6", order="goto", position=(30.0, 10.0, 25.0), speed=5.0)
        probe.spin_until(
            lambda: abs(enu_of(mons[0].latest("GLOBAL_POSITION_INT"))[0] - 30.0) < 2.0,
            120.0,
            "the copter near its point",
        )

        # --- the autopilot dies in flight
        mons[0].close()
        t_kill = time.monotonic()
        sitl.kill()
        probe.spin_until(
            lambda: any(f.fault == FaultReport.FAULT_HEARTBEAT_LOSS and f.active for f in faults),
            LINK_TIMEOUT + 5.0,
            "a heartbeat-loss FaultReport",
        )
        t_fault = time.monotonic()
        probe.spin_until(lambda: not statuses["uav6"][-1].link_ok, 3.0, "autopilot/status link_ok false")
        detect = t_fault - t_kill
        refusals = {}
        for o, fields in (
            ("goto", {"position": (0.0, 0.0, 30.0), "speed": 5.0}),
            ("rtl", {}),
            ("takeoff", {"altitude": 30.0}),
            ("land", {}),
        ):
            res = order(probe, "uav6", order=o, **fields)
            assert not res.accepted, f"{o} accepted while the link is down: {res.message}"
            assert "autopilot link is down" in res.message, res.message
            refusals[o] = res.message
        lost = next(f for f in faults if f.fault == FaultReport.FAULT_HEARTBEAT_LOSS and f.active)
        print(
            f"\nlink loss reported {detect:.2f} s after the kill, heartbeat age {lost.residual:.2f} s "
            f"(link_timeout {LINK_TIMEOUT:g} s); refusal: {refusals['goto']}"
        )
        assert lost.residual >= LINK_TIMEOUT
        assert detect <= LINK_TIMEOUT + 1.5

        # --- the autopilot restarts (parameters kept) and is adopted again
        t_restart = time.monotonic()
        sitl = start_sitl("copter", INSTANCE, home_of(0.0), run, speedup=SPEEDUP, wipe=False)
        probe.spin_until(lambda: statuses["uav6"][-1].link_ok, 60.0, "link_ok again after the restart")
        t_back = time.monotonic()
        probe.spin_until(
            lambda: any(f.fault == FaultReport.FAULT_HEARTBEAT_LOSS and not f.active for f in faults),
            5.0,
            "the heartbeat-loss FaultReport cleared",
        )
        mons.append(Monitor(sitl.monitor_port))
        back = next(f for f in faults if f.fault == FaultReport.FAULT_HEARTBEAT_LOSS and not f.active)
        print(
            f"link back {t_back - t_restart:.2f} s after the restart ({t_back - t_kill:.1f} s after the kill; "
            f"outage {back.residual:.1f} s without heartbeat)"
        )
        alt2 = take_off(probe, statuses, mons[1], 20.0)
        print(f"takeoff before the loss {alt1:.2f} m, after the restart {alt2:.2f} m (ordered 20 m)")
        assert abs(alt1 - 20.0) < 1.0 and abs(alt2 - 20.0) < 1.0
        assert sitl.alive(), f"the restarted SITL exited:\n{sitl.output()[-2000:]}"
        order_ok(probe, "uav6", order="land")
        probe.spin_until(lambda: rel_alt(mons[1]) < 0.5, 120.0, "landed")
    finally:
        for m in mons:
            m.close()
        sitl.kill()
