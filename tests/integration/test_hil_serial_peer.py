"""px4_hil over a serial line (HITL), without hardware: the node opens a pseudo-terminal's slave side by name,
a pymavlink peer playing PX4 is on the master side.

1. ``serial_lockstep:=true``: the F450 flight of the TCP test (tests/helpers/hil_peer.py: lockstep, sensors
   against /hil2/sim/truth_odom, quad-x responses) over the pty, with garbage on the line first, and the
   device disappearing and coming back while the aircraft waits on the ground: the node stays up, says so,
   re-opens it and goes on from the same simulated time.
2. The default (HITL): the flags PX4's HITL stream sends (a motor bitmask, bit 0 set) do not engage the
   lockstep: the simulator free-runs at real time on the newest outputs, sensors keep coming without
   actuator messages, and the armed motors lift the aircraft.
"""

from __future__ import annotations

import os
import random
import time
import tty
from pathlib import Path

import numpy as np
import pytest

from helpers.hil_peer import (
    DT_US,
    NODE_ARGS,
    ORIGIN,
    FdStream,
    Px4Peer,
    Truth,
    engage_lockstep,
    fly_f450_in_lockstep,
    stamp_us,
)
from uav_sim_bridge import frames
from uav_sim_bridge.hil import FIELDS_BARO


class Pty:
    """A pseudo-terminal pair in raw mode behind a stable symlink (as /dev/serial/by-id/... is for a USB port)."""

    def __init__(self, link: Path) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.master)
        tty.setraw(self.slave)
        tmp = link.with_name(link.name + ".new")
        tmp.unlink(missing_ok=True)
        tmp.symlink_to(os.ttyname(self.slave))
        os.replace(tmp, link)

    def close(self) -> None:
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


def _wait_log(node, text: str, timeout: float, count: int = 1) -> None:
    deadline = time.monotonic() + timeout
    while node.output().count(text) < count:
        assert node.alive(), node.output()[-3000:]
        assert time.monotonic() < deadline, (
            f"no {text!r} ({count}x) in the node's log in {timeout:g} s:\n" + (node.output()[-3000:])
        )
        time.sleep(0.1)


def test_pymavlink_peer_on_a_pty_flies_the_f450_in_lockstep_through_garbage_and_a_lost_device(
    launcher, probe, tmp_path
):
    dev = tmp_path / "ttyHIL"
    pty = Pty(dev)
    node = launcher.run(
        "uav_sim_bridge", "px4_hil", "-p", "vehicle_id:=hil2", "-p", f"serial_device:={dev}", "-p", "baud:=921600",
        "-p", "serial_lockstep:=true", *NODE_ARGS, name="px4_hil_serial",
    )  # fmt: skip
    truth = Truth(probe, "hil2")
    stream = FdStream(pty.master)
    try:
        assert stream.recv(30.0), "no sensor bytes on the serial line within 30 s"  # the node opened the device
        rng = random.Random(3)
        stream.send(bytes(rng.getrandbits(8) for _ in range(3000)) + b"\x00" * 300)  # noise, then a quiet line
        peer = Px4Peer(stream)
        engage_lockstep(peer)
        _wait_log(node, "unreadable MAVLink frames skipped", 10.0)

        def lose_and_restore_the_device() -> None:
            nonlocal pty
            t_before = peer.last_t
            pty.close()  # unplugged
            _wait_log(node, "autopilot link lost: read error", 10.0)
            _wait_log(node, "cannot open", 15.0)  # gone for a while: the node retries and says it cannot open it
            pty = Pty(dev)
            peer.stream = FdStream(pty.master)
            _wait_log(node, "autopilot link open", 20.0, count=2)
            boot = engage_lockstep(peer)
            assert boot[0] == t_before  # the same state again, then on from there: time did not move meanwhile

        fly_f450_in_lockstep(peer, truth, on_ground=lose_and_restore_the_device)
        log = node.output()
        assert "lockstep on" in log and "cannot open" in log, log[-3000:]
        assert node.alive(), log[-2000:]
    finally:
        pty.close()


def test_hitl_default_free_runs_at_real_time_whatever_the_motor_bitmask_flags_say(launcher, probe, tmp_path):
    dev = tmp_path / "ttyACM0"
    pty = Pty(dev)
    node = launcher.run(
        "uav_sim_bridge", "px4_hil", "-p", "vehicle_id:=hil3", "-p", f"serial_device:={dev}", *NODE_ARGS,
        name="px4_hil_hitl",
    )  # fmt: skip
    truth = Truth(probe, "hil3")
    try:
        peer = Px4Peer(FdStream(pty.master), flags=0b1111)  # PX4's HITL stream: MAIN1..4 are motors
        assert peer.read(30.0), "no sensors on the serial line within 30 s"
        msgs: list = []
        t0 = time.monotonic()
        while time.monotonic() - t0 < 3.0:  # an FC on its own clock: 50 Hz of outputs, not one per sensor
            peer.send_controls([0.7] * 4, armed=True)
            msgs += peer.read(0.02)
        quiet: list = []
        t1 = time.monotonic()
        while time.monotonic() - t1 < 1.0:  # no actuator messages: a free-running simulator goes on anyway
            quiet += peer.read(0.1)
        sensors = [m.time_usec for m in msgs + quiet if m.get_type() == "HIL_SENSOR"]
        assert all(b - a == DT_US for a, b in zip(sensors, sensors[1:], strict=False)), "steps of 4 ms, none lost"
        in_quiet = [m for m in quiet if m.get_type() == "HIL_SENSOR"]
        assert len(in_quiet) > 100, len(in_quiet)  # 250 Hz at real time (loaded machine: at least 40 %)
        span = (sensors[-1] - sensors[0]) * 1e-6
        assert 2.0 < span < 4.5 + 0.5, span  # about real time over the 4 s of wall time
        # Sensors = truth at the same simulated time (the truth topic keeps only the newest sample: sample it)
        by_time = {m.time_usec: m for m in msgs + quiet if m.get_type() == "HIL_SENSOR"}
        matched = []
        for _ in range(20):
            probe.spin_for(0.03)
            for m in peer.read(0.05) + peer.read(0.05):
                if m.get_type() == "HIL_SENSOR":
                    by_time[m.time_usec] = m
            matched = [(by_time[stamp_us(o)], o) for o in truth.odom if stamp_us(o) in by_time]
            if len(matched) >= 3:
                break
        assert len(matched) >= 3, f"{len(truth.odom)} truth samples, none at a sensor time seen"
        for s, o in matched:
            p = o.pose.pose.position
            _, _, alt = frames.enu_to_geodetic(p.x, p.y, p.z, ORIGIN)
            if s.fields_updated & FIELDS_BARO == FIELDS_BARO:  # a fresh barometer sample (50 Hz)
                assert s.pressure_alt == pytest.approx(alt, abs=0.01)
            else:  # the last one, at most 16 ms old
                assert s.pressure_alt == pytest.approx(alt, abs=0.5)
            tw = o.twist.twist
            np.testing.assert_allclose(
                [s.xgyro, s.ygyro, s.zgyro], frames.flu_to_frd([tw.angular.x, tw.angular.y, tw.angular.z]), atol=1e-5
            )
        assert max(o.pose.pose.position.z for _, o in matched) > 1.0  # the armed motors at 0.7 lifted it
        assert "lockstep on" not in node.output()
        assert node.alive(), node.output()[-2000:]
    finally:
        pty.close()
