"""px4_hil's serial link (HITL) without ROS: the lockstep flag PX4's HITL stream misuses, the link on a pty."""

from __future__ import annotations

import os
import select
import time
import tty

import pytest
from test_hil import FakeVehicle, Peer  # the scripted vehicle and autopilot of the protocol's own tests

from uav_sim_bridge.hil import EXACT, HilConfig, HilSession
from uav_sim_bridge.hil_link import LinkLost, SerialHilLink, output_bytes_per_second, serial_url

PX4_HITL_QUAD_FLAGS = 0b1111  # PX4's HIL_ACTUATOR_CONTROLS stream: bit i = output i is a motor (HIL_ACT_FUNCi)


def _hitl_actuators(peer: Peer, controls) -> bytes:
    c = list(controls) + [0.0] * (16 - len(controls))
    return peer.mav.hil_actuator_controls_encode(0, c, 129, PX4_HITL_QUAD_FLAGS).pack(peer.mav)


def test_with_the_lockstep_flag_ignored_a_hitl_motor_bitmask_free_runs_on_the_newest_outputs():
    v, peer = FakeVehicle(), Peer()
    session = HilSession(v, HilConfig(noise=EXACT, lockstep_flag=False))
    session.receive(_hitl_actuators(peer, [0.2] * 4) + _hitl_actuators(peer, [0.6] * 4))
    session.advance()
    assert not session.lockstep and session.ready()  # never waits for the next actuator message
    session.advance()
    assert v.steps == 2 and [c.controls[0] for c in v.applied[1:]] == pytest.approx([0.6, 0.6])
    assert not any("lockstep on" in line for line in session.drain_log())
    # The same bytes with the flag honoured (PX4 SITL over TCP) engage the lockstep
    strict = HilSession(FakeVehicle(), HilConfig(noise=EXACT))
    strict.receive(_hitl_actuators(peer, [0.2] * 4))
    strict.advance()
    assert strict.lockstep and not strict.ready()


def test_garbage_is_counted_with_a_reason_and_the_next_frame_still_parses():
    session, peer = HilSession(FakeVehicle(), HilConfig(noise=EXACT)), Peer()
    junk = bytes(range(256)) * 4 + b"\x00" * 300  # zeros after it: a fake frame header cannot swallow the next frame
    session.receive(junk + peer.actuators([0.3] * 4))
    assert session.received["bad"] > 0 and session.bad_reason
    assert session.received["HIL_ACTUATOR_CONTROLS"] == 1 and session.lockstep


def test_serial_url_refuses_what_a_serial_port_cannot_be():
    assert str(serial_url("/dev/ttyACM0", 921600)) == "/dev/ttyACM0:921600"
    with pytest.raises(ValueError, match="absolute path"):
        serial_url("ttyACM0", 921600)
    with pytest.raises(ValueError, match="baud rate 12345 is not one of"):
        serial_url("/dev/ttyACM0", 12345)


def test_output_rate_estimate_is_what_a_session_sends():
    session = HilSession(FakeVehicle(), HilConfig(noise=EXACT, gps_rate=10.0, state_rate=50.0))
    sent = sum(len(session.advance()) for _ in range(250))  # 1 s at 250 Hz
    est = output_bytes_per_second(250.0, 10.0, 50.0)
    assert 0.8 * est <= sent <= est  # an upper bound, within 20 %


def _wait_open(link: SerialHilLink, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while not link.connected:
        assert time.monotonic() < deadline, f"the port did not open in {timeout:g} s: {link.drain_log()}"
        link.poll(time.monotonic())
        time.sleep(0.05)


def test_serial_link_on_a_pty_waits_for_the_device_and_reopens_it_after_it_disappeared(tmp_path):
    dev = tmp_path / "ttyHIL"  # a stable name (as /dev/serial/by-id/...) for ptys that come and go
    link = SerialHilLink(serial_url(str(dev), 921600))
    link.poll(time.monotonic())  # not there yet: no exception, a retry is scheduled
    assert not link.connected and "cannot open" in "\n".join(link.drain_log())
    with pytest.raises(LinkLost):
        link.fileno()
    fds = []
    try:
        for round_ in range(2):
            master, slave = os.openpty()
            fds += [master, slave]
            tty.setraw(master)
            tty.setraw(slave)
            tmp = tmp_path / "ttyHIL.new"
            tmp.symlink_to(os.ttyname(slave))
            os.replace(tmp, dev)
            _wait_open(link, 10.0)
            link.write(b"\xfd\x01sensors")
            got, deadline = b"", time.monotonic() + 2.0
            while len(got) < 9 and time.monotonic() < deadline:
                if select.select([master], [], [], 0.1)[0]:
                    got += os.read(master, 100)
            assert got == b"\xfd\x01sensors"
            os.write(master, b"actuators")
            assert _read_some(link, 9) == b"actuators"
            os.close(master)  # the device disappears: the next read fails with the reason
            os.close(slave)
            fds.clear()
            with pytest.raises(LinkLost, match="read error"):
                _read_some(link, 1)
            assert not link.connected, round_
    finally:
        link.close()
        for fd in fds:
            os.close(fd)


def _read_some(link: SerialHilLink, n: int, timeout: float = 2.0) -> bytes:
    got, deadline = b"", time.monotonic() + timeout
    while len(got) < n and time.monotonic() < deadline:
        if select.select([link], [], [], 0.1)[0]:
            got += link.read()
    return got
