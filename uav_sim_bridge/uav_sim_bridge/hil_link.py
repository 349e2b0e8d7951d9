"""Byte links of ``px4_hil`` to its autopilot: an accepted TCP connection (PX4 SITL) or a serial port (HITL).

Both look the same to the node's loop (``nodes/px4_hil.py``): :meth:`fileno` to wait on with
``select``, :meth:`read` what arrived, :meth:`write` a burst of frames; a link that is gone raises
:class:`LinkLost` with the reason. No ROS, no protocol (that is ``hil.py``'s ``HilSession``).

=======  ==========================================================================================
tcp      one connection accepted on ``4560 + instance`` (PX4's simulator_mavlink connects); writes
         block up to 5 s (a peer that stops reading that long is gone); EOF or a reset ends it
serial   ``device`` at ``baud``, raw 8N1, no flow control (a flight controller's USB port in HITL):
         the project's serial transport (``mavlink_transport.SerialPort``, also ``mavlink_bridge``'s),
         non-blocking; an I/O error or a hang-up (unplugged, the pty's other end closed) ends it and
         the port is re-opened after a back-off (1 s doubling to 8 s). The device need not exist at
         start; frames that do not fit the 64 kB output buffer (the autopilot is not reading, or the
         baud rate is too low for the message rates) are dropped and counted.
=======  ==========================================================================================
"""

from __future__ import annotations

import socket

from uav_sim_bridge.mavlink_link import SERIAL, LinkUrl, LinkUrlError, parse_link_url
from uav_sim_bridge.mavlink_transport import SerialPort

TCP_WRITE_TIMEOUT = 5.0  # s: a peer that stops reading for this long is gone

# MAVLink 2 frame sizes (header 10 + payload + checksum 2, unsigned; zero-trimmed payloads are shorter)
_FRAME_BYTES = {"HIL_SENSOR": 77, "HIL_GPS": 51, "HIL_STATE_QUATERNION": 76}


class LinkLost(Exception):
    """The autopilot link is gone; the message says why."""


def serial_url(device: str, baud: int) -> LinkUrl:
    """The serial link of ``device`` at ``baud``; ValueError saying what is wrong (relative path, odd baud)."""
    try:
        url = parse_link_url(f"serial:{device}:{baud}")  # mavlink_bridge's serial URL: the same checks
    except LinkUrlError as exc:
        raise ValueError(f"parameters 'serial_device' / 'baud': {exc}") from None
    assert url.scheme == SERIAL
    return url


def output_bytes_per_second(physics_rate: float, gps_rate: float, state_rate: float) -> float:
    """Upper bound of what the simulator sends per second of simulated time (MAVLink 2, unsigned)."""
    return (
        physics_rate * _FRAME_BYTES["HIL_SENSOR"]
        + gps_rate * _FRAME_BYTES["HIL_GPS"]
        + state_rate * _FRAME_BYTES["HIL_STATE_QUATERNION"]
    )


class TcpHilLink:
    """One accepted TCP connection from PX4 SITL."""

    def __init__(self, conn: socket.socket, peer: tuple[str, int]) -> None:
        self.conn = conn
        self.name = f"tcp {peer[0]}:{peer[1]}"
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        conn.settimeout(TCP_WRITE_TIMEOUT)

    def fileno(self) -> int:
        return self.conn.fileno()

    def read(self) -> bytes:
        try:
            data = self.conn.recv(65536)
        except (ConnectionError, TimeoutError) as exc:
            raise LinkLost(str(exc)) from None
        if not data:
            raise LinkLost("the autopilot closed the connection")
        return data

    def write(self, data: bytes) -> None:
        try:
            self.conn.sendall(data)
        except (ConnectionError, TimeoutError) as exc:
            raise LinkLost(str(exc)) from None

    def poll(self, now: float) -> None:
        """Nothing to do: a TCP link is accepted whole and written synchronously."""

    def close(self) -> None:
        self.conn.close()


class SerialHilLink(SerialPort):
    """A serial port to a flight controller in HITL (see the module doc); :meth:`poll` opens and re-opens it."""

    def __init__(self, url: LinkUrl) -> None:
        super().__init__(url, max_chunks=64, max_backoff=8.0)
        self.name = f"serial {url.device} at {url.baud} baud"
        self.lost_reason = ""

    def fileno(self) -> int:
        if self._fd is None:
            raise LinkLost(self.lost_reason or "the serial port is closed")
        return self._fd

    def drain_log(self) -> list[str]:
        return [line for line in super().drain_log() if not line.endswith(": re-opened")]  # the node says it

    def _fail(self, why: str) -> None:
        self.lost_reason = why
        super()._fail(why)

    def read(self) -> bytes:
        data = b"".join(d for d, _ in self.receive())
        if not self.connected:
            raise LinkLost(self.lost_reason)
        return data

    def write(self, data: bytes) -> None:
        self.send(data)  # False: dropped (buffer full, counted in dropped_bytes) or the port failed
        if not self.connected:
            raise LinkLost(self.lost_reason)
