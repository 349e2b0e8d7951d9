"""A pymavlink peer that plays PX4 SITL flies the JSBSim F450 through px4_hil's simulator MAVLink interface.

Like PX4's simulator_mavlink it connects by TCP to the simulator's port, sends a heartbeat and then
HIL_ACTUATOR_CONTROLS with the lockstep flag, one per HIL_SENSOR. Checked (tests/helpers/hil_peer.py,
shared with the serial test test_hil_serial_peer.py): lockstep (one physics step of 4 ms per actuator
message, nothing without one), HIL_SENSOR / HIL_GPS against the ground truth the node publishes on
/<id>/sim/truth_odom at the same simulated time (position, velocity, body rates, attitude through
the magnetometer, pressure altitude, gravity at rest, the climb explained by the accelerometer), and
that motor commands move the aircraft the PX4 quad-x way.
"""

from __future__ import annotations

from helpers.hil_peer import (
    NODE_ARGS,
    Px4Peer,
    SocketStream,
    Truth,
    engage_lockstep,
    fly_f450_in_lockstep,
    free_tcp_port,
)


def test_pymavlink_peer_playing_px4_flies_the_f450_through_hil_in_lockstep(launcher, probe):
    port = free_tcp_port()
    node = launcher.run(
        "uav_sim_bridge", "px4_hil", "-p", "vehicle_id:=hil1", "-p", f"port:={port}", *NODE_ARGS, name="px4_hil"
    )
    truth = Truth(probe, "hil1")
    peer = Px4Peer(SocketStream(port, timeout=60.0))
    engage_lockstep(peer)
    fly_f450_in_lockstep(peer, truth)
    peer.stream.close()
    assert node.alive(), node.output()[-2000:]
