"""MAVLink 2 signing set up with a real ArduCopter SITL over the link, and unsigned commands refused by it.

The bridge starts with a key file and ``signing_setup`` true: it adopts the autopilot
(unsigned at first), sends SETUP_SIGNING with the key over SITL's SERIAL0 (ArduPilot
treats channel 0 as its USB port: the trusted one), and from the autopilot's first
signed frame on refuses every unsigned frame. The flight then runs on signed frames
only (takeoff through level 1). On SITL's SERIAL2 (5763+10*I, a telemetry port) a
client without the key sends DO_SET_MODE LAND: no ACK, the mode stays; the same client
with a wrong key: the same; with the key: ACCEPTED and the copter lands (the positive
control). The independent monitor on SERIAL1 signs with the key too (ArduPilot refuses
its unsigned telemetry requests once signing is on).
"""

from __future__ import annotations

import os
import time

import pytest

from helpers.sitl import (
    Monitor,
    home_of,
    order,
    origin_args,
    setup_signing_ahead,
    sitl_dir_or_skip,
    start_sitl,
    subscribe_status,
)

SPEEDUP = float(os.environ.get("UAV_SITL_SPEEDUP", "3"))
INSTANCE = 8
KEY = bytes(range(101, 133))
GUIDED, LAND = 4, 9  # ArduCopter custom modes


def _client(port: int, key: bytes | None, sysid: int):
    from pymavlink import mavutil

    c = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=sysid, source_component=191)
    if key is not None:
        setup_signing_ahead(c, key, sysid % 256)
    return c


def _command_answer(c, target: tuple[int, int], command: int, params, timeout: float):
    """Send a COMMAND_LONG; the COMMAND_ACK result, or None if none came."""
    c.mav.command_long_send(target[0], target[1], command, 0, *params)
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        m = c.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.2)
        if m is not None and m.command == command:
            return m.result
    return None


@pytest.mark.scenario
def test_sitl_signing_set_up_over_the_link_and_unsigned_commands_refused(launcher, probe, tmp_path):
    from pymavlink.dialects.v20 import ardupilotmega as mav

    sitl_dir_or_skip()
    key_file = tmp_path / "team.key"
    key_file.write_bytes(KEY)
    key_file.chmod(0o600)
    sitl = start_sitl("copter", INSTANCE, home_of(0.0), tmp_path / "copter", speedup=SPEEDUP)
    mon = None
    clients = []
    try:
        launcher.run(
            "uav_sim_bridge", "mavlink_bridge", "-p", f"links:=['uav8=tcp://127.0.0.1:{sitl.port}']", *origin_args(),
            "-p", "heartbeat_rate:=2.0", "-p", f"signing_key_file:={key_file}", "-p", "signing_setup:=true",
            name="bridge",
        )  # fmt: skip
        bridge = launcher.procs[-1]
        launcher.run("uav_level1_vehicle", "level1_stack", args=("--vehicles", "uav8"), name="level1")
        statuses = subscribe_status(probe, ["uav8"])
        probe.spin_until(lambda: "the autopilot signs its frames" in bridge.output(), 60.0, "the autopilot signing")
        mon = Monitor(sitl.monitor_port, key=KEY)
        t0 = time.monotonic()
        while True:
            if statuses["uav8"] and statuses["uav8"][-1].vehicle_model == "quadrotor":
                res = order(probe, "uav8", order="takeoff", altitude=20.0)
                if res.accepted:
                    break
            probe.spin_for(0.5)
            assert time.monotonic() - t0 < 90.0, "takeoff not accepted"

        def alt() -> float:
            g = mon.latest("GLOBAL_POSITION_INT")
            return float("nan") if g is None else g.relative_alt * 1e-3

        probe.spin_until(lambda: alt() > 19.5, 180.0, "the copter at 20 m on a signed link")
        assert mon.latest("HEARTBEAT").custom_mode == GUIDED
        target = (sitl.system_id, 1)
        serial2 = sitl.port + 3
        land = (1.0, float(LAND), 0, 0, 0, 0, 0)
        answers = {}
        # one client at a time: SITL's TCP serial port serves a single connection
        for name, key, sysid in (("unsigned", None, 201), ("wrong key", bytes(32 - i for i in range(32)), 202)):
            c = _client(serial2, key, sysid)
            clients.append(c)
            if key is None:
                assert c.recv_match(type="HEARTBEAT", blocking=True, timeout=10) is not None  # it hears the autopilot
            answers[name] = _command_answer(c, target, mav.MAV_CMD_DO_SET_MODE, land, 3.0)
            probe.spin_for(1.0)
            assert mon.latest("HEARTBEAT").custom_mode == GUIDED, f"a {name} DO_SET_MODE changed the mode"
            assert alt() > 19.0
            c.close()
            clients.remove(c)
        print(f"\nDO_SET_MODE LAND on SERIAL2: ACK {answers} (None = no answer), mode stayed GUIDED at {alt():.1f} m")
        assert answers == {"unsigned": None, "wrong key": None}
        signed = _client(serial2, KEY, 203)
        clients.append(signed)
        result = _command_answer(signed, target, mav.MAV_CMD_DO_SET_MODE, land, 5.0)
        assert result == mav.MAV_RESULT_ACCEPTED, f"signed DO_SET_MODE answered {result}"
        probe.spin_until(lambda: mon.latest("HEARTBEAT").custom_mode == LAND, 10.0, "mode LAND from the signed client")
        diag = bridge.output()
        assert "SETUP_SIGNING" in diag
        print("the signed client's DO_SET_MODE LAND: ACCEPTED, mode LAND")
        assert sitl.alive()
    finally:
        for c in clients:
            c.close()
        if mon is not None:
            mon.close()
        sitl.kill()
